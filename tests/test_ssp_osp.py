"""OSP system structures as shipped (cosim/ssp/osp.py): variable groups from the models'
OspModelDescription.xml, libcosim's functions, proxyfmu sources, initial values, the algorithm.

The systems are made of the C test models ``body`` (a planar rigid body: force and torque in,
velocity and angular velocity out) and ``spring`` (a planar and a torsion spring: velocity in,
force and torque out), each with its ``<model>_OspModelDescription.xml`` (fmus/testmodels/osp.py):
a ``LinearMechanicalPort`` (``Force`` + ``LinearVelocity``) and an ``AngularMechanicalPort``
(``Torque`` + ``AngularVelocity``) on both, a ``Force`` and a ``Generic`` group on the body, a
``Force`` group ``pull`` on the spring.

Tolerance: **bit for bit** against libcosim (libcosimpy 0.0.6). No FMU output here has direct
feedthrough and the base step is 2**-8 s from t0 = 0.5 s (binary fractions, whole nanoseconds),
where libcosim's fixed-step algorithm and our Jacobi master coincide (tests/test_ssp_write.py
explains why); libcosim computes its functions during the transfer of the step, as our master
computes the ``Affine`` and ``Sum`` blocks at the same communication point. libcosim cannot run
``proxyfmu://`` here: it needs DNV's ``proxyfmu`` server executable beside the Python interpreter,
which no package ships (without it libcosim aborts the process); so libcosim runs the same file
with the plain path, and ours runs both, bit for bit the same.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.fmi.isolated import IsolatedFmuBlock
from cosim.ssp import SystemFileError, read_system
from cosim.ssp.osp import GroupMismatch, VariableGroup, pair_variables

libcosimpy = pytest.importorskip("libcosimpy")

STEP, T0, N_STEPS = 2.0**-8, 0.5, 256
WANTED = {
    "body": ["p.x", "p.y", "v.x", "v.y", "theta", "omega"],
    "spring": ["F.x", "F.y", "tau"],
}


def group_link(a: str, b: str) -> str:
    """A VariableGroupConnection between "simulator.group" ``a`` and ``b``."""
    (sa, ga), (sb, gb) = a.split(".", 1), b.split(".", 1)
    return (
        f'\n    <VariableGroupConnection><VariableGroup simulator="{sa}" name="{ga}"/>'
        f'<VariableGroup simulator="{sb}" name="{gb}"/></VariableGroupConnection>'
    )


def signal_link(signal: str, variable: str, group: bool = False) -> str:
    """A SignalConnection (``group``: a SignalGroupConnection) of "function.signal" and "simulator.variable"."""
    (function, name), (simulator, target) = signal.split(".", 1), variable.split(".", 1)
    kind, end, other = (
        ("SignalGroup", "VariableGroup", "SignalGroupConnection")
        if group
        else ("Signal", "Variable", "SignalConnection")
    )
    return (
        f'\n    <{other}><{kind} function="{function}" name="{name}"/>'
        f'<{end} simulator="{simulator}" name="{target}"/></{other}>'
    )


BOND_SIMULATORS = """
    <Simulator name="body" source="body.fmu">
      <InitialValues>
        <InitialValue variable="m"><Real value="2.5"/></InitialValue>
        <InitialValue variable="F_ext.y"><Real value="0.5"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="spring" source="{spring}" stepSize="0.0078125">
      <InitialValues>
        <InitialValue variable="d.x"><Real value="0.1"/></InitialValue>
        <InitialValue variable="phi"><Real value="-0.2"/></InitialValue>
      </InitialValues>
    </Simulator>"""
BOND_CONNECTIONS = group_link("body.linear", "spring.linear") + group_link("spring.angular", "body.angular")


# ----- files and runs --------------------------------------------------------------------------------
@pytest.fixture
def folder(tmp_path, c_fmu) -> Path:
    """A folder with body.fmu, spring.fmu and their OspModelDescription.xml files."""
    for model in ("body", "spring"):
        fmu = c_fmu(model, "2.0")
        shutil.copy(fmu, tmp_path / f"{model}.fmu")
        shutil.copy(fmu.parent / f"{model}_OspModelDescription.xml", tmp_path)
    return tmp_path


def write_osp(folder: Path, simulators: str, connections: str, functions: str = "", algorithm: str = "fixedStep"):
    """An OspSystemStructure.xml in ``folder``; returns its path."""
    path = folder / "OspSystemStructure.xml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">\n'
        f"  <StartTime>{T0}</StartTime>\n  <BaseStepSize>{STEP}</BaseStepSize>\n  <Algorithm>{algorithm}</Algorithm>\n"
        f"  <Simulators>{simulators}\n  </Simulators>\n"
        + (f"  <Functions>{functions}\n  </Functions>\n" if functions else "")
        + f"  <Connections>{connections}\n  </Connections>\n</OspSystemStructure>\n"
    )
    return path


def bond_system(folder: Path, spring: str = "spring.fmu") -> Path:
    return write_osp(folder, BOND_SIMULATORS.format(spring=spring), BOND_CONNECTIONS)


def our_run(path: Path, wanted: dict[str, list[str]]) -> dict[str, np.ndarray]:
    """ "simulator.variable" -> its values at t0 + h .. t0 + N h, from our master."""
    system = read_system(path)
    assert system.simulation == {"t0": T0, "step": STEP}
    try:
        result = Simulation(system.diagram, **system.simulation).run(T0 + N_STEPS * STEP)
        values = {}
        for simulator, variables in wanted.items():
            block = system.components[simulator]
            for variable in variables:
                port, index, _ = block.variable_port(variable)
                values[f"{simulator}.{variable}"] = result[f"{block.name}.{port}"][1:, index or 0]
        return values
    finally:
        for block in system.components.values():
            block.terminate()


def libcosim_run(path: Path, wanted: dict[str, list[str]]) -> dict[str, np.ndarray]:
    """The same from libcosim (``CosimExecution.from_osp_config_file``, last-value observer)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_osp_config_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    references = {
        simulator: {v.name.decode(): v.reference for v in execution.slave_variables(index[simulator])}
        for simulator in wanted
    }
    rows: dict[str, list] = {f"{s}.{v}": [] for s, variables in wanted.items() for v in variables}
    for _ in range(N_STEPS):
        assert execution.step(1)
        for simulator, variables in wanted.items():
            values = observer.last_real_values(index[simulator], [references[simulator][v] for v in variables])
            for variable, value in zip(variables, values):
                rows[f"{simulator}.{variable}"].append(value)
    return {key: np.array(value) for key, value in rows.items()}


