"""Run a set of runs of one diagram file -- scenarios, a parameter study, or both -- and compare them.

The runs are the matching scenarios (``patterns``, ``cosim sweep --scenarios``), each combined with
every point of a parameter study (``grid``, ``samples`` in ``ranges``: ``cosim.runs.parameter_study``),
or the points alone on one base scenario (``scenario``) or on ``build``'s defaults. Each run is
``cosim run`` (``cosim.runs.runner.run_file``) into ``out/NAME/``, NAME the scenario's or the point's
(``k_e=0.02__shape=linear``); the point's parameters go into its summary.json
(``study_parameters``). Its figures are the study's ``sweep_report`` when it has one (the
path-following study's leaves out the 3D animation), its ``report`` with ``full_report=True``.
After the runs: the metrics table of every run folder in ``out`` (``cosim.runs.metrics_table``:
``metrics.csv``, ``metrics.md``, ``metrics.parquet`` with pyarrow), optionally the sensitivity
indices of one metric over a sample (``cosim.runs.sensitivity``), and the study's ``compare(results,
out, summaries)`` overlay figures of the completed runs.

Where the runs execute is the executor's business (``cosim.runs.executors``): each in its own process
here by default (``ProcessExecutor``: a crash, an exit or ``timeout`` fails that run only, named
with its signal or exit code in ``out/NAME/summary.json``, the metrics and the error), or on a Dask
cluster (``cosim.runs.dask_executor``, which brings each run's files back into ``out/NAME``). The task
an executor runs (``_RunScenario``) writes ``out/NAME`` and returns the run's summary, so the
sweep reads every result from ``out``, wherever the runs executed.

Signals (``handle_signals=True``, as ``cosim sweep`` does): SIGINT or SIGTERM starts no further
run, stops the running ones (with ``ProcessExecutor`` they stop at their next step and write their
partial results, status "interrupted"), writes the metrics of what finished and raises
``cosim.errors.Interrupted`` (exit 130 / 143).

``resume=True`` (``cosim sweep --resume``) skips every run whose folder holds a completed run of the
same configuration (the diagram file's SHA-256, the scenario, its parameters, end time, options,
loop solver and swapped FMUs: ``cosim.runs.runner.run_config``) and continues interrupted or killed ones
from their checkpoints (``checkpoint_every``); the others run again.

``progress(name, value, done, total)`` is called once with ``name=None`` and ``done=0`` when the
runs start, then after each run (``value``: its summary or failure dict; ``cosim.runs.progress``).
"""

from __future__ import annotations

import copy
import fnmatch
import os
import signal
import sys
import threading
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Iterable, Mapping, Sequence

from cosim.runs import executors
from cosim.runs.diagram_file import load_study
from cosim.errors import CosimError, Interrupted, brief, cut, signal_name
from cosim.runs.executors import ProcessExecutor
from cosim.files import temporary_folder, write_json
from cosim.runs.metrics_table import collect_summaries, write_metrics
from cosim.runs.parameter_study import Run, plan_runs, study_points
from cosim.master.result import Result
from cosim.runs.study import Study, as_study

__all__ = ["plan", "select_scenarios", "sweep_file", "worker_modules"]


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
    """The picklable task of one run: run it into ``out/NAME`` (or resume it there) and return its
    summary; a run that fails returns ``{"status": "failed", "error": ...}`` instead.

    For executors on other machines: ``in_folder(folder)`` is the same task writing into
    ``folder/NAME``, and ``inputs(name)`` the files (relative path -> bytes) of ``out/NAME`` that
    the run reads (the checkpoint and summary of one it resumes)."""

    def __init__(
        self,
        path: str,
        out: Path,
        runs: Mapping[str, Run],
        overrides: dict[str, Any],
        t_end: float | None,
        swaps: dict[str, str],
        loop_solver=None,
        checkpoint_every: float | None = None,
        resuming: Iterable[str] = (),
        isolate_fmus: bool = False,
        full_report: bool = False,
    ):
        self.path, self.out, self.runs, self.overrides = path, out, dict(runs), overrides
        self.t_end, self.swaps, self.isolate_fmus = t_end, swaps, isolate_fmus
        self.full_report = full_report
        self.loop_solver, self.checkpoint_every, self.resuming = loop_solver, checkpoint_every, set(resuming)

    def in_folder(self, folder: Path) -> "_RunScenario":
        task = copy.copy(self)
        task.path, task.out = str(Path(self.path).resolve()), Path(folder)
        return task

    def inputs(self, name: str) -> dict[str, bytes]:
        from cosim.runs.runner import CHECKPOINT_FILE, SUMMARY_FILE

        if name not in self.resuming:
            return {}
        return {file: (self.out / name / file).read_bytes() for file in (CHECKPOINT_FILE, SUMMARY_FILE)}

    def __call__(self, name: str) -> dict[str, Any]:
        from cosim.runs.runner import resume_run, run_file

        run = self.runs[name]
        options = {
            "checkpoint_every": self.checkpoint_every,
            "handle_signals": executors.IN_WORKER,
            "figures_when_stopped": False,
            "sweep_report": not self.full_report,
        }
        try:
            if name in self.resuming:
                _, summary = resume_run(self.out / name, **options)
            else:
                _, summary = run_file(
                    self.path,
                    scenario=run.scenario,
                    overrides={**self.overrides, **run.parameters},
                    t_end=self.t_end,
                    out=self.out / name,
                    swaps=self.swaps,
                    loop_solver=self.loop_solver,
                    isolate_fmus=self.isolate_fmus,
                    study_parameters=run.parameters,
                    **options,
                )
        except Interrupted as exc:
            return {**(exc.summary or {}), "status": "interrupted", "error": str(exc)}
        except Exception as exc:  # reported with the run's name once the sweep is done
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


