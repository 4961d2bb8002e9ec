"""Export small blocks as FMUs, import them again and compare with the native blocks, bit for bit."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.cli import main
from cosim.fmi import FmuBlock, FmuCallError, FmuError, FmuVariableError, group_variables
from cosim.fmi.bundle import bundle
from cosim.fmi.export import SLAVE_MODULES, FmuExportError, export_fmu
from cosim.library import Gain, Integrator, UnitDelay
from cosim.testing import assert_traces_equal, drive_block
from fmus.example_blocks import Counter, MassSpringDamper, Switch

PROJECT = Path(__file__).resolve().parents[1]
H = 0.01
MSD_ARGS = {"m": 2.0, "k": 3.0, "c": 0.1, "x0": [0.3, -0.2], "substeps": 2}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("fmus")
    return {
        "integrator": export_fmu("cosim.library:Integrator", out / "Integrator.fmu", {"x0": [1.0, 2.0]}),
        "msd": export_fmu("fmus.example_blocks:MassSpringDamper", out / "MassSpringDamper.fmu", MSD_ARGS),
        "delay": export_fmu("cosim.library:UnitDelay", out / "UnitDelay.fmu", {"x0": 1.0 / 3.0}),
        "gain": export_fmu("cosim.library:Gain", out / "Gain.fmu", {"gain": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]}),
        "switch": export_fmu("fmus.example_blocks:Switch", out / "Switch.fmu", {"offset": 2}),
        "counter": export_fmu("fmus.example_blocks:Counter", out / "Counter.fmu", {"start": 2**31 - 3}),
    }


def force(t: float) -> dict[str, np.ndarray]:
    return {"f": np.array([np.sin(3.0 * t) + 0.1])}


def run(block, inputs, n_steps: int, t0: float = 0.0, initialize: bool = True) -> list[dict[str, np.ndarray]]:
    """Outputs at t0 + k h, k = 0..n_steps, stepping between them (communication points t0 + k h)."""
    return drive_block(block, inputs, n_steps, H, t0=t0, initialize=initialize)


# ----- export: the model description ------------------------------------------------------------
def test_exported_fmus_pass_fmpy_validate(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path


def test_vector_ports_and_parameters_become_indexed_scalars(fmus):
    md = read_model_description(str(fmus["msd"]))
    by_name = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["f"]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["x[1]", "x[2]", "a"]
    assert by_name["x0[1]"].start == "0.3" and by_name["x0[2]"].start == "-0.2"
    assert by_name["substeps"].type == "Integer" and by_name["substeps"].start == "2"
    assert by_name["integrator"].type == "String" and by_name["integrator"].start == "rk4"
    assert by_name["m"].causality == "parameter" and by_name["m"].variability == "fixed"
    gain = {v.name for v in read_model_description(str(fmus["gain"])).modelVariables}
    assert {"gain[1,1]", "gain[3,2]", "u[2]", "y[3]"} <= gain


def test_start_values_are_written_exactly(fmus):
    # pythonfmu writes 16 significant digits; 1/3 needs 17 to read back bit for bit
    md = read_model_description(str(fmus["delay"]))
    start = {v.name: v.start for v in md.modelVariables}["x0"]
    assert float(start) == 1.0 / 3.0


def test_model_structure_lists_the_direct_dependencies(fmus):
    md = read_model_description(str(fmus["msd"]))
    deps = {u.variable.name: [v.name for v in u.dependencies] for u in md.outputs}
    assert deps == {"x[1]": [], "x[2]": [], "a": ["f"]}
    assert [u.variable.name for u in md.initialUnknowns] == ["x[1]", "x[2]", "a"]
    gain_outputs = read_model_description(str(fmus["gain"])).outputs
    gain_deps = {u.variable.name: [v.name for v in u.dependencies] for u in gain_outputs}
    assert gain_deps["y[1]"] == ["u[1]", "u[2]"]


def test_fmu_declares_state_support_and_bundles_the_sources(fmus):
    md = read_model_description(str(fmus["msd"]))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    names = zipfile.ZipFile(fmus["msd"]).namelist()
    for module in ("cosim/fmi/slave.py", "cosim/core/block.py", "fmus/example_blocks.py"):
        assert f"resources/{module}" in names
    assert not [n for n in names if n.startswith(("resources/components/", "resources/cosim/master"))]
    assert not [n for n in names if "__pycache__" in n or n.startswith("resources/fmus/build")]


def test_bundled_modules_follow_the_imports_not_a_fixed_list():
    """What an FMU carries is derived from the slave's and the block's imports, module by module:
    the plant brings components.usm, numpy and numba; a block of fmus/ needs numpy only; none of
    them carries the master, the FMU importer or the runs (networkx, matplotlib, fmpy)."""
    plant = bundle([*SLAVE_MODULES, "components.snake_model"])
    assert "components.usm.dynamics" in plant.modules and "cosim.core.block" in plant.modules
    assert [r.module for r in plant.required] == ["numba", "numpy"]
    msd = bundle([*SLAVE_MODULES, "fmus.example_blocks"])
    assert [r.module for r in msd.required] == ["numpy"]
    assert [r.module for r in msd.optional] == ["scipy"]  # only ContinuousBlock's integrator="scipy:..." imports it
    assert not [m for m in msd.modules if m.startswith("components")]
    for contents in (plant, msd):
        assert not [m for m in contents.modules if m.startswith(("cosim.master", "cosim.runs", "cosim.fmi.block"))]
        assert not {"networkx", "matplotlib", "fmpy"} & {r.module for r in contents.required + contents.optional}


def test_cli_export_fmu_with_set(tmp_path, capsys):
    out = tmp_path / "Delay.fmu"
    assert main(["export-fmu", "cosim.library:UnitDelay", "--out", str(out), "--set", "x0=[1.5, 2.5]"]) == 0
    printed = capsys.readouterr().out  # the size and what the importer's Python needs
    assert re.fullmatch(
        rf"wrote {re.escape(str(out))}: \d+ kB; needs numpy==\S+ \(on use: numba==\S+, scipy==\S+\)\n", printed
    )
    assert f"{round(out.stat().st_size / 1000)} kB" in printed
    md = read_model_description(str(out))
    parameters = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert parameters == {"x0[1]": "1.5", "x0[2]": "2.5"}


@pytest.mark.parametrize(
    "target, arguments, words",
    [
        ("cosim.library", {}, "MODULE:CLASS"),
        ("cosim.library:NoSuchBlock", {}, "no class 'NoSuchBlock'"),
        ("cosim.errors:CosimError", {}, "not a subclass of cosim.Block"),
        ("cosim.library:Integrator", {"no_such_argument": 1}, "no_such_argument"),
        ("fmus.example_blocks:MassSpringDamper", {"m": -1.0}, "mass m must be positive"),
        ("cosim.library:Constant", {"value": Fraction(1, 3)}, "must be plain Python literals"),
    ],
)
def test_export_errors_name_the_block_and_the_reason(tmp_path, target, arguments, words):
    with pytest.raises(FmuExportError, match=words):
        export_fmu(target, tmp_path / "x.fmu", arguments)


def test_export_refuses_an_output_path_without_fmu_suffix(tmp_path):
    with pytest.raises(FmuExportError, match="must end in .fmu"):
        export_fmu("cosim.library:Integrator", tmp_path / "x.zip")


def test_fmpy_simulate_runs_the_bundled_sources_in_a_fresh_process(fmus, tmp_path):
    """A fresh interpreter without the project on its path runs the FMU from the code bundled in it.

    The script leaves by ``os._exit`` once it has printed: pythonfmu's binary sometimes corrupts the
    heap when the interpreter finalizes after fmpy freed the instance (glibc aborts with "corrupted
    double-linked list" after the results; seen in about one of ten runs under load, the same as
    PythonFMU issue #228, "free(): corrupted unsorted chunks" after an fmpy run)."""
    script = (
        "import os, sys\n"
        f"sys.path = [p for p in sys.path if p.rstrip('/') != {str(PROJECT)!r}]\n"
        "from fmpy import simulate_fmu\n"
        f"r = simulate_fmu({str(fmus['msd'])!r}, stop_time=1.0, output_interval=0.01, step_size=0.01)\n"
        "print(repr(float(r['x[1]'][-1])))\n"
        "print(sys.modules['cosim'].__file__)\n"
        "sys.stdout.flush()\n"
        "os._exit(0)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    position, cosim_file = done.stdout.split()
    assert "resources" in cosim_file and not cosim_file.startswith(str(PROJECT))
    native = MassSpringDamper("native", **MSD_ARGS)
    x_native = run(native, lambda t: {"f": np.zeros(1)}, 100)[-1]["x"][0]
    # fmpy steps by differences of communication points (t_{k+1} - t_k, not exactly h): equal to rounding
    assert float(position) == pytest.approx(x_native, rel=1e-12, abs=1e-15)


# ----- Integer and Boolean ports ----------------------------------------------------------------
def switch_inputs(t: float) -> dict[str, np.ndarray]:
    k = round(t / H)
    return {"count": np.array([k - 7, 3 * k + 1], dtype=np.int64), "on": np.array([k % 3 != 0])}


def test_integer_and_boolean_ports_become_integer_and_boolean_variables(fmus):
    md = read_model_description(str(fmus["switch"]))
    kinds = {v.name: (v.type, v.causality, v.variability, v.start) for v in md.modelVariables}
    assert kinds["count[1]"] == ("Integer", "input", "discrete", "3")
    assert kinds["count[2]"] == ("Integer", "input", "discrete", "-4")
    assert kinds["on"] == ("Boolean", "input", "discrete", "true")
    assert kinds["shifted[2]"][:3] == ("Integer", "output", "discrete")
    assert kinds["state"][:3] == ("Boolean", "output", "discrete")
    assert kinds["level"][:2] == ("Real", "output")
    deps = {u.variable.name: [v.name for v in u.dependencies] for u in md.outputs}
    assert deps["shifted[1]"] == ["count[1]", "count[2]"] and deps["state"] == ["on"]
    assert deps["level"] == ["count[1]", "count[2]", "on"]


@pytest.mark.parametrize(
    "key, native, inputs, parameters",
    [
        ("switch", lambda: Switch("n", offset=2), switch_inputs, {}),
        ("switch", lambda: Switch("n", offset=-9, invert=True), switch_inputs, {"offset": -9, "invert": True}),
        ("counter", lambda: Counter("n", start=2**31 - 3), lambda t: {}, {}),
    ],
)
def test_typed_round_trip_matches_the_native_block(fmus, key, native, inputs, parameters):
    """Integers and booleans cross FMI as fmi2Integer / fmi2Boolean and come back as the native
    block's, parameters set through FMI included; the counter reaches 2**31 - 1, FMI's largest."""
    block = FmuBlock("imported", fmus[key], parameters=parameters)
    try:
        assert {n: p.type for n, p in block.output_ports.items()} == {
            n: p.type for n, p in native().output_ports.items()
        }
        trace = run(block, inputs, 2 if key == "counter" else 60)
        assert_traces_equal(trace, run(native(), inputs, len(trace) - 1))
        assert all(y[name].dtype == native().output_ports[name].dtype for y in trace for name in y)
    finally:
        block.terminate()


def test_fmpy_reads_and_writes_the_typed_ports(fmus, tmp_path):
    """fmpy's own FMU2Slave sets fmi2Integer/fmi2Boolean inputs and reads the outputs back: equal
    to the native block at every step."""
    md = read_model_description(str(fmus["switch"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmus["switch"]), unzipdir=str(tmp_path / "switch")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="fmpy_switch",
    )
    native = Switch("n", offset=2)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(30):
        u = switch_inputs(k * H)
        fmu.setInteger([vr["count[1]"], vr["count[2]"]], [int(c) for c in u["count"]])
        fmu.setBoolean([vr["on"]], [bool(u["on"][0])])
        expected = native.compute_outputs(k * H, u)
        assert fmu.getInteger([vr["shifted[1]"], vr["shifted[2]"]]) == expected["shifted"].tolist()
        assert fmu.getBoolean([vr["state"]]) == [bool(expected["state"][0])]
        assert fmu.getReal([vr["level"]]) == [float(expected["level"][0])]
        fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    fmu.terminate()
    fmu.freeInstance()


def test_an_integer_output_beyond_32_bits_is_named(tmp_path):
    """FMI 2.0 Integers are 32 bits: the Counter's default start (2**62 + 1) cannot cross."""
    block = FmuBlock("big", export_fmu("fmus.example_blocks:Counter", tmp_path / "Big.fmu"))
    try:
        block.initialize(0.0)
        with pytest.raises(FmuCallError, match=r"fmi2GetInteger failed.*n = 4611686018427387905 does not fit"):
            block.compute_outputs(0.0, {})
    finally:
        block.terminate()


# ----- what the FMU needs ------------------------------------------------------------------------
def test_model_description_names_the_python_modules_it_needs(fmus):
    root = ElementTree.fromstring(zipfile.ZipFile(fmus["msd"]).read("modelDescription.xml"))
    tool = root.find("VendorAnnotations/Tool[@name='usm-cosim']/Python")
    assert tool.get("version") == "%d.%d" % sys.version_info[:2]
    modules = {m.get("name"): (m.get("requirement"), m.get("needed")) for m in tool.findall("Module")}
    assert modules == {"numpy": (f"numpy=={np.__version__}", "always"), "scipy": (modules["scipy"][0], "on use")}
    assert f"with numpy=={np.__version__}" in root.get("description")
    assert [child.tag for child in root].index("VendorAnnotations") < [child.tag for child in root].index(
        "ModelVariables"
    )


def requiring(fmu: Path, out: Path, module: str) -> Path:
    """A copy of ``fmu`` whose python_requirements.txt also requires ``module`` (version 1.0)."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/python_requirements.txt":
                data = data.replace(b"'required': [", f"'required': [('{module}', '{module}==1.0'), ".encode())
            dst.writestr(item, data)
    return out


def test_a_missing_module_is_named_through_the_fmi_logger(fmus, tmp_path, capfd):
    """pythonfmu drops every log message unless debug logging is on; the FMU calls the importer's
    logger itself (fmi2Error), so fmpy prints the name without --debug-logging, and FmuBlock's error
    carries it."""
    from fmpy import simulate_fmu

    path = requiring(fmus["msd"], tmp_path / "needs.fmu", "no_such_module_here")
    with pytest.raises(Exception, match="Failed to instantiate model"):
        simulate_fmu(str(path), stop_time=0.1)
    printed = capfd.readouterr().out
    assert "[ERROR] FMU 'MassSpringDamper' needs the Python module(s) no_such_module_here" in printed
    assert "pip install no_such_module_here==1.0" in printed
    with pytest.raises(FmuCallError, match="fmi2Instantiate failed.*needs the Python module.*no_such_module_here"):
        FmuBlock("needs", path)


def test_libcosim_logs_the_missing_module_too(fmus, tmp_path):
    """libcosim (libcosimpy) gets the same message through its FMI logger, at error (it logs to
    stdout). In a child process: libcosimpy 0.0.6 crashes (SIGSEGV) after any failed fmi2Instantiate
    of a slave it adds, with or without that message (tried by hand)."""
    path = requiring(fmus["msd"], tmp_path / "needs.fmu", "no_such_module_here")
    script = (
        "from libcosimpy.CosimExecution import CosimExecution\n"
        "from libcosimpy.CosimSlave import CosimLocalSlave\n"
        "execution = CosimExecution.from_step_size(step_size=10**7)\n"
        f"execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path={str(path)!r}, instance_name='needs'))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    logged = "[FMI status=error, category=logStatusError] FMU 'MassSpringDamper' needs the Python module(s)"
    assert logged in done.stdout


# ----- import: round trip -------------------------------------------------------------------------
def test_imported_ports_parameters_and_dependencies(fmus):
    block = FmuBlock("msd", fmus["msd"])
    try:
        assert {n: p.size for n, p in block.input_ports.items()} == {"f": 1}
        assert {n: p.size for n, p in block.output_ports.items()} == {"x": 2, "a": 1}
        assert block.direct_dependencies("x") == () and block.direct_dependencies("a") == ("f",)
        assert np.array_equal(block.input_ports["f"].default, [0.0])
        assert np.array_equal(block.parameter("x0"), [0.3, -0.2]) and block.parameter("substeps") == 2
        assert block.parameter("integrator") == "rk4"
    finally:
        block.terminate()


@pytest.mark.parametrize(
    "key, native, inputs",
    [
        ("integrator", lambda: Integrator("n", x0=[1.0, 2.0]), lambda t: {"u": np.array([np.sin(t), np.cos(3 * t)])}),
        ("msd", lambda: MassSpringDamper("n", **MSD_ARGS), force),
        ("delay", lambda: UnitDelay("n", x0=1.0 / 3.0), lambda t: {"u": np.array([t * t])}),
        ("gain", lambda: Gain("n", [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]), lambda t: {"u": np.array([t, 1.0 - t])}),
    ],
)
def test_round_trip_matches_the_native_block_bit_for_bit(fmus, key, native, inputs):
    block = FmuBlock("imported", fmus[key])
    try:
        assert_traces_equal(run(block, inputs, 200), run(native(), inputs, 200))
    finally:
        block.terminate()


def test_parameters_set_on_import_reach_the_fmu(fmus):
    changed = {"m": 0.5, "x0": [1.0, 0.5], "integrator": "rk4", "substeps": 4}
    block = FmuBlock("msd", fmus["msd"], parameters=changed)
    try:
        assert_traces_equal(run(block, force, 100), run(MassSpringDamper("n", **{**MSD_ARGS, **changed}), force, 100))
    finally:
        block.terminate()


def test_second_initialize_resets_the_fmu(fmus):
    block = FmuBlock("msd", fmus["msd"])
    try:
        first = run(block, force, 50)
        assert_traces_equal(run(block, force, 50), first)
    finally:
        block.terminate()


def test_several_instances_of_one_fmu_in_one_process(fmus):
    """Three instances with different parameters, stepped interleaved, each equal to its native twin."""
    masses = (0.5, 1.0, 4.0)
    blocks = [FmuBlock(f"msd{i}", fmus["msd"], parameters={"m": m}) for i, m in enumerate(masses)]
    natives = [MassSpringDamper(f"n{i}", **{**MSD_ARGS, "m": m}) for i, m in enumerate(masses)]
    try:
        for b in blocks + natives:
            b.initialize(0.0)
        for k in range(100):
            t = k * H
            for b, n in zip(blocks, natives):
                yb, yn = b.compute_outputs(t, force(t)), n.compute_outputs(t, force(t))
                assert np.array_equal(yb["x"], yn["x"]) and np.array_equal(yb["a"], yn["a"])
                b.do_step(t, H, force(t))
                n.do_step(t, H, force(t))
        finals = [b.compute_outputs(1.0, force(1.0))["x"][0] for b in blocks]
        assert len(set(finals)) == 3
    finally:
        for b in blocks:
            b.terminate()


def test_state_save_and_restore_reproduce_the_continuation_bit_for_bit(fmus):
    block = FmuBlock("msd", fmus["msd"])
    try:
        run(block, force, 40)
        t_save = 40 * H
        block.do_step(t_save, H, force(t_save))
        t_save += H
        saved = block.get_state()
        assert saved["fmu_state"].dtype == np.uint8
        continuation = run(block, force, 60, t0=t_save, initialize=False)
        block.set_state(saved)
        assert_traces_equal(run(block, force, 60, t0=t_save, initialize=False), continuation)
        other = FmuBlock("other", fmus["msd"])  # the serialised state moves to another instance
        try:
            other.initialize(0.0)
            other.set_state(saved)
            assert_traces_equal(run(other, force, 60, t0=t_save, initialize=False), continuation)
        finally:
            other.terminate()
    finally:
        block.terminate()


def test_unknown_or_misshaped_parameter_is_named(fmus):
    with pytest.raises(FmuVariableError, match="no parameter 'mass'.*it has: integrator"):
        FmuBlock("msd", fmus["msd"], parameters={"mass": 1.0})
    with pytest.raises(FmuVariableError, match=r"parameter 'x0' \(Real\).*needs shape \(2,\)"):
        FmuBlock("msd", fmus["msd"], parameters={"x0": [1.0, 2.0, 3.0]})


def test_a_failed_fmi_call_names_the_fmu_the_instance_and_the_call(fmus):
    block = FmuBlock("bad_mass", fmus["msd"], parameters={"m": -1.0})
    try:
        with pytest.raises(
            FmuCallError, match="MassSpringDamper.fmu' \\(instance 'bad_mass'\\): fmi2EnterInitializationMode failed"
        ) as info:
            block.initialize(0.0)
        assert info.value.call == "fmi2EnterInitializationMode" and info.value.instance == "bad_mass"
        assert info.value.status == 4 and "mass m must be positive" in str(info.value)
        with pytest.raises(FmuError, match="after the FMU reported a fatal error"):
            block.do_step(0.0, H, force(0.0))
    finally:
        block.terminate()


def test_use_before_initialize_and_after_terminate_is_an_error(fmus):
    block = FmuBlock("msd", fmus["msd"])
    with pytest.raises(FmuError, match="compute_outputs before initialize"):
        block.compute_outputs(0.0, force(0.0))
    folder = block._folder
    block.terminate()
    block.terminate()
    assert not folder.exists()
    with pytest.raises(FmuError, match="initialize after terminate"):
        block.initialize(0.0)


def test_missing_ports_against_the_native_block_are_named(fmus):
    block = FmuBlock("integ", fmus["integrator"])
    try:
        block.check_replaces(Integrator("native", x0=[0.0, 0.0]))
        with pytest.raises(FmuVariableError, match=r"no input variable\(s\) f; no output variable\(s\) x\[1\], x\[2\]"):
            block.check_replaces(MassSpringDamper("native"))
        with pytest.raises(FmuVariableError, match="input 'u' has 2 element"):
            block.check_replaces(Integrator("native", x0=[0.0, 0.0, 0.0]))
    finally:
        block.terminate()


def test_model_description_of_the_fmu_is_readable_xml(fmus):
    root = ElementTree.fromstring(zipfile.ZipFile(fmus["integrator"]).read("modelDescription.xml"))
    assert root.get("fmiVersion") == "2.0" and root.find("CoSimulation").get("modelIdentifier") == "Integrator"


# ----- import: description variants ---------------------------------------------------------------
def patched(fmu: Path, out: Path, edit) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml is ``edit(text)``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode("utf-8")).encode("utf-8")
            dst.writestr(item, data)
    return out


def test_outputs_without_dependencies_have_no_feedthrough_unless_told(fmus, tmp_path):
    """As other masters run them: outputs from the last doStep; "all" is FMI 2.0's strict reading."""
    path = patched(
        fmus["msd"],
        tmp_path / "nodeps.fmu",
        lambda text: re.sub(r' dependencies="[^"]*"( dependenciesKind="[^"]*")?', "", text),
    )
    for feedthrough, expected in (("declared", ()), ("none", ()), ("all", ("f",))):
        block = FmuBlock("msd", path, feedthrough=feedthrough)
        try:
            assert block.undeclared_outputs == ["x", "a"]
            assert block.direct_dependencies("x") == expected and block.direct_dependencies("a") == expected
        finally:
            block.terminate()
    declared = FmuBlock("msd", fmus["msd"], feedthrough="none")
    try:
        assert declared.undeclared_outputs == [] and declared.direct_dependencies("a") == ()
    finally:
        declared.terminate()


def test_fmu_that_can_get_but_not_serialise_its_state(fmus, tmp_path):
    path = patched(
        fmus["msd"],
        tmp_path / "handles.fmu",
        lambda text: text.replace('canSerializeFMUstate="true"', 'canSerializeFMUstate="false"'),
    )
    block = FmuBlock("msd", path)
    try:
        run(block, force, 20)
        saved = block.get_state()
        assert "fmu_state" not in saved
        continuation = run(block, force, 30, t0=20 * H, initialize=False)
        block.set_state(saved)
        assert_traces_equal(run(block, force, 30, t0=20 * H, initialize=False), continuation)
    finally:
        block.terminate()


def test_fmu_that_cannot_get_its_state_says_so(fmus, tmp_path):
    path = patched(
        fmus["msd"],
        tmp_path / "stateless.fmu",
        lambda text: text.replace('canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"'),
    )
    block = FmuBlock("msd", path)
    try:
        block.initialize(0.0)
        with pytest.raises(FmuCallError, match="fmi2GetFMUstate failed: the FMU cannot get and set its state"):
            block.get_state()
    finally:
        block.terminate()


def test_variable_names_are_grouped_into_identifier_ports():
    names = ["body.v[2]", "body.v[1]", "K[1,2]", "K[1,1]", "K[2,1]", "K[2,2]", "der(h)", "3d"]
    groups = group_variables([SimpleNamespace(name=n, shape=(), type="Real") for n in names], Path("x.fmu"), "x")
    assert {name: group.shape for name, group in groups.items()} == {
        "body_v": (2,),
        "K": (2, 2),
        "der_h_": (),
        "_3d": (),
    }
    assert [v.name for v in groups["body_v"].variables] == ["body.v[1]", "body.v[2]"]
    assert [v.name for v in groups["K"].variables] == ["K[1,1]", "K[1,2]", "K[2,1]", "K[2,2]"]


def test_many_instantiations_in_one_process(fmus):
    """pythonfmu 0.7.0 drops a reference to the slave module's dict at every instantiation; without
    cosim.fmi.slave.keep_module_alive this crashes after a few instances."""
    for i in range(40):
        block = FmuBlock(f"b{i}", fmus["delay"])
        block.initialize(0.0)
        assert block.compute_outputs(0.0, {"u": np.zeros(1)})["y"][0] == 1.0 / 3.0
        block.terminate()