def assert_identical(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> None:
    assert ours.keys() == theirs.keys()
    for key in ours:
        np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)


# ----- variable groups ---------------------------------------------------------------------------------
def test_a_variable_group_bond_runs_bit_for_bit_as_libcosim_runs_the_same_file(folder):
    """Two VariableGroupConnections (linear and angular mechanical ports) pair force with force
    and velocity with velocity, each from the output to the input; the initial values of a
    parameter (m), an unconnected input (F_ext.y) and two states (d.x, phi) apply, and the spring
    steps at its own stepSize (2 base steps)."""
    path = bond_system(folder)
    system = read_system(path)
    assert sorted(system.diagram.connections) == sorted(
        [
            ("spring.F_x", "body.F_x"),
            ("spring.F_y", "body.F_y"),
            ("body.v_x", "spring.v_x"),
            ("body.v_y", "spring.v_y"),
            ("spring.tau", "body.tau"),
            ("body.omega", "spring.omega"),
        ]
    )
    assert system.components["spring"].period == 2 * STEP
    assert system.components["body"].input_ports["F_ext_y"].default.tolist() == [0.5]
    result = Simulation(system.diagram, **system.simulation).run(T0 + STEP)
    assert result["spring.F_x"][0, 0] == -8.0 * 0.1  # the spring starts stretched: d.x = 0.1
    assert result["spring.tau"][0, 0] == -2.0 * -0.2
    for block in system.components.values():
        block.terminate()

    ours = our_run(path, WANTED)
    assert np.ptp(ours["body.p.x"]) > 0.05 and np.ptp(ours["body.theta"]) > 0.05  # it moves
    assert ours["body.p.y"][-1] > 0.05  # pushed by F_ext.y
    assert_identical(ours, libcosim_run(path, WANTED))


