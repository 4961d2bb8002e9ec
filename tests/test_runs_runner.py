"""Nothing computed is lost by ``cosim run``: signals, kills, bad or full output folders, stale
figures, checkpoints and resuming."""

from __future__ import annotations

import errno
import importlib.util
import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError, Interrupted
from cosim.master.result import Result
from cosim.master.loops import LoopSolver
from cosim.runs import checkpoints
from cosim.runs.checkpoints import MOVED_MODULES, SealedCheckpoint
from cosim.runs.runner import resume_run, run_file
from cosim.testing import assert_results_equal
from processes import SLOW_LOOP, start_cosim, status, summary, wait_for

FIRST_ORDER = Path(__file__).resolve().parents[1] / "diagrams" / "first_order.py"


def assert_same_bits(a: Result, b: Result) -> None:
    np.testing.assert_array_equal(a.t, b.t)
    assert a.signals == b.signals
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def no_temporaries(folder: Path) -> bool:
    return not [p for p in Path(folder).iterdir() if ".cosim-tmp" in p.name]


# ----- signals ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_a_real_run_at_the_next_step_and_writes_what_it_computed(tmp_path, signum, code):
    """The run's own clock, not the wall clock, tells when it stopped (so a loaded machine changes
    nothing): the loop's block writes the time of every step into ``trace``; read after the signal
    was sent, it is at or after the step the signal came in, and the run ends at most two steps later."""
    out, trace = tmp_path / "run", tmp_path / "trace"
    step = 0.01  # slow_loop's communication step [s]
    run = start_cosim(
        "run",
        SLOW_LOOP,
        "--t-end",
        "60",
        "--set",
        "delay=0.002",
        "--set",
        f"trace={trace}",
        "--out",
        out,
        "--no-progress",
    )
    try:
        wait_for(lambda: trace.exists() and float(trace.read_text()) >= 0.5, timeout=120, what="the run to reach 0.5 s")
        run.send_signal(signum)
        at_signal = float(trace.read_text())
        _, err = run.communicate(timeout=120)
    finally:
        run.kill()
    assert run.returncode == code, err
    assert f"interrupted by {signal.Signals(signum).name}" in err and "--resume" in err
    written = summary(out)
    assert written["status"] == "interrupted" and written["signal"] == signal.Signals(signum).name
    assert 0.1 < written["t_reached"] < 60.0
    result = Result.load(out / "result.npz")  # loads, and ends where the run stopped (off the 0.05 s grid too)
    assert result.t[-1] == pytest.approx(written["t_reached"])
    assert_results_equal(Result.load(out / "result.csv"), result)
    assert (out / "signals.png").stat().st_size > 1000 and (out / "checkpoint.pkl").is_file()
    assert set(written["files"]) == {
        "result.npz",
        "result.csv",
        "result.units.csv",
        "summary.json",
        "checkpoint.pkl",
        "signals.png",
    }
    assert written["t_reached"] <= at_signal + 2 * step + 1e-9, (written["t_reached"], at_signal)  # the next step
    assert no_temporaries(out)


def test_an_interrupted_run_resumes_bit_for_bit(tmp_path):
    """In one process: a SIGINT from inside the run (as from a terminal), then resume_run."""
    reference, _ = run_file(SLOW_LOOP, t_end=3.0, out=tmp_path / "whole")

    def interrupt_at_one_third(t, t_end):
        if t >= 1.0:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run_file(SLOW_LOOP, t_end=3.0, out=tmp_path / "cut", progress=interrupt_at_one_third, handle_signals=True)
    assert info.value.exit_code == 130 and 1.0 <= info.value.summary["t_reached"] < 1.1
    assert summary(tmp_path / "cut")["status"] == "interrupted"
    resumed, resumed_summary = resume_run(tmp_path / "cut")
    assert (
        resumed_summary["status"] == "completed" and resumed_summary["resumed_from"] == info.value.summary["t_reached"]
    )
    assert_same_bits(resumed, reference)
    assert_same_bits(Result.load(tmp_path / "cut" / "result.npz"), Result.load(tmp_path / "whole" / "result.npz"))
    assert not (tmp_path / "cut" / "checkpoint.pkl").exists()  # completed: nothing left to resume
    with pytest.raises(CosimError, match="is completed: nothing to resume"):
        resume_run(tmp_path / "cut")


