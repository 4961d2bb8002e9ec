"""Systems out: ``cosim export-ssp`` / ``cosim.runs.export.export_ssp`` writes a diagram file as an SSP
archive of our FMUs (and an OSP system structure), and other masters run it.

What is shown, and to which tolerance (docs/fmu.md, "Systems: SSP and OSP export"):

* **libcosim** (libcosimpy 0.0.6, ``CosimExecution.from_ssp_file`` and ``from_osp_config_file``)
  runs ``diagrams/first_order.py`` (2 s) and ``diagrams/path_following.py`` (default scenario, 1 s,
  the plant at 1 kHz, direction control at 500 Hz, guidance and thrusters at 100 Hz). The SSP and
  the OSP run give the same bits, and both give **bit for bit** what ``emulate_libcosim`` below
  computes with our native blocks, a transcription of libcosim's fixed-step algorithm: every FMU
  steps from t_k with the inputs transferred at the end of the previous step, its outputs are read
  right after its doStep (so an output with direct feedthrough comes from the inputs of t_k, not of
  t_k+1), a simulator with step m h transfers at the end of its step, a connection only when the
  step counter is a multiple of the lcm of both decimation factors, the time is t0 + k h counted in
  whole nanoseconds and given to the FMU as k h_ns / 1e9, the step as t_k+1 - t_k.
* Against **our native Jacobi master** (``Simulation``) the results differ because of that read
  order, not of the FMUs: our master computes feedthrough outputs from the inputs at the same
  communication point, libcosim's are one step old (for a sampled block one of its periods). In
  first_order the loop has two feedthrough blocks, so libcosim runs x_k+1 = x_k + 2 h (1 - x_k-2)
  where we run x_k+1 = x_k + 2 h (1 - x_k): measured max |plant.y - native| = 1.48e-3 over 2 s. In
  path_following the controllers' first samples are computed from 10 ms old inputs: the end
  effector is within 1.1 mm of the native run (at t = 0.47 s), the joint torques differ by 3.6 N m at
  t = 10 ms, decaying to 0.02 N m at 1 s.
* Where the semantics coincide -- no output with direct feedthrough, sampled blocks whose periods
  divide each other, a step that is a binary fraction of a second and a whole number of
  nanoseconds (2**-9 s) -- libcosim equals our native master **bit for bit**; with a step of 1 ms the
  same system differs in the last bits only, 4.4e-16 at most (libcosim's t_k+1 - t_k is not the
  double 1e-3 in 992 of 1000 steps).
* **fmpy** (``fmpy.ssp.simulation.simulate_ssp``) runs first_order bit for bit as ``emulate_fmpy``
  says: the libcosim read order, but every input starts at 0.0 (no initial outputs are read), the
  time is accumulated and every component steps at the master step (no rates); 5.99e-3 from our
  run at t = 3 ms. path_following cannot run there: guidance gets the zero quaternion at its first
  step.
"""

from __future__ import annotations

import math
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.cli import main
from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters, simulation_defaults
from cosim.errors import CosimError
from cosim.runs.export import export_ssp
from cosim.ssp.write import SspExportError

pytest.importorskip("pythonfmu")
libcosimpy = pytest.importorskip("libcosimpy")

ROOT = Path(__file__).resolve().parents[1]
FIRST_ORDER = ROOT / "diagrams" / "first_order.py"
PATH_FOLLOWING = ROOT / "diagrams" / "path_following.py"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
OSPA = "{http://opensimulationplatform.com/SSP/OSPAnnotations}"


# ----- running a system in libcosim and fmpy -----------------------------------------------------
def element_names(port) -> list[str]:
    return [port.name] if port.size == 1 else [f"{port.name}[{i + 1}]" for i in range(port.size)]


