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

The ecco section (``method="ecco"``, libcosim's energy-conservation step control): on the oscillator
of our C FMUs ``body`` and ``spring`` joined by a power bond (fmus/testmodels/oscillator.py, an
OspSystemStructure.xml with an exact solution) our ecco and libcosim's ecco (libcosimpy, the same
file) per absolute tolerance, libcosim's fixed step and our Jacobi hold on the same FMUs, our
adaptive method, and extrapolation (which these FMUs cannot use: they do not interpolate inputs);
on the native two-mass oscillator ecco against the fixed grid and extrapolation of order 2. Error
(body position against the exact solution, relative to its largest excursion), macro steps and wall
time of every run; a figure of error against macro steps (``--ecco-figure``, default
docs/results/coupling_ecco.png). Target: libcosim's ecco takes our number of steps.

Run: ``.venv/bin/python benchmarks/bench_coupling.py`` (``COSIM_BENCH_BUDGET=tiny``: 0.2 s runs at
two steps, no figure; benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim import Simulation
from cosim.errors import SimulationError
from cosim.master.ecco import PowerBond
from cosim.ssp import read_system
from cosim.testing import (
    TWO_MASS_VARIANTS,
    first_order_error,
    first_order_loop,
    two_mass_error,
    two_mass_oscillator,
)

from fmus.testmodels.oscillator import oscillator_error, write_oscillator_system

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


# ----- ecco ------------------------------------------------------------------------------------------------
ECCO_RATES = {"min_change_rate": 0.2, "max_change_rate": 1.5, "min_step": 1e-5, "max_step": 0.05}
"""The ecco settings of the native runs besides the tolerances (the FMU file's: ``ECCO_SETTINGS``)."""
TWO_MASS_BOND = PowerBond("coupling", ("mass1.F", "mass1.v"), ("mass2.v_c", "mass2.F_c"))


def ours(path: Path, t_end: float, **settings) -> tuple[float, int, float]:
    """(error, macro steps, wall time [s]) of our run of the system file ``path`` (``settings``
    replace its run settings)."""
    start = time.perf_counter()
    system = read_system(path)
    simulation = Simulation(system.diagram, **{**system.simulation, **settings})
    try:
        result = simulation.run(t_end)
    finally:
        simulation.terminate()
    steps = result.meta.get("steps", {}).get("macro_steps", simulation.k)
    return oscillator_error(result.t, result["body.p_x"][:, 0]), steps, time.perf_counter() - start


def libcosim(path: Path, t_end: float) -> tuple[float, int, float] | None:
    """The same from libcosim (libcosimpy, ``from_osp_config_file``, a step at a time until
    ``t_end``; the error over the points up to ``t_end``, the steps all it took); None without
    libcosimpy."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError:
        return None
    start = time.perf_counter()
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_osp_config_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    body = next(i.index for i in execution.slave_infos() if i.name.decode() == "body")
    reference = next(v.reference for v in execution.slave_variables(body) if v.name.decode() == "p.x")
    times, positions = [0.0], [0.0]
    while times[-1] < t_end - 1e-12:
        execution.step(1)
        times.append(execution.status().current_time * 1e-9)
        positions.append(observer.last_real_values(body, [reference])[0])
    wall = time.perf_counter() - start
    inside = np.array(times) <= t_end + 1e-12  # its last step overshoots the end: not in the error
    error = oscillator_error(np.array(times)[inside], np.array(positions)[inside])
    return error, len(times) - 1, wall


def cells(row: tuple[float, int, float] | None) -> str:
    return "libcosimpy not installed" if row is None else f"{row[0]:.3e}, {row[1]} steps, {row[2]:.3f} s"


def ecco_fmus(tolerances: list[float], steps: list[float], rtols: list[float], t_end: float, folder: Path) -> dict:
    """The FMU oscillator: every method's (error, macro steps, wall) by label, printed as measured."""
    measured: dict[str, list] = {k: [] for k in ("ecco", "libcosim ecco", "jacobi hold", "libcosim fixed", "adaptive")}
    print(
        f"ecco: oscillator of the C FMUs body and spring, one power bond, {t_end:g} s (fmus/testmodels/oscillator.py)"
    )
    for atol in tolerances:
        path = write_oscillator_system(
            folder / f"ecco_{atol:g}", ecco={"AbsoluteTolerance": atol, "MinimumStepSize": 1e-5}
        )
        mine, theirs = ours(path, t_end), libcosim(path, t_end)
        measured["ecco"].append(mine)
        measured["libcosim ecco"].append(theirs)
        same = (
            ""
            if theirs is None
            else f" (target: libcosim's steps = ours + 1 past the end: {verdict(theirs[1] in (mine[1], mine[1] + 1))})"
        )
        print(f"  atol {atol:g} J: ecco {cells(mine)}; libcosim ecco {cells(theirs)}{same}")
    for h in steps:
        path = write_oscillator_system(folder / f"fixed_{h:g}", algorithm="fixedStep", base_step=h)
        mine, theirs = ours(path, t_end), libcosim(path, t_end)
        measured["jacobi hold"].append(mine)
        measured["libcosim fixed"].append(theirs)
        print(f"  fixed step {h * 1e3:g} ms: our Jacobi hold {cells(mine)}; libcosim fixedStep {cells(theirs)}")
    held = ours(path, t_end, extrapolation=2)
    print(
        f"  fixed step {steps[-1] * 1e3:g} ms, extrapolation=2: {cells(held)} (body and spring do not declare "
        "canInterpolateInputs: their inputs are held, the hold's error)"
    )
    for rtol in rtols:
        row = ours(path, t_end, method="adaptive", step=1e-3, rtol=rtol, atol=1e-6)
        measured["adaptive"].append(row)
        print(f"  adaptive rtol {rtol:g}: {cells(row)}")
    return measured


def ecco_two_mass(tolerances: list[float], steps: list[float], t_end: float) -> dict:
    """The native two-mass oscillator: ecco per tolerance against the hold and extrapolation 2."""
    measured: dict[str, list] = {}
    print(f"ecco: native two-mass oscillator, bond mass1.F/v -- mass2.v_c/F_c, {t_end:g} s, first step 1 ms")
    for variant in TWO_MASS_VARIANTS:
        for atol in tolerances:
            start = time.perf_counter()
            sim = Simulation(
                two_mass_oscillator(variant), 1e-3, method="ecco", power_bonds=[TWO_MASS_BOND], atol=atol, **ECCO_RATES
            )
            result = sim.run(t_end)
            row = two_mass_error(result, variant), result.meta["steps"]["macro_steps"], time.perf_counter() - start
            measured.setdefault((variant, "ecco"), []).append(row)
            print(f"  {variant:>9} ecco atol {atol:g} J: {cells(row)}")
        for order in (0, 2):
            for h in steps:
                row = run(variant, "jacobi", order, h, t_end)
                measured.setdefault((variant, f"extrapolation {order}"), []).append(row)
                print(f"  {variant:>9} fixed {h * 1e3:g} ms, extrapolation {order}: {cells(row)}")
    return measured


def ecco_figure(fmus: dict, native: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"ecco": "o-", "libcosim ecco": "x", "jacobi hold": "s--", "libcosim fixed": "+", "adaptive": "^-"}
    for label, rows in fmus.items():
        rows = [r for r in rows if r is not None]
        if rows:
            axes[0].loglog([r[1] for r in rows], [r[0] for r in rows], styles[label], label=label, ms=8)
    axes[0].set(title="C FMUs body + spring (power bond)", xlabel="macro steps", ylabel="error / largest excursion [1]")
    for (variant, label), rows in native.items():
        if variant == "stiff":
            axes[1].loglog([r[1] for r in rows], [r[0] for r in rows], "o-", label=label)
    axes[1].set(title="two-mass oscillator, stiff (native blocks)", xlabel="macro steps", ylabel="error [1]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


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
    parser.add_argument("--ecco-figure", type=Path, default=ROOT / "docs" / "results" / "coupling_ecco.png")
    args = parser.parse_args()
    errors = convergence(args.steps, args.t_end)
    stability(pick(full=[0.01, 0.02, 0.04, 0.05], tiny=[0.02]), args.t_end)
    adaptive_steps(pick(full=[1e-1, 1e-2, 1e-3], tiny=[1e-1]), args.t_end)
    with tempfile.TemporaryDirectory() as folder:
        fmus = ecco_fmus(
            pick(full=[1e-3, 1e-4, 1e-5, 1e-6], tiny=[1e-3]),
            pick(full=[0.02, 0.01, 0.005, 0.0025, 0.00125], tiny=[0.02]),
            pick(full=[3e-2, 1e-2, 3e-3], tiny=[3e-2]),
            args.t_end,
            Path(folder),
        )
    native = ecco_two_mass(
        pick(full=[1e-1, 1e-2, 1e-3], tiny=[1e-1]), pick(full=[0.01, 0.004, 0.001], tiny=[0.01]), args.t_end
    )
    if not is_tiny():
        figure(args.steps, errors, args.figure)
        ecco_figure(fmus, native, args.ecco_figure)


if __name__ == "__main__":
    main()
