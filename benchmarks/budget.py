"""The budget a benchmark runs with, from the environment variable ``COSIM_BENCH_BUDGET``:

* ``full`` (the default): the repetitions and run lengths whose figures docs/performance.md quotes;
* ``tiny``: the same code paths with a few repetitions, short runs and small sweeps, so that
  ``tests/test_benchmarks.py`` runs every benchmark in CI in seconds and none of them can rot
  unnoticed. Its figures mean nothing, and the targets are not judged.

Each benchmark takes its defaults from ``pick(full=..., tiny=...)``; an explicit command-line
argument still overrides either. Run: ``COSIM_BENCH_BUDGET=tiny .venv/bin/python benchmarks/bench_X.py``.
"""

from __future__ import annotations

import os
from typing import TypeVar

VARIABLE = "COSIM_BENCH_BUDGET"
BUDGETS = ("full", "tiny")

T = TypeVar("T")


def budget() -> str:
    """``"full"`` or ``"tiny"``; any other value of ``COSIM_BENCH_BUDGET`` stops the benchmark."""
    value = os.environ.get(VARIABLE, "full").strip().lower() or "full"
    if value not in BUDGETS:
        raise SystemExit(f"{VARIABLE}={value!r}: expected one of {', '.join(BUDGETS)}")
    return value


def is_tiny() -> bool:
    """Whether the benchmark runs with the tiny budget."""
    return budget() == "tiny"


def pick(full: T, tiny: T) -> T:
    """``full`` or ``tiny``, by the budget."""
    return tiny if budget() == "tiny" else full


def verdict(met: bool) -> str:
    """How a target reads in the output: met or MISSED at the full budget; at the tiny one the figures
    mean nothing, so it is not judged."""
    if budget() == "tiny":
        return "not judged at the tiny budget"
    return "met" if met else "MISSED"
