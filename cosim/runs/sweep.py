"""Run a set of runs of one diagram file -- scenarios, a parameter study, or both -- and compare them.

The runs are the matching scenarios (``patterns``, ``cosim sweep --scenarios``), each combined with
every point of a parameter study (``grid``, ``samples`` in ``ranges``: ``cosim.runs.parameter_study``),
or the points alone on one base scenario (``scenario``) or on ``build``'s defaults. Each run is
``cosim run`` (``cosim.runs.runner.run_file``) into ``out/NAME/``, NAME the scenario's or the point's
(``k_e=0.02__shape=linear``); the point's parameters go into its summary.json
(``study_parameters``). Its figures are the study's ``sweep_report`` when it has one (the
path-following study's is False: none), its ``report`` with ``full_report=True``.
After the runs: the metrics table of every run folder in ``out`` (``cosim.runs.metrics_table``:
``metrics.csv``, ``metrics.md``, ``metrics.parquet`` with pyarrow), optionally the sensitivity
indices of one metric over a sample (``cosim.runs.sensitivity``), and the study's ``compare(results,
out, summaries)`` overlay figures of the completed runs (given ``jobs``, the sweep's processes, when
it takes that keyword).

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
recorded signals, loop solver, swapped FMUs and result formats: ``cosim.runs.configuration``),
continues interrupted or killed ones from their checkpoints (``checkpoint_every``) and draws the
figures of those stopped after their last step (``figures_pending``); the others run again.

``out`` is locked while the sweep runs (``cosim.runs.folder_lock``), as each run locks its folder:
a second sweep or run into it is refused.

``progress(name, value, done, total)`` is called once with ``name=None`` and ``done=0`` when the
runs start, then after each run (``value``: its summary or failure dict; ``cosim.runs.progress``).
"""

from __future__ import annotations

import contextlib
import copy
import fnmatch
import inspect
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Iterable, Mapping, Sequence

