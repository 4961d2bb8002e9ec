"""Run a set of scenarios of one diagram file, each in its own process, and compare them.

Each scenario runs as in ``cosim run`` (``cosim.runner.run_file``) into ``out/NAME/``; results
travel through those files, not through the executor, so any executor works. After the runs:
``out/metrics.csv`` and ``out/metrics.md`` tabulate every scenario folder in ``out`` (also those of
earlier sweeps, so rerunning a subset never shrinks the table): its ``status`` (completed, failed,
interrupted), the scalar entries of its summary, and for one that did not complete its ``error``.
The study's optional ``compare(results, out, summaries)`` (``cosim.study``) draws overlay figures
from the completed ones.

Isolation: ``ProcessExecutor`` (the default, also for ``jobs=1``) runs every scenario in a fresh
spawned process, so a scenario that crashes (a segfault), exits (``os._exit(3)``) or runs longer
than ``timeout`` seconds is marked failed -- named, with its signal or exit code, in
``out/NAME/summary.json``, the metrics and the error -- while the others run. A worker notices
when the sweep's process is gone (it polls ``os.getppid()``; on Linux the kernel also sends it
SIGTERM) and stops as a run does on SIGTERM, then exits.

Signals (``handle_signals=True``, as ``cosim sweep`` does): SIGINT or SIGTERM starts no further
scenario, sends SIGTERM to the running ones (which stop at their next step and write their partial
results, status "interrupted"; those still alive after ``grace`` seconds are killed), writes the
metrics of what finished and raises ``cosim.errors.Interrupted`` (exit 130 / 143).

``resume=True`` (``cosim sweep --resume``) skips every scenario whose folder holds a completed
run of the same configuration (the diagram file's SHA-256, the scenario, its parameters, end time,
options, loop solver and swapped FMUs: ``cosim.runner.run_config``) and continues interrupted or
killed ones from their checkpoints (``checkpoint_every``); the others run again.

Executors have one method, ``map_unordered(function, items)``, yielding ``(item, value)`` pairs as
they complete; a value for an item whose worker died is a dict ``{"status": "failed", "error":
...}``. ``SerialExecutor`` (in this process, no isolation) and ``ProcessExecutor`` are provided; a
distributed engine (e.g. a Dask client's ``submit`` and ``as_completed``) plugs in by implementing
the same method. Each run is deterministic, so the results do not depend on the executor or on the
number of jobs.
"""

from __future__ import annotations

import csv
import ctypes
import fnmatch
import io
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from cosim.diagram_file import load_study
from cosim.errors import CosimError, Interrupted, brief, cut, signal_name
from cosim.files import temporary_folder, write_json, write_text
from cosim.result import Result
from cosim.study import Study, as_study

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
    """Runs every item in a fresh spawned process, at most ``jobs`` at a time (see the module
    docstring); ``timeout`` [s] ends an item's process (SIGTERM, then SIGKILL after ``grace`` s)."""

    def __init__(self, jobs: int, timeout: float | None = None, grace: float = GRACE):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise CosimError(f"--jobs must be a whole number of at least 1, got {brief(jobs)}")
        self.jobs, self.timeout, self.grace = jobs, timeout, grace

    def map_unordered(self, function: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        context = multiprocessing.get_context("spawn")
        pending = list(items)
        running: list[_Worker] = []
        in_main_thread = threading.current_thread() is threading.main_thread()
        try:
            while pending or running:
                while pending and len(running) < self.jobs:
                    item = pending.pop(0)
                    reader, writer = context.Pipe(duplex=False)
                    process = context.Process(
                        target=_worker_main,
                        name=f"cosim-sweep-{item}",
                        args=(writer, function, item, os.getpid(), in_main_thread, self.grace),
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


def _worker_main(writer, function: Callable, item, parent: int, parent_in_main_thread: bool, grace: float) -> None:
    """A ``ProcessExecutor`` worker: run ``function(item)``, send the value, exit; stop when the
    sweep's process ``parent`` disappears."""
    global IN_WORKER
    IN_WORKER = True
    if sys.platform.startswith("linux") and parent_in_main_thread:  # the kernel's notice of the parent's death
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before that took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent, grace), daemon=True).start()
    try:
        value = function(item)
    except BaseException as exc:  # noqa: BLE001 -- whatever happens is the item's result
        value = {"status": "failed", "error": f"{type(exc).__name__}: {cut(exc, 500)}"}
    try:
        writer.send(value)
        writer.close()
    except (OSError, ValueError):  # the parent is gone
        pass


