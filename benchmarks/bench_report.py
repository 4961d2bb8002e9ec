"""What a path-following run costs besides its simulation: CPU seconds of each
phase a run goes through before and after ``Simulation.run`` -- imports, loading the diagram file,
build, writing result.npz / result.csv / summary.json, the metrics, and what ``cosim run`` (or a
sweep with ``--full-report``) draws: each figure of ``components.reporting.figures``, the animation
-- and of the sweep's comparison step, from the recorded results of a finished sweep
(``cosim sweep diagrams/path_following.py --scenarios '6.*'``); without SWEEP_DIR it runs that
sweep itself first (``--jobs 2``, into a temporary folder), and then also prints what each of its
forked workers spent besides stepping: the worker's whole CPU time (fork, setup, first step, result
files; a sweep's runs draw no figures) less the run's ``cpu_time_s`` -- the figure the sweep's wall
time pays per run, every warm-up of the fork server included.

Every phase is ``time.process_time`` of this process, the minimum of ``--repeats`` repetitions
(the imports once, in a fresh interpreter, as a spawned worker pays them). Targets: everything but
the simulation <= 2.5 s CPU per run, the comparison of the 22 runs <= 10 s.

Run: .venv/bin/python benchmarks/bench_report.py [SWEEP_DIR] [--run NAME] [--repeats 3] [--skip-comparison]
[--skip-workers] [--scenarios GLOB ...] [--t-end T]
(COSIM_BENCH_BUDGET=tiny: one repetition and one worker of each kind, and without SWEEP_DIR a sweep
of 6.2-linear and 6.2-uniform over 0.05 s; benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from budget import pick  # benchmarks/budget.py

ROOT = Path(__file__).resolve().parents[1]
DIAGRAM = ROOT / "diagrams" / "path_following.py"

IMPORTS = """
import time
start = time.process_time()
import cosim.runs.runner, cosim.runs.diagram_file  # what a sweep worker imports for its task
from cosim.runs.diagram_file import load_study
mid = time.process_time()
study = load_study({diagram!r})
loaded = time.process_time()
import components.reporting  # matplotlib, drawn only after the simulation
end = time.process_time()
print(mid - start, loaded - mid, end - loaded)
"""


def imports() -> dict[str, float]:
    """CPU seconds of a fresh interpreter's imports: the runner, the diagram file (with the blocks
    it builds), and the reporting modules (matplotlib)."""
    output = subprocess.run(
        [sys.executable, "-c", IMPORTS.format(diagram=str(DIAGRAM))],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout.split()
    runner, diagram_file, reporting = (float(x) for x in output[-3:])
    return {"import runner": runner, "load diagram file": diagram_file, "import reporting": reporting}


def worker_start_cpu(path: str) -> float:
    """In an executor's worker: load the diagram file and build its default diagram as a run does;
    the worker's CPU seconds so far."""
    from cosim.runs.diagram_file import load_study

    study = load_study(path)
    study.build_diagram(study.scenarios.parameters(None))
    return time.process_time()


def worker_starts(n: int = pick(full=4, tiny=1)) -> dict[str, float]:
    """CPU seconds a sweep worker spends from its start to a built diagram, spawned (a new
    interpreter importing everything) and forked by the fork server (``cosim sweep``'s), the
    smallest of ``n`` workers each."""
    from bench_report import worker_start_cpu  # by module name, so that the workers can unpickle it

    from cosim.runs.diagram_file import load_study
    from cosim.runs.executors import ProcessExecutor
    from cosim.runs.sweep import worker_modules

    preload = (*worker_modules(load_study(DIAGRAM)), "bench_report")
    items = [str(DIAGRAM)] * n
    costs = {}
    for method in ("spawn", "forkserver"):
        executor = ProcessExecutor(1, start_method=method, preload=preload)
        task = functools.partial(worker_start_cpu)
        values = [value for _, value in executor.map_unordered(task, items)]
        costs[f"worker start to built diagram ({method})"] = min(values)
    return costs


class TimedTask:
    """A sweep's task that adds to the run's summary the CPU time [s] its worker process spent in all
    (``worker_cpu_s``: from its fork to the summary)."""

    def __init__(self, task):
        self.task = task

    def __call__(self, name: str):
        value = self.task(name)
        return {**value, "worker_cpu_s": time.process_time()} if isinstance(value, dict) else value


class TimedExecutor:
    """An executor whose workers run ``TimedTask``s; ``values`` holds what each returned, by run."""

    def __init__(self, executor):
        self.executor, self.values = executor, {}

    def map_unordered(self, task, items):
        for name, value in self.executor.map_unordered(TimedTask(task), items):
            self.values[name] = value
            yield name, value


def sweep_workers(scenarios: list[str], t_end: float, out: Path) -> dict[str, dict]:
    """Sweep ``scenarios`` over ``t_end`` [s] into ``out`` as ``cosim sweep --jobs 2`` does (its fork
    server, its preload); returns what each run's worker returned, ``worker_cpu_s`` added."""
    from bench_report import TimedExecutor  # by module name, so that the workers can unpickle its task

    from cosim.runs.diagram_file import load_study
    from cosim.runs.executors import ProcessExecutor
    from cosim.runs.sweep import sweep_file, worker_modules

    study = load_study(DIAGRAM)
    preload = (*worker_modules(study), "bench_report")
    executor = TimedExecutor(ProcessExecutor(2, start_method="forkserver", preload=preload))
    sweep_file(DIAGRAM, scenarios, out=out, executor=executor, study=study, t_end=t_end)
    return executor.values