from cosim.errors import CosimError, Interrupted, brief, cut, signal_name
from cosim.files import temporary_folder, write_json
from cosim.master.result import Result
from cosim.runs import executors
from cosim.runs.diagram_file import load_study
from cosim.runs.executors import ProcessExecutor
from cosim.runs.folder_lock import FolderLock
from cosim.runs.metrics_table import collect_summaries, write_metrics
from cosim.runs.options import CONFIG_FIELDS, RunOptions, seconds
from cosim.runs.out_folder import CHECKPOINT_FILE, SUMMARY_FILE, check_out, read_summary, stored_result
from cosim.runs.parameter_study import Run, plan_runs, study_points
from cosim.runs.signals import SweepInterrupted, SweepSignals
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
        options: RunOptions,
        resuming: Iterable[str] = (),
        full_report: bool = False,
    ):
        self.path, self.out, self.runs, self.options = path, out, dict(runs), options
        self.resuming, self.full_report = set(resuming), full_report

    def in_folder(self, folder: Path) -> "_RunScenario":
        task = copy.copy(self)
        task.path, task.out = str(Path(self.path).resolve()), Path(folder)
        return task

    def inputs(self, name: str) -> dict[str, bytes]:
        if name not in self.resuming:
            return {}
        folder = self.out / name
        summary = read_summary(folder) or {}
        if summary.get("figures_pending") is True:  # drawn from its result files
            files = [f for f in summary.get("files", []) if isinstance(f, str) and (folder / f).is_file()]
        else:
            files = [CHECKPOINT_FILE, SUMMARY_FILE]
        return {file: (folder / file).read_bytes() for file in files}

    def __call__(self, name: str) -> dict[str, Any]:
        from cosim.runs.runner import resume_run, run_file

        how = RunOptions(
            checkpoint_every=self.options.checkpoint_every,
            handle_signals=executors.IN_WORKER,
            figures_when_stopped=False,
            sweep_report=not self.full_report,
            log_level=self.options.log_level,
        )
        try:
            if name in self.resuming:
                _, summary = resume_run(self.out / name, how)
            else:
                _, summary = run_file(self.path, self._options(name, how), out=self.out / name)
        except Interrupted as exc:
            return {**(exc.summary or {}), "status": "interrupted", "error": str(exc)}
        except Exception as exc:  # reported with the run's name once the sweep is done
            return {
                "status": "failed",
                "error": str(exc) if isinstance(exc, CosimError) else f"{type(exc).__name__}: {exc}",
            }
        return summary

    def _options(self, name: str, how: RunOptions) -> RunOptions:
        """The options of the run ``name``: the sweep's with its scenario and point, carried out ``how``."""
        run = self.runs[name]
        what = {field: getattr(self.options, field) for field in CONFIG_FIELDS}
        what.update(scenario=run.scenario, overrides={**self.options.overrides, **run.parameters})
        return RunOptions.of(how, {**what, "study_parameters": run.parameters})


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
    options: RunOptions | None = None,
    *,
    out: str | Path,
    jobs: int = 1,
    executor=None,
    progress: Callable[[str | None, Any, int, int], None] | None = None,
    timeout: float | None = None,
    resume: bool = False,
    handle_signals: bool = False,
    study: Study | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    ranges: Mapping[str, Sequence[Any]] | None = None,
    samples: int | None = None,
    seed: int = 0,
    method: str = "lhs",
    sensitivity: str | None = None,
    full_report: bool = False,
    **changes: Any,
) -> dict[str, dict[str, Any]]:
    """Run the sweep's runs (``plan``) of ``path``; returns the summaries of those that completed,
    by name, in the plan's order (scenarios sorted, then the points in their order).

    ``options`` (``cosim.runs.options.RunOptions``, with ``changes`` to its fields) are those of
    every run: ``scenario`` is the base scenario of a parameter study, ``overrides`` apply to every
    run, ``checkpoint_every`` to each. Every run goes on even when others fail or crash; then the
    metrics and comparison cover every run in ``out``, and a ``CosimError`` names each failed run of
    this sweep with its error (an interrupted sweep raises ``Interrupted``). ``study`` is the
    file's, when already loaded; ``sensitivity`` names the metric whose sensitivity indices to the
    sampled parameters are written (``cosim.runs.sensitivity``); ``full_report`` draws every run's
    ``report`` instead of the study's ``sweep_report``."""
    options = RunOptions.of(options, changes)
    if timeout is not None:
        timeout = seconds("--timeout", timeout)
    study = study if study is not None else load_study(path)
    runs = plan(
        study,
        patterns,
        scenario=options.scenario,
        overrides=options.overrides,
        grid=grid,
        ranges=ranges,
        samples=samples,
        seed=seed,
        method=method,
    )
    if study.preflight is not None:  # keys build() takes as any keyword, checked once for every run
        keys = {key: "--set" for key in options.overrides}
        study.preflight({**keys, **{key: "--grid" for key in grid or {}}, **{key: "--range" for key in ranges or {}}})
    if sensitivity is not None:
        from cosim.runs.sensitivity import check_request

        check_request(sensitivity, runs, ranges, grid)
    out = check_out(out)
    if executor is None:
        executor = ProcessExecutor(jobs, timeout=timeout, start_method="forkserver", preload=worker_modules(study))
    elif timeout is not None:
        raise CosimError("timeout is enforced by the executor; give it to the executor (or use the default one)")
    with FolderLock(out, "a sweep"):
        sweep = _Sweep(path, study, runs, options, out)
        sweep.sort(resume)
        sweep.execute(executor, progress, handle_signals, full_report)
        return sweep.finish(sensitivity, jobs)


