"""Isolated FMUs (``FmuBlock(..., isolate=True)``, ``cosim run --isolate-fmus``) and the removal of
extraction folders: a crashing, exiting or hanging FMU ends its host process only and becomes an
``FmuCallError`` naming FMU, instance, call and signal, with the partial result kept; results
through the proxy are bit for bit those in process; neither a killed parent nor a SIGTERM'd run
leaves a host process or an extraction folder behind.

Uses the C test FMUs (``c_fmu``): ``faulty`` (mode 4 segfault, 5 exit(3), 6 hang in doStep from
``fail_at`` = 0.5 s on) and ``lag``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.cli import main
from cosim.errors import SimulationError, StopSimulation
from cosim.fmi import FmuBlock, FmuCallError, FmuError, FmuHostError, FmuVariableError, IsolatedFmuBlock
from cosim.fmi.archive import remove_stale_folders
from cosim.library import Constant, Gain, Sum
from cosim.master.result import Result
from cosim.testing import assert_results_equal, drive_block

ROOT = Path(__file__).resolve().parents[1]
FAULTY_LOOP = ROOT / "tests" / "data" / "faulty_loop.py"
FIRST_ORDER = ROOT / "diagrams" / "first_order.py"


@pytest.fixture(autouse=True)
def private_tempdir(tmp_path, monkeypatch) -> Path:
    """Extraction folders (ours and the host processes') go to a folder of this test only."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def folders(tempdir: Path) -> list[str]:
    return sorted(p.name for p in tempdir.glob("cosim_fmu_*"))


def gone(pid: int, within: float = 5.0) -> bool:
    """True when process ``pid`` has ended (no longer exists, or is a zombie) within ``within`` s."""
    deadline = time.monotonic() + within
    while True:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state == "Z":
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


def loop(block) -> Diagram:
    """ref -> err -> k -> block.u, block.y -> err: a feedback loop through the FMU."""
    d = Diagram("loop")
    d.add(Constant("ref", value=1.0))
    d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=3.0))
    d.add(block)
    d.connect("ref.y", "err.u1")
    d.connect(f"{block.name}.y", "err.u2")
    d.connect("err.y", "k.u")
    d.connect("k.y", f"{block.name}.u")
    return d


def run_failing(block, t_end: float = 1.0, step: float = 0.01) -> SimulationError:
    sim = Simulation(loop(block), step=step)
    try:
        with pytest.raises(SimulationError) as info:
            sim.run(t_end)
    finally:
        sim.terminate()
    return info.value


# ----- crashes, exits, hangs ----------------------------------------------------------------------
@pytest.mark.parametrize("version, call", [("2.0", "fmi2DoStep"), ("3.0", "fmi3DoStep")])
def test_a_segfault_in_do_step_is_a_call_error_with_the_partial_result(c_fmu, private_tempdir, version, call):
    path = c_fmu("faulty", version)
    block = FmuBlock("bad", path, parameters={"mode": 4}, isolate=True)
    assert isinstance(block, IsolatedFmuBlock) and isinstance(block, FmuBlock)
    error = run_failing(block)
    cause = error.__cause__
    assert isinstance(cause, FmuCallError) and isinstance(cause, FmuHostError)
    assert cause.call == call and cause.returncode == -signal.SIGSEGV
    text = str(cause)
    assert f"FMU '{path}' (instance 'bad'): {call} failed" in text and "SIGSEGV" in text and "t = 0.5 s" in text
    assert "block 'bad' failed in do_step at t = 0.5 s" in str(error)
    np.testing.assert_allclose(error.result.t, np.arange(51) * 0.01, rtol=0, atol=1e-12)  # up to 0.5 s
    np.testing.assert_allclose(error.result["bad.y"][:, 0], error.result.t, atol=1e-12)  # y = time
    assert gone(block.host_pid) and folders(private_tempdir) == []  # the crashed host's folder too
    block.terminate()  # nothing left to do
    with pytest.raises(FmuError, match="host process ended .*SIGSEGV.*cannot be used any more"):
        block.initialize(0.0)


def test_exit_in_do_step_gives_the_exit_code(c_fmu, private_tempdir):
    error = run_failing(FmuBlock("bad", c_fmu("faulty", "2.0"), parameters={"mode": 5}, isolate=True))
    assert isinstance(error.__cause__, FmuHostError) and error.__cause__.returncode == 3
    assert "fmi2DoStep failed: the FMU ended its host process" in str(error) and "exit code 3" in str(error)
    assert error.result.t[-1] == pytest.approx(0.5)
    assert folders(private_tempdir) == []