def libcosim_run(path: Path, diagram, n_steps: int, *, osp: bool = False) -> dict[str, np.ndarray]:
    """Every output of every component after each of ``n_steps`` base steps of libcosim (the
    last-value observer after ``step(1)``): ``"block.port" -> (n_steps, size)``."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_osp_config_file(str(path)) if osp else CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    assert sorted(index) == sorted(diagram.blocks)
    wanted = {}
    for name, block in diagram.blocks.items():
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index[name])}
        wanted[name] = [(port.name, [refs[n] for n in element_names(port)]) for port in block.output_ports.values()]
    rows: dict[str, list] = {f"{b}.{p}": [] for b, ports in wanted.items() for p, _ in ports}
    for _ in range(n_steps):
        assert execution.step(1)
        for name, ports in wanted.items():
            values = observer.last_real_values(index[name], [r for _, refs in ports for r in refs])
            start = 0
            for port, refs in ports:
                rows[f"{name}.{port}"].append(values[start : start + len(refs)])
                start += len(refs)
    return {k: np.array(v, dtype=float) for k, v in rows.items()}


def _links(diagram):
    for source, destination in diagram.connections:
        assert "[" not in source + destination, "the emulations connect whole ports"
        yield (*source.split("."), *destination.split("."))


def _start_inputs(block, zero: bool) -> dict[str, np.ndarray]:
    return {
        p.name: np.zeros(p.size) if zero or p.default is None else p.default.astype(float)
        for p in block.input_ports.values()
    }


def emulate_libcosim(diagram, step: float, n_steps: int, t0: float = 0.0) -> dict[str, np.ndarray]:
    """libcosim's fixed-step algorithm (libcosim 0.11: fixed_step_algorithm.cpp, slave_simulator.cpp,
    fmi/v2/fmu.cpp) run on our native blocks, recorded as ``libcosim_run`` records."""
    blocks, links = diagram.blocks, list(_links(diagram))
    h_ns, t0_ns = round(step * 1e9), round(t0 * 1e9)
    decimation = {n: 1 if b.period is None else round(b.period * 1e9) // h_ns for n, b in blocks.items()}
    held = {n: _start_inputs(b, zero=False) for n, b in blocks.items()}  # what each FMU holds
    pending: dict[str, dict] = {n: {} for n in blocks}  # set, applied at its next call
    outputs: dict[str, dict] = {}

    def apply(name: str) -> dict[str, np.ndarray]:
        held[name].update(pending[name])
        pending[name] = {}
        return {k: v.copy() for k, v in held[name].items()}

    def transfer(counter: int) -> None:
        for sb, sp, db, dp in links:
            if counter % decimation[sb] == 0 and counter % math.lcm(decimation[sb], decimation[db]) == 0:
                pending[db][dp] = outputs[sb][sp].copy()

    for block in blocks.values():
        block.initialize(t0)
    for _ in range(len(blocks) + 1):  # N initialization iterations, then start_simulation
        for name, block in blocks.items():
            outputs[name] = block.compute_outputs(t0, apply(name))
        transfer(0)
    visible = dict(outputs)  # what the observer has: outputs of finished steps
    rows: dict[str, list] = {f"{b}.{p}": [] for b, blk in blocks.items() for p in blk.output_ports}
    for counter in range(n_steps):
        t = (t0_ns + counter * h_ns) / 1e9
        for name, block in blocks.items():
            if counter % decimation[name] == 0:
                u = apply(name)
                h = (t0_ns + (counter + decimation[name]) * h_ns) / 1e9 - t
                block.do_step(t, h, u)
                outputs[name] = block.compute_outputs(t + h, u)  # the FMU's own time: t + h
        transfer(counter + 1)
        for name in blocks:
            if (counter + 1) % decimation[name] == 0:
                visible[name] = outputs[name]
        for name, block in blocks.items():
            for port in block.output_ports:
                rows[f"{name}.{port}"].append(np.array(visible[name][port], dtype=float))
    return {k: np.array(v) for k, v in rows.items()}


def emulate_fmpy(diagram, step: float, n_steps: int, t0: float = 0.0) -> dict[str, np.ndarray]:
    """fmpy 0.3's ``simulate_ssp``: connectors start at 0.0, every component sets its inputs, steps
    at ``step`` and gets its outputs, then all connections are applied; time accumulated."""
    blocks, links = diagram.blocks, list(_links(diagram))
    held = {n: _start_inputs(b, zero=True) for n, b in blocks.items()}
    for block in blocks.values():
        block.initialize(t0)
    rows: dict[str, list] = {f"{b}.{p}": [] for b, blk in blocks.items() for p in blk.output_ports}
    outputs: dict[str, dict] = {}
    time = t0
    for _ in range(n_steps):
        for name, block in blocks.items():
            u = {k: v.copy() for k, v in held[name].items()}
            block.do_step(time, step, u)
            outputs[name] = block.compute_outputs(time + step, u)
        for sb, sp, db, dp in links:
            held[db][dp] = outputs[sb][sp].copy()
        for key in rows:
            b, p = key.split(".")
            rows[key].append(np.array(outputs[b][p], dtype=float))
        time += step
    return {k: np.array(v) for k, v in rows.items()}


def fmpy_run(path: Path, diagram, step: float, n_steps: int) -> dict[str, np.ndarray]:
    from fmpy.ssp.simulation import simulate_ssp

    result = simulate_ssp(str(path), stop_time=n_steps * step, step_size=step)
    return {
        f"{b}.{p.name}": np.column_stack([result[f"{b}.{n}"][:n_steps] for n in element_names(p)])
        for b, blk in diagram.blocks.items()
        for p in blk.output_ports.values()
    }


def native(diagram, step: float, n_steps: int) -> dict[str, np.ndarray]:
    """Our master (Jacobi): every output at t_1 .. t_n."""
    result = Simulation(diagram, step=step).run(n_steps * step)
    return {name: result[name][1:] for name in result.signals}


def build(path: Path, scenario: str | None = None, **overrides):
    module = load_diagram_file(path)
    params = scenario_parameters(module, scenario)
    params.update(overrides)
    return build_diagram(module, params)


def max_difference(a: dict, b: dict) -> dict[str, float]:
    assert a.keys() == b.keys()
    return {k: float(np.max(np.abs(a[k] - b[k]))) for k in a}


def assert_identical(a: dict, b: dict) -> None:
    differing = {k: v for k, v in max_difference(a, b).items() if v != 0.0}
    assert not differing, f"not bit for bit: {differing}"


# ----- the exports used by several tests ------------------------------------------------------------
@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("ssp_export")
    return {
        "first_order": export_ssp(FIRST_ORDER, out / "first_order.ssp", osp=True),
        "path_following": export_ssp(PATH_FOLLOWING, out / "path_following.ssp", osp=True),
    }


def read_ssd(path: Path):
    from xml.etree import ElementTree

    with zipfile.ZipFile(path) as archive:
        return ElementTree.fromstring(archive.read("SystemStructure.ssd")), archive.namelist()


# ----- the files ------------------------------------------------------------------------------------
def test_the_archive_holds_the_system_and_is_valid_against_fmpys_ssp_schema(exported):
    """SystemStructure.ssd passes fmpy's SSP 1.0 schema (fmpy/ssp/schema, lxml) and fmpy's reader;
    components, connectors per FMI variable, element connections, bindings, step and rates."""
    from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd
    from lxml import etree

    import fmpy.ssp

    schema = etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd"))
    for name, path in exported.items():
        with zipfile.ZipFile(path) as archive:
            document = etree.fromstring(archive.read("SystemStructure.ssd"))
        assert schema.validate(document), f"{name}: {schema.error_log}"
        fmpy_read_ssd(str(path), validate=True)

    root, files = read_ssd(exported["first_order"])
    assert sorted(files) == [
        "SystemStructure.ssd",
        "resources/err.fmu",
        "resources/k.fmu",
        "resources/plant.fmu",
        "resources/ref.fmu",
    ]
    components = {c.get("name"): c for c in root.iter(f"{SSD}Component")}
    assert {n: c.get("source") for n, c in components.items()} == {
        n: f"resources/{n}.fmu" for n in ("ref", "err", "k", "plant")
    }
    connections = {
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iter(f"{SSD}Connection")
    }
    assert connections == {
        ("ref", "y", "err", "u1"),
        ("plant", "y", "err", "u2"),
        ("err", "y", "k", "u"),
        ("k", "y", "plant", "u"),
    }
    gain = components["k"].find(f".//{SSV}Parameter[@name='gain']/{SSV}Real")
    assert gain.get("value") == "2.0"
    algorithm = root.find(
        f"{SSD}DefaultExperiment/{SSD}Annotations/{SSC}Annotation/{OSPA}Algorithm/{OSPA}FixedStepAlgorithm"
    )
    assert algorithm.get("baseStepSize") == "0.001"
    assert root.find(f"{SSD}DefaultExperiment").attrib == {"startTime": "0.0", "stopTime": "5.0"}

    root, _ = read_ssd(exported["path_following"])
    components = {c.get("name"): c for c in root.iter(f"{SSD}Component")}
    plant_connectors = [c.get("name") for c in components["plant"].iter(f"{SSD}Connector")]
    assert plant_connectors[:3] == ["u[1]", "u[2]", "u[3]"] and "x[29]" in plant_connectors
    assert [c.get("name") for c in components["direction"].iter(f"{SSD}Connector") if c.get("kind") == "output"][
        -1
    ] == "phi"  # a size-1 port is one variable without index
    hints = {n: c.find(f".//{OSPA}StepSizeHint") for n, c in components.items()}
    assert {n: h.get("value") for n, h in hints.items() if h is not None} == {
        "guidance": "0.01",
        "direction": "0.002",
        "thrusters": "0.01",
    }
    # 3 + 4 + 6 (guidance) + 4 + 6 + 3 * 3 (direction) + 29 + 8 (joints) + 8 (plant) + 29 (thrusters)
    # + 7 + 7 + 8 + 8 (plant.u, effort.u, effort.tau, effort.theta_dot) element connections
    assert len(root.findall(f".//{SSD}Connection")) == 13 + 19 + 37 + 8 + 29 + 30
    osp = (exported["path_following"].with_suffix("") / "OspSystemStructure.xml").read_text()
    assert '<Simulator name="guidance" source="guidance.fmu" stepSize="0.01">' in osp


# ----- libcosim ---------------------------------------------------------------------------------------
def test_first_order_in_libcosim_is_bit_for_bit_libcosims_algorithm_and_within_1_5e_3_of_ours(exported):
    """first_order, 2 s at 1 ms. SSP and OSP runs are identical and equal ``emulate_libcosim`` bit
    for bit. Against our native Jacobi run: 1.48e-3 at most in plant.y (y -> 1), because libcosim
    reads the outputs of the feedthrough blocks err and k right after their doStep, from the inputs
    of the previous point: two steps of delay in the loop (x_k+1 = x_k + 2h (1 - x_k-2))."""
    n = 2000
    ssp = libcosim_run(exported["first_order"], build(FIRST_ORDER), n)
    osp = libcosim_run(exported["first_order"].with_suffix(""), build(FIRST_ORDER), n, osp=True)
    assert_identical(ssp, osp)
    assert_identical(ssp, emulate_libcosim(build(FIRST_ORDER), 0.001, n))
    ours = native(build(FIRST_ORDER), 0.001, n)
    difference = max_difference(ssp, ours)
    assert difference["ref.y"] == 0.0
    assert 1.4e-3 < difference["plant.y"] < 1.5e-3
    # the delay, exactly: the input libcosim's plant integrates at step k is 2 (1 - y_k-2)
    y = ssp["plant.y"][:, 0]
    assert np.array_equal(ssp["k.y"][2:, 0], 2.0 * (1.0 - y[:-2]))


def test_path_following_in_libcosim_is_bit_for_bit_libcosims_algorithm_and_within_2_mm_of_ours(exported):
    """path_following, default scenario, 1 s at 1 ms with direction control every 2 ms, guidance
    and thrusters every 10 ms (``osp:StepSizeHint`` / OSP ``stepSize``). SSP and OSP give the same
    bits and equal ``emulate_libcosim`` bit for bit, every output of every block. Against our
    native run: end-effector position within 1.1 mm, joint angles within 2.2 mrad; the largest
    differences are at t = 10 ms, the first sample of guidance and direction control, which
    libcosim computes from the 10 ms old inputs it holds (joint torques 3.6 N m)."""
    n = 1000
    ssp = libcosim_run(exported["path_following"], build(PATH_FOLLOWING), n)
    osp = libcosim_run(exported["path_following"].with_suffix(""), build(PATH_FOLLOWING), n, osp=True)
    assert_identical(ssp, osp)
    assert_identical(ssp, emulate_libcosim(build(PATH_FOLLOWING), 0.001, n))
    difference = max_difference(ssp, native(build(PATH_FOLLOWING), 0.001, n))
    assert 5e-4 < difference["plant.p_e"] < 2e-3
    assert difference["plant.theta"] < 3e-3
    assert difference["joints.tau"] < 4.0
    torque_gap = np.abs(ssp["joints.tau"] - native(build(PATH_FOLLOWING), 0.001, n)["joints.tau"]).max(axis=1)
    assert int(np.argmax(torque_gap)) == 9  # after the step ending at t = 10 ms
    assert torque_gap[-1] < 0.05


NO_FEEDTHROUGH = '''
"""Two integrators and a sampled delay, no output with direct feedthrough: a' = d, b' = a, d = b sampled."""
from cosim import Diagram
from cosim.library import Integrator, UnitDelay

SIMULATION = {{"step": {step!r}, "t_end": 1.0}}


def build():
    d = Diagram("no_feedthrough")
    d.add(Integrator("a", x0=1.0))
    d.add(Integrator("b", x0=0.0))
    d.add(UnitDelay("d", x0=0.5, period={period!r}))
    d.connect("d.y", "a.u")
    d.connect("a.y", "b.u")
    d.connect("b.y", "d.u")
    return d
'''


@pytest.mark.parametrize("step", [2.0**-9, 1e-3])
def test_where_the_semantics_coincide_libcosim_equals_our_master(tmp_path, step):
    """No direct feedthrough and a step of 2**-9 s (a binary fraction, 1953125 ns): libcosim gives
    our native master's bits. At 1 ms the same system differs in the last bits: libcosim steps the
    FMUs by t_k+1 - t_k with t_k = k * 1000000 / 1e9, which is not always the double 0.001."""
    path = tmp_path / "no_feedthrough.py"
    path.write_text(NO_FEEDTHROUGH.format(step=step, period=2 * step))
    ssp = export_ssp(path, tmp_path / "no_feedthrough.ssp")
    n = round(1.0 / step)
    theirs, ours = libcosim_run(ssp, build(path), n), native(build(path), step, n)
    assert_identical(theirs, emulate_libcosim(build(path), step, n))
    if step == 2.0**-9:
        assert_identical(theirs, ours)
    else:
        relative = max(d / np.abs(ours[k]).max() for k, d in max_difference(theirs, ours).items())
        assert 0.0 < relative < 1e-15  # measured 2.9e-16: one or two units in the last place


def test_a_copied_fmu_keeps_its_file_and_gets_its_changed_parameters_as_bindings(tmp_path):
    """An ``FmuBlock`` goes in as its FMU file, byte for byte; its parameters set away from the
    FMU's start values become ParameterBindings, which libcosim applies (the gain of 3 shows)."""
    from cosim.fmi.export import export_fmu

    gain_fmu = export_fmu("cosim.library:Gain", tmp_path / "Gain.fmu", {"gain": 1.0})
    path = tmp_path / "copied.py"
    path.write_text(
        textwrap.dedent(f"""
        from cosim import Diagram
        from cosim.fmi import FmuBlock
        from cosim.library import Constant, Integrator

        SIMULATION = {{"step": 0.001, "t_end": 1.0}}


        def build():
            d = Diagram("copied")
            d.add(Constant("ref", value=1.0))
            d.add(FmuBlock("k", {str(gain_fmu)!r}, parameters={{"gain": 3.0}}))
            d.add(Integrator("plant"))
            d.connect("ref.y", "k.u")
            d.connect("k.y", "plant.u")
            return d
    """)
    )
    ssp = export_ssp(path, tmp_path / "copied.ssp")
    with zipfile.ZipFile(ssp) as archive:
        assert archive.read("resources/k.fmu") == gain_fmu.read_bytes()
    root, _ = read_ssd(ssp)
    k = next(c for c in root.iter(f"{SSD}Component") if c.get("name") == "k")
    assert [(p.get("name"), p[0].get("value")) for p in k.iter(f"{SSV}Parameter")] == [("gain", "3.0")]
    theirs = libcosim_run(ssp, build(path), 1000)
    assert_identical(theirs, emulate_libcosim(build(path), 0.001, 1000))
    assert theirs["plant.y"][-1, 0] == pytest.approx(3.0, abs=1e-9)