def _watch_parent(parent: int, grace: float) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os.kill(os.getpid(), signal.SIGTERM)  # stop as on SIGTERM: write the partial result
    time.sleep(grace)
    os._exit(1)


IN_WORKER = False
"""True in a ``ProcessExecutor`` worker, where a run handles SIGINT/SIGTERM itself."""


# ----- the sweep -----------------------------------------------------------------------------------
def select_scenarios(study, patterns: Iterable[str]) -> list[str]:
    """The scenario names of ``study`` (a ``Study`` or a diagram file's module) matching any glob in
    ``patterns``, sorted."""
    names = as_study(study).scenario_names()
    pats = list(patterns)
    chosen = sorted(n for n in names if any(fnmatch.fnmatchcase(n, p) for p in pats))
    if not chosen:
        raise CosimError(f"no scenario matches {', '.join(cut(p) for p in pats)}; the file has: {', '.join(names)}")
    return chosen


class _RunScenario:
    """The picklable task of one scenario: run it into ``out/NAME`` (or resume it there) and return
    its summary; a scenario that fails returns ``{"status": "failed", "error": ...}`` instead."""

    def __init__(
        self,
        path: str,
        out: Path,
        overrides: dict[str, Any],
        t_end: float | None,
        swaps: dict[str, str],
        loop_solver=None,
        checkpoint_every: float | None = None,
        resuming: Iterable[str] = (),
        isolate_fmus: bool = False,
    ):
        self.path, self.out, self.overrides, self.t_end, self.swaps = path, out, overrides, t_end, swaps
        self.isolate_fmus = isolate_fmus
        self.loop_solver, self.checkpoint_every, self.resuming = loop_solver, checkpoint_every, set(resuming)

    def __call__(self, name: str) -> dict[str, Any]:
        from cosim.runner import resume_run, run_file

        options = {
            "checkpoint_every": self.checkpoint_every,
            "handle_signals": IN_WORKER,
            "figures_when_stopped": False,
        }
        try:
            if name in self.resuming:
                _, summary = resume_run(self.out / name, **options)
            else:
                _, summary = run_file(
                    self.path,
                    scenario=name,
                    overrides=self.overrides,
                    t_end=self.t_end,
                    out=self.out / name,
                    swaps=self.swaps,
                    loop_solver=self.loop_solver,
                    isolate_fmus=self.isolate_fmus,
                    **options,
                )
        except Interrupted as exc:
            return {**(exc.summary or {}), "status": "interrupted", "error": str(exc)}
        except Exception as exc:  # reported with the scenario's name once the sweep is done
            return {
                "status": "failed",
                "error": str(exc) if isinstance(exc, CosimError) else f"{type(exc).__name__}: {exc}",
            }
        return summary