def test_a_proxyfmu_source_is_hosted_out_of_process_with_the_same_bits(folder):
    plain = our_run(bond_system(folder), WANTED)
    path = bond_system(folder, spring="proxyfmu://localhost?file=spring.fmu")
    system = read_system(path)
    assert isinstance(system.components["spring"], IsolatedFmuBlock)
    assert not isinstance(system.components["body"], IsolatedFmuBlock)
    for block in system.components.values():
        block.terminate()
    assert_identical(our_run(path, WANTED), plain)


def test_the_bond_written_as_an_ssd_with_plain_connections_gives_the_same_bits(folder):
    connections = [
        ("spring", "F.x", "body", "F.x"),
        ("spring", "F.y", "body", "F.y"),
        ("body", "v.x", "spring", "v.x"),
        ("body", "v.y", "spring", "v.y"),
        ("spring", "tau", "body", "tau"),
        ("body", "omega", "spring", "omega"),
    ]
    links = "\n".join(
        f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
        for a, b, c, d in connections
    )

    def component(name: str, values: dict[str, float], step: str = "") -> str:
        connectors = {c[1] for c in connections if name in (c[0], c[2])}
        kinds = {(c[0], c[1]): "output" for c in connections} | {(c[2], c[3]): "input" for c in connections}
        parameters = "".join(
            f'<ssv:Parameter name="{k}"><ssv:Real value="{v}"/></ssv:Parameter>' for k, v in values.items()
        )
        hint = (
            f'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="{step}"/>'
            "</ssc:Annotation></ssd:Annotations>"
            if step
            else ""
        )
        return (
            f'<ssd:Component name="{name}" source="{name}.fmu"><ssd:Connectors>'
            + "".join(f'<ssd:Connector name="{c}" kind="{kinds[(name, c)]}"/>' for c in sorted(connectors))
            + "</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f"<ssv:ParameterSet version='1.0' name='{name}'><ssv:Parameters>{parameters}</ssv:Parameters>"
            f"</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>{hint}"
            "</ssd:Component>"
        )

    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="bond">'
        '<ssd:System name="bond"><ssd:Elements>'
        + component("body", {"m": 2.5, "F_ext.y": 0.5})
        + component("spring", {"d.x": 0.1, "phi": -0.2}, step="0.0078125")
        + f"</ssd:Elements><ssd:Connections>{links}</ssd:Connections></ssd:System>"
        f'<ssd:DefaultExperiment startTime="{T0}"><ssd:Annotations>'
        '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
        f'<osp:FixedStepAlgorithm baseStepSize="{STEP}"/></osp:Algorithm></ssc:Annotation>'
        "</ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>"
    )
    assert_identical(our_run(ssd, WANTED), our_run(bond_system(folder), WANTED))


# ----- functions ---------------------------------------------------------------------------------------
FUNCTION_SIMULATORS = """
    <Simulator name="body" source="body.fmu">
      <InitialValues>
        <InitialValue variable="F.x"><Real value="0.25"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="spring_a" source="spring.fmu">
      <InitialValues><InitialValue variable="d.x"><Real value="0.1"/></InitialValue></InitialValues>
    </Simulator>
    <Simulator name="spring_b" source="proxyfmu://localhost?file=spring.fmu">
      <InitialValues>
        <InitialValue variable="k"><Real value="3.0"/></InitialValue>
        <InitialValue variable="d.y"><Real value="-0.2"/></InitialValue>
        <InitialValue variable="phi"><Real value="0.3"/></InitialValue>
      </InitialValues>
    </Simulator>"""
FUNCTIONS = """
    <LinearTransformation name="half" factor="0.5" offset="0.125"/>
    <Sum name="torques" inputCount="2"/>
    <VectorSum name="forces" inputCount="2" dimension="2"/>"""
