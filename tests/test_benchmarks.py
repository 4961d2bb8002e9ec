"""Every script of benchmarks/ runs to its end with the tiny budget and prints its figures.

``COSIM_BENCH_BUDGET=tiny`` (benchmarks/budget.py) takes the same code paths as the full budget with
one repetition, short runs and small sweeps, so that a change that breaks a benchmark fails here, in
CI, and not when someone next measures. The figures themselves are not checked: at that budget they
mean nothing. Each benchmark runs as ``make bench`` runs it, a script in its own interpreter.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted((ROOT / "benchmarks").glob("bench_*.py"))
SLOW = {"bench_report.py": "a sweep, then spawned and forked workers", "bench_sweep_dask.py": "two Dask clusters"}
"""The benchmarks that take more than about 15 s with the tiny budget, and why."""
FIGURE = re.compile(r"\d\.\d+ ?(us|s|x)\b")
"""A printed figure: '4.68 us', '1.805 s CPU', '1.77x'."""


def benchmark_params() -> list:
    """One parameter per benchmark, each its own xdist unit (so that the workers share them out)."""
    params = []
    for path in BENCHMARKS:
        marks = [pytest.mark.xdist_group(f"benchmark {path.stem}")]
        if path.name in SLOW:
            marks.append(pytest.mark.slow)
        params.append(pytest.param(path, id=path.stem, marks=marks))
    return params


def test_there_are_benchmarks_and_each_takes_its_defaults_from_the_budget():
    assert len(BENCHMARKS) >= 6, [p.name for p in BENCHMARKS]
    without = [p.name for p in BENCHMARKS if "from budget import" not in p.read_text()]
    assert not without, f"benchmarks without a tiny budget (benchmarks/budget.py): {without}"


@pytest.mark.parametrize("script", benchmark_params())
def test_the_benchmark_runs_with_the_tiny_budget_and_prints_figures(script: Path):
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=ROOT,
        env={**os.environ, "COSIM_BENCH_BUDGET": "tiny"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"{script.name} exited with {done.returncode}:\n{done.stderr[-3000:]}"
    assert FIGURE.search(done.stdout), f"{script.name} printed no figure:\n{done.stdout[-3000:]}"


def test_the_budget_is_full_unless_the_variable_says_tiny_and_anything_else_stops(monkeypatch):
    spec = importlib.util.spec_from_file_location("benchmark_budget", ROOT / "benchmarks" / "budget.py")
    budget = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(budget)
    monkeypatch.delenv("COSIM_BENCH_BUDGET", raising=False)
    assert budget.pick(full=16, tiny=1) == 16 and budget.verdict(True) == "met"
    monkeypatch.setenv("COSIM_BENCH_BUDGET", "tiny")
    assert budget.pick(full=16, tiny=1) == 1 and budget.verdict(False) == "not judged at the tiny budget"
    monkeypatch.setenv("COSIM_BENCH_BUDGET", "small")
    with pytest.raises(SystemExit, match=r"COSIM_BENCH_BUDGET='small': expected one of full, tiny"):
        budget.pick(full=16, tiny=1)