def test_a_hang_ends_after_call_timeout(c_fmu, private_tempdir):
    block = FmuBlock("bad", c_fmu("faulty", "2.0"), parameters={"mode": 6}, isolate=True, call_timeout=1)
    start = time.monotonic()
    error = run_failing(block)
    elapsed = time.monotonic() - start
    assert 1.0 <= elapsed < 4.0
    cause = error.__cause__
    assert isinstance(cause, FmuHostError) and cause.timeout == 1.0 and cause.call == "fmi2DoStep"
    assert "fmi2DoStep failed: did not return within 1 s" in str(cause) and "instance 'bad'" in str(cause)
    assert error.result.t[-1] == pytest.approx(0.5)
    assert gone(block.host_pid) and folders(private_tempdir) == []


def test_call_timeout_needs_isolation_and_a_positive_value(c_fmu, private_tempdir):
    path = c_fmu("lag", "2.0")
    with pytest.raises(FmuError, match="call_timeout=1 needs isolate=True"):
        FmuBlock("lag", path, call_timeout=1)
    for bad in (0, -1.0, float("nan"), "soon", True):
        with pytest.raises(FmuError, match="call_timeout must be a positive number of seconds"):
            FmuBlock("lag", path, isolate=True, call_timeout=bad)
    assert folders(private_tempdir) == []


def test_errors_in_the_host_arrive_as_the_same_exceptions(c_fmu, private_tempdir):
    path = c_fmu("faulty", "2.0")
    for mode in (2, 7):  # an Error status from doStep, from getReal
        errors = [
            run_failing(FmuBlock("bad", path, parameters={"mode": mode}, isolate=isolate)) for isolate in (False, True)
        ]
        assert type(errors[1].__cause__) is type(errors[0].__cause__) is FmuCallError
        assert str(errors[1]) == str(errors[0]) and errors[1].__cause__.call == errors[0].__cause__.call
        assert_results_equal(errors[1].result, errors[0].result)
    with pytest.raises(FmuVariableError, match=r"instance 'bad'\): no parameter 'gain'"):
        FmuBlock("bad", path, parameters={"gain": 1.0}, isolate=True)
    with pytest.raises(FmuVariableError, match="'mode' .* does not fit"):
        FmuBlock("bad", path, isolate=True).set_parameter("mode", 2.5)
    stopped = FmuBlock("term", c_fmu("terminator", "2.0"), isolate=True)
    stopped.initialize(0.0)
    with pytest.raises(StopSimulation, match="asked to terminate at t = 3.5 s") as info:
        for k in range(40):
            stopped.do_step(k * 0.1, 0.1, {})
    assert info.value.time == 3.5
    stopped.terminate()
    assert folders(private_tempdir) == []


# ----- the proxy gives what the FMU in process gives --------------------------------------------
@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_an_isolated_lag_gives_the_in_process_results_bit_for_bit(c_fmu, private_tempdir, version):
    path = c_fmu("lag", version, "cs" if version == "1.0" else "both")
    results, mirrored = [], []
    for isolate in (False, True):
        block = FmuBlock("lag", path, parameters={"T": 0.3}, isolate=isolate)
        mirrored.append(
            (
                block.kind,
                block.fmi_version,
                block.input_ports,
                block.output_ports,
                block.parameters,
                block.undeclared_outputs,
                block.unported,
                block.can_get_set_state,
                block.model_description.guid,
            )
        )
        sim = Simulation(loop(block), step=0.01)
        results.append(sim.run(2.0))
        sim.terminate()
    assert mirrored[0][:2] == ("cs", version) and mirrored[0][4]["T"].value == 0.3
    assert repr(mirrored[1]) == repr(mirrored[0])
    assert_results_equal(results[1], results[0], rtol=0, atol=0)
    assert folders(private_tempdir) == []


