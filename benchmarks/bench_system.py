"""Speed of the path-following system (diagrams/path_following.py): where the 1 ms master step of the
default scenario (6.2 linear; plant, joint servo and effort meter at 1 kHz, direction control at
500 Hz, guidance and thrusters at 100 Hz) goes, block by block and in the master, against the plant
alone; the first run's setup with a cold and a warm numba cache; the real-time factor of the whole
default scenario and the wall time of the chapter 6 set (the '6.*' scenarios, with what a sweep
writes: each run's results and metrics, then the comparison) swept with one process per core
(``cosim sweep``'s default), also as a ratio to the runs' simulation CPU time (``cpu_time_s`` of
their summaries) over the processes.

Targets (2-core machine): the default scenario at >= 25x real time; the first run's setup under 5 s;
the chapter 6 set under 120 s with 2 processes, and its wall time at most 1.2x the runs' simulation CPU
time over the processes (startup, figures, animations and metrics within 20 %).

On a shared machine wall times mean little: the per-step costs are CPU time of this process
``time.process_time``), the minimum of ``--repeats`` interleaved repetitions; a block's cost is
the whole loop's less that of the loop with the block reduced to constant outputs (timers around
each call would distort what they measure), and the comparisons are ratios measured in the same
run.

Run: .venv/bin/python benchmarks/bench_system.py [--t-end T] [--scenarios GLOB ...] [--skip-sweep] [--skip-cold-start]
(COSIM_BENCH_BUDGET=tiny: one repetition of 0.02 s for the step costs, runs of 0.05 s, a sweep of two
scenarios; benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim import Simulation
from cosim.cli import usable_cores
from cosim.runs.diagram_file import load_study
from cosim.runs.runner import run_file
from cosim.runs.sweep import sweep_file

from budget import is_tiny, pick, verdict  # benchmarks/budget.py

ROOT = Path(__file__).resolve().parents[1]
DIAGRAM = ROOT / "diagrams" / "path_following.py"
STEP = 0.001
SETTLE = 0.01
"""[s] simulated before a measurement starts (the first samples of every block)."""


def default_diagram(study):
    """The default scenario's diagram (6.2 linear)."""
    return study.build_diagram(study.scenarios.parameters(None))


def closed_loop(study, t_span: float, stubbed: tuple[str, ...] = (), compiled: bool = True) -> float:
    """CPU microseconds per master step of the default scenario over ``t_span`` [s], recording as
    ``cosim run`` does, with the blocks ``stubbed`` reduced to constant outputs (their outputs at
    ``SETTLE``) and no step: the difference to the whole loop is what those blocks cost in it.
    ``compiled``: with the compiled group (``cosim.master.compiled_group``), else every block in Python."""
    diagram = default_diagram(study)
    options = study.simulation_defaults()
    settings = {"record": options["record"], "record_interval": options["record_interval"], "compiled_group": compiled}
    simulation = Simulation(diagram, STEP, **settings)
    simulation.run(SETTLE)
    for name in stubbed:
        block = diagram.blocks[name]
        outputs = block.compute_outputs(SETTLE, simulation.master.inputs[name])
        block.compute_outputs = lambda t, u, outputs=outputs: outputs
        block.do_step = lambda t, h, u: None
        block.native_member = lambda: None  # a stub is Python: not in the compiled group
    simulation.terminate()  # a new master takes the stubs in
    simulation = Simulation(diagram, STEP, **settings)
    try:
        simulation.run(SETTLE)
        start = time.process_time()
        simulation.run(SETTLE + t_span)
        cpu = time.process_time() - start
    finally:
        simulation.terminate()
    return cpu / (t_span / STEP) * 1e6


def member_costs(study, t_span: float) -> dict[str, float]:
    """CPU microseconds per master step of each member of the default scenario's compiled group: its
    compiled calls alone (step and outputs, at its rate) over ``t_span`` [s], from the state after
    ``SETTLE`` with its inputs held, less the cost of calling an empty program from Python."""
    simulation = Simulation(default_diagram(study), STEP, record=[])
    try:
        simulation.run(SETTLE)
        group, per_sample = simulation.master.fast.group, simulation.master.steps_per_sample
        group.t, group.h = SETTLE, STEP
        steps, empty = int(round(t_span / STEP)), np.zeros((0, 4), np.int64)
        start = time.process_time()
        for _ in range(steps):
            group.run(empty, SETTLE, 0, False)
        call = (time.process_time() - start) / steps  # the call from Python itself, counted in the rest
        costs = {}
        for name in group.members:
            program, calls = group.member_program(name), steps // per_sample[name]
            start = time.process_time()
            for _ in range(calls):
                group.run(program, SETTLE, 0, False)
            costs[name] = max(0.0, time.process_time() - start - calls * call) / steps * 1e6
    finally:
        simulation.terminate()
    return costs


