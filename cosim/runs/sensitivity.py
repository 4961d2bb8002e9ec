"""Sensitivity indices of one metric to the sampled parameters of a sweep (SALib, an optional extra).

From the runs of one space-filling sample (``cosim sweep --samples N --range ...``, one base
scenario, no grid) that completed with a finite value of the metric: the RBD-FAST first-order indices
``S1`` (Tarantola et al. 2006, bias-corrected by Tissot and Prieur 2012), the share of the metric's
variance each parameter explains alone, which SALib estimates from any sample and so from the
Latin-hypercube and Sobol points of ``cosim.runs.parameter_study``; with their 95 % bootstrap
half-widths ``S1_conf``, seeded so the same runs give the same numbers. Written to
``out/sensitivity.csv`` and ``out/sensitivity.md`` (one row per parameter). Indices from few runs
are rough: the half-widths say how rough. (The moment-independent delta of SALib needs a few
hundred runs before it answers at all; Sobol total indices need Saltelli's own design.)
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

from cosim.errors import CosimError, cut
from cosim.files import write_text
from cosim.runs.parameter_study import Run

SEED = 0
"""Seed of the bootstrap resampling (the indices are deterministic)."""
MIN_RUNS = 16
"""Runs below which RBD-FAST's bootstrap has nothing to resample."""


def check_request(metric: str, runs: Sequence[Run], ranges: Mapping | None, grid: Mapping | None) -> None:
    """A ``CosimError`` when the sweep cannot give indices: no sample, a grid, several base
    scenarios, or SALib missing."""
    if not isinstance(metric, str) or not metric:
        raise CosimError(f"--sensitivity needs a metric name, got {metric!r}")
    if not ranges:
        raise CosimError("--sensitivity needs a sample: --samples N --range KEY=LOW:HIGH ...")
    if grid:
        raise CosimError("--sensitivity with --grid: the indices are of one sample; drop --grid or --sensitivity")
    if len({run.scenario for run in runs}) > 1:
        raise CosimError("--sensitivity: the sample must be on one base scenario (--scenario NAME), not several")
    try:
        import SALib  # noqa: F401
    except ImportError as exc:
        raise CosimError("--sensitivity needs SALib: pip install 'usm-cosim[sensitivity]'") from exc


def indices(metric: str, runs: Sequence[Run], summaries: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One dict per sampled parameter: ``parameter``, ``S1``, ``S1_conf`` and ``runs`` (how many
    runs they come from)."""
    import numpy as np
    from SALib.analyze import rbd_fast

    keys = list(runs[0].parameters)
    used = [
        run
        for run in runs
        if summaries.get(run.name, {}).get("status") == "completed" and _finite(summaries[run.name].get(metric))
    ]
    if len(used) < MIN_RUNS:
        known = sorted({k for s in summaries.values() for k, v in s.items() if _finite(v)})
        raise CosimError(
            f"--sensitivity {metric}: {len(used)} completed run(s) with a finite {metric!r}, at least "
            f"{MIN_RUNS} needed; the summaries' numbers are: {cut(', '.join(known), 400)}"
        )
    x = np.array([[float(run.parameters[k]) for k in keys] for run in used])
    y = np.array([float(summaries[run.name][metric]) for run in used])
    if np.ptp(y) == 0:
        raise CosimError(f"--sensitivity {metric}: it is {y[0]:g} in every run; nothing to attribute to the parameters")
    problem = {
        "num_vars": len(keys),
        "names": keys,
        "bounds": [[float(x[:, i].min()), float(x[:, i].max())] for i in range(len(keys))],
    }
    harmonics = max(1, min(10, len(used) // 64 + 1))  # more than the bootstrap's resamples resolve give 1/0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            fast = rbd_fast.analyze(problem, x, y, M=harmonics, seed=SEED)
    except (ArithmeticError, ValueError) as exc:
        raise CosimError(f"--sensitivity {metric}: SALib's RBD-FAST failed on {len(used)} runs: {exc!r}") from exc
    return [
        {"parameter": key, "S1": float(fast["S1"][i]), "S1_conf": float(fast["S1_conf"][i]), "runs": len(used)}
        for i, key in enumerate(keys)
    ]


def write_sensitivity(
    metric: str, runs: Sequence[Run], summaries: Mapping[str, Mapping[str, Any]], out: Path
) -> list[dict[str, Any]]:
    """``out/sensitivity.csv`` and ``out/sensitivity.md`` of ``metric`` (see the module docstring)."""
    table = indices(metric, runs, summaries)
    header = list(table[0])
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, header)
    writer.writeheader()
    writer.writerows(table)
    write_text(out / "sensitivity.csv", buffer.getvalue())
    lines = [f"Sensitivity of {metric} ({table[0]['runs']} runs)", "", "| " + " | ".join(header) + " |"]
    lines.append("|---" * len(header) + "|")
    lines += ["| " + " | ".join(_format(row[c]) for c in header) + " |" for row in table]
    write_text(out / "sensitivity.md", "\n".join(lines) + "\n")
    return table


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _format(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)