def plan(
    study: Study,
    patterns: Iterable[str] | None = None,
    *,
    scenario: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    ranges: Mapping[str, Sequence[Any]] | None = None,
    samples: int | None = None,
    seed: int = 0,
    method: str = "lhs",
) -> list[Run]:
    """The runs of a sweep (see the module docstring), every argument checked."""
    points = study_points(study, grid=grid, ranges=ranges, samples=samples, seed=seed, method=method)
    studied = sorted(set(points[0]) & set(overrides or {}))
    if studied:
        raise CosimError(f"{', '.join(studied)}: set both with --set and by the parameter study; choose one")
    if patterns is not None and scenario is not None:
        raise CosimError("give the base scenarios either as --scenarios GLOB ... or as one --scenario NAME")
    if patterns is not None:
        return plan_runs(select_scenarios(study, patterns), points, prefix=True)
    if not points[0]:
        raise CosimError("nothing to sweep: give --scenarios GLOB ..., or a parameter study (--grid, --samples)")
    study.scenario(scenario)  # a known one
    return plan_runs([scenario], points, prefix=False)


def sweep_file(
    path: str | Path,
    patterns: Iterable[str] | None = None,
    *,
    out: str | Path,
    jobs: int = 1,
    overrides: dict[str, Any] | None = None,
    t_end: float | None = None,
    executor=None,
    progress: Callable[[str | None, Any, int, int], None] | None = None,
    swaps: dict[str, str | Path] | None = None,
    timeout: float | None = None,
    resume: bool = False,
    checkpoint_every: float | None = None,
    loop_solver=None,
    handle_signals: bool = False,
    isolate_fmus: bool = False,
    study: Study | None = None,
    scenario: str | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    ranges: Mapping[str, Sequence[Any]] | None = None,
    samples: int | None = None,
    seed: int = 0,
    method: str = "lhs",
    sensitivity: str | None = None,
    full_report: bool = False,
) -> dict[str, dict[str, Any]]:
    """Run the sweep's runs (``plan``) of ``path``; returns the summaries of those that completed,
    by name, in the plan's order (scenarios sorted, then the points in their order).

    Every run goes on even when others fail or crash; then the metrics and comparison cover every
    run in ``out``, and a ``CosimError`` names each failed run of this sweep with its error (an
    interrupted sweep raises ``Interrupted``). ``study`` is the file's, when already loaded;
    ``sensitivity`` names the metric whose sensitivity indices to the sampled parameters are
    written (``cosim.runs.sensitivity``); ``full_report`` draws every run's ``report`` instead of the
    study's ``sweep_report``."""
    from cosim.runs.runner import CHECKPOINT_FILE, check_out, comparable, read_summary, run_config, seconds

    if t_end is not None:
        t_end = seconds("--t-end", t_end)
    if timeout is not None:
        timeout = seconds("--timeout", timeout)
    if checkpoint_every is not None:
        checkpoint_every = seconds("--checkpoint-every", checkpoint_every)
    study = study if study is not None else load_study(path)
    runs = plan(
        study,
        patterns,
        scenario=scenario,
        overrides=overrides,
        grid=grid,
        ranges=ranges,
        samples=samples,
        seed=seed,
        method=method,
    )
    if sensitivity is not None:
        from cosim.runs.sensitivity import check_request

        check_request(sensitivity, runs, ranges, grid)
    names = [run.name for run in runs]
    by_name = {run.name: run for run in runs}
    out = check_out(out)
    if executor is None:
        executor = ProcessExecutor(jobs, timeout=timeout, start_method="forkserver", preload=worker_modules(study))
    elif timeout is not None:
        raise CosimError("timeout is enforced by the executor; give it to the executor (or use the default one)")
    failed: dict[str, str] = {}
    skipped: list[str] = []
    resuming: list[str] = []
    for run in runs:
        try:
            _, config = run_config(
                path,
                scenario=run.scenario,
                overrides={**(overrides or {}), **run.parameters},
                t_end=t_end,
                swaps=swaps,
                loop_solver=loop_solver,
                module=study,
                isolate_fmus=isolate_fmus,
            )
        except CosimError as exc:  # a bad scenario file: that run fails, the others go on
            failed[run.name] = str(exc)
            _mark(out / run.name, {"scenario": run.scenario, "status": "failed", "error": cut(exc, 2000)})
            continue
        stored = read_summary(out / run.name) if resume else None
        if stored is not None and comparable(stored.get("config")) == comparable(config):
            if stored.get("status") == "completed":
                skipped.append(run.name)
            elif stored.get("status") in ("interrupted", "running") and (out / run.name / CHECKPOINT_FILE).is_file():
                resuming.append(run.name)
    to_run = [n for n in names if n not in failed and n not in skipped]
    task = _RunScenario(
        str(path),
        out,
        by_name,
        dict(overrides or {}),
        t_end,
        {name: str(fmu) for name, fmu in (swaps or {}).items()},
        loop_solver,
        checkpoint_every,
        resuming,
        isolate_fmus,
        full_report,
    )
    done: dict[str, dict[str, Any]] = {}
    if progress is not None:
        progress(None, None, 0, len(to_run))
    with _SweepSignals(handle_signals) as signals:
        results = executor.map_unordered(task, to_run)
        try:
            for name, value in results:
                done[name] = value
                if not isinstance(value, dict):
                    value = {"status": "failed", "error": f"the executor returned {brief(value)}"}
                if value.get("status", "completed") != "completed":
                    failed[name] = str(value.get("error"))
                    stored = read_summary(out / name) or {}
                    if value["status"] == "failed" and stored.get("status") != "failed":
                        # crashed, exited or timed out: the run could not say so itself
                        point = {"study_parameters": by_name[name].parameters} if by_name[name].parameters else {}
                        _mark(out / name, {**stored, "scenario": by_name[name].scenario, **point, **value})
                if progress is not None:
                    progress(name, value, len(done), len(to_run))
        except _SweepInterrupted:
            pass
        finally:
            close = getattr(results, "close", None)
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
    if sensitivity is not None and signals.signum is None:
        from cosim.runs.sensitivity import write_sensitivity

        write_sensitivity(sensitivity, runs, everything, out)
    finished = {name: everything[name] for name in names if name in completed}
    what = "run(s)" if any(run.parameters for run in runs) else "scenario(s)"
    if signals.signum is not None:
        raise Interrupted(
            f"sweep interrupted by {signal_name(signals.signum)}: {len(finished)} of {len(names)} "
            f"{what} finished; metrics of every finished {what[:-3]} in {out}/metrics.md "
            f"(continue with --resume)",
            signal=signals.signum,
            summary=finished,
        )
    if failed:
        lines = "\n".join(
            f"  - {name}: {cut(error.splitlines()[0] if error else '', 300)}" for name, error in sorted(failed.items())
        )
        raise CosimError(
            f"{len(failed)} of {len(names)} {what} failed (the others' results and metrics are in {out}):\n{lines}"
        )
    return finished


def worker_modules(study: Study) -> tuple[str, ...]:
    """The modules a sweep's worker imports anyway, for the fork server to import once
    (``ProcessExecutor(start_method="forkserver")``): the runner, and those whose names the diagram
    file's module holds (modules, and the modules of its classes and functions), as a diagram file's
    imports are; then ``cosim.runs.worker_preload`` and the study's ``worker_preload``."""
    names = {"cosim.runs.runner", __name__}
    module = sys.modules.get(getattr(study.build, "__module__", None) or "")
    for value in vars(module).values() if module is not None else ():
        name = value.__name__ if isinstance(value, ModuleType) else getattr(value, "__module__", None)
        if isinstance(name, str) and name in sys.modules and not name.startswith("_") and name != module.__name__:
            names.add(name)
    return (*sorted(names), "cosim.runs.worker_preload", *study.worker_preload)  # after numba came with the others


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