class _SweepInterrupted(BaseException):
    """Raised by the sweep's signal handler (a BaseException, so no task's ``except Exception``
    swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _SweepSignals:
    def __init__(self, enabled: bool):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "_SweepSignals":
        if self.enabled:
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame) -> None:
        self.signum = self.signum or signum
        raise _SweepInterrupted(signum)


def sweep_file(
    path: str | Path,
    patterns: Iterable[str],
    *,
    out: str | Path,
    jobs: int = 1,
    overrides: dict[str, Any] | None = None,
    t_end: float | None = None,
    executor=None,
    progress: Callable[[float, float], None] | None = None,
    swaps: dict[str, str | Path] | None = None,
    timeout: float | None = None,
    resume: bool = False,
    checkpoint_every: float | None = None,
    loop_solver=None,
    handle_signals: bool = False,
    isolate_fmus: bool = False,
    study: Study | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the matching scenarios of ``path``; returns the summaries of those that completed, by name
    (sorted).

    Every scenario runs even when others fail or crash; then the metrics and comparison cover
    every scenario in ``out``, and a ``CosimError`` names each failed scenario of this sweep with
    its error (an interrupted sweep raises ``Interrupted``). ``study`` is the file's, when already
    loaded."""
    from cosim.runner import CHECKPOINT_FILE, check_out, comparable, read_summary, run_config, seconds

    if t_end is not None:
        t_end = seconds("--t-end", t_end)
    if timeout is not None:
        timeout = seconds("--timeout", timeout)
    if checkpoint_every is not None:
        checkpoint_every = seconds("--checkpoint-every", checkpoint_every)
    study = study if study is not None else load_study(path)
    names = select_scenarios(study, patterns)
    out = check_out(out)
    if executor is None:
        executor = ProcessExecutor(jobs, timeout=timeout)
    elif timeout is not None:
        raise CosimError("timeout is enforced by the built-in ProcessExecutor; give one or the other")
    failed: dict[str, str] = {}
    skipped: list[str] = []
    resuming: list[str] = []
    for name in names:
        try:
            _, config = run_config(
                path,
                scenario=name,
                overrides=overrides,
                t_end=t_end,
                swaps=swaps,
                loop_solver=loop_solver,
                module=study,
                isolate_fmus=isolate_fmus,
            )
        except CosimError as exc:  # a bad scenario file: that scenario fails, the others run
            failed[name] = str(exc)
            _mark(out / name, {"scenario": name, "status": "failed", "error": cut(exc, 2000)})
            continue
        stored = read_summary(out / name) if resume else None
        if stored is not None and comparable(stored.get("config")) == comparable(config):
            if stored.get("status") == "completed":
                skipped.append(name)
            elif stored.get("status") in ("interrupted", "running") and (out / name / CHECKPOINT_FILE).is_file():
                resuming.append(name)
    to_run = [n for n in names if n not in failed and n not in skipped]
    task = _RunScenario(
        str(path),
        out,
        dict(overrides or {}),
        t_end,
        {name: str(fmu) for name, fmu in (swaps or {}).items()},
        loop_solver,
        checkpoint_every,
        resuming,
        isolate_fmus,
    )
    done: dict[str, dict[str, Any]] = {}
    with _SweepSignals(handle_signals) as signals:
        runs = executor.map_unordered(task, to_run)
        try:
            for name, value in runs:
                done[name] = value
                if not isinstance(value, dict):
                    value = {"status": "failed", "error": f"the executor returned {brief(value)}"}
                if value.get("status", "completed") != "completed":
                    failed[name] = str(value.get("error"))
                    stored = read_summary(out / name) or {}
                    if value["status"] == "failed" and stored.get("status") != "failed":
                        # crashed, exited or timed out: the run could not say so itself
                        _mark(out / name, {**stored, "scenario": name, **value})
                if progress is not None:
                    progress(len(done), len(to_run))
        except _SweepInterrupted:
            pass
        finally:
            close = getattr(runs, "close", None)
            if close is not None:
                close()  # ends the executor's workers, also when the loop above was interrupted
    for name in to_run:  # a worker killed while running leaves "running" behind
        stored = read_summary(out / name)
        if stored is not None and stored.get("status") == "running":
            reason = "stopped with the sweep" if signals.signum else "its worker ended without a result"
            _mark(out / name, {**stored, "status": "interrupted" if signals.signum else "failed", "error": reason})
    everything = collect_summaries(out)
    write_metrics(everything, out)
    completed = {name: s for name, s in everything.items() if s.get("status") == "completed"}
    if study.compare is not None and completed:
        results = {name: Result.load(out / name / "result.npz") for name in completed}
        _compare(study.compare, results, out, completed)
    finished = {name: everything[name] for name in names if name in completed}
    if signals.signum is not None:
        raise Interrupted(
            f"sweep interrupted by {signal_name(signals.signum)}: {len(finished)} of {len(names)} "
            f"scenario(s) finished; metrics of every finished scenario in {out}/metrics.md "
            f"(continue with --resume)",
            signal=signals.signum,
            summary=finished,
        )
    if failed:
        lines = "\n".join(
            f"  - {name}: {cut(error.splitlines()[0] if error else '', 300)}" for name, error in sorted(failed.items())
        )
        raise CosimError(
            f"{len(failed)} of {len(names)} scenario(s) failed (the others' results and metrics are in {out}):\n{lines}"
        )
    return finished


