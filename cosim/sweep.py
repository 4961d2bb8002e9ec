"""Run a set of scenarios of one diagram file, in parallel, and compare them.

Each scenario runs as in ``cosim run`` (``cosim.runner.run_file``) into ``out/NAME/``; results
travel through those files, not through the executor, so any executor works. After the runs:
``out/metrics.csv`` and ``out/metrics.md`` tabulate the scalar entries of every summary, and the
diagram file's optional ``compare(results, out, summaries)`` draws overlay figures from the results.
``swaps`` (block name -> FMU file) replaces those blocks in every scenario, as in ``cosim run --swap``.

Executors have one method, ``map_unordered(function, items)``, yielding ``(item, value)`` pairs as
they complete. ``SerialExecutor`` and ``ProcessExecutor`` are provided; a distributed engine (e.g. a
Dask client's ``submit`` and ``as_completed``) plugs in by implementing the same method. Each run is
deterministic, so the results do not depend on the executor or on the number of jobs.
"""

from __future__ import annotations

import csv
import fnmatch
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from cosim.diagram_file import load_diagram_file
from cosim.errors import CosimError
from cosim.result import Result


class SerialExecutor:
    """Runs the items one after another in this process."""

    def map_unordered(self, function: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        for item in items:
            yield item, function(item)


class ProcessExecutor:
    """Runs the items in ``jobs`` worker processes (spawned, so no state leaks from this one)."""

    def __init__(self, jobs: int):
        if jobs < 1:
            raise CosimError(f"--jobs must be at least 1, got {jobs}")
        self.jobs = jobs

    def map_unordered(self, function: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=context) as pool:
            futures = {pool.submit(function, item): item for item in items}
            for future in as_completed(futures):
                yield futures[future], future.result()


def select_scenarios(module, patterns: Iterable[str]) -> list[str]:
    """The scenario names of ``module`` matching any glob in ``patterns``, sorted."""
    lister = getattr(module, "list_scenarios", None)
    if lister is None:
        raise CosimError(f"diagram file '{module.__file__}' defines no list_scenarios(); nothing to sweep")
    names = list(lister())
    pats = list(patterns)
    chosen = sorted(n for n in names if any(fnmatch.fnmatchcase(n, p) for p in pats))
    if not chosen:
        raise CosimError(f"no scenario matches {', '.join(pats)}; the file has: {', '.join(names)}")
    return chosen


class _RunScenario:
    """The picklable task of one scenario: run it into ``out/NAME`` and return its summary; a
    scenario that fails returns ``{"error": ...}`` instead, so the others still run."""

    def __init__(self, path: str, out: Path, overrides: dict[str, Any], t_end: float | None,
                 swaps: dict[str, str]):
        self.path, self.out, self.overrides, self.t_end, self.swaps = path, out, overrides, t_end, swaps

    def __call__(self, name: str) -> dict[str, Any]:
        from cosim.runner import run_file

        try:
            _, summary = run_file(self.path, scenario=name, overrides=self.overrides, t_end=self.t_end,
                                  out=self.out / name, swaps=self.swaps)
        except Exception as exc:  # reported with the scenario's name once the sweep is done
            return {"error": str(exc) if isinstance(exc, CosimError) else f"{type(exc).__name__}: {exc}"}
        return summary


def sweep_file(path: str | Path, patterns: Iterable[str], *, out: str | Path, jobs: int = 1,
               overrides: dict[str, Any] | None = None, t_end: float | None = None, executor=None,
               progress: Callable[[float, float], None] | None = None,
               swaps: dict[str, str | Path] | None = None) -> dict[str, dict[str, Any]]:
    """Run the matching scenarios of ``path``; returns their summaries by name (sorted).

    Every scenario runs even when others fail; the metrics and comparison cover those that
    succeeded, and then a ``CosimError`` names each failed scenario with its error."""
    module = load_diagram_file(path)
    names = select_scenarios(module, patterns)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if executor is None:
        executor = SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)
    task = _RunScenario(str(path), out, dict(overrides or {}), t_end,
                        {name: str(fmu) for name, fmu in (swaps or {}).items()})
    summaries: dict[str, dict[str, Any]] = {}
    for name, summary in executor.map_unordered(task, names):
        summaries[name] = summary
        if progress is not None:
            progress(len(summaries), len(names))
    failed = {name: summaries[name]["error"] for name in names if "error" in summaries[name]}
    summaries = {name: summaries[name] for name in names if name not in failed}
    write_metrics(summaries, out)
    compare = getattr(module, "compare", None)
    if compare is not None and summaries:
        results = {name: Result.load(out / name / "result.npz") for name in summaries}
        compare(results, out, summaries)
    if failed:
        lines = "\n".join(f"  - {name}: {error.splitlines()[0]}" for name, error in failed.items())
        raise CosimError(f"{len(failed)} of {len(names)} scenario(s) failed (the others' results and "
                         f"metrics are in {out}):\n{lines}")
    return summaries


def metric_columns(summaries: dict[str, dict[str, Any]]) -> list[str]:
    """The summary keys whose values are numbers in at least one scenario, in first-seen order."""
    columns: list[str] = []
    for summary in summaries.values():
        for key, value in summary.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool) and key not in columns:
                columns.append(key)
    return columns


def write_metrics(summaries: dict[str, dict[str, Any]], out: Path) -> None:
    """``out/metrics.csv`` and ``out/metrics.md``: one row per scenario, one column per number."""
    columns = metric_columns(summaries)
    with (out / "metrics.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["scenario"] + columns)
        for name, summary in summaries.items():
            writer.writerow([name] + [summary.get(c, "") for c in columns])
    lines = ["| scenario | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for name, summary in summaries.items():
        cells = [f"{summary[c]:.4g}" if isinstance(summary.get(c), (int, float)) else "" for c in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    (out / "metrics.md").write_text("\n".join(lines) + "\n")
