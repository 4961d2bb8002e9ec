"""Sweeps on stock Dask processes: a ``dask scheduler`` and ``dask worker`` started as separate
programs with Dask's own settings (daemonic workers: ``DASK_DISTRIBUTED__WORKER__DAEMON`` not
set), as a user starts them. A run's own process is a program the worker starts
(``cosim.runs.subprocess_worker``), since a daemonic process may have no ``multiprocessing`` child:
the outputs are a serial sweep's bit for bit, a crash fails its run alone, and a worker killed
while running leaves every run completed on the others."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cosim.errors import CosimError
from cosim.runs.executors import SerialExecutor
from processes import ROOT, SLOW_LOOP, children, wait_for

distributed = pytest.importorskip("distributed")

from cosim.runs.dask_executor import DaskExecutor  # noqa: E402
from cosim.runs.sweep import sweep_file  # noqa: E402
from test_runs_dask_executor import STUDY_FILE, assert_same_folders  # noqa: E402


def _daemon() -> bool:
    return multiprocessing.current_process().daemon


@pytest.fixture(scope="module")
def stock(tmp_path_factory):
    """The scheduler's address of a stock ``dask scheduler`` with two stock ``dask worker`` processes
    (one thread each); stopped after the module."""
    folder = tmp_path_factory.mktemp("dask")
    file = folder / "scheduler.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    here = [str(ROOT), str(ROOT / "tests")]  # this work tree, and this module for client.run
    env["PYTHONPATH"] = os.pathsep.join([*here, os.environ.get("PYTHONPATH", "")])
    dask = str(Path(sys.executable).parent / "dask")  # the command line the package installs
    quiet = dict(env=env, cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
        **quiet,
    )
    workers = subprocess.Popen(
        [dask, "worker", "--scheduler-file", str(file), "--nworkers", "2", "--nthreads", "1"]
        + ["--no-dashboard", "--host", "127.0.0.1"],
        **quiet,
    )
    try:
        wait_for(lambda: file.is_file() and json.loads(file.read_text()).get("address"), 60, what="the scheduler")
        address = json.loads(file.read_text())["address"]
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in (workers, scheduler):
            process.send_signal(signal.SIGINT)
        for process in (workers, scheduler):
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def test_stock_workers_are_daemonic_and_give_a_serial_sweeps_outputs_bit_for_bit(stock, tmp_path):
    with distributed.Client(stock) as client:
        assert set(client.run(_daemon).values()) == {True}  # what multiprocessing refuses a child
    options = dict(grid={"k": [0.5, 4.0], "shape": ["constant", "step"]}, scenario="slow")
    serial = sweep_file(STUDY_FILE, out=tmp_path / "serial", executor=SerialExecutor(), **options)
    remote = sweep_file(STUDY_FILE, out=tmp_path / "dask", executor=DaskExecutor(stock), **options)
    assert sorted(serial) == sorted(remote) and len(serial) == 4
    assert all(s["status"] == "completed" for s in remote.values())
    assert_same_folders(tmp_path / "serial", tmp_path / "dask", serial)


def test_a_crash_on_a_stock_worker_fails_its_run_alone(stock, tmp_path):
    with pytest.raises(CosimError) as raised:
        sweep_file(SLOW_LOOP, ["ok-fast", "segfault"], out=tmp_path, executor=DaskExecutor(stock))
    assert "1 of 2 scenario(s) failed" in str(raised.value) and "- segfault: crashed: killed by SIGSEGV" in str(
        raised.value
    )
    assert json.loads((tmp_path / "ok-fast" / "summary.json").read_text())["status"] == "completed"
    with distributed.Client(stock) as client:
        assert len(client.scheduler_info()["workers"]) == 2  # no worker was lost


def test_a_stock_worker_killed_while_running_leaves_every_run_completed(stock, tmp_path):
    """SIGKILL to a worker whose run's program is stepping: the program sees its parent gone and
    stops; Dask runs the task again on a worker (the nanny restarts the killed one), so every run
    completes, equal to a serial run of it."""
    with distributed.Client(stock) as client:
        pids = list(client.run(os.getpid).values())
    killed: list[int] = []

    def kill_a_running_worker():
        running = wait_for(
            lambda: next((pid for pid in pids if any(_is_run(c) for c in children(pid))), None),
            120,
            what="a run's program on a worker",
        )
        os.kill(running, signal.SIGKILL)
        killed.append(running)

    killer = threading.Thread(target=kill_a_running_worker)
    killer.start()
    names = ["long", "ok-fast"]
    try:
        done = sweep_file(SLOW_LOOP, names, out=tmp_path / "dask", executor=DaskExecutor(stock))
    finally:
        killer.join()
    assert killed and sorted(done) == names
    sweep_file(SLOW_LOOP, names, out=tmp_path / "serial", executor=SerialExecutor())
    assert_same_folders(tmp_path / "serial", tmp_path / "dask", names)


def _is_run(pid: int) -> bool:
    """Whether process ``pid`` is a run's program (``cosim.runs.subprocess_worker``)."""
    try:
        return b"cosim.runs.subprocess_worker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
