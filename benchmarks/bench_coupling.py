"""Coupling accuracy: the two-mass oscillator against its exact solution, for zero-order hold and
input extrapolation of order 1 and 2, in Jacobi and Gauss-Seidel, at several macro steps.

For each variant (``cosim.testing.TWO_MASS_VARIANTS``: stiff k2 = 1000 N/m, non-stiff k2 = 10 N/m),
method and extrapolation order it prints, per step h, the error (largest position error over the
run relative to the largest exact position, ``cosim.testing.two_mass_error``; the exact solution is
the matrix exponential of the linear system), the number of macro steps and the wall time, then the
convergence order fitted over the steps (slope of log error against log h). Targets: the fitted
order is above 0.9, 1.8 and 2.7 for extrapolation 0, 1 and 2. It also scans larger steps of the
stiff variant for where each scheme stops being bounded, with one pass per step and iterated
(an error above 1, or a non-finite output),
runs the adaptive method (``method="adaptive"``) at three tolerances against the fixed grid with
as many steps, and draws error against step (``--figure``, default docs/results/coupling_convergence.png).

Run: ``.venv/bin/python benchmarks/bench_coupling.py`` (``COSIM_BENCH_BUDGET=tiny``: 0.2 s runs at
two steps, no figure; benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cosim import Simulation
from cosim.errors import SimulationError
from cosim.testing import (
    TWO_MASS_VARIANTS,
    first_order_error,
    first_order_loop,
    two_mass_error,
    two_mass_oscillator,
)

from budget import is_tiny, pick, verdict  # benchmarks/budget.py

METHODS = ("jacobi", "gauss-seidel")
ORDERS = (0, 1, 2)
TARGET_ORDER = {0: 0.9, 1: 1.8, 2: 2.7}
ROOT = Path(__file__).resolve().parents[1]


def run(variant: str, method: str, order: int, h: float, t_end: float, iterate: bool = False) -> tuple:
    """(error, macro steps, wall time [s]) of one run, error inf when it blew up; iterated, also
    the passes made over all steps."""
    start = time.perf_counter()
    sim = Simulation(two_mass_oscillator(variant), h, method=method, extrapolation=order, iterate=iterate)
    try:
        error = two_mass_error(sim.run(t_end), variant)
    except SimulationError:
        error = np.inf
    measured = error, sim.k, time.perf_counter() - start
    return (*measured, sim.statistics()["iterations"]) if iterate else measured


def fitted_order(steps: list[float], errors: list[float]) -> float:
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def convergence(steps: list[float], t_end: float) -> dict[tuple[str, str, int], list[float]]:
    """Print the table; return (variant, method, order) -> errors per step."""
    errors: dict[tuple[str, str, int], list[float]] = {}
    print(f"two-mass oscillator, {t_end:g} s; error relative to the largest exact position")
    for variant in TWO_MASS_VARIANTS:
        for method in METHODS:
            for order in ORDERS:
                rows = [run(variant, method, order, h, t_end) for h in steps]
                errors[variant, method, order] = [e for e, _, _ in rows]
                slope = fitted_order(steps, errors[variant, method, order])
                cells = ", ".join(
                    f"h {h * 1e3:g} ms: {e:.3e} ({n} steps, {w:.3f} s)" for h, (e, n, w) in zip(steps, rows)
                )
                print(
                    f"  {variant:>9} {method:>12} extrapolation {order}: {cells}; fitted order {slope:.2f} "
                    f"(target > {TARGET_ORDER[order]}: {verdict(slope > TARGET_ORDER[order])})"
                )
    return errors


def stability(steps: list[float], t_end: float) -> None:
    """The stiff variant at large steps: the error, inf where the run blew up; with one pass per
    step at each extrapolation order, and iterated (``iterate=True``) with the passes it took.
    Target: iterated Jacobi stays below 0.1 at 40 ms, where the hold is unbounded."""
    print(f"stiff variant, {t_end:g} s, larger steps (error > 1: unbounded)")
    for method in METHODS:
        for order in ORDERS:
            cells = ", ".join(f"{h * 1e3:g} ms: {run('stiff', method, order, h, t_end)[0]:.2g}" for h in steps)
            print(f"  {method:>12} extrapolation {order}: {cells}")
        cells = []
        for h in steps:
            error, n, wall, passes = run("stiff", method, 0, h, t_end, iterate=True)
            cells.append(f"{h * 1e3:g} ms: {error:.2g} ({passes / n:.1f} passes a step, {wall:.2f} s)")
            if method == "jacobi" and h == 0.04:
                cells[-1] += f" (target < 0.1: {verdict(error < 0.1)})"
        print(f"  {method:>12} iterated: {', '.join(cells)}")


PROBLEMS = {
    "first-order transient": (first_order_loop, first_order_error),
    "two-mass stiff": (lambda: two_mass_oscillator("stiff"), lambda r: two_mass_error(r, "stiff")),
    "two-mass non-stiff": (lambda: two_mass_oscillator("non-stiff"), lambda r: two_mass_error(r, "non-stiff")),
}
"""Name -> (diagram builder, error of a result against the exact solution)."""


def adaptive_steps(tolerances: list[float], t_end: float) -> None:
    """``method="adaptive"`` per tolerance: error, macro and rejected steps, wall time; and the
    fixed grid with as many steps (its error). Target: on the transient, the fixed grid's error
    at equal steps is at least 4 times the adaptive one's."""
    print(f"adaptive steps (first step 1 ms, atol 1e-6), {t_end:g} s, against the fixed grid at equal steps")
    for name, (build, error_of) in PROBLEMS.items():
        for rtol in tolerances:
            start = time.perf_counter()
            sim = Simulation(build(), 1e-3, method="adaptive", rtol=rtol)
            result = sim.run(t_end)
            wall = time.perf_counter() - start
            steps = result.meta["steps"]
            start = time.perf_counter()
            fixed = error_of(Simulation(build(), t_end / steps["macro_steps"]).run(t_end))
            fixed_wall = time.perf_counter() - start
            error = error_of(result)
            judged = f" (target >= 4: {verdict(fixed >= 4 * error)})" if name.startswith("first") else ""
            print(
                f"  {name:>21} rtol {rtol:g}: error {error:.3e}, {steps['macro_steps']} steps "
                f"({steps['rejected_steps']} rejected, {steps['steps_at_min_step']} at min_step, "
                f"h {steps['step_min']:.3g}..{steps['step_max']:.3g} s), {wall:.3f} s; fixed grid: "
                f"{fixed:.3e}, {fixed_wall:.3f} s; ratio {fixed / error:.2f}{judged}"
            )