# ----- fmpy ---------------------------------------------------------------------------------------------
def test_fmpy_runs_first_order_as_its_algorithm_says_and_cannot_run_path_following(exported):
    """fmpy's ``simulate_ssp`` on first_order, 2 s at 1 ms: bit for bit ``emulate_fmpy`` (inputs
    start at 0, the libcosim read order, no initial outputs). From our native run: 5.99e-3 at most,
    at t = 3 ms: the zeros need three steps through ref -> err -> k to reach the plant, which
    starts to integrate 3 ms late (1.8e-4 left at 2 s). path_following fails at the first step:
    guidance's q_e input is set to 0.0 (a zero quaternion), as fmpy never reads the FMUs' initial
    outputs."""
    n = 2000
    theirs = fmpy_run(exported["first_order"], build(FIRST_ORDER), 0.001, n)
    assert_identical(theirs, emulate_fmpy(build(FIRST_ORDER), 0.001, n))
    difference = max_difference(theirs, native(build(FIRST_ORDER), 0.001, n))
    assert 5.9e-3 < difference["plant.y"] < 6.1e-3
    with pytest.raises(Exception, match="fmi2GetReal"):
        fmpy_run(exported["path_following"], build(PATH_FOLLOWING), 0.001, 10)


# ----- refusals and the command line -------------------------------------------------------------------
BAD = '''
import numpy as np
from cosim import Block, Diagram, Subsystem
from cosim.library import Constant, Gain, Integrator

SIMULATION = {"step": 0.01, "t_end": 1.0}


class Local(Block):
    """A block class of the diagram file itself: no FMU can import it by name."""

    def __init__(self, name):
        super().__init__(name)
        self.add_output("y", depends_on=())

    def compute_outputs(self, t, u):
        return {"y": np.ones(1)}


def build():
    inner = Diagram("inner")
    inner.add(Gain("g", gain=2.0))
    d = Diagram("bad")
    d.add(Subsystem("ctrl", inner, inputs={"u": "g.u"}, outputs={"y": "g.y"}))
    d.add(Local("local"))
    k = d.add(Gain("k", gain=2.0))
    k._K = np.array(5.0)          # changed behind the constructor's back
    d.add(Integrator("plant"))
    d.connect("local.y", "ctrl.u")
    d.connect("ctrl.y", "k.u")
    d.connect("k.y", "plant.u")
    return d
'''