def plant_alone(study, t_span: float) -> float:
    """CPU microseconds per step of the plant block alone, called as the master calls it (outputs,
    then one RK4 step), with the inputs held at those of the default scenario's start."""
    plant = default_diagram(study).blocks["plant"]
    plant.initialize(0.0)
    inputs = {"u": np.array([0.0, 0.0, 3.25, 3.25, 0.0, 0.0, 0.0]), "tau": np.zeros(plant.P.n_joints)}
    steps = int(round(t_span / STEP))
    start = time.process_time()
    for k in range(steps):
        plant.compute_outputs(k * STEP, inputs)
        plant.do_step(k * STEP, STEP, inputs)
    return (time.process_time() - start) / steps * 1e6


def step_costs(t_span: float, repeats: int) -> None:
    """Print where the master step goes, as the minimum over ``repeats`` interleaved repetitions: on
    the compiled path each member's compiled calls alone and the rest (master, recorder, the
    group's call); on the Python path (every block in Python) each block's cost as the whole loop
    less the loop with that block stubbed (its calls' own cost and what they do to the caches), the
    master's the loop with every block stubbed."""
    study = load_study(DIAGRAM)
    periods = {name: block.period for name, block in default_diagram(study).blocks.items()}
    blocks = tuple(periods)
    variants = {"whole": (), **{name: (name,) for name in blocks}, "master": blocks}
    best = dict.fromkeys([*variants, "compiled", "plant alone"], np.inf)
    members: dict[str, float] = {}
    for _ in range(repeats):
        best["compiled"] = min(best["compiled"], closed_loop(study, t_span))
        for name, cost in member_costs(study, t_span).items():
            members[name] = min(members.get(name, np.inf), cost)
        for name, stubbed in variants.items():
            best[name] = min(best[name], closed_loop(study, t_span, stubbed, compiled=False))
        best["plant alone"] = min(best["plant alone"], plant_alone(study, t_span))
    compiled, whole, master, alone = best["compiled"], best["whole"], best["master"], best["plant alone"]

    def row(name: str, rate: float | str, cost: float, of: float) -> None:
        per_call = f"{cost / rate:8.1f}" if isinstance(rate, float) else f"{'':8s}"
        rate = f"{rate:10.2f}" if isinstance(rate, float) else f"{rate:10s}"
        print(f"  {name:28s} {rate} {per_call} {cost:8.1f} {cost / of:6.1%}")

    def rate_of(name: str) -> float:
        return 1.0 if periods[name] is None else STEP / periods[name]

    print(f"one master step of the default scenario, CPU us (min of {repeats} x {t_span:g} s, interleaved):")
    print("compiled group (the default): each member's compiled calls alone, and the rest")
    print(f"  {'block (outputs + step)':28s} {'calls/step':>10s} {'us/call':>8s} {'us/step':>8s} {'share':>6s}")
    for name in sorted(members, key=members.get, reverse=True):
        row(name, rate_of(name), members[name], compiled)
    row("master, recorder, the call", "", compiled - sum(members.values()), compiled)
    print(f"  {'closed loop':28s} {'':10s} {'':8s} {compiled:8.1f}: {1e3 / compiled:.1f}x real time (CPU)")
    print("every block in Python (compiled_group=False): the loop less the loop with the block stubbed")
    costs = {name: whole - best[name] for name in blocks}
    for name in sorted(costs, key=costs.get, reverse=True):
        row(name, rate_of(name), costs[name], whole)
    row("master and recorder", "", master, whole)
    row("not apportioned", "", whole - master - sum(costs.values()), whole)
    print(f"  {'closed loop':28s} {'':10s} {'':8s} {whole:8.1f}: {1e3 / whole:.1f}x real time (CPU)")
    print(f"  {'plant alone (outputs + step)':28s} {'':10s} {'':8s} {alone:8.1f}: {1e3 / alone:.1f}x real time (CPU)")
    print(
        f"  closed loop / plant alone speed: {alone / compiled:.2f} compiled (target >= 0.8: "
        f"{verdict(alone / compiled >= 0.8)}), {alone / whole:.2f} in Python"
    )


COLD_CHILD = """
import json, time
from cosim import Simulation
from cosim.runs.diagram_file import load_study
study = load_study("diagrams/path_following.py")
diagram = study.build_diagram(study.scenarios.parameters(None))
stamps = {"built": time.process_time()}
simulation = Simulation(diagram, 0.001)
stamps["initialized"] = time.process_time()
simulation.run(0.001)
stamps["first step"] = time.process_time()
print(json.dumps(stamps))
"""