def test_feedthrough_and_model_exchange_through_the_proxy(c_fmu, private_tempdir):
    """Every input type, direct feedthrough, inputs that change or stay (the outputs are not taken
    from a do_step ahead), and model exchange integrated in the host."""

    def inputs(t):
        k = int(round(t / 0.1))
        return {
            "u_real": np.array([0.5 * (k // 3)]),
            "u_integer": np.array([k // 2]),
            "u_boolean": np.array([k % 4 == 0]),
            "u_enum": np.array([1 + k % 3]),
        }

    for model, kind, options, feed in (
        ("types", "cs", {"parameters": {"k": 3.0}}, inputs),
        ("ball", "me", {"kind": "me", "integrator": "cvode"}, lambda t: {}),
    ):
        traces = []
        for isolate in (False, True):
            block = FmuBlock("m", c_fmu(model, "2.0"), isolate=isolate, **options)
            assert block.kind == kind
            traces.append(drive_block(block, feed, 25, 0.1))
            block.terminate()
        for a, b in zip(*traces):
            assert a.keys() == b.keys() and all(a[n].dtype == b[n].dtype and np.array_equal(a[n], b[n]) for n in a)


def test_a_checkpoint_resumes_bit_for_bit_through_the_proxy(c_fmu, private_tempdir):
    path = c_fmu("lag", "2.0")
    native = Simulation(loop(FmuBlock("lag", path)), step=0.01)
    whole = native.run(1.5)
    native.terminate()
    sim = Simulation(loop(FmuBlock("lag", path, isolate=True)), step=0.01)
    try:
        sim.run(0.7)
        checkpoint = sim.save_checkpoint()
        assert checkpoint["master"]["blocks"]["lag"]["fmu_state"].dtype == np.uint8
        sim.run(1.2)
        sim.restore_checkpoint(checkpoint)
        resumed = sim.run(1.5)
    finally:
        sim.terminate()
    assert_results_equal(resumed, whole, rtol=0, atol=0)


@pytest.mark.slow
def test_the_isolated_fmu_plant_gives_the_native_closed_loop_bit_for_bit(tmp_path):
    from cosim.fmi.export import export_fmu
    from cosim.runs.runner import run_file

    fmu = export_fmu("components.snake_model:SnakeModel", tmp_path / "SnakeModel.fmu")
    diagram = ROOT / "diagrams" / "path_following.py"
    native, _ = run_file(diagram, scenario="6.2-linear", t_end=0.3)
    isolated, summary = run_file(diagram, scenario="6.2-linear", t_end=0.3, swaps={"plant": fmu}, isolate_fmus=True)
    assert summary["swaps"] == {"plant": str(fmu)}
    assert_results_equal(isolated, native, rtol=0, atol=0)


# ----- the command line ---------------------------------------------------------------------------
def test_cosim_run_isolate_fmus_writes_the_partial_result_of_a_crash(c_fmu, tmp_path, private_tempdir, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "run",
            str(FAULTY_LOOP),
            "--scenario",
            "crash",
            "--plant",
            str(c_fmu("faulty", "2.0")),
            "--isolate-fmus",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and "cosim: error:" in err and "fmi2DoStep failed" in err and "SIGSEGV" in err
    result = Result.load(out / "result.npz")
    assert result.t[-1] == pytest.approx(0.5)
    assert "SIGSEGV" in json.loads((out / "summary.json").read_text())["error"]
    assert folders(private_tempdir) == []


def test_cosim_sweep_isolate_fmus_reaches_the_runs(monkeypatch):
    seen = {}

    def fake_sweep(*args, **kwargs):
        seen.update(kwargs)
        return {}

    monkeypatch.setattr("cosim.runs.sweep.sweep_file", fake_sweep)
    assert main(["sweep", str(FAULTY_LOOP), "--scenarios", "*", "--isolate-fmus", "--no-progress"]) == 0
    assert seen["isolate_fmus"] is True


def test_a_sweep_with_isolated_fmus_survives_a_crashing_scenario(c_fmu, tmp_path):
    """Without isolation the segfault ends the sweep process (exit -11) with nothing written."""
    out = tmp_path / "sweep"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim.cli",
            "sweep",
            str(FAULTY_LOOP),
            "--scenarios",
            "*",
            "--jobs",
            "1",
            "--plant",
            str(c_fmu("faulty", "2.0")),
            "--isolate-fmus",
            "--out",
            str(out),
            "--no-progress",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, TMPDIR=str(tmp_path)),
    )
    assert done.returncode == 1, done.stderr
    assert "crash" in done.stderr and "SIGSEGV" in done.stderr
    assert (out / "ok" / "result.npz").is_file() and Result.load(out / "ok" / "result.npz").t[-1] == 1.0
    assert folders(tmp_path) == []


# ----- death of the parent; extraction folders ------------------------------------------------
HOLDER = """
import sys, time
from cosim.fmi import FmuBlock
block = FmuBlock("held", sys.argv[1], isolate=sys.argv[2] == "1", parameters={"mode": 6} if "faulty" in sys.argv[1] else {})
block.initialize(0.0)
print(getattr(block, "host_pid", 0), flush=True)
if "faulty" in sys.argv[1]:
    block.do_step(0.0, 0.5, {})
    block.do_step(0.5, 0.1, {})  # the faulty FMU hangs here
time.sleep(120)
"""


def start_holder(path: Path, isolate: bool, tempdir: Path) -> tuple[subprocess.Popen, int]:
    """A process holding an FMU (isolated or not; a faulty one hangs in doStep), and its host's pid
    (0 when not isolated)."""
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(path), "1" if isolate else "0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ, TMPDIR=str(tempdir)),
    )
    line = holder.stdout.readline()
    assert line, "the holder process did not start"
    return holder, int(line)


@pytest.mark.parametrize("model", ["lag", "faulty"], ids=["idle", "busy in doStep"])
def test_killing_the_parent_ends_the_host_process_and_its_folder(c_fmu, private_tempdir, model):
    holder, host = start_holder(c_fmu(model, "2.0"), True, private_tempdir)
    time.sleep(0.3)  # the faulty FMU is in its doStep now
    assert folders(private_tempdir) == [name for name in folders(private_tempdir) if f"_{host}_" in name] != []
    holder.kill()
    holder.wait()
    assert gone(host), "the FMU host process outlived its parent"
    deadline = time.monotonic() + 5
    while folders(private_tempdir) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert folders(private_tempdir) == []


def test_stale_folders_of_killed_processes_are_removed_at_the_next_extraction(c_fmu, private_tempdir):
    path = c_fmu("lag", "2.0")
    holder, _ = start_holder(path, False, private_tempdir)
    stale = folders(private_tempdir)
    assert len(stale) == 1 and stale[0].startswith(f"cosim_fmu_{holder.pid}_")
    holder.kill()
    holder.wait()
    assert folders(private_tempdir) == stale  # SIGKILL runs no clean-up
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    kept = [f"cosim_fmu_{alive.pid}_live", "cosim_fmu_notapid", f"cosim_fmu_{os.getpid()}_mine"]
    for name in kept:
        (private_tempdir / name).mkdir()
    try:
        block = FmuBlock("lag", path)
        assert folders(private_tempdir) == sorted(kept + [block._folder.name])
        block.terminate()
        assert folders(private_tempdir) == sorted(kept)
        assert remove_stale_folders(private_tempdir) == []
    finally:
        alive.kill()
        alive.wait()
    assert remove_stale_folders(private_tempdir) == [private_tempdir / kept[0]]


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
def test_a_sigtermed_cosim_run_leaves_no_extraction_folder(c_fmu, tmp_path, private_tempdir, isolate):
    command = [
        sys.executable,
        "-m",
        "cosim.cli",
        "run",
        str(FIRST_ORDER),
        "--swap",
        f"plant={c_fmu('lag', '2.0')}",
        "--t-end",
        "10000",
        "--no-progress",
        "--out",
        str(tmp_path / "out"),
    ] + (["--isolate-fmus"] * isolate)
    run = subprocess.Popen(
        command,
        cwd=ROOT,
        env=dict(os.environ, TMPDIR=str(private_tempdir)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not folders(private_tempdir):
            assert run.poll() is None and time.monotonic() < deadline, "the run did not extract its FMU"
            time.sleep(0.05)
        time.sleep(0.5)  # stepping now
        hosts = [int(name.split("_")[2]) for name in folders(private_tempdir)]
        assert (hosts[0] != run.pid) == isolate
        run.send_signal(signal.SIGTERM)
        code = run.wait(30)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert code in (-signal.SIGTERM, 128 + signal.SIGTERM), run.stderr.read()
    assert all(gone(pid) for pid in hosts)
    assert folders(private_tempdir) == []


def test_unusable_files_give_the_same_errors_isolated(tmp_path, private_tempdir):
    import zipfile

    from cosim.fmi import FmuFileError

    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("resources/readme.txt", "nothing")
    for path, words in ((tmp_path / "absent.fmu", "no such file"), (empty, "no modelDescription.xml")):
        errors = []
        for isolate in (False, True):
            with pytest.raises(FmuFileError, match=words) as info:
                FmuBlock("plant", path, isolate=isolate)
            errors.append(str(info.value))
        assert errors[1] == errors[0] and f"FMU '{path}' (instance 'plant')" in errors[0]
    assert folders(private_tempdir) == []


def test_every_public_method_of_fmu_block_is_forwarded_or_works_on_the_mirror():
    """A method added to FmuBlock that reads its FMU-side attributes must be forwarded too."""
    on_the_mirror = {"check_ports", "check_replaces"}  # read only ports, path and name
    public = {name for name, member in vars(FmuBlock).items() if callable(member) and not name.startswith("_")}
    assert public - set(vars(IsolatedFmuBlock)) - on_the_mirror == set()


def test_fmi_variables_by_name_through_the_proxy(c_fmu, private_tempdir):
    path = c_fmu("types", "3.0")
    seen = []
    for isolate in (False, True):
        block = FmuBlock("t", path, isolate=isolate)
        try:
            block.set_variable("k", 2.5)
            with pytest.raises(FmuVariableError) as info:
                block.variable_port("nothing")
            seen.append(
                (block.variable_port("u.real"), block.variable_port("y.uint8"), block.parameter("k"), str(info.value))
            )
        finally:
            block.terminate()
    assert seen[1] == seen[0] and seen[0][2] == 2.5
