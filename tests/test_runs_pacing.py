"""Soft real-time pacing (cosim.runs.pacing, ``cosim run --real-time [FACTOR]``): a run takes at
least its simulated time over FACTOR of wall time, and the steps that come late are counted."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.runs.options import RunOptions
from cosim.runs.pacing import Pacer
from cosim.runs.runner import run_file
from processes import SLOW_LOOP

FIRST_ORDER = Path(__file__).resolve().parents[1] / "diagrams" / "first_order.py"


class FakeClock:
    """A wall clock that moves only when told to (``work``) or when slept on."""

    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def work(self, seconds: float) -> None:
        self.now += seconds

    sleep = work


def test_the_pacer_sleeps_until_each_moment_and_counts_the_late_steps_with_their_lag():
    clock = FakeClock()
    pacer = Pacer(2.0, 1.0, clock=clock, sleep=clock.sleep)  # from t = 1 s, 2 simulated s per wall s
    clock.work(0.1)
    pacer(1.5)  # due at 0.25 s of wall time: sleeps 0.15 s
    assert clock.now == pytest.approx(100.25) and pacer.overruns == 0
    clock.work(0.5)
    pacer(2.0)  # due at 0.5 s, reached at 0.75 s: late by 0.25 s, no sleep
    clock.work(0.01)
    pacer(2.5)  # due at 0.75 s, reached at 0.76 s: late by 0.01 s
    clock.work(0.0)
    pacer(3.0)  # due at 1.0 s, reached at 0.76 s: caught up, sleeps 0.24 s
    stats = pacer.statistics()
    assert stats["steps"] == 4 and stats["overruns"] == 2 and stats["factor"] == 2.0
    assert stats["worst_lag_s"] == pytest.approx(0.25) and stats["worst_lag_at_s"] == 2.0
    assert stats["slept_s"] == pytest.approx(0.15 + 0.24) and clock.now == pytest.approx(101.0)


@pytest.mark.parametrize("factor, least", [(1.0, 0.49), (10.0, 0.049)])
def test_a_paced_run_takes_its_simulated_time_over_the_factor(tmp_path, factor, least):
    """0.5 s with a 10 ms step; pacing starts after the first step (where kernels compile), so the
    rest, 0.49 s of simulated time, takes at least 0.49 s / FACTOR."""
    start = time.perf_counter()
    _, summary = run_file(FIRST_ORDER, t_end=0.5, step=0.01, real_time=factor)
    assert time.perf_counter() - start >= least and summary["wall_time_s"] >= least
    paced = summary["real_time"]
    assert paced["factor"] == factor and paced["steps"] == 49 and paced["overruns"] < 49
    # it slept (how much depends on how long the steps took: the machine's load), never longer than the run
    assert 0 < paced["slept_s"] <= summary["wall_time_s"] and summary["real_time_factor"] <= factor * 1.001


def test_a_block_slower_than_real_time_makes_every_step_an_overrun_written_to_the_summary(tmp_path):
    """slow_loop sleeps 20 ms a step of 10 ms: each step comes later than the one before, by 10 ms."""
    _, summary = run_file(SLOW_LOOP, t_end=0.2, overrides={"delay": 0.02}, real_time=1.0, out=tmp_path)
    paced = json.loads((tmp_path / "summary.json").read_text())["real_time"]
    assert paced == summary["real_time"]
    assert paced["steps"] == 19 and paced["overruns"] == 19 and paced["slept_s"] == 0.0
    assert paced["worst_lag_s"] >= 0.18 and paced["worst_lag_at_s"] == pytest.approx(0.2)


def test_an_unpaced_run_says_nothing_of_pacing_and_bad_factors_are_refused(tmp_path, capsys):
    _, summary = run_file(FIRST_ORDER, t_end=0.05)
    assert "real_time" not in summary
    for bad in (0, -1.0, float("inf"), "fast", True):
        with pytest.raises(CosimError, match="--real-time takes a positive, finite factor"):
            RunOptions(real_time=bad)
    assert main(["run", str(FIRST_ORDER), "--t-end", "0.05", "--real-time", "0", "--out", str(tmp_path)]) == 1
    assert "--real-time takes a positive, finite factor" in capsys.readouterr().err


def test_the_cli_flag_alone_means_factor_one_and_says_how_many_steps_came_late(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(FIRST_ORDER), "--t-end", "0.2", "--step", "0.01", "--out", str(out), "--no-progress"]
    assert main([*args, "--real-time"]) == 0
    paced = json.loads((out / "summary.json").read_text())["real_time"]
    assert paced["factor"] == 1.0
    assert f"paced at 1x real time: {paced['overruns']} of 19 steps late" in capsys.readouterr().out
    assert main([*args, "--real-time", "4"]) == 0
    assert json.loads((out / "summary.json").read_text())["real_time"]["factor"] == 4.0