class _Sweep:
    """The runs of one sweep and what became of them: ``failed`` (name -> error), ``skipped`` (done
    before, ``--resume``), ``resuming`` (from their checkpoints), ``done`` (name -> what the task
    returned), ``signum`` (the signal that stopped the sweep), ``results`` (name -> the result of a
    completed run, read when it arrived while the others run, not all at once after them)."""

    def __init__(self, path: str | Path, study: Study, runs: list[Run], options: RunOptions, out: Path):
        self.path, self.study, self.runs, self.options, self.out = path, study, runs, options, out
        self.by_name = {run.name: run for run in runs}
        self.failed: dict[str, str] = {}
        self.skipped: list[str] = []
        self.resuming: list[str] = []
        self.done: dict[str, Any] = {}
        self.signum: int | None = None
        self.results: dict[str, Result] = {}  # completed runs' results, read as they arrive, for compare

    def sort(self, resume: bool) -> None:
        """Check every run's configuration (a bad one fails that run alone) and, with ``resume``,
        find those done before and those to continue from their checkpoints."""
        from cosim.runs.configuration import comparable, run_config

        for run in self.runs:
            overrides = {**self.options.overrides, **run.parameters}
            try:
                _, config, _ = run_config(
                    self.path, self.options, study=self.study, scenario=run.scenario, overrides=overrides
                )
            except CosimError as exc:  # a bad scenario file: that run fails, the others go on
                self.failed[run.name] = str(exc)
                _mark(self.out / run.name, {"scenario": run.scenario, "status": "failed", "error": cut(exc, 2000)})
                continue
            stored = read_summary(self.out / run.name) if resume else None
            if stored is None or comparable(stored.get("config")) != comparable(config):
                continue
            if stored.get("status") == "completed":
                self.skipped.append(run.name)
            elif stored.get("status") in ("interrupted", "running"):
                if stored.get("figures_pending") is True or (self.out / run.name / CHECKPOINT_FILE).is_file():
                    self.resuming.append(run.name)

    @property
    def to_run(self) -> list[str]:
        return [run.name for run in self.runs if run.name not in self.failed and run.name not in self.skipped]

    def execute(self, executor, progress, handle_signals: bool, full_report: bool) -> None:
        """Hand the runs to ``executor``, noting each outcome as it arrives, until all are done or a
        signal stops the sweep; then mark the runs a killed worker left "running"."""
        to_run = self.to_run
        task = _RunScenario(str(self.path), self.out, self.by_name, self.options, self.resuming, full_report)
        if progress is not None:
            progress(None, None, 0, len(to_run))
        with SweepSignals(handle_signals) as signals:
            results = executor.map_unordered(task, to_run)
            try:
                for name, value in results:
                    self._arrived(name, value)
                    if progress is not None:
                        progress(name, value, len(self.done), len(to_run))
            except SweepInterrupted:
                pass
            finally:
                close = getattr(results, "close", None)
                if close is not None:
                    try:
                        close()  # ends the executor's workers, also when the loop above was interrupted
                    except SweepInterrupted:  # a further signal while they stop: they were killed
                        pass
        self.signum = signals.signum
        for name in to_run:  # a worker killed while running leaves "running" behind
            stored = read_summary(self.out / name)
            if stored is not None and stored.get("status") == "running":
                reason = "stopped with the sweep" if self.signum else "its worker ended without a result"
                status = "interrupted" if self.signum else "failed"
                _mark(self.out / name, {**stored, "status": status, "error": reason})

    def _arrived(self, name: str, value: Any) -> None:
        self.done[name] = value
        if not isinstance(value, dict):
            value = {"status": "failed", "error": f"the executor returned {brief(value)}"}
        if value.get("status", "completed") == "completed":
            if self.study.compare is not None:
                with contextlib.suppress(Exception):  # whatever fails is read again in finish, and said there
                    self.results[name] = Result.load(stored_result(self.out / name, value))
            return
        self.failed[name] = str(value.get("error"))
        stored = read_summary(self.out / name) or {}
        if value["status"] == "failed" and stored.get("status") != "failed":
            # crashed, exited or timed out: the run could not say so itself
            run = self.by_name[name]
            point = {"study_parameters": run.parameters} if run.parameters else {}
            _mark(self.out / name, {**stored, "scenario": run.scenario, **point, **value})

    def finish(self, sensitivity: str | None, jobs: int = 1) -> dict[str, dict[str, Any]]:
        """The metrics of every run in ``out``, the comparison (in ``jobs`` processes, when the
        study's ``compare`` takes them) and the sensitivity indices; returns
        the completed runs of this sweep, or raises naming what failed or that a signal stopped it."""
        out, names = self.out, [run.name for run in self.runs]
        everything = collect_summaries(out)
        write_metrics(everything, out)
        completed = {name: s for name, s in everything.items() if s.get("status") == "completed"}
        if self.study.compare is not None and completed:
            results = {
                name: self.results[name] if name in self.results else Result.load(stored_result(out / name, s))
                for name, s in completed.items()
            }
            _compare(self.study.compare, results, out, completed, jobs)
        if sensitivity is not None and self.signum is None:
            from cosim.runs.sensitivity import write_sensitivity

            write_sensitivity(sensitivity, self.runs, everything, out)
        finished = {name: everything[name] for name in names if name in completed}
        what = "run(s)" if any(run.parameters for run in self.runs) else "scenario(s)"
        if self.signum is not None:
            raise Interrupted(
                f"sweep interrupted by {signal_name(self.signum)}: {len(finished)} of {len(names)} "
                f"{what} finished; metrics of every finished {what[:-3]} in {out}/metrics.md "
                f"(continue with --resume)",
                signal=self.signum,
                summary=finished,
            )
        if self.failed:
            lines = "\n".join(
                f"  - {name}: {cut(error.splitlines()[0] if error else '', 300)}"
                for name, error in sorted(self.failed.items())
            )
            where = f"the others' results and metrics are in {out}"
            raise CosimError(f"{len(self.failed)} of {len(names)} {what} failed ({where}):\n{lines}")
        return finished