def _compare(compare: Callable, results, out: Path, summaries) -> None:
    """The study's ``compare``, drawn into a temporary folder and moved into ``out`` (no half-written
    figure under a final name)."""
    import shutil

    staging = temporary_folder(out, "comparison")
    try:
        compare(results, staging, summaries)
        for path in sorted(p for p in staging.rglob("*") if p.is_file()):
            target = out / path.relative_to(staging)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _mark(folder: Path, summary: dict[str, Any]) -> None:
    """Write the summary of a scenario whose own run could not."""
    write_json(folder / "summary.json", summary)


def collect_summaries(out: Path) -> dict[str, dict[str, Any]]:
    """The summary of every scenario folder in ``out`` (those with a summary.json that has a
    status), by name, sorted."""
    from cosim.runner import read_summary

    found = {}
    for folder in sorted(p for p in Path(out).iterdir() if p.is_dir() and not p.name.startswith(".")):
        summary = read_summary(folder)
        if summary is not None and "status" in summary:
            found[folder.name] = summary
    return found


def metric_columns(summaries: dict[str, dict[str, Any]]) -> list[str]:
    """The summary keys whose values are numbers in at least one scenario, in first-seen order
    (completed scenarios first)."""
    columns: list[str] = []
    ordered = sorted(summaries.values(), key=lambda s: s.get("status") != "completed")
    for summary in ordered:
        for key, value in summary.items():
            if (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and key not in columns
                and key != "exit_code"
            ):
                columns.append(key)
    return columns


def write_metrics(summaries: dict[str, dict[str, Any]], out: Path) -> None:
    """``out/metrics.csv`` and ``out/metrics.md``: one row per scenario (its status, one column per
    number, and the error of one that did not complete)."""
    columns = metric_columns(summaries)
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(["scenario", "status"] + columns + ["error"])
    for name, summary in summaries.items():
        writer.writerow(
            [name, summary.get("status", "")] + [_number(summary.get(c)) for c in columns] + [_error(summary, 300)]
        )
    write_text(out / "metrics.csv", buffer.getvalue())
    lines = ["| scenario | status | " + " | ".join(columns) + " | error |", "|---" * (len(columns) + 3) + "|"]
    for name, summary in summaries.items():
        cells = [f"{summary[c]:.4g}" if _number(summary.get(c)) != "" else "" for c in columns]
        error = _error(summary, 80).replace("|", "\\|")
        lines.append(f"| {name} | {summary.get('status', '')} | " + " | ".join(cells) + f" | {error} |")
    write_text(out / "metrics.md", "\n".join(lines) + "\n")


def _number(value: Any) -> Any:
    return value if isinstance(value, (int, float)) and not isinstance(value, bool) else ""


def _error(summary: dict[str, Any], limit: int) -> str:
    if summary.get("status") == "completed":
        return ""
    error = summary.get("error") or (f"interrupted by {summary['signal']}" if summary.get("signal") else "")
    return cut(" ".join(str(error).split()), limit)