def cpu(function, repeats: int) -> float:
    """The smallest CPU time [s] of ``repeats`` calls of ``function``."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        function()
        best = min(best, time.process_time() - start)
    return best


def run_phases(folder: Path, repeats: int) -> dict[str, float]:
    """CPU seconds of each post-simulation phase of the run recorded in ``folder``."""
    from components.path_following import metrics
    from components.path_following.report import Report
    from components.reporting import animation, figures
    from cosim.runs.diagram_file import load_study
    from cosim.files import write_json
    from cosim.master.result import Result

    study = load_study(DIAGRAM)
    summary = json.loads((folder / "summary.json").read_text())
    params = summary["params"]
    result = Result.load(folder / "result.npz")
    report: Report = study.report
    full = {**report.defaults, **params, "scenario": summary["scenario"], "description": summary.get("description")}
    costs = {"build": cpu(lambda: study.build_diagram(params), repeats)}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        costs["result.npz"] = cpu(lambda: result.save(out / "result.npz"), repeats)
        costs["result.csv"] = cpu(lambda: result.save(out / "result.csv"), repeats)
        costs["summary.json"] = cpu(lambda: write_json(out / "summary.json", summary), repeats)
        costs["metrics"] = cpu(lambda: metrics(result), repeats)
        signals = figures.signals_with_derived(result)
        costs["derived signals"] = cpu(lambda: figures.signals_with_derived(result), repeats)
        for spec in figures.figure_specs(signals):

            def draw(spec=spec):
                fig = figures.render(spec, result.t, signals, full)
                if fig is not None:
                    figures.save_figure(fig, out / f"{spec.stem}.png")

            costs[f"figure {spec.stem}"] = cpu(draw, repeats)
        usm = report.model(full)
        costs["animation.gif"] = cpu(lambda: animation.write_animation(result, out, full, usm), repeats)
        costs["whole report()"] = cpu(lambda: report(result, out, params), repeats)
    return costs


def comparison(sweep: Path) -> tuple[float, float, int]:
    """CPU seconds of loading every completed run's result.npz and of the study's ``compare``, and
    the number of runs."""
    from cosim.runs.diagram_file import load_study
    from cosim.runs.metrics_table import collect_summaries
    from cosim.master.result import Result

    study = load_study(DIAGRAM)
    completed = {n: s for n, s in collect_summaries(sweep).items() if s.get("status") == "completed"}
    start = time.process_time()
    results = {name: Result.load(sweep / name / "result.npz") for name in completed}
    loaded = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        study.compare(results, Path(tmp), completed)
    return loaded - start, time.process_time() - loaded, len(completed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "sweep", type=Path, nargs="?", help="folder of a finished sweep (one sub-folder per run); none: sweep first"
    )
    parser.add_argument("--run", default="6.2-linear", help="the run whose report is timed")
    parser.add_argument("--repeats", type=int, default=pick(full=3, tiny=1))
    parser.add_argument("--skip-comparison", action="store_true")
    parser.add_argument("--skip-workers", action="store_true", help="not the spawned and forked workers' start")
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=pick(full=["6.*"], tiny=["6.2-linear", "6.2-uniform"]),  # tiny: two, so that a comparison is drawn
        help="without SWEEP_DIR: the scenarios swept first (default: the chapter 6 set)",
    )
    parser.add_argument(
        "--t-end", type=float, default=pick(full=200.0, tiny=0.05), help="without SWEEP_DIR: their run length [s]"
    )
    args = parser.parse_args()
    if args.sweep is not None:
        measure(args)
        return
    with tempfile.TemporaryDirectory() as folder:
        args.sweep = Path(folder)
        print(f"sweeping {' '.join(args.scenarios)} over {args.t_end:g} s with --jobs 2 into a temporary folder first")
        workers = sweep_workers(args.scenarios, args.t_end, args.sweep)
        besides = sorted(v["worker_cpu_s"] - v["cpu_time_s"] for v in workers.values())
        print(
            f"a sweep worker's CPU besides stepping, {len(besides)} runs: mean {sum(besides) / len(besides):.3f} s, "
            f"min {besides[0]:.3f} s, max {besides[-1]:.3f} s"
        )
        measure(args)


def measure(args: argparse.Namespace) -> None:
    """Print the CPU time of each part, for the sweep in ``args.sweep``."""
    costs = {**imports(), **({} if args.skip_workers else worker_starts())}
    costs.update(run_phases(args.sweep / args.run, args.repeats))
    width = max(map(len, costs))
    for name, seconds in costs.items():
        print(f"{name:<{width}}  {seconds:7.3f} s CPU")
    parts = ("import ", "load ", "build", "figure ", "animation", "derived", "worker start to built diagram (spawn)")
    per_run = sum(v for k, v in costs.items() if not k.startswith(parts))  # forked worker to built, files, report
    print(f"{'non-simulation total per run':<{width}}  {per_run:7.3f} s CPU (target <= 2.5 s)")
    if not args.skip_comparison:
        load, draw, n = comparison(args.sweep)
        print(f"comparison of {n} runs: loading {load:.3f} s + figures {draw:.3f} s CPU (target <= 10 s)")


if __name__ == "__main__":
    main()