def test_a_signal_after_the_last_step_leaves_the_figures_pending_and_resume_only_draws_them(tmp_path):
    def at_the_end(t, t_end):
        if t >= t_end:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted, match="SIGTERM after the run's last step, before its figures") as info:
        run_file(FIRST_ORDER, t_end=0.5, out=tmp_path, progress=at_the_end, handle_signals=True)
    assert info.value.exit_code == 143 and f"cosim run --resume {tmp_path}" in str(info.value)
    written = summary(tmp_path)
    assert written["status"] == "interrupted" and written["figures_pending"] is True and written["signal"] == "SIGTERM"
    assert len(Result.load(tmp_path / "result.npz")) == 501 and not (tmp_path / "signals.png").exists()
    assert not (tmp_path / "checkpoint.pkl").exists()  # nothing to simulate again
    simulated = (tmp_path / "result.npz").stat().st_mtime_ns
    assert main(["run", "--resume", str(tmp_path), "--no-progress"]) == 0
    drawn = summary(tmp_path)
    assert drawn["status"] == "completed" and "figures_pending" not in drawn and "signal" not in drawn
    assert "signals.png" in drawn["files"] and (tmp_path / "signals.png").stat().st_size > 1000
    assert (tmp_path / "result.npz").stat().st_mtime_ns == simulated  # drawn from the result, not run again
    with pytest.raises(CosimError, match="is completed: nothing to resume"):
        resume_run(tmp_path)


LOOP = """
import os, signal, time
from pathlib import Path
from cosim import Diagram
from cosim.library import Constant, Gain, Integrator, Sum
SIMULATION = {"step": 0.01, "t_end": 0.5}

def build(k=2.0, figures=("a", "b"), interrupt=""):
    d = Diagram("loop")
    d.add(Constant("ref", value=1.0)); d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=k)); d.add(Integrator("plant", x0=0.0))
    d.connect("ref.y", "err.u1"); d.connect("plant.y", "err.u2")
    d.connect("err.y", "k.u"); d.connect("k.y", "plant.u")
    return d
"""
"""A diagram file of a small loop; each test adds its own report (``figures``, ``interrupt``: their parameters)."""

INTERRUPTED_REPORT = (
    LOOP
    + """
def report(result, out_dir, params, scenario):
    if os.path.exists(params["interrupt"]):  # a Ctrl-C while drawing, once
        os.remove(params["interrupt"])
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
    (Path(out_dir) / "y.png").write_bytes(b"figure of this run")
    return {"figures": [str(Path(out_dir) / "y.png")], "metrics": {"y_end": float(result["plant.y"][-1, 0])}}
"""
)


def test_a_run_interrupted_while_drawing_is_not_completed_and_resume_draws_its_figures(tmp_path):
    diagram, out, marker = tmp_path / "drawing.py", tmp_path / "run", tmp_path / "interrupt"
    diagram.write_text(INTERRUPTED_REPORT)
    marker.touch()
    with pytest.raises(Interrupted, match="SIGINT after the run's last step, before its figures"):
        run_file(diagram, out=out, overrides={"interrupt": str(marker)}, handle_signals=True)
    written = summary(out)
    assert written["status"] == "interrupted" and written["figures_pending"] is True
    assert "metrics" not in written and not (out / "y.png").exists() and no_temporaries(out)
    result, drawn = resume_run(out, handle_signals=True)
    assert drawn["status"] == "completed" and drawn["metrics"]["y_end"] == pytest.approx(1 - np.exp(-1.0), abs=1e-2)
    assert "y.png" in drawn["files"] and (out / "y.png").read_bytes() == b"figure of this run"
    assert drawn == {k: v for k, v in summary(out).items() if k != "config"}
    assert_same_bits(result, Result.load(out / "result.npz"))


def test_a_second_run_into_an_output_folder_in_use_is_refused_naming_the_first(tmp_path, capsys):
    out = tmp_path / "run"
    first = start_cosim("run", SLOW_LOOP, "--scenario", "long", "--out", out, "--no-progress")
    try:
        wait_for(lambda: status(out) == "running", what="the first run to start")
        before = (out / "summary.json").read_bytes()
        assert main(["run", str(SLOW_LOOP), "--t-end", "0.1", "--out", str(out), "--no-progress"]) == 1
        err = capsys.readouterr().err
        assert f"'{out}' is in use by a run (PID {first.pid}, started " in err, err
        assert main(["sweep", str(SLOW_LOOP), "--scenarios", "ok-fast", "--out", str(out), "--no-progress"]) == 1
        assert f"PID {first.pid}" in capsys.readouterr().err
        assert (out / "summary.json").read_bytes() == before  # the refused ones touched nothing
        first.kill()  # SIGKILL: the kernel drops its lock
        first.wait(timeout=10)
    finally:
        first.kill()
    assert main(["run", str(SLOW_LOOP), "--t-end", "0.1", "--out", str(out), "--no-progress"]) == 0
    assert status(out) == "completed" and not (out / ".cosim.lock").exists()


