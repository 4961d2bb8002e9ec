"""The progress of a sweep: one bar for the whole sweep on a terminal (done,
failed, ETA), one line per finished run in a log."""

from __future__ import annotations

import io
import re
from pathlib import Path

from cosim.cli import main
from cosim.runs.progress import SweepProgress

STUDY_FILE = Path(__file__).resolve().parent / "data" / "gain_study.py"


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_in_a_log_each_finished_run_is_one_line_with_its_status_time_error_and_eta():
    log, clock = io.StringIO(), Clock()
    progress = SweepProgress(log, clock=clock)
    progress(None, None, 0, 4)
    clock.now += 10.0
    progress("k=1.0", {"status": "completed", "setup_s": 0.5, "wall_time_s": 2.0}, 1, 4)
    clock.now += 10.0
    progress("k=2.0", {"status": "failed", "error": "crashed:\n killed by SIGSEGV"}, 2, 4)
    progress.close()
    assert log.getvalue().splitlines() == [
        "[1/4] k=1.0 completed (simulation 2.5 s)  (eta 30 s)",  # 10 s for 1 run, 3 to go
        "[2/4] k=2.0 failed: crashed: killed by SIGSEGV  (eta 20 s)",
    ]
    assert "\r" not in log.getvalue()


def test_on_a_terminal_one_bar_for_the_whole_sweep_is_redrawn_in_place():
    screen, clock = Terminal(), Clock()
    progress = SweepProgress(screen, clock=clock, width=10)
    progress(None, None, 0, 4)
    for done, status in enumerate(("completed", "failed", "completed", "completed"), start=1):
        clock.now += 5.0
        progress(f"run{done}", {"status": status}, done, 4)
    progress.close()
    frames = screen.getvalue().split("\r")[1:]
    assert len(frames) == 5 and screen.getvalue().endswith("\n") and screen.getvalue().count("\n") == 1
    assert frames[0].startswith("sweep [----------] 0/4 done  eta --")
    assert frames[2].startswith("sweep [#####-----] 2/4 done, 1 failed  eta 10 s")
    assert frames[4].startswith("sweep [##########] 4/4 done, 1 failed  eta 0 s")
    assert "run1" not in screen.getvalue()  # no line per run on a terminal


def test_a_real_sweep_logs_one_line_per_run(tmp_path, capsys):
    assert (
        main(
            ["sweep", str(STUDY_FILE), "--scenario", "slow", "--grid", "k=1,2,3", "--jobs", "2", "--out", str(tmp_path)]
        )
        == 0
    )
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.startswith("[")]
    assert len(lines) == 3 and len(captured.err.splitlines()) == 3, captured.err
    assert sorted(re.match(r"\[[1-3]/3\] (\S+) completed \(simulation ", line).group(1) for line in lines) == [
        "k=1.0",
        "k=2.0",
        "k=3.0",
    ]
    assert captured.out.strip() == f"3 run(s) completed; metrics in {tmp_path}/metrics.md"
