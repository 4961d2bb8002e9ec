"""Run a sweep on a Dask cluster (``cosim sweep --executor dask [--scheduler ADDRESS]``).

``DaskExecutor(address)`` connects to the scheduler at ``address``, or starts a ``LocalCluster`` of
``jobs`` worker processes (one thread each, on the loopback interface) for the sweep and closes it
after. Dask is an optional extra: ``pip install 'usm-cosim[dask]'``.

Where the results go: **back to the client**, so no disk is shared. Each run executes on a worker in
a temporary folder, in its own process there, started as a new program
(``cosim.runs.executors.ProcessExecutor(start_method="subprocess")``: a segfault, an exit or
``timeout`` fails that run with its reason, while the worker and the other runs go on);
then the worker returns every file of the run's folder as bytes and removes the folder, and the
client writes them into ``out/NAME`` atomically (``cosim.files``), ``summary.json`` last, with the
paths in it pointed at ``out/NAME`` -- the same layout and the same bits as a local sweep. A run
``--resume`` continues gets its checkpoint and summary sent along. What the workers must have is
the code: the same Python packages, the diagram file at the same absolute path (its SHA-256 is
checked) and any swapped FMU. The workers may be stock ``dask worker`` processes: they are
daemonic, which ``multiprocessing`` refuses a child, but they may start a program
(``cosim.runs.subprocess_worker``), and the ``LocalCluster`` started here has such workers too.

Interruption: the sweep's SIGINT/SIGTERM sets a Dask ``Event`` (runs not started yet then return at once)
that the running ones poll, so they stop at their next step as on SIGTERM, and their partial
results and checkpoints (status "interrupted") are written to ``out`` when they come back within
``grace`` seconds. A worker lost while running (its machine gone) makes its runs fail with the
reason; Dask's own retries on other workers come first.
"""

from __future__ import annotations

import contextlib
import json
import logging
import shutil
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from cosim.errors import CosimError, brief, cut
from cosim.runs.executors import GRACE, ProcessExecutor
from cosim.files import TEMP_MARK, json_default, write_bytes
from cosim.runs.out_folder import SUMMARY_FILE as SUMMARY, remove_previous_outputs


def _dask():
    try:
        import dask  # noqa: F401
        import distributed
    except ImportError as exc:
        raise CosimError("--executor dask needs dask.distributed: pip install 'usm-cosim[dask]'") from exc
    return distributed


def start_local_cluster(workers: int):
    """A ``LocalCluster`` of ``workers`` worker processes with one thread each, on the loopback
    interface (the scheduler's HTTP server on a free port); Dask's own worker settings, so
    daemonic workers, as ``dask worker`` starts them."""
    distributed = _dask()
    return distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # its HTTP server (always there) on a free loopback port
        silence_logs=logging.ERROR,
    )