@pytest.mark.slow
def test_resume_after_kill_9_gives_the_uninterrupted_run_bit_for_bit(tmp_path):
    args = ["--t-end", "8", "--set", "delay=0.002", "--no-progress"]
    assert main(["run", str(SLOW_LOOP), *args, "--out", str(tmp_path / "whole")]) == 0
    out = tmp_path / "killed"
    run = start_cosim("run", SLOW_LOOP, *args, "--out", out, "--checkpoint-every", "0.2")
    try:
        wait_for(lambda: (out / "checkpoint.pkl").is_file(), what="a checkpoint")
        time.sleep(0.5)
        run.kill()  # SIGKILL: no handler runs
        run.wait(timeout=10)
    finally:
        run.kill()
    assert run.returncode == -signal.SIGKILL and status(out) == "running"
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    assert summary(out)["status"] == "completed" and 0 < summary(out)["resumed_from"] < 8
    for name in ("result.npz", "result.csv"):
        assert_same_bits(Result.load(out / name), Result.load(tmp_path / "whole" / name))


def test_periodic_checkpoints_are_written_and_removed_when_the_run_completes(tmp_path):
    _, written = run_file(SLOW_LOOP, t_end=1.0, overrides={"delay": 0.003}, out=tmp_path, checkpoint_every=0.05)
    stats = written["checkpoints"]
    assert stats["written"] >= 3 and stats["bytes"] > 1000 and stats["seconds"] > 0
    assert not (tmp_path / "checkpoint.pkl").exists() and "checkpoint.pkl" not in written["files"]


def test_a_checkpoint_naming_the_module_paths_of_before_the_packages_still_loads(tmp_path):
    """A checkpoint is a pickle, which names the module of each class it holds; cosim's modules
    moved into packages, and the loader maps their old paths (checkpoints.MOVED_MODULES)."""
    saved = {"config": {}, "t": 0.0, "simulation": LoopSolver(tol=1e-9)}
    old = pickle.dumps(saved, protocol=0).replace(b"ccosim.master.loops\n", b"ccosim.loops\n")
    assert b"cosim.loops\n" in old and b"cosim.master" not in old
    sealed = SealedCheckpoint(tmp_path / "checkpoint.pkl", {"config": {}, "scenario_params": None}, old)
    assert sealed.load()["simulation"] == LoopSolver(tol=1e-9)
    for before, now in MOVED_MODULES.items():  # each alias leads to a module, none to a module kept alive
        assert importlib.util.find_spec(now) is not None and importlib.util.find_spec(before) is None, before


def test_resume_is_refused_when_it_cannot_be_bit_for_bit(tmp_path, capsys):
    diagram = tmp_path / "loop.py"
    diagram.write_text(SLOW_LOOP.read_text())
    with pytest.raises(Interrupted):
        run_file(
            diagram,
            t_end=2.0,
            out=tmp_path / "run",
            handle_signals=True,
            progress=lambda t, t_end: os.kill(os.getpid(), signal.SIGTERM) if t >= 0.5 else None,
        )
    diagram.write_text(SLOW_LOOP.read_text() + "\n# edited\n")
    assert main(["run", "--resume", str(tmp_path / "run")]) == 1
    assert "changed or disappeared since the checkpoint" in capsys.readouterr().err
    assert main(["run", "--resume", str(tmp_path / "run"), "--set", "k=2"]) == 1
    assert "--resume takes the run's configuration from its checkpoint; drop --set" in capsys.readouterr().err
    assert main(["run", "--resume", str(tmp_path / "nothing")]) == 1
    assert "holds no checkpoint.pkl: nothing to resume" in capsys.readouterr().err


def interrupted_run(diagram: Path, out: Path, **options) -> Path:
    """Run ``diagram`` (with more ``options``) into ``out`` and stop it by SIGTERM at t >= 0.5 s."""
    with pytest.raises(Interrupted):
        run_file(
            diagram,
            t_end=2.0,
            out=out,
            handle_signals=True,
            progress=lambda t, t_end: os.kill(os.getpid(), signal.SIGTERM) if t >= 0.5 else None,
            **options,
        )
    assert (out / "checkpoint.pkl").is_file()
    return out


