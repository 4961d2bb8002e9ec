"""Helpers of the tests that drive real ``cosim`` processes: start one on this work tree, wait for
its output folder, find its children, tell whether a process is gone (from /proc, no psutil)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SLOW_LOOP = ROOT / "tests" / "data" / "slow_loop.py"


def start_cosim(*args: str, **popen) -> subprocess.Popen:
    """``python -m cosim.cli ARGS`` with this work tree first on the path (so it tests this tree)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", *map(str, args)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def wait_for(condition, timeout: float = 30.0, poll: float = 0.05, what: str = "condition"):
    """Poll ``condition()`` until it returns something true; that value, or AssertionError."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def summary(folder: Path) -> dict | None:
    try:
        return json.loads((Path(folder) / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def status(folder: Path) -> str | None:
    s = summary(folder)
    return s.get("status") if s else None


def children(pid: int) -> list[int]:
    """The pids of the children of ``pid`` (all its threads')."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def gone(pid: int) -> bool:
    """True when ``pid`` has exited (a zombie waiting for a reaper counts as exited)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")


def where_am_i(item: str) -> dict:
    """A task for an executor: the worker's folder, ``COSIM_TEST_MARK``, pid and parent's pid."""
    return {
        "item": item,
        "cwd": os.getcwd(),
        "mark": os.environ.get("COSIM_TEST_MARK"),
        "pid": os.getpid(),
        "ppid": os.getppid(),
    }
