"""Sweeps lose nothing either: each scenario in its own process, crashes and timeouts named, no
orphan workers, prompt interruption, resume, metrics over the whole folder."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.master.result import Result
from cosim.runs.executors import GRACE, ProcessExecutor, SerialExecutor
from cosim.runs.configuration import file_sha256
from cosim.runs.runner import run_file
from cosim.runs.sweep import sweep_file
from processes import SLOW_LOOP, children, gone, start_cosim, status, summary, wait_for, where_am_i


def metrics_rows(out: Path) -> dict[str, dict[str, str]]:
    lines = (out / "metrics.md").read_text().splitlines()
    header = [c.strip() for c in lines[0].split("|")[1:-1]]
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in lines[2:]]
    return {row[0]: dict(zip(header, row)) for row in rows}


def test_a_segfault_and_an_exit_fail_their_scenarios_while_the_others_run(tmp_path, capsys):
    """--jobs 1 too: before, the whole sweep died silently with exit 139."""
    out = tmp_path / "sweep"
    assert (
        main(
            [
                "sweep",
                str(SLOW_LOOP),
                "--scenarios",
                "ok-*",
                "segfault",
                "exit",
                "--jobs",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "2 of 4 scenario(s) failed" in err
    assert "- segfault: crashed: killed by SIGSEGV" in err and "- exit: exited with code 3 without a result" in err
    rows = metrics_rows(out)
    assert {name: row["status"] for name, row in rows.items()} == {
        "exit": "failed",
        "ok-fast": "completed",
        "ok-slow": "completed",
        "segfault": "failed",
    }
    assert rows["segfault"]["error"] == "crashed: killed by SIGSEGV" and rows["ok-fast"]["t_reached"] == "5"
    crashed = summary(out / "segfault")
    assert crashed["status"] == "failed" and crashed["signal"] == "SIGSEGV" and crashed["exit_code"] == -11
    assert summary(out / "exit")["exit_code"] == 3
    for name in ("ok-fast", "ok-slow"):
        assert len(Result.load(out / name / "result.npz")) == 101


@pytest.mark.slow
def test_a_scenario_over_its_timeout_is_stopped_failed_and_keeps_its_partial_result(tmp_path, capsys):
    """The timeout counts from each worker's start, so it is set from what a one-scenario sweep of
    ok-fast takes on this machine now (three times that, at least 4 s), and ``long`` sleeps 0.2 s a
    step (100 s for its 5 s) in this copy of the loop: ok-fast surely ends within it, long surely not."""
    diagram = tmp_path / "loop.py"
    diagram.write_text(SLOW_LOOP.read_text() + '\nSCENARIOS["long"] = {"delay": 0.2}\n')
    started = time.monotonic()
    sweep_file(diagram, ["ok-fast"], out=tmp_path / "warm", executor=ProcessExecutor(1))
    timeout = max(4.0, round(3.0 * (time.monotonic() - started), 1))
    out = tmp_path / "sweep"
    args = ["sweep", str(diagram), "--scenarios", "ok-fast", "long", "--jobs", "2", "--timeout", f"{timeout:g}"]
    assert main(args + ["--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "1 of 2 scenario(s) failed" in err and f"- long: timed out after {timeout:g} s; stopped at t = " in err
    stopped = summary(out / "long")
    assert stopped["status"] == "failed" and 0 < stopped["t_reached"] < 5
    assert Result.load(out / "long" / "result.npz").t[-1] == pytest.approx(stopped["t_reached"])
    assert status(out / "ok-fast") == "completed"


def test_a_hung_scenario_is_killed_after_the_grace_period(tmp_path):
    """The timeout counts from the worker's start, so it is set from what a whole one-scenario sweep
    takes on this machine now (at least 1 s): the worker is then surely hung in its block, with the
    run's SIGTERM handler in place, when the SIGTERM comes. The SIGKILL follows after the 0.5 s grace
    given: the sweep ends before the default grace (10 s) after the timeout would have."""
    started = time.monotonic()
    sweep_file(SLOW_LOOP, ["ok-fast"], out=tmp_path / "warm", executor=ProcessExecutor(1))
    timeout = max(1.0, round(2.0 * (time.monotonic() - started), 1))
    started = time.monotonic()
    with pytest.raises(CosimError, match=rf"hang: timed out after {timeout:g} s; killed by SIGKILL"):
        sweep_file(SLOW_LOOP, ["hang"], out=tmp_path, executor=ProcessExecutor(1, timeout=timeout, grace=0.5))
    assert time.monotonic() - started - timeout < GRACE  # the default grace would have ended later
    assert status(tmp_path / "hang") == "failed" and summary(tmp_path / "hang")["signal"] == "SIGKILL"


def test_serial_in_process_and_isolated_parallel_sweeps_give_the_same_bits(tmp_path):
    names = ["ok-fast", "ok-slow"]

    class Recording(SerialExecutor):  # a plug-in executor: map_unordered is all it takes
        items: list = []

        def map_unordered(self, function, items):
            for item, value in super().map_unordered(function, items):
                self.items.append(item)
                yield item, value

    serial = sweep_file(SLOW_LOOP, names, out=tmp_path / "serial", executor=Recording())
    parallel = sweep_file(SLOW_LOOP, names, out=tmp_path / "parallel", jobs=2)
    assert Recording.items == names and set(serial) == set(parallel) == set(names)
    for name in names:
        a, b = (Result.load(tmp_path / kind / name / "result.npz") for kind in ("serial", "parallel"))
        for signal_name in a.signals:
            np.testing.assert_array_equal(a[signal_name], b[signal_name])


@pytest.mark.slow
def test_resume_skips_what_matches_and_the_metrics_cover_every_finished_scenario(tmp_path):
    diagram = tmp_path / "loop.py"
    diagram.write_text(SLOW_LOOP.read_text())
    out = tmp_path / "sweep"
    sweep_file(diagram, ["ok-*"], out=out, jobs=2)
    sweep_file(diagram, ["ok-fast"], out=out)  # a subset again: the table keeps ok-slow
    assert set(metrics_rows(out)) == {"ok-fast", "ok-slow"}
    stamps = {name: (out / name / "result.npz").stat().st_mtime_ns for name in ("ok-fast", "ok-slow")}
    sweep_file(diagram, ["ok-*"], out=out, jobs=2, resume=True)
    assert {name: (out / name / "result.npz").stat().st_mtime_ns for name in stamps} == stamps  # both skipped
    sweep_file(diagram, ["ok-*"], out=out, jobs=2, resume=True, overrides={"k": 2.5})  # other parameters
    assert all((out / name / "result.npz").stat().st_mtime_ns != stamps[name] for name in stamps)
    stamps = {name: (out / name / "result.npz").stat().st_mtime_ns for name in stamps}
    diagram.write_text(SLOW_LOOP.read_text() + "\n# the diagram file changed\n")
    sweep_file(diagram, ["ok-fast"], out=out, resume=True, overrides={"k": 2.5})
    assert (out / "ok-fast" / "result.npz").stat().st_mtime_ns != stamps["ok-fast"]
    assert set(metrics_rows(out)) == {"ok-fast", "ok-slow"}


def test_resume_runs_again_a_completed_run_whose_diagram_file_changed(tmp_path):
    """The fast twin of the test above: a completed run is skipped only while its diagram file's
    SHA-256 is the one its summary.json holds; in-process, 0.3 s of simulated time."""

    class Recording(SerialExecutor):
        def __init__(self):
            self.items = []

        def map_unordered(self, function, items):
            for item, value in super().map_unordered(function, items):
                self.items.append(item)
                yield item, value

    diagram, out = tmp_path / "loop.py", tmp_path / "sweep"
    diagram.write_text(SLOW_LOOP.read_text())
    sweep = {"out": out, "t_end": 0.3, "resume": True}
    sweep_file(diagram, ["ok-fast"], executor=Recording(), **sweep)
    unchanged, changed = Recording(), Recording()
    sweep_file(diagram, ["ok-fast"], executor=unchanged, **sweep)
    assert unchanged.items == []  # the same file: skipped
    diagram.write_text(SLOW_LOOP.read_text() + "\n# the diagram file changed\n")
    sweep_file(diagram, ["ok-fast"], executor=changed, **sweep)
    assert changed.items == ["ok-fast"]
    assert summary(out / "ok-fast")["config"]["diagram_sha256"] == file_sha256(diagram)


def test_an_interrupted_sweep_stops_promptly_and_writes_the_metrics(tmp_path):
    out = tmp_path / "sweep"
    sweep = start_cosim(
        "sweep",
        SLOW_LOOP,
        "--scenarios",
        "ok-*",
        "long",
        "--set",
        "delay=0.01",
        "--jobs",
        "1",
        "--out",
        out,
        "--no-progress",
        "--checkpoint-every",
        "0.2",
    )
    try:
        wait_for(lambda: status(out / "long") == "running", what="the first scenario to run")
        time.sleep(0.8)
        workers = children(sweep.pid)
        sent = time.monotonic()
        sweep.send_signal(signal.SIGINT)
        _, err = sweep.communicate(timeout=30)
        took = time.monotonic() - sent
    finally:
        sweep.kill()
    assert sweep.returncode == 130 and "sweep interrupted by SIGINT: 0 of 3 scenario(s) finished" in err
    assert took < 5.0, f"{took:.1f} s from the signal to the exit"
    wait_for(lambda: all(gone(pid) for pid in workers), timeout=5, what="the workers to exit")
    assert metrics_rows(out)["long"]["status"] == "interrupted"
    assert not (out / "ok-fast").exists() and not (out / "ok-slow").exists()  # queued ones never started
    assert 0 < summary(out / "long")["t_reached"] < 5 and Result.load(out / "long" / "result.npz")
    assert (
        main(
            [
                "sweep",
                str(SLOW_LOOP),
                "--scenarios",
                "long",
                "--set",
                "delay=0.0",
                "--jobs",
                "1",
                "--out",
                str(out),
                "--no-progress",
                "--resume",
            ]
        )
        == 0
    )  # other parameters: run anew
    assert summary(out / "long")["status"] == "completed" and "resumed_from" not in summary(out / "long")


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_its_scenarios_from_their_checkpoints(tmp_path):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        SLOW_LOOP,
        "--scenarios",
        "ok-fast",
        "--set",
        "delay=0.004",
        "--jobs",
        "1",
        "--out",
        out,
        "--no-progress",
        "--checkpoint-every",
        "0.2",
    ]
    sweep = start_cosim(*args)
    try:
        wait_for(lambda: (out / "ok-fast" / "checkpoint.pkl").is_file(), what="a checkpoint")
        sweep.send_signal(signal.SIGTERM)
        sweep.communicate(timeout=30)
    finally:
        sweep.kill()
    assert sweep.returncode == 143 and status(out / "ok-fast") == "interrupted"
    assert main([str(a) for a in args] + ["--resume"]) == 0
    resumed = summary(out / "ok-fast")
    assert resumed["status"] == "completed" and resumed["resumed_from"] > 0
    whole = tmp_path / "whole"
    assert (
        main(
            [
                "run",
                str(SLOW_LOOP),
                "--scenario",
                "ok-fast",
                "--set",
                "delay=0.004",
                "--out",
                str(whole),
                "--no-progress",
            ]
        )
        == 0
    )
    a, b = Result.load(out / "ok-fast" / "result.npz"), Result.load(whole / "result.npz")
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name])


def test_killing_the_sweep_with_sigkill_leaves_no_worker_behind(tmp_path):
    out = tmp_path / "sweep"
    sweep = start_cosim(
        "sweep", SLOW_LOOP, "--scenarios", "ok-*", "--set", "delay=0.01", "--jobs", "2", "--out", out, "--no-progress"
    )
    try:
        wait_for(
            lambda: status(out / "ok-fast") == "running" and status(out / "ok-slow") == "running",
            what="both workers to run",
        )
        time.sleep(0.5)  # past their setup, into the stepping
        workers = [pid for child in children(sweep.pid) for pid in (child, *children(child))]  # forked by the server
        assert len(workers) >= 4  # the fork server, two workers (and the resource tracker)
        sweep.kill()
        sweep.wait(timeout=10)
        wait_for(lambda: all(gone(pid) for pid in workers), timeout=15, what="the workers to exit")
    finally:
        sweep.kill()
    # they noticed, stopped as on SIGTERM and wrote their partial results
    for name in ("ok-fast", "ok-slow"):
        assert status(out / name) == "interrupted"
        assert len(Result.load(out / name / "result.npz")) >= 1


def test_a_stop_request_ends_the_running_items_as_a_signal_would_and_starts_no_more(tmp_path):
    """What an interrupted Dask sweep asks of the process executor on each worker."""
    from cosim.runs.diagram_file import load_study
    from cosim.runs.options import RunOptions
    from cosim.runs.sweep import _RunScenario, plan

    study = load_study(SLOW_LOOP)
    runs = {run.name: run for run in plan(study, ["long", "ok-fast"])}
    task = _RunScenario(str(SLOW_LOOP), tmp_path, runs, RunOptions())
    asked_at: list[float] = []

    def stop():  # once the first run is stepping
        asked_at.append(time.monotonic())
        return status(tmp_path / "long") == "running" and asked_at[-1] - asked_at[0] > 2.5

    values = dict(ProcessExecutor(1).map_unordered(task, ["long", "ok-fast"], stop=stop))
    assert list(values) == ["long"] and not (tmp_path / "ok-fast").exists()  # the queued one never started
    assert values["long"]["status"] == "interrupted" and 0 < values["long"]["t_reached"] < 5
    assert status(tmp_path / "long") == "interrupted" and (tmp_path / "long" / "checkpoint.pkl").is_file()


def test_a_worker_forked_by_the_server_runs_in_the_sweeps_current_folder_and_environment(tmp_path, monkeypatch):
    """The fork server keeps the folder and environment it started with; each worker takes the
    sweep's of the moment, as a spawned one does."""
    executor = ProcessExecutor(2, start_method="forkserver", preload=("cosim.master.result",))
    first = dict(executor.map_unordered(where_am_i, ["a"]))["a"]  # the server runs from here on
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COSIM_TEST_MARK", "set after the server started")
    later = dict(executor.map_unordered(where_am_i, ["b", "c"]))
    for value in later.values():
        assert (value["cwd"], value["mark"]) == (str(tmp_path), "set after the server started")
        assert value["ppid"] == first["ppid"] != os.getpid()  # forked by the one server, not by this process
    assert len({first["pid"], *(v["pid"] for v in later.values())}) == 3  # a fresh process for each item
    with pytest.raises(CosimError, match="start_method must be one of spawn, forkserver, subprocess"):
        ProcessExecutor(1, start_method="fork")


