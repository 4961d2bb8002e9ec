"""Executors of a sweep: where and how its runs execute.

An executor has one method, ``map_unordered(task, names)``, yielding ``(name, value)`` pairs as the
runs complete; a value for a run whose worker died is a dict ``{"status": "failed", "error": ...}``.

* ``SerialExecutor`` runs them one after another in this process (no isolation: a crash ends the
  sweep).
* ``ProcessExecutor`` (the default, also for ``jobs=1``) runs every one in a fresh spawned process,
  at most ``jobs`` at a time, so a run that crashes (a segfault), exits (``os._exit(3)``) or runs
  longer than ``timeout`` seconds is marked failed -- with its signal or exit code -- while the
  others run. A worker notices when the sweep's process is gone (it polls ``os.getppid()``; on Linux
  the kernel also sends it SIGTERM) and stops as a run does on SIGTERM, then exits.
  ``start_method="forkserver"`` (what ``cosim sweep`` uses) forks every worker from a server
  process that imported the ``preload`` modules once, instead of a new interpreter importing them
  again for each run (about 1 s of CPU per path-following run: numpy, numba, networkx,
  matplotlib); each worker still starts clean (the server runs no task), in the sweep's current
  folder and environment; it watches the sweep's pid (its parent is the server, which outlives
  the sweep while it has workers). A worker removes the extraction folders it still holds (FMUs,
  system archives: ``cosim.fmi.archive``) before it sends its value and exits.
  A worker blocks SIGINT: a terminal's Ctrl-C, sent to the whole process group, reaches the sweep,
  which stops each running worker with one SIGTERM (its first signal: it checkpoints and writes its
  partial result); a second Ctrl-C kills them.
* ``cosim.runs.dask_executor.DaskExecutor`` runs them on a Dask cluster, each in its own process there.

Each run is deterministic, so the results do not depend on the executor or on the number of jobs.
"""

from __future__ import annotations

import ctypes
import functools
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from cosim.errors import CosimError, brief, cut, signal_name
from cosim.fmi.archive import remove_all_folders

START_METHODS = ("spawn", "forkserver", "subprocess")
"""How a ``ProcessExecutor`` starts its workers (``multiprocessing`` start methods, or a new
program: ``cosim.runs.subprocess_worker``)."""
GRACE = 10.0
"""Seconds a worker gets after SIGTERM to write its partial results before it is killed."""
PARENT_POLL = 0.5
"""Seconds between a worker's checks that the sweep's process is still there."""