class Marker:
    """Unpickled, it creates the file ``path``: what a crafted checkpoint could do."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


@pytest.mark.parametrize("where", ["digest", "header", "header end", "payload", "payload middle", "last"])
def test_one_changed_byte_anywhere_in_a_checkpoint_is_refused_before_it_is_unpickled(tmp_path, capsys, where):
    out = interrupted_run(SLOW_LOOP, tmp_path / "run")
    path = out / "checkpoint.pkl"
    data = bytearray(path.read_bytes())
    first, header = data.index(b"\n"), data.index(b"\n", data.index(b"\n") + 1)
    at = {"digest": 40, "header": first + 5, "header end": header - 2, "payload": header + 3}.get(where)
    at = {"payload middle": (header + len(data)) // 2, "last": len(data) - 1}.get(where, at)
    data[at] ^= 0x01
    path.write_bytes(bytes(data))
    assert main(["run", "--resume", str(out), "--no-progress"]) == 1
    assert f"checkpoint '{path}' is damaged: its content's SHA-256 is" in capsys.readouterr().err


def test_a_crafted_checkpoint_runs_no_code_before_it_is_refused(tmp_path):
    out = interrupted_run(SLOW_LOOP, tmp_path / "run")
    marker, path = tmp_path / "ran", out / "checkpoint.pkl"
    crafted = pickle.dumps({"config": {}, "t": 0.0, "simulation": Marker(marker)})
    lines = path.read_bytes().split(b"\n", 2)
    for data, words in (
        (b"\n".join([lines[0], lines[1], crafted]), "is damaged"),
        (crafted, "is a checkpoint of format 1 (a bare pickle, without the digest that shows it intact)"),
    ):
        path.write_bytes(data)
        with pytest.raises(CosimError, match=re.escape(words)):
            resume_run(out)
        assert not marker.exists()
    pickle.loads(crafted)  # the test's own check that the payload would have run
    assert marker.exists()


def test_a_checkpoint_of_another_run_or_other_versions_is_refused_naming_what_differs(tmp_path, monkeypatch):
    ours = interrupted_run(SLOW_LOOP, tmp_path / "ours", overrides={"delay": 0.0})
    other = interrupted_run(SLOW_LOOP, tmp_path / "other", overrides={"delay": 0.001})
    written = (ours / "checkpoint.pkl").read_bytes()
    (ours / "checkpoint.pkl").write_bytes((other / "checkpoint.pkl").read_bytes())
    with pytest.raises(CosimError, match=r"belongs to another run than its folder's summary.json: params .*'delay'"):
        resume_run(ours)
    (ours / "checkpoint.pkl").write_bytes(written)
    now = checkpoints.versions()
    monkeypatch.setattr(checkpoints, "versions", lambda: {**now, "numpy": "0.0"})
    with pytest.raises(CosimError, match=rf"was written with numpy {now['numpy']} \(now 0.0\): it resumes"):
        resume_run(ours)


def test_a_checkpoint_is_refused_after_its_scenario_file_was_edited(tmp_path):
    diagram = tmp_path / "gain_study.py"
    diagram.write_text((Path(__file__).parent / "data" / "gain_study.py").read_text())
    shutil.copytree(Path(__file__).parent / "data" / "gain_cases", tmp_path / "gain_cases")
    out = interrupted_run(diagram, tmp_path / "run", scenario="fast")
    (tmp_path / "gain_cases" / "fast.toml").write_text('description = "a fast loop"\nk = 5.0\n')
    with pytest.raises(CosimError, match=r"scenario 'fast' changed since the checkpoint \(its parameters were"):
        resume_run(out)
    (tmp_path / "gain_cases" / "fast.toml").write_text('description = "a fast loop"\nk = 4.0\n')
    _, written = resume_run(out)
    assert written["status"] == "completed"


# ----- the output folder -----------------------------------------------------------------------------
def test_out_that_is_a_file_or_under_a_file_is_refused_before_anything_runs(tmp_path, capsys):
    blocker = tmp_path / "taken"
    blocker.write_text("mine")
    for out, words in ((blocker, "is a file, not a folder"), (blocker / "sub", "cannot be created")):
        started = time.perf_counter()
        assert main(["run", str(SLOW_LOOP), "--set", "delay=0.01", "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("cosim: error: --out") and words in err
        assert time.perf_counter() - started < 2.0  # 500 steps of 10 ms were not run first
    assert blocker.read_text() == "mine"


@pytest.fixture
def small_mount(tmp_path):
    """A mount point for a tmpfs of our own (needs root; skipped where mount is not allowed)."""
    point = tmp_path / "mnt"
    point.mkdir()
    mounted = []

    def mount(options: str) -> Path:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
        mounted.append(point)
        return point

    yield mount
    for p in mounted:
        subprocess.run(["umount", "-l", str(p)], capture_output=True)


def test_unwritable_out_is_refused(small_mount, capsys):
    point = small_mount("ro,size=64k")
    assert main(["run", str(FIRST_ORDER), "--out", str(point / "x")]) == 1
    assert "cosim: error: --out" in capsys.readouterr().err


def test_a_full_disk_leaves_no_truncated_file_and_says_so(small_mount, capsys):
    out = small_mount("size=56k")  # room for the lock, summary.json and result.npz (41 kB), not result.csv (76 kB)
    assert main(["run", str(SLOW_LOOP), "--t-end", "40", "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "cannot write" in err
    for name in ("result.npz", "result.csv"):
        if (out / name).exists():  # complete, or not there at all
            assert len(Result.load(out / name)) == 801
    written = json.loads((out / "summary.json").read_text())
    assert written["status"] == "failed" and "No space left on device" in written["error"]
    assert no_temporaries(out)


def test_a_failing_write_keeps_the_previous_file_whole(tmp_path, monkeypatch):
    """Injected where no tmpfs can be mounted: the write fails half way with ENOSPC."""
    path = tmp_path / "result.csv"
    old = run_file(FIRST_ORDER, t_end=0.5)[0]
    old.save(path)
    before = path.read_bytes()
    new = run_file(FIRST_ORDER, t_end=1.0)[0]
    real_open = Path.open

    class HalfFull:
        """A CSV file on a disk that fills up half way through the rows, after the header."""

        def __init__(self, f):
            self.f, self.writes = f, 0

        def write(self, text):
            self.writes += 1
            if self.writes == 1:
                return self.f.write(text)
            self.f.write(text[: len(text) // 2])
            self.f.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __enter__(self):
            return self

        def __exit__(self, *exc_info):
            self.f.close()

    def open_half_full(self, mode="r", *args, **kwargs):
        f = real_open(self, mode, *args, **kwargs)
        return HalfFull(f) if "w" in mode and self.suffix == ".csv" else f

    monkeypatch.setattr(Path, "open", open_half_full)
    with pytest.raises(CosimError, match="cannot write .*result.csv.*No space left on device"):
        new.save(path)
    assert path.read_bytes() == before and no_temporaries(tmp_path)


REPORTING = (
    LOOP
    + """