def test_a_terminal_ctrl_c_checkpoints_the_running_runs_and_resume_continues_them(tmp_path):
    """Ctrl-C in a terminal sends SIGINT to the whole process group: each worker must still stop once
    (a checkpoint at its step), not count the group's signal and the sweep's stop as two."""
    out = tmp_path / "sweep"
    args = ["sweep", SLOW_LOOP, "--scenarios", "ok-*", "--set", "delay=0.01", "--jobs", "2", "--out", out]
    sweep = start_cosim(*args, "--no-progress", start_new_session=True)  # its own group, as a terminal's job
    try:
        wait_for(
            lambda: status(out / "ok-fast") == "running" and status(out / "ok-slow") == "running",
            what="both workers to run",
        )
        time.sleep(1.0)  # past their setup, into the stepping
        os.killpg(sweep.pid, signal.SIGINT)
        _, err = sweep.communicate(timeout=30)
    finally:
        sweep.kill()
    assert sweep.returncode == 130, err
    for name in ("ok-fast", "ok-slow"):
        stopped = summary(out / name)
        assert stopped["status"] == "interrupted" and "twice" not in stopped["figures_skipped"], stopped
        assert 0 < stopped["t_reached"] < 5 and (out / name / "checkpoint.pkl").is_file()
    assert main([str(a) for a in args] + ["--no-progress", "--resume"]) == 0
    for name in ("ok-fast", "ok-slow"):
        resumed = summary(out / name)
        assert resumed["status"] == "completed" and resumed["resumed_from"] > 0


def test_resume_draws_the_figures_of_a_run_stopped_after_its_last_step_without_running_it_again(tmp_path):
    out = tmp_path / "sweep"

    def at_the_end(t, t_end):
        if t >= t_end:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(CosimError, match="before its figures"):  # as the sweep's worker would have run it
        run_file(SLOW_LOOP, scenario="ok-fast", out=out / "ok-fast", progress=at_the_end, handle_signals=True)
    assert summary(out / "ok-fast")["figures_pending"] is True
    simulated = (out / "ok-fast" / "result.npz").stat().st_mtime_ns
    sweep_file(SLOW_LOOP, ["ok-fast"], out=out, resume=True)
    drawn = summary(out / "ok-fast")
    assert drawn["status"] == "completed" and "signals.png" in drawn["files"] and "figures_pending" not in drawn
    assert (out / "ok-fast" / "result.npz").stat().st_mtime_ns == simulated  # not simulated again
    assert metrics_rows(out)["ok-fast"]["status"] == "completed"