FUNCTION_CONNECTIONS = (
    group_link("body.velocity", "spring_a.velocity")
    + group_link("spring_b.velocity", "body.velocity")
    + signal_link("forces.in[0]", "spring_a.pull", group=True)
    + signal_link("forces.in[1]", "spring_b.pull", group=True)
    + signal_link("forces.out", "body.external_force", group=True)
    + signal_link("torques.in[0]", "spring_a.tau")
    + signal_link("torques.in[1]", "spring_b.tau")
    + signal_link("torques.out", "body.tau")
    + signal_link("half.in", "body.omega")
    + signal_link("half.out", "spring_a.omega")
    + '\n    <VariableConnection><Variable simulator="body" name="omega"/>'
    '<Variable simulator="spring_b" name="omega"/></VariableConnection>'
)
FUNCTION_WANTED = {
    "body": WANTED["body"],
    "spring_a": ["F.x", "F.y", "tau"],
    "spring_b": ["F.x", "F.y", "tau"],
}


def test_linear_transformation_sum_and_vector_sum_run_bit_for_bit_as_in_libcosim(folder):
    """Both springs pull the body (VectorSum of their Force groups into its external_force),
    their torques add (Sum), spring_a twists at half the body's rate plus 0.125 rad/s
    (LinearTransformation); velocity groups are nested ones (inside the LinearMechanicalPort),
    found by name; spring_b is proxied (libcosim runs it by its path); body.F.x, an unconnected
    input, starts at 0.25 N."""
    path = write_osp(folder, FUNCTION_SIMULATORS, FUNCTION_CONNECTIONS, FUNCTIONS)
    system = read_system(path)
    connections = set(system.diagram.connections)
    assert {
        ("spring_a.F_x", "forces.u1[0]"),
        ("spring_b.F_y", "forces.u2[1]"),
        ("forces.y[1]", "body.F_ext_y"),
        ("spring_b.tau", "torques.u2"),
        ("torques.y", "body.tau"),
        ("body.omega", "half.u"),
        ("half.y", "spring_a.omega"),
        ("body.omega", "spring_b.omega"),
    } <= connections
    assert (system.diagram.blocks["half"].parameter("factor"), system.diagram.blocks["half"].parameter("offset")) == (
        0.5,
        0.125,
    )
    for block in system.components.values():
        block.terminate()
    ours = our_run(path, FUNCTION_WANTED)
    assert np.ptp(ours["body.theta"]) > 0.01 and np.ptp(ours["body.p.y"]) > 0.01
    plain = write_osp(
        folder,
        FUNCTION_SIMULATORS.replace("proxyfmu://localhost?file=spring.fmu", "spring.fmu"),
        FUNCTION_CONNECTIONS,
        FUNCTIONS,
    )
    assert_identical(ours, libcosim_run(plain, FUNCTION_WANTED))


# ----- errors ------------------------------------------------------------------------------------------
def problems(path: Path) -> str:
    with pytest.raises(SystemFileError) as error:
        read_system(path)
    assert error.value.path == str(path)
    return "\n".join(error.value.problems)


def test_groups_of_different_types_are_an_error_naming_both(folder):
    found = problems(
        write_osp(folder, BOND_SIMULATORS.format(spring="spring.fmu"), group_link("body.linear", "spring.angular"))
    )
    assert "'body.linear' is a LinearMechanicalPort and 'spring.angular' a AngularMechanicalPort" in found
    found = problems(
        write_osp(
            folder, BOND_SIMULATORS.format(spring="spring.fmu"), group_link("body.external_force", "spring.torque")
        )
    )
    assert "'body.external_force' is a Force and 'spring.torque' a Torque" in found


def test_groups_of_different_sizes_are_an_error_naming_both(folder):
    description = folder / "spring_OspModelDescription.xml"
    description.write_text(description.read_text().replace('<Variable ref="v.y" unit="m/s" />', ""))
    found = problems(bond_system(folder))
    assert "'body.linear.velocity' has 2 variable(s) and 'spring.linear.velocity' 1" in found