def figure(steps: list[float], errors: dict[tuple[str, str, int], list[float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TWO_MASS_VARIANTS), figsize=(10, 4), sharey=True)
    for ax, variant in zip(axes, TWO_MASS_VARIANTS):
        for (v, method, order), errs in errors.items():
            if v == variant:
                style = "-" if method == "jacobi" else "--"
                ax.loglog(np.array(steps) * 1e3, errs, style, marker="o", label=f"{method}, extrapolation {order}")
        ax.set(title=f"two-mass oscillator, {variant}", xlabel="macro step h [ms]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("error / largest exact position [1]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=pick(full=10.0, tiny=0.2), help="simulated time [s]")
    parser.add_argument(
        "--steps",
        type=float,
        nargs="+",
        default=pick(full=[4e-3, 2e-3, 1e-3, 5e-4], tiny=[4e-3, 2e-3]),
        help="macro steps [s]",
    )
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "results" / "coupling_convergence.png")
    args = parser.parse_args()
    errors = convergence(args.steps, args.t_end)
    stability(pick(full=[0.01, 0.02, 0.04, 0.05], tiny=[0.02]), args.t_end)
    adaptive_steps(pick(full=[1e-1, 1e-2, 1e-3], tiny=[1e-1]), args.t_end)
    if not is_tiny():
        figure(args.steps, errors, args.figure)


if __name__ == "__main__":
    main()
