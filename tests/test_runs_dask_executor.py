"""Sweeps on Dask: a real LocalCluster of two worker processes gives the same
outputs as the local executor bit for bit, with the files returned to the client (no shared disk);
a crashing run fails alone with its reason; a resumed sweep works on Dask too."""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import CosimError, Interrupted
from cosim.master.result import Result
from cosim.runs.runner import run_file
from cosim.cli import main
from processes import SLOW_LOOP, start_cosim, wait_for

distributed = pytest.importorskip("distributed")

from cosim.runs.dask_executor import DaskExecutor, start_local_cluster  # noqa: E402
from cosim.runs.sweep import sweep_file  # noqa: E402

STUDY_FILE = Path(__file__).resolve().parent / "data" / "gain_study.py"
TIMING = ("setup_s", "wall_time_s", "cpu_time_s", "real_time_factor")


@pytest.fixture(scope="module")
def cluster():
    cluster = start_local_cluster(2)
    yield cluster
    cluster.close()


def dask(cluster, **options) -> DaskExecutor:
    return DaskExecutor(cluster.scheduler_address, **options)


def untimed(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING}


def assert_same_folders(a: Path, b: Path, names) -> None:
    """The same files, result arrays bit for bit and summaries equal but for timings and the folder."""
    for name in names:
        files = sorted(p.relative_to(a / name) for p in (a / name).rglob("*") if p.is_file())
        assert files == sorted(p.relative_to(b / name) for p in (b / name).rglob("*") if p.is_file()), name
        ra, rb = Result.load(a / name / "result.npz"), Result.load(b / name / "result.npz")
        assert ra.signals == rb.signals
        np.testing.assert_array_equal(ra.t, rb.t)
        for signal_name in ra.signals:
            np.testing.assert_array_equal(ra[signal_name], rb[signal_name], err_msg=f"{name} {signal_name}")
        assert (a / name / "result.csv").read_bytes() == (b / name / "result.csv").read_bytes()
        sa, sb = (json.loads((f / name / "summary.json").read_text()) for f in (a, b))
        text = json.dumps(untimed(sa)).replace(str(a), "OUT")
        assert text == json.dumps(untimed(sb)).replace(str(b), "OUT"), name


def test_dask_gives_the_local_sweeps_outputs_bit_for_bit(cluster, tmp_path):
    options = dict(grid={"k": [0.5, 4.0], "shape": ["constant", "step"]}, scenario="slow")
    local = sweep_file(STUDY_FILE, out=tmp_path / "local", jobs=2, **options)
    remote = sweep_file(STUDY_FILE, out=tmp_path / "dask", executor=dask(cluster), **options)
    assert (
        sorted(local)
        == sorted(remote)
        == ["k=0.5__shape=constant", "k=0.5__shape=step", "k=4.0__shape=constant", "k=4.0__shape=step"]
    )
    assert_same_folders(tmp_path / "local", tmp_path / "dask", local)
    # the report's file, written on a worker in a temporary folder, is named where it now is
    figure = Path(remote["k=4.0__shape=step"]["figures"][0])
    assert figure == tmp_path / "dask" / "k=4.0__shape=step" / "seen.txt" and figure.is_file()
    for name in local:
        assert untimed(local[name]) == json.loads(
            json.dumps(untimed(remote[name])).replace(str(tmp_path / "dask"), str(tmp_path / "local"))
        )
    rows = [line.split(",")[:5] for line in (tmp_path / "dask" / "metrics.csv").read_text().splitlines()]
    assert rows == [line.split(",")[:5] for line in (tmp_path / "local" / "metrics.csv").read_text().splitlines()]
    assert not list(tmp_path.glob("dask/*/.*"))  # no temporary file came along


def test_a_crashing_run_fails_alone_with_its_reason_and_the_workers_go_on(cluster, tmp_path):
    with pytest.raises(CosimError) as raised:
        sweep_file(SLOW_LOOP, ["ok-fast", "segfault", "exit"], out=tmp_path, executor=dask(cluster))
    message = str(raised.value)
    assert "2 of 3 scenario(s) failed" in message and "- segfault: crashed: killed by SIGSEGV" in message
    assert "- exit: exited with code 3 without a result" in message
    crashed = json.loads((tmp_path / "segfault" / "summary.json").read_text())
    assert crashed["status"] == "failed" and crashed["signal"] == "SIGSEGV"
    assert json.loads((tmp_path / "ok-fast" / "summary.json").read_text())["status"] == "completed"
    with distributed.Client(cluster.scheduler_address) as client:
        assert len(client.scheduler_info()["workers"]) == 2  # no worker was lost