def test_an_unknown_group_names_the_simulator_and_its_groups(folder):
    found = problems(
        write_osp(folder, BOND_SIMULATORS.format(spring="spring.fmu"), group_link("body.linear", "spring.hull"))
    )
    assert (
        "simulator 'spring' has no variable group 'hull' (its groups: pull, linear, force, velocity, angular" in found
    )


def test_a_missing_osp_model_description_is_an_error_naming_the_file_looked_for(folder):
    (folder / "spring_OspModelDescription.xml").unlink()
    assert "simulator 'spring' has no spring_OspModelDescription.xml (looked beside 'spring.fmu'" in problems(
        bond_system(folder)
    )


def test_ecco_without_its_configuration_and_unknown_algorithms_are_errors_naming_the_file(folder):
    """(The ecco method itself: tests/test_master_ecco.py.)"""
    path = write_osp(folder, BOND_SIMULATORS.format(spring="spring.fmu"), BOND_CONNECTIONS, algorithm="ecco")
    with pytest.raises(SystemFileError) as error:
        read_system(path)
    assert str(path) in str(error.value) and "<EccoConfiguration>: missing" in str(error.value)
    assert "ecco needs power bonds" in str(error.value)
    path = write_osp(folder, BOND_SIMULATORS.format(spring="spring.fmu"), BOND_CONNECTIONS, algorithm="rk4")
    assert "unknown algorithm 'rk4' (libcosim's: fixedStep, ecco)" in problems(path)


def test_bad_sources_and_signals_are_errors_naming_them(folder):
    found = problems(write_osp(folder, BOND_SIMULATORS.format(spring="spring.fmu").replace("0.0078125", "2 ms"), ""))
    assert "simulator 'spring': stepSize='2 ms' is not a number [s]" in found
    found = problems(bond_system(folder, spring="proxyfmu://ship-server:9090?file=spring.fmu"))
    assert (
        "simulator 'spring': source 'proxyfmu://ship-server:9090?file=spring.fmu': a proxy on host 'ship-server'"
        in found
    )
    found = problems(
        write_osp(
            folder,
            BOND_SIMULATORS.format(spring="spring.fmu"),
            signal_link("sum.in[2]", "spring.tau"),
            '<Sum name="sum" inputCount="2"/>',
        )
    )
    assert "function 'sum' has no signal 'in[2]' (it has: in[0], in[1], out)" in found
    assert "function 'sum': input signal(s) in[0], in[1] not connected" in found


def test_pair_variables_matches_nested_groups_by_type_whatever_their_order():
    def port(*order: str) -> VariableGroup:
        nested = {
            "Force": VariableGroup("Force", "f", ["F"]),
            "LinearVelocity": VariableGroup("LinearVelocity", "v", ["v"]),
        }
        return VariableGroup("LinearMechanicalPort", "port", [], [nested[t] for t in order])

    assert pair_variables(port("Force", "LinearVelocity"), port("LinearVelocity", "Force"), "a", "b") == [
        ("F", "F"),
        ("v", "v"),
    ]
    with pytest.raises(GroupMismatch, match="'a' has 1 nested Force group"):
        pair_variables(port("Force", "LinearVelocity"), port("LinearVelocity"), "a", "b")


def test_vector_sum_numeric_type_real_is_read_and_another_is_an_error_naming_the_function(folder):
    """libcosim 0.11's schema has no numericType (it sums reals); newer OSP files write it."""
    real = FUNCTIONS.replace('inputCount="2" dimension', 'inputCount="2" numericType="real" dimension')
    system = read_system(write_osp(folder, FUNCTION_SIMULATORS, FUNCTION_CONNECTIONS, real))
    assert system.diagram.blocks["forces"].input_ports["u1"].size == 2
    for block in system.components.values():
        block.terminate()
    integer = real.replace('numericType="real"', 'numericType="integer"')
    found = problems(write_osp(folder, FUNCTION_SIMULATORS, FUNCTION_CONNECTIONS, integer))
    assert "function <VectorSum name='forces'>: numericType 'integer' is not supported (real only)" in found