class DaskExecutor:
    """See the module docstring. ``timeout`` [s] and ``grace`` [s] act on each run as in
    ``ProcessExecutor``. ``map_unordered(task, names)`` takes a sweep's task (``cosim.runs.sweep``:
    ``task.out``, ``task.in_folder``, ``task.inputs``)."""

    def __init__(self, address: str | None = None, jobs: int = 1, timeout: float | None = None, grace: float = GRACE):
        _dask()
        if address is None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
            raise CosimError(f"--jobs must be a whole number of at least 1, got {brief(jobs)}")
        self.address, self.jobs, self.timeout, self.grace = address, jobs, timeout, grace

    def _connect(self):
        distributed = _dask()
        cluster = start_local_cluster(self.jobs) if self.address is None else None
        try:
            client = distributed.Client(cluster if cluster is not None else self.address, timeout="30s")
        except (OSError, TimeoutError) as exc:
            if cluster is not None:
                cluster.close()
            raise CosimError(f"--scheduler {self.address}: no Dask scheduler answers: {cut(exc, 300)}") from exc
        return client, cluster

    def map_unordered(self, task, names: Iterable[str]) -> Iterator[tuple[str, Any]]:
        distributed = _dask()
        names = list(names)
        if not names:
            return
        client, cluster = self._connect()
        try:
            stop = distributed.Event(f"cosim-sweep-stop-{uuid.uuid4().hex}", client=client)
            remote = task.in_folder(task.out)  # the diagram file's path made absolute here
            futures = {
                client.submit(
                    _run_on_worker, remote, name, task.inputs(name), self.timeout, self.grace, stop.name, pure=False
                ): name
                for name in names
            }
            collected: set = set()
            try:
                for future in distributed.as_completed(list(futures)):
                    collected.add(future)
                    yield futures[future], self._collect(future, task.out / futures[future])
            finally:
                if len(collected) < len(futures):  # interrupted: stop the running ones, keep what they wrote
                    self._stop(client, [f for f in futures if f not in collected], futures, task, stop)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    def _collect(self, future, folder: Path) -> Any:
        try:
            bundle = future.result()
        except Exception as exc:  # the worker died (KilledWorker), or the task could not start there
            return {"status": "failed", "error": f"on the Dask cluster: {type(exc).__name__}: {cut(exc, 500)}"}
        return receive(folder, bundle)

    def _stop(self, client, left: list, futures: dict, task, stop) -> None:
        """Tell the running runs to stop (those not started return at once) and write what they return
        within ``grace`` seconds (and a few for the transfer); cancel the rest."""
        try:
            stop.set()
            deadline = time.monotonic() + self.grace + 5.0
            for future in left:
                with contextlib.suppress(Exception):
                    receive(task.out / futures[future], future.result(timeout=max(0.1, deadline - time.monotonic())))
        finally:
            with contextlib.suppress(Exception):
                client.cancel([f for f in left if not f.done()])


def _run_on_worker(task, name: str, inputs: dict[str, bytes], timeout, grace, stop_event: str) -> dict[str, Any]:
    """On a worker: the run ``name`` in a temporary folder, in its own process (a program, which
    a daemonic worker may start); its value, its files (relative path -> bytes) and the folder they
    came from."""
    import distributed

    stop = distributed.Event(stop_event)
    if stop.is_set():  # the sweep was interrupted before this run started
        return None
    root = Path(tempfile.mkdtemp(prefix="cosim-run-"))
    try:
        folder = root / name
        for relative, data in inputs.items():
            write_bytes(folder / relative, data)
        executor = ProcessExecutor(1, timeout=timeout, grace=grace, start_method="subprocess")
        [(_, value)] = executor.map_unordered(task.in_folder(root), [name], stop=_poll(stop))
        files = {
            str(path.relative_to(folder)): path.read_bytes()
            for path in sorted(folder.rglob("*"))
            if path.is_file() and TEMP_MARK not in path.name
        }
        return {"value": value, "files": files, "folder": str(folder)}
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _poll(event) -> Callable[[], bool]:
    def stopped() -> bool:
        try:
            return event.is_set()
        except Exception:  # the client and scheduler are gone: the run stops too
            return True

    return stopped


def receive(folder: Path, bundle: dict[str, Any]) -> Any:
    """Write a run's files returned by a worker into ``folder`` (see the module docstring); its value,
    paths pointed at ``folder``."""
    from cosim.runs.outputs import relocated

    if bundle is None:  # never started
        return None
    folder.mkdir(parents=True, exist_ok=True)
    remove_previous_outputs(folder)
    old, new = bundle["folder"], str(folder)
    files = bundle["files"]
    for relative in sorted(files, key=lambda r: r == SUMMARY):  # the summary last
        data = files[relative]
        if relative == SUMMARY:
            summary = relocated(json.loads(data), old, new)
            data = (json.dumps(summary, indent=2, default=json_default) + "\n").encode("utf-8")
        write_bytes(folder / relative, data)
    return relocated(bundle["value"], old, new)
