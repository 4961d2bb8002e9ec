"""Overhead of the Dask executor against the local one: the start of a two-worker LocalCluster, and
the wall time of a sweep of N small runs (tests/data/gain_study.py, 100 steps each, so the runs
themselves cost little and what is measured is the executors' own cost: a fresh process per run
on both (spawned here, a program started by the worker on Dask), plus Dask's scheduling and the
return of each run's files to the client).

Run: .venv/bin/python benchmarks/bench_sweep_dask.py [--runs N] [--jobs J]   (numbers for docs/sweeps.md;
COSIM_BENCH_BUDGET=tiny: 1 run on 1 worker, benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cosim.runs.dask_executor import DaskExecutor, start_local_cluster
from cosim.runs.sweep import sweep_file

from budget import pick  # benchmarks/budget.py

STUDY = Path(__file__).resolve().parents[1] / "tests" / "data" / "gain_study.py"


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=pick(full=16, tiny=1))
    parser.add_argument("--jobs", type=int, default=pick(full=2, tiny=1))
    args = parser.parse_args()
    options = dict(scenario="slow", ranges={"k": (0.5, 3.0)}, samples=args.runs)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        local = timed(lambda: sweep_file(STUDY, out=out / "local", jobs=args.jobs, **options))
        holder = {}
        start = timed(lambda: holder.update(cluster=start_local_cluster(args.jobs)))
        cluster = holder["cluster"]
        try:
            remote = timed(
                lambda: sweep_file(STUDY, out=out / "dask", executor=DaskExecutor(cluster.scheduler_address), **options)
            )
        finally:
            cluster.close()
        own = timed(lambda: sweep_file(STUDY, out=out / "own", executor=DaskExecutor(jobs=args.jobs), **options))
    print(f"{args.runs} runs, {args.jobs} workers")
    print(f"  local ProcessExecutor           {local:6.2f} s  ({local / args.runs:.2f} s per run)")
    print(f"  LocalCluster start              {start:6.2f} s")
    print(f"  Dask on a running cluster       {remote:6.2f} s  ({remote / local:.2f}x local)")
    print(f"  Dask with its own LocalCluster  {own:6.2f} s  ({own / local:.2f}x local)")


if __name__ == "__main__":
    main()