def test_a_timeout_on_dask_stops_the_run_and_keeps_its_partial_result(cluster, tmp_path):
    """The timeout is set from what one ok-fast run takes on the cluster now (three times that, at
    least 4 s): on a loaded machine a worker that is still starting when the timeout comes is killed
    before it handles signals, and that is a different case. ``long`` sleeps 0.2 s a step in this copy
    of the loop (100 s for its 5 s), so it surely outlasts the timeout."""
    diagram = tmp_path / "loop.py"
    diagram.write_text(SLOW_LOOP.read_text() + '\nSCENARIOS["long"] = {"delay": 0.2}\n')
    started = time.monotonic()
    sweep_file(diagram, ["ok-fast"], out=tmp_path / "warm", executor=dask(cluster))
    timeout = max(4.0, round(3.0 * (time.monotonic() - started), 1))
    out = tmp_path / "sweep"
    with pytest.raises(CosimError, match=rf"long: timed out after {timeout:g} s; stopped at t = "):
        sweep_file(diagram, ["long"], out=out, executor=dask(cluster, timeout=timeout))
    stopped = json.loads((out / "long" / "summary.json").read_text())
    assert stopped["status"] == "failed" and 0 < stopped["t_reached"] < 5
    assert Result.load(out / "long" / "result.npz").t[-1] == pytest.approx(stopped["t_reached"])


def test_a_resumed_sweep_on_dask_skips_what_completed_and_continues_from_a_checkpoint(cluster, tmp_path):
    out = tmp_path / "sweep"

    def interrupt_after_one_second(t, t_end):
        if t >= 1.0:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted):  # ok-slow stops at t = 1 s with its checkpoint, as a killed sweep leaves it
        run_file(
            SLOW_LOOP, scenario="ok-slow", out=out / "ok-slow", progress=interrupt_after_one_second, handle_signals=True
        )
    assert (out / "ok-slow" / "checkpoint.pkl").is_file()
    sweep_file(SLOW_LOOP, ["ok-fast"], out=out, executor=dask(cluster))
    stamp = (out / "ok-fast" / "result.npz").stat().st_mtime_ns
    finished = sweep_file(SLOW_LOOP, ["ok-*"], out=out, executor=dask(cluster), resume=True)
    assert sorted(finished) == ["ok-fast", "ok-slow"]
    assert (out / "ok-fast" / "result.npz").stat().st_mtime_ns == stamp  # skipped
    resumed = json.loads((out / "ok-slow" / "summary.json").read_text())
    assert resumed["status"] == "completed" and resumed["resumed_from"] >= 1.0
    assert not (out / "ok-slow" / "checkpoint.pkl").exists()  # the completed run removed it, here too
    whole = tmp_path / "whole"
    run_file(SLOW_LOOP, scenario="ok-slow", out=whole)
    a, b = Result.load(out / "ok-slow" / "result.npz"), Result.load(whole / "result.npz")
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name])


@pytest.mark.slow
def test_an_interrupted_dask_sweep_brings_back_the_partial_run_and_resumes_it_on_dask(cluster, tmp_path):
    out = tmp_path / "sweep"
    args = ["sweep", SLOW_LOOP, "--scenarios", "long", "--executor", "dask", "--scheduler", cluster.scheduler_address]
    args += ["--out", out, "--no-progress", "--checkpoint-every", "0.3"]
    started = time.time()

    def stepping_on_a_worker():  # its checkpoint in the worker's temporary folder (the same machine here)
        found = Path(tempfile.gettempdir()).glob("cosim-run-*/long/checkpoint.pkl")
        return [p for p in found if p.stat().st_mtime > started]

    sweep = start_cosim(*args)
    try:
        wait_for(stepping_on_a_worker, timeout=60, what="the run to step on a worker")  # it takes about 10 s
        sweep.send_signal(signal.SIGINT)
        _, err = sweep.communicate(timeout=60)
    finally:
        sweep.kill()
    assert sweep.returncode == 130 and "sweep interrupted by SIGINT: 0 of 1 scenario(s) finished" in err, err
    stopped = json.loads((out / "long" / "summary.json").read_text())
    assert stopped["status"] == "interrupted" and 0 < stopped["t_reached"] < 5
    assert (out / "long" / "checkpoint.pkl").is_file()  # stopped on the worker, brought back here
    assert main([str(a) for a in args] + ["--resume"]) == 0
    resumed = json.loads((out / "long" / "summary.json").read_text())
    assert resumed["status"] == "completed" and resumed["resumed_from"] == pytest.approx(stopped["t_reached"])


def test_scheduler_without_the_dask_executor_is_refused(tmp_path, capsys):
    args = [
        "sweep",
        str(SLOW_LOOP),
        "--scenarios",
        "ok-fast",
        "--scheduler",
        "tcp://127.0.0.1:1",
        "--out",
        str(tmp_path),
    ]
    assert main(args) == 1
    assert "--scheduler is the Dask scheduler's address: give it with --executor dask" in capsys.readouterr().err


@pytest.mark.slow
def test_cosim_sweep_on_dask_starts_and_closes_its_own_local_cluster(tmp_path, capsys):
    args = ["sweep", str(STUDY_FILE), "--scenario", "fast", "--grid", "k=1,2", "--executor", "dask", "--jobs", "2"]
    assert main(args + ["--out", str(tmp_path / "dask"), "--no-progress"]) == 0
    assert main(args[:-4] + ["--out", str(tmp_path / "local"), "--no-progress"]) == 0
    assert_same_folders(tmp_path / "local", tmp_path / "dask", ["k=1.0", "k=2.0"])