def first_run_setup() -> None:
    """Print the CPU time from process start to the first step of the default scenario in a copy of
    the source tree: with no numba cache (a fresh clone before ``make``), and after
    ``python -m components.warmup`` (what ``make`` runs), which is timed too. With the tiny budget the
    copy keeps this tree's numba cache, so that nothing compiles: the same steps, but not a fresh
    clone's figures."""
    fresh = not is_tiny()

    def child(tree: Path, *args: str) -> tuple[float, str]:
        start = os.times()
        out = subprocess.run(
            [sys.executable, *args], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)}, check=True, text=True,
            capture_output=True,
        ).stdout  # fmt: skip
        end = os.times()
        return (end.children_user + end.children_system) - (start.children_user + start.children_system), out

    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp)
        for folder in ("cosim", "components", "diagrams"):
            shutil.copytree(
                ROOT / folder, tree / folder, ignore=shutil.ignore_patterns("__pycache__") if fresh else None
            )
        cold, _ = child(tree, "-c", COLD_CHILD)
        for cache in list(tree.glob("components/**/__pycache__")) if fresh else ():
            shutil.rmtree(cache)
        warmup, _ = child(tree, "-m", "components.warmup")
        warm, out = child(tree, "-c", COLD_CHILD)
    stamps = json.loads(out.splitlines()[-1])
    initialise, first_step = stamps["initialized"] - stamps["built"], stamps["first step"] - stamps["initialized"]
    print(
        "first run's setup, CPU s from process start to the first step of the default scenario"
        + ("" if fresh else " (tiny budget: the numba cache copied along, so nothing compiled)")
        + ":"
    )
    print(f"  cold numba cache (a fresh clone): {cold:5.1f}")
    print(f"  make's warm-up (components.warmup, every kernel): {warmup:5.1f}")
    print(
        f"  after it: {warm:5.1f} (imports and build {stamps['built']:.1f}, initialise {initialise:.1f}, "
        f"first step {first_step:.1f})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=pick(full=200.0, tiny=0.05), help="run length [s]")
    parser.add_argument(
        "--span", type=float, default=pick(full=2.0, tiny=0.02), help="simulated time of each step-cost repetition [s]"
    )
    parser.add_argument(
        "--repeats", type=int, default=pick(full=5, tiny=1), help="repetitions of the step costs (the minimum counts)"
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=pick(full=["6.*"], tiny=["6.2-linear", "6.5-comb-3"]),
        help="the set swept with 2 processes (default: the chapter 6 set, '6.*')",
    )
    parser.add_argument("--skip-sweep", action="store_true", help="not the chapter 6 set")
    parser.add_argument("--skip-cold-start", action="store_true", help="not the first run's setup")
    args = parser.parse_args()

    run_file(DIAGRAM, t_end=SETTLE)  # numba caches loaded, nothing compiled in the timing
    step_costs(args.span, args.repeats)
    if not args.skip_cold_start:
        first_run_setup()
    _, summary = run_file(DIAGRAM, t_end=args.t_end)
    rtf = summary["real_time_factor"]
    print(
        f"default scenario (6.2-linear), {args.t_end:g} s: wall {summary['wall_time_s']:.1f} s, "
        f"real-time factor {rtf:.1f} (target >= 25: {verdict(rtf >= 25)}); "
        f"{summary['wall_time_s'] / (args.t_end / STEP) * 1e6:.0f} us per 1 ms step (wall)"
    )
    if args.skip_sweep:
        return
    jobs = usable_cores()  # cosim sweep's default --jobs
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        summaries = sweep_file(DIAGRAM, args.scenarios, out=out, jobs=jobs, t_end=args.t_end)
        wall = time.perf_counter() - start
    slowest = max(summaries, key=lambda n: summaries[n]["wall_time_s"])
    besides = (jobs * wall - sum(s["wall_time_s"] for s in summaries.values())) / len(summaries)
    bound = sum(s["cpu_time_s"] for s in summaries.values()) / jobs
    chapter_6 = args.scenarios == ["6.*"] and args.t_end == 200.0
    print(
        f"{'chapter 6 set' if chapter_6 else ' '.join(args.scenarios)}: {len(summaries)} scenarios of "
        f"{args.t_end:g} s on {jobs} processes in {wall:.0f} s"
        + (f" (target < 120 s: {verdict(wall < 120)})" if chapter_6 else "")
        + f"; slowest {slowest} {summaries[slowest]['wall_time_s']:.1f} s; besides stepping {besides:.1f} s "
        f"per run (setup, files, figures, comparison; benchmarks/bench_report.py has each part's CPU time)"
    )
    print(
        f"  wall {wall:.1f} s against the runs' simulation CPU time over the processes, {bound:.1f} s: "
        f"{wall / bound:.2f}x (target <= 1.2x: {verdict(wall <= 1.2 * bound)})"
    )


if __name__ == "__main__":
    main()
