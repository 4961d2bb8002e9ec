"""What the coupling methods buy on the path-following system (issue 24, item 6): the default
scenario of diagrams/path_following.py run with the hold at the scenario's 1 ms step and at 2 ms,
extrapolation of order 2 and iteration at 2 ms, and the adaptive method, each against a reference
at 0.25 ms: the largest deviation of the robot's position ``plant.p`` [m] from the reference over
the run, the number of macro steps and the wall time.

The master step of this system is also the plant's RK4 step (diagrams/path_following.py: the
plant integrates over one communication step) and the rate of the blocks without a period (the joint
servo, the effort meter), so a method that takes larger macro steps also takes larger plant steps and
samples the servo more slowly: the coupling error is not what limits the step. Last line: the methods
(if any) that reach the 1 ms hold's deviation in less wall time than the 1 ms hold itself.

Run: ``.venv/bin/python benchmarks/bench_coupling_usm.py [--t-end T]`` (default 20 s;
``COSIM_BENCH_BUDGET=tiny``: 0.1 s; benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cosim import Simulation
from cosim.runs.diagram_file import load_study

from budget import pick  # benchmarks/budget.py

ROOT = Path(__file__).resolve().parents[1]
REFERENCE_STEP = 2.5e-4
"""The reference run's step [s]: a quarter of the scenario's."""
METHODS = {
    "hold, 1 ms (the scenario)": (1e-3, {}),
    "hold, 2 ms": (2e-3, {}),
    "extrapolation 2, 2 ms": (2e-3, {"extrapolation": 2}),
    "iterated (Jacobi), 2 ms": (2e-3, {"iterate": True, "coupling_tol": 1e-6}),
    "adaptive, rtol 1e-3, atol 1e-4": (1e-3, {"method": "adaptive", "rtol": 1e-3, "atol": 1e-4}),
}
"""Each method's name: its first (or only) step [s] and its ``Simulation`` settings."""


def simulate(diagram_of, step: float, t_end: float, **settings) -> tuple[np.ndarray, np.ndarray, dict, float]:
    """The times [s], ``plant.p`` [m], step statistics and wall time [s] of a run of a fresh diagram."""
    simulation = Simulation(diagram_of(), step, record=["plant.p"], **settings)
    try:
        start = time.perf_counter()
        result = simulation.run(t_end)
        wall = time.perf_counter() - start
        return result.t, result["plant.p"], simulation.statistics(), wall
    finally:
        simulation.terminate()


def deviation(t: np.ndarray, p: np.ndarray, t_ref: np.ndarray, p_ref: np.ndarray) -> float:
    """The largest distance [m] of ``p`` from the reference at the run's own times (the reference's
    grid holds every time of the other grids: 0.25 ms divides them, and adaptive times are
    interpolated linearly between the reference's points)."""
    on_reference = np.column_stack([np.interp(t, t_ref, p_ref[:, i]) for i in range(p_ref.shape[1])])
    return float(np.linalg.norm(p - on_reference, axis=1).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=pick(full=20.0, tiny=0.1), help="simulated time [s]")
    args = parser.parse_args()
    study = load_study(ROOT / "diagrams" / "path_following.py")

    def diagram_of():
        return study.build_diagram(study.scenarios.parameters(None))  # the default scenario, 6.2-linear

    t_ref, p_ref, _, wall_ref = simulate(diagram_of, REFERENCE_STEP, args.t_end)
    print(f"path-following system, default scenario, {args.t_end:g} s; reference: hold at 0.25 ms ({wall_ref:.2f} s)")
    print(f"{'method':34s} {'|p - p_ref| max [m]':>20s} {'macro steps':>12s} {'rejected':>9s} {'wall [s]':>9s}")
    rows = {}
    for name, (step, settings) in METHODS.items():
        t, p, stats, wall = simulate(diagram_of, step, args.t_end, **settings)
        rows[name] = (deviation(t, p, t_ref, p_ref), wall)
        steps = stats.get("macro_steps", len(t) - 1)
        rejected = stats.get("rejected_steps", 0)
        extra = f"  ({stats['iterations'] / steps:.1f} passes a step)" if "iterations" in stats else ""
        print(f"{name:34s} {rows[name][0]:20.2e} {steps:12d} {rejected:9d} {wall:9.2f}{extra}")
    baseline_error, baseline_wall = rows["hold, 1 ms (the scenario)"]
    better = [n for n, (e, w) in rows.items() if e <= baseline_error and w < baseline_wall and "1 ms (the" not in n]
    print(
        f"as accurate as the 1 ms hold in less wall time: {', '.join(better) or 'no method'} "
        "(the master step is the plant's RK4 step)"
    )


if __name__ == "__main__":
    main()