def report(result, out_dir, params, scenario):
    for name in params.get("figures", ("a", "b")):
        (Path(out_dir) / f"{name}.png").write_bytes(b"figure of this run")
    return {"figures": [str(Path(out_dir) / f"{n}.png") for n in params.get("figures", ("a", "b"))]}
"""
)


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_an_earlier_runs_figures_never_pass_for_a_new_runs(tmp_path):
    diagram = tmp_path / "reporting.py"
    diagram.write_text(REPORTING)
    out = tmp_path / "out"
    _, first = run_file(diagram, out=out)
    assert {"a.png", "b.png"} <= set(first["files"]) and first["figures"] == [str(out / "a.png"), str(out / "b.png")]
    (out / "notes.txt").write_text("the user's own")
    _, second = run_file(diagram, out=out, overrides={"figures": ["a"]})
    assert (out / "a.png").exists() and not (out / "b.png").exists()
    with pytest.raises(CosimError):  # a run that fails at once leaves none of the earlier figures
        run_file(diagram, out=out, overrides={"k": 1e308, "figures": []})
    assert not (out / "a.png").exists() and summary(out)["status"] == "failed"
    assert (out / "notes.txt").read_text() == "the user's own"
    assert no_temporaries(out)


def test_an_off_grid_end_time_is_recorded_exactly(tmp_path):
    diagram = tmp_path / "grid.py"
    diagram.write_text(
        FIRST_ORDER.read_text().replace(
            'SIMULATION = {"step": 0.001, "t_end": 5.0}',
            'SIMULATION = {"step": 0.005, "t_end": 5.0, "record_interval": 0.1}',
        )
    )
    assert main(["run", str(diagram), "--t-end", "0.125", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    result = Result.load(tmp_path / "out" / "result.npz")
    np.testing.assert_allclose(result.t, [0.0, 0.1, 0.125])
    assert summary(tmp_path / "out")["t_reached"] == 0.125 == summary(tmp_path / "out")["t_end"]
    assert result["plant.y"][-1, 0] == pytest.approx(1 - np.exp(-2 * 0.125), abs=1e-3)