class SerialExecutor:
    """Runs the items one after another in this process (no isolation: a crash ends the sweep)."""

    def map_unordered(self, function: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        for item in items:
            yield item, function(item)


class _Worker:
    """One running item of a ``ProcessExecutor``."""

    def __init__(self, item, process, reader):
        self.item, self.process, self.reader = item, process, reader
        self.started = time.monotonic()
        self.value: Any = None
        self.received = False
        self.stopped_at: float | None = None  # when SIGTERM was sent
        self.reason: str | None = None


class ProcessExecutor:
    """Runs every item in a fresh process, at most ``jobs`` at a time (see the module docstring),
    spawned, (``start_method="forkserver"``) forked by a server that imported ``preload`` (module
    names) first, or (``"subprocess"``) started as a program; ``timeout`` [s] ends an item's
    process (SIGTERM, then SIGKILL after ``grace`` s)."""

    def __init__(
        self,
        jobs: int,
        timeout: float | None = None,
        grace: float = GRACE,
        *,
        start_method: str = "spawn",
        preload: tuple[str, ...] = (),
    ):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise CosimError(f"--jobs must be a whole number of at least 1, got {brief(jobs)}")
        if start_method not in START_METHODS:
            raise CosimError(f"start_method must be one of {', '.join(START_METHODS)}, got {brief(start_method)}")
        self.jobs, self.timeout, self.grace = jobs, timeout, grace
        self.start_method, self.preload = start_method, tuple(preload)

    def map_unordered(
        self, function: Callable, items: Iterable, stop: Callable[[], bool] | None = None
    ) -> Iterator[tuple[Any, Any]]:
        """``stop()``, asked about once a second, True: start no further item and send SIGTERM to the
        running ones (they stop as on a signal; their values come through)."""
        context = self._context()
        if self.start_method == "forkserver" and self.preload:
            context.set_forkserver_preload(list(self.preload))  # taken when the server starts
        forked = self.start_method == "forkserver"  # the server's folder and environment may be older:
        where = (os.getcwd(), dict(os.environ)) if forked else None  # the worker takes the sweep's
        pending = list(items)
        running: list[_Worker] = []
        in_main_thread = threading.current_thread() is threading.main_thread()
        try:
            while pending or running:
                if stop is not None and (pending or any(w.stopped_at is None for w in running)) and stop():
                    pending.clear()
                    for w in running:
                        if w.stopped_at is None:
                            w.stopped_at = time.monotonic()
                            _signal(w.process, signal.SIGTERM)
                while pending and len(running) < self.jobs:
                    item = pending.pop(0)
                    reader, writer = context.Pipe(duplex=False)
                    process = context.Process(
                        target=_worker_main,
                        name=f"cosim-sweep-{item}",
                        args=(writer, function, item, os.getpid(), in_main_thread, self.grace, where),
                    )
                    process.start()
                    writer.close()
                    running.append(_Worker(item, process, reader))
                ready = multiprocessing.connection.wait(
                    [w.reader for w in running if not w.received] + [w.process.sentinel for w in running],
                    timeout=self._wait(running),
                )
                for worker in list(running):
                    if not worker.received and (worker.reader in ready or worker.process.sentinel in ready):
                        self._receive(worker)
                    if worker.process.sentinel in ready:
                        worker.process.join()
                        running.remove(worker)
                        worker.reader.close()
                        yield worker.item, self._value(worker)
                self._enforce_timeouts(running)
        finally:
            self._stop(running)

    def _context(self):
        if self.start_method == "subprocess":
            from cosim.runs.subprocess_worker import SUBPROCESS

            return SUBPROCESS
        return multiprocessing.get_context(self.start_method)

    def _wait(self, running: list[_Worker]) -> float:
        """Seconds until the next timeout or kill is due (at most 1)."""
        now, due = time.monotonic(), [1.0]
        for w in running:
            if w.stopped_at is not None:
                due.append(w.stopped_at + self.grace - now)
            elif self.timeout is not None:
                due.append(w.started + self.timeout - now)
        return max(0.01, min(due))

    @staticmethod
    def _receive(worker: _Worker) -> None:
        try:
            if worker.reader.poll():
                worker.value, worker.received = worker.reader.recv(), True
        except (EOFError, OSError):  # the worker died without sending
            worker.received = False

    def _value(self, worker: _Worker) -> Any:
        if worker.received and worker.reason is None:
            return worker.value
        code = worker.process.exitcode
        value: dict[str, Any] = {"status": "failed", "exit_code": code}
        if code is not None and code < 0:
            value["signal"] = signal_name(-code)
        how = f"killed by {signal_name(-code)}" if code is not None and code < 0 else f"exited with code {code}"
        if worker.reason is not None and worker.received and isinstance(worker.value, dict):
            value["t_reached"] = worker.value.get("t_reached")  # it stopped and wrote its partial result
            value["error"] = f"{worker.reason}; stopped at t = {value['t_reached']} s"
        elif worker.reason is not None:
            value["error"] = f"{worker.reason}; {how}"
        elif code is not None and code < 0:
            value["error"] = f"crashed: {how}"
        else:
            value["error"] = f"{how} without a result"
        return value

    def _enforce_timeouts(self, running: list[_Worker]) -> None:
        now = time.monotonic()
        for w in running:
            if w.stopped_at is None and self.timeout is not None and now - w.started > self.timeout:
                w.reason = f"timed out after {self.timeout:g} s"
                w.stopped_at = now
                _signal(w.process, signal.SIGTERM)
            elif w.stopped_at is not None and now - w.stopped_at > self.grace:
                _signal(w.process, signal.SIGKILL)

    def _stop(self, running: list[_Worker]) -> None:
        """End every worker still running: SIGTERM, up to ``grace`` seconds to finish writing, then
        SIGKILL (at once on a further interruption)."""
        if not running:
            return
        try:
            for w in running:
                _signal(w.process, signal.SIGTERM)
            deadline = time.monotonic() + self.grace
            for w in running:
                w.process.join(max(0.0, deadline - time.monotonic()))
        finally:
            for w in running:
                if w.process.is_alive():
                    _signal(w.process, signal.SIGKILL)
                w.process.join()
                w.reader.close()


def _signal(process, signum: int) -> None:
    try:
        os.kill(process.pid, signum)
    except (ProcessLookupError, TypeError):
        pass


def _worker_main(
    writer,
    function: Callable,
    item,
    sweep: int,
    parent_in_main_thread: bool,
    grace: float,
    where: tuple[str, dict[str, str]] | None = None,
) -> None:
    """A ``ProcessExecutor`` worker: run ``function(item)``, send the value, exit; stop when the
    sweep's process ``sweep`` disappears. Spawned, that is its parent; forked by the server
    (``where``: the sweep's folder and environment) the parent is the server, which outlives the
    sweep while it has workers, so the worker watches the sweep's pid."""
    global IN_WORKER
    IN_WORKER = True
    # A terminal's Ctrl-C reaches the whole process group: the sweep's too, which then stops this
    # worker with one SIGTERM. Counted here as well, it would be a second signal (no checkpoint).
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    if where is not None:
        os.chdir(where[0])
        os.environ.clear()
        os.environ.update(where[1])
        sweep_alive = functools.partial(_alive, sweep)
    else:
        if sys.platform.startswith("linux") and parent_in_main_thread:  # the kernel's notice of the parent's death
            try:
                ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
            except (OSError, AttributeError):
                pass
        sweep_alive = functools.partial(_is_parent, sweep)
    if not sweep_alive():  # the sweep died before that took effect
        os._exit(1)
    threading.Thread(target=_watch_sweep, args=(sweep_alive, grace), daemon=True).start()
    try:
        value = function(item)
    except BaseException as exc:  # noqa: BLE001 -- whatever happens is the item's result
        value = {"status": "failed", "error": f"{type(exc).__name__}: {cut(exc, 500)}"}
    remove_all_folders()  # os._exit follows, which runs no atexit or weakref.finalize
    try:
        writer.send(value)
        writer.close()
    except (OSError, ValueError):  # the parent is gone
        pass


def _is_parent(pid: int) -> bool:
    return os.getppid() == pid


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:  # no /proc: os.kill's answer
        return True
    return stat[stat.rindex(")") + 2 :].split()[0] not in ("Z", "X")


def _watch_sweep(sweep_alive: Callable[[], bool], grace: float) -> None:
    while sweep_alive():
        time.sleep(PARENT_POLL)
    os.kill(os.getpid(), signal.SIGTERM)  # stop as on SIGTERM: write the partial result
    time.sleep(grace)
    os._exit(1)


IN_WORKER = False
"""True in a ``ProcessExecutor`` worker, where a run handles SIGINT/SIGTERM itself."""
