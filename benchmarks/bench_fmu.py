"""Cost of the FMU plant: the path-following closed loop (diagrams/path_following.py, default
scenario 6.2-linear, 1 kHz) with the exported SnakeModel FMU in place of the native plant, against
the native plant; and the FMI overhead per step of the plant alone.

Target: the closed loop with the FMU plant costs at most 1.5x the native one. The runs are
interleaved (native, FMU, native, ...) so that the load of other work on the machine hits both
alike; min and median of the wall times of ``Simulation.run`` (building, FMU instantiation and
initialisation excluded). The recorded results of all runs are checked to be bit for bit equal.

Second: the master's and ``FmuBlock``'s overhead per communication step on a one-state
co-simulation FMU (the C test model ``lag``, FMI 2.0), against the floor a user would write by
hand: a plain Python loop of fmpy's ``doStep`` and ``getReal`` on the same FMU. Target: at most
1.5x. Interleaved, min of the repeats.

Third: the cost of isolation, the same lag FMU hosted in a child process
(``FmuBlock(..., isolate=True)``) against in process, per step.

Run: .venv/bin/python benchmarks/bench_fmu.py [--t-end T] [--repeats N] [--only-lag]   (numbers for docs/fmu.md;
COSIM_BENCH_BUDGET=tiny: one repetition of each, a hundredth of the steps, closed loops of 0.02 s;
benchmarks/budget.py)
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim import Diagram, Simulation
from cosim.runs.diagram_file import load_study
from cosim.fmi import FmuBlock, swap_block
from cosim.fmi.export import export_fmu
from cosim.testing import first_difference
from components.snake_model import SnakeModel

from budget import pick  # benchmarks/budget.py

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
SCENARIO = "6.2-linear"
LAG_STEPS, ISOLATED_STEPS, PLANT_STEPS = pick(full=(20000, 5000, 2000), tiny=(200, 100, 50))
"""Communication steps timed: of the lag FMU (in process, isolated) and of the plant alone."""


def closed_loop_run(study, fmu: Path | None, t_end: float):
    """Wall time [s] of ``Simulation.run`` of the scenario (plant swapped for ``fmu`` unless None,
    copying what the study's ``swap_parameters`` names, as ``cosim run --plant`` does), and the result."""
    diagram = study.build_diagram(study.scenarios.parameters(SCENARIO))
    if fmu is not None:
        swap_block(diagram, "plant", fmu, copy_parameters=study.swaps()["plant"])
    options = study.simulation_defaults()
    options.pop("t_end", None)
    sim = Simulation(diagram, **options)
    try:
        start = time.perf_counter()
        result = sim.run(t_end)
        return time.perf_counter() - start, result
    finally:
        sim.terminate()


def plant_alone_us(block, steps: int = PLANT_STEPS, h: float = 1e-3) -> float:
    """Microseconds per master step (compute_outputs + do_step) of the plant alone, with inputs that
    change at every step (so no input transfer is skipped)."""
    block.initialize(0.0)
    rng = np.random.default_rng(0)
    inputs = [{"u": rng.uniform(-1, 1, 7), "tau": rng.uniform(-1, 1, 8)} for _ in range(steps)]
    start = time.perf_counter()
    for k, u in enumerate(inputs):
        block.compute_outputs(k * h, u)
        block.do_step(k * h, h, u)
    return (time.perf_counter() - start) / steps * 1e6


def lag_master_us(path: Path, steps: int, h: float = 1e-3) -> float:
    """Microseconds per communication step of ``Simulation.run`` on a diagram of the one FMU."""
    diagram = Diagram("lag")
    diagram.add(FmuBlock("lag", path))
    sim = Simulation(diagram, step=h)
    try:
        start = time.perf_counter()
        sim.run(steps * h)
        return (time.perf_counter() - start) / steps * 1e6
    finally:
        sim.terminate()


def lag_plain_us(path: Path, steps: int, h: float = 1e-3) -> float:
    """Microseconds per step of a plain loop of fmpy's doStep and getReal on the same FMU."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    folder = extract(str(path))
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="lag"
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = [v.valueReference for v in md.modelVariables if v.name == "y"]
    try:
        start = time.perf_counter()
        for k in range(steps):
            fmu.doStep(k * h, h)
            fmu.getReal(vr)
        return (time.perf_counter() - start) / steps * 1e6
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


def lag_libcosim_us(path: Path, steps: int, h: float = 1e-3) -> float | None:
    """Microseconds per step of DNV's libcosim (libcosimpy, fixed-step algorithm) on the same FMU,
    or None when libcosimpy is not installed."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return None
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory() as folder:
        shutil.copy(path, Path(folder) / "lag.fmu")
        (Path(folder) / "OspSystemStructure.xml").write_text(
            '<?xml version="1.0" encoding="utf-8"?><OspSystemStructure '
            'xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
            f"<StartTime>0.0</StartTime><BaseStepSize>{h!r}</BaseStepSize><Algorithm>fixedStep</Algorithm>"
            '<Simulators><Simulator name="lag" source="lag.fmu"/></Simulators><Connections/></OspSystemStructure>'
        )
        execution = CosimExecution.from_osp_config_file(folder)
        start = time.perf_counter()
        execution.simulate_until(round(steps * h * 1e9))
        return (time.perf_counter() - start) / steps * 1e6


def bench_lag(repeats: int, steps: int = LAG_STEPS) -> None:
    from fmus.testmodels import build_fmu

    with tempfile.TemporaryDirectory() as folder:
        path = build_fmu("lag", "2.0", "cs", folder)
        lag_master_us(path, 200), lag_plain_us(path, 200)  # warm up
        ours, plain = [], []
        for _ in range(repeats):
            ours.append(lag_master_us(path, steps))
            plain.append(lag_plain_us(path, steps))
    print(f"one-state CS FMU (C lag, FMI 2.0), {steps} steps, min of {repeats} interleaved runs:")
    print(
        f"  Simulation + FmuBlock {min(ours):.2f} us a step (median {statistics.median(ours):.2f}); "
        f"plain fmpy doStep + getReal loop {min(plain):.2f} us (median {statistics.median(plain):.2f})"
    )
    print(
        f"  ratio {min(ours) / min(plain):.2f}x (min/min), "
        f"{statistics.median(ours) / statistics.median(plain):.2f}x (median/median); target <= 1.5x"
    )
    with tempfile.TemporaryDirectory() as folder:
        libcosim = lag_libcosim_us(build_fmu("lag", "2.0", "cs", folder), steps)
    if libcosim is not None:
        print(f"  DNV libcosim (libcosimpy, fixedStep, its worker threads) on the same FMU: {libcosim:.2f} us a step")


def bench_isolation(repeats: int, steps: int = ISOLATED_STEPS) -> None:
    """Cost of ``FmuBlock(..., isolate=True)`` (the FMU in a child process, one round trip over a
    socket per step) against the same FMU in process: ``Simulation.run`` of the one C lag FMU (no
    feedthrough, so its outputs come back with each doStep), microseconds per step."""
    from fmus.testmodels import build_fmu

    with tempfile.TemporaryDirectory() as folder:
        path = build_fmu("lag", "2.0", "cs", folder)
        costs: dict[bool, list[float]] = {False: [], True: []}
        for isolate in (False, True):  # warm up; the child's start (about 1 s) is not timed
            lag_run_us(path, 200, isolate)
        for _ in range(repeats):
            for isolate in (False, True):
                costs[isolate].append(lag_run_us(path, steps, isolate))
    best = {isolate: min(values) for isolate, values in costs.items()}
    print(f"isolated FMU (C lag, FMI 2.0, host in a child process), {steps} steps, min of {repeats} interleaved runs:")
    print(
        f"  in process {best[False]:.1f} us a step (median {statistics.median(costs[False]):.1f}); isolated "
        f"{best[True]:.1f} us (median {statistics.median(costs[True]):.1f}); isolation costs "
        f"{best[True] - best[False]:.1f} us per step"
    )


def lag_run_us(path: Path, steps: int, isolate: bool, h: float = 1e-3) -> float:
    """Microseconds per step of ``Simulation.run`` on a diagram of the one FMU (started beforehand)."""
    diagram = Diagram("lag")
    diagram.add(FmuBlock("lag", path, isolate=isolate))
    sim = Simulation(diagram, step=h)
    try:
        sim.run(h)
        start = time.perf_counter()
        sim.run((steps + 1) * h)
        return (time.perf_counter() - start) / steps * 1e6
    finally:
        sim.terminate()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--t-end", type=float, default=pick(full=3.0, tiny=0.02), help="simulated time of each closed-loop run [s]"
    )
    parser.add_argument("--repeats", type=int, default=pick(full=5, tiny=1), help="runs of each kind (interleaved)")
    parser.add_argument("--only-lag", action="store_true", help="only the one-state FMU overhead")
    args = parser.parse_args()
    bench_lag(args.repeats)
    bench_isolation(args.repeats)
    if args.only_lag:
        return
    study = load_study(DIAGRAM)
    with tempfile.TemporaryDirectory() as folder:
        fmu = export_fmu("components.snake_model:SnakeModel", Path(folder) / "SnakeModel.fmu")
        closed_loop_run(study, None, 0.05)  # compile and warm up both
        closed_loop_run(study, fmu, 0.05)
        times: dict[str, list[float]] = {"native": [], "fmu": []}
        reference = None
        for _ in range(args.repeats):
            for kind, path in (("native", None), ("fmu", fmu)):
                wall, result = closed_loop_run(study, path, args.t_end)
                times[kind].append(wall)
                reference = reference or result
                difference = first_difference(result, reference)
                if difference:
                    raise SystemExit(f"the {kind} run differs from the first run: {difference}")
        print(
            f"path-following {SCENARIO}, {args.t_end:g} s at 1 kHz, {args.repeats} interleaved runs each "
            f"(results bit for bit equal)"
        )
        for kind, walls in times.items():
            print(
                f"  {kind:>6} plant: min {min(walls):.3f} s, median {statistics.median(walls):.3f} s "
                f"({args.t_end / min(walls):.1f}x real time at best)"
            )
        ratio_min = min(times["fmu"]) / min(times["native"])
        ratio_median = statistics.median(times["fmu"]) / statistics.median(times["native"])
        print(f"  ratio FMU / native: {ratio_min:.2f}x (min/min), {ratio_median:.2f}x (median/median); target <= 1.5x")

        native, swapped = SnakeModel("plant"), FmuBlock("plant", fmu)
        try:
            costs = {"native": [], "fmu": []}
            for _ in range(args.repeats):
                costs["native"].append(plant_alone_us(native))
                costs["fmu"].append(plant_alone_us(swapped))
        finally:
            swapped.terminate()
        best = {kind: min(values) for kind, values in costs.items()}
        print(
            f"plant alone, compute_outputs + do_step (min of {args.repeats} x {PLANT_STEPS} steps): native "
            f"{best['native']:.1f} us, FMU {best['fmu']:.1f} us, FMI overhead {best['fmu'] - best['native']:.1f} us "
            f"per step"
        )


if __name__ == "__main__":
    main()