def worker_modules(study: Study) -> tuple[str, ...]:
    """The modules a sweep's worker imports anyway, for the fork server to import once
    (``ProcessExecutor(start_method="forkserver")``): the runner and the simulation it imports when
    a run starts (with networkx: about 0.15 s of CPU a run), and those whose names the diagram
    file's module holds (modules, and the modules of its classes and functions), as a diagram
    file's imports are; then ``cosim.runs.worker_preload`` and the study's ``worker_preload``."""
    names = {"cosim.runs.runner", "cosim.master.simulation", __name__}
    module = sys.modules.get(getattr(study.build, "__module__", None) or "")
    for value in vars(module).values() if module is not None else ():
        name = value.__name__ if isinstance(value, ModuleType) else getattr(value, "__module__", None)
        if isinstance(name, str) and name in sys.modules and not name.startswith("_") and name != module.__name__:
            names.add(name)
    return (*sorted(names), "cosim.runs.worker_preload", *study.worker_preload)  # after numba came with the others


def _compare(compare: Callable, results, out: Path, summaries, jobs: int) -> None:
    """The study's ``compare``, drawn into a temporary folder and moved into ``out`` (no half-written
    figure under a final name); given ``jobs`` (the sweep's processes, free once its runs are done)
    when it takes that keyword."""
    import shutil

    staging = temporary_folder(out, "comparison")
    try:
        takes_jobs = "jobs" in inspect.signature(compare).parameters
        compare(results, staging, summaries, **({"jobs": jobs} if takes_jobs else {}))
        for path in sorted(p for p in staging.rglob("*") if p.is_file()):
            target = out / path.relative_to(staging)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _mark(folder: Path, summary: dict[str, Any]) -> None:
    """Write the summary of a scenario whose own run could not."""
    write_json(folder / "summary.json", summary)