def test_blocks_that_cannot_be_rebuilt_faithfully_are_refused_all_at_once(tmp_path):
    path = tmp_path / "bad.py"
    path.write_text(BAD)
    with pytest.raises(SspExportError) as caught:
        export_ssp(path, tmp_path / "bad.ssp")
    text = str(caught.value)
    assert len(caught.value.problems) == 3, text
    assert "block 'ctrl' is a Subsystem" in text
    assert "block 'local': its class Local is defined in 'cosim_diagram_bad'" in text
    assert "block 'k' (Gain) rebuilt from (gain=2.0, size=None) differs from the block in the diagram in: _K" in text
    assert not (tmp_path / "bad.ssp").exists()
    # a scenario whose block class lives in the diagram file
    with pytest.raises(SspExportError, match="block 'direction': its class FixedJointReference is defined in"):
        export_ssp(PATH_FOLLOWING, tmp_path / "zero.ssp", overrides={"joint_reference": "zero"})


def test_the_output_must_be_an_ssp_archive(tmp_path):
    with pytest.raises(CosimError, match=r"output path '.*first_order.zip' must end in .ssp"):
        export_ssp(FIRST_ORDER, tmp_path / "first_order.zip")


def test_cosim_export_ssp(tmp_path, capsys):
    out = tmp_path / "fast.ssp"
    assert main(["export-ssp", str(FIRST_ORDER), "--set", "k=3", "--out", str(out), "--osp"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    root, _ = read_ssd(out)
    assert root.find(f".//{SSD}Component[@name='k']//{SSV}Parameter[@name='gain']/{SSV}Real").get("value") == "3.0"
    assert sorted(p.name for p in (tmp_path / "fast").iterdir()) == [
        "OspSystemStructure.xml",
        "err.fmu",
        "k.fmu",
        "plant.fmu",
        "ref.fmu",
    ]
    assert main(["export-ssp", str(FIRST_ORDER), "--out", str(tmp_path / "fast.zip")]) == 1
    assert "cosim: error: output path" in capsys.readouterr().err


# ----- export, then import with our reader ----------------------------------------------------------
@pytest.mark.parametrize("name, t_end", [("first_order", 2.0), ("path_following", 0.3)])
def test_export_then_import_gives_the_same_diagram_and_the_same_bits(exported, name, t_end):
    """The system read back has the blocks, periods, connections and step of the diagram exported,
    and runs as the native diagram under our master: first_order bit for bit (each block's FMU runs
    the same code on the same doubles, see docs/fmu.md); path_following to 1e-12, because an FMU
    keeps its own clock, t_k + h, where the master says t0 + (k + 1) h (they differ in the last bit),
    and guidance reads the time (the plant alone, which does not, swaps bit for bit)."""
    from cosim.core.diagram import split_element
    from cosim.ssp import read_system

    diagram = build(FIRST_ORDER if name == "first_order" else PATH_FOLLOWING)
    defaults = simulation_defaults(load_diagram_file(FIRST_ORDER if name == "first_order" else PATH_FOLLOWING))
    for path in (exported[name], exported[name].with_suffix("") / "OspSystemStructure.xml"):
        system = read_system(path)
        imported = system.diagram
        assert system.simulation["step"] == defaults["step"]
        assert system.simulation["t_end"] == defaults["t_end"]  # the OSP file's EndTime too: runs as exported
        assert list(imported.blocks) == list(diagram.blocks)
        assert {n: b.period for n, b in imported.blocks.items()} == {n: b.period for n, b in diagram.blocks.items()}
        wired = {(split_element(s)[0], split_element(d)[0]) for s, d in imported.connections}
        assert wired == set(diagram.connections)
        ours, theirs = Simulation(diagram, step=defaults["step"]), Simulation(imported, step=defaults["step"])
        try:
            a, b = native_result(ours, t_end), native_result(theirs, t_end)
            if name == "first_order":
                assert_identical(a, b)
            else:
                assert a.keys() == b.keys()
                for signal in a:
                    np.testing.assert_allclose(b[signal], a[signal], rtol=1e-12, atol=1e-12, err_msg=signal)
        finally:
            theirs.terminate()
        diagram = build(FIRST_ORDER if name == "first_order" else PATH_FOLLOWING)


def native_result(simulation, t_end: float) -> dict[str, np.ndarray]:
    result = simulation.run(t_end)
    return {name: result[name] for name in result.signals}
