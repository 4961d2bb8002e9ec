"""Cost of the FMU plant: the path-following closed loop (diagrams/path_following.py, default
scenario 6.2-linear, 1 kHz) with the exported SnakeModel FMU in place of the native plant, against
the native plant; and the FMI overhead per step of the plant alone.

Target: the closed loop with the FMU plant costs at most 1.5x the native one. The runs are
interleaved (native, FMU, native, ...) so that the load of other work on the machine hits both
alike; min and median of the wall times of ``Simulation.run`` (building, FMU instantiation and
initialisation excluded). The recorded results of all runs are checked to be bit for bit equal.

Second: the overhead per FMU step on one-state co-simulation FMUs (the C test model ``lag``, FMI
2.0, whose own step is a few arithmetic operations), one alone and a chain of 10: ``Simulation`` +
``FmuBlock`` as members of the compiled group (``cosim.fmi.native_member``, the default), in the
compiled step group (``cosim.fmi.step_group``) and on the Python path, a plain
Python loop of fmpy's ``getReal``, ``setReal`` and ``doStep``, and DNV's libcosim (libcosimpy) on
the same FMUs. Targets (issue 26): the compiled path at most half the fmpy loop, and below
libcosim; moonshot within 2x of NTNU ecos's 0.26 us (quoted, not measured). Interleaved, min of
the repeats; the member and step-group runs are checked to be bit for bit those of the Python path.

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
from typing import Any

import numpy as np

from cosim import Diagram, Simulation
from cosim.runs.diagram_file import load_study
from cosim.fmi import FmuBlock, swap_block
from cosim.fmi.export import export_fmu
from cosim.testing import first_difference
from components.snake_model import SnakeModel

from budget import pick, verdict  # benchmarks/budget.py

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


CHAIN = 10
"""FMUs in the chain of the per-step comparison (lag0.y -> lag1.u -> ...), besides one FMU alone."""


def lag_diagram(path: Path, n: int) -> Diagram:
    """``n`` lag FMUs in a chain, lag0's input held at 1."""
    diagram = Diagram("lags")
    for i in range(n):
        diagram.add(FmuBlock(f"lag{i}", path))
    diagram.blocks["lag0"].set_input_default("u", [1.0])
    for i in range(1, n):
        diagram.connect(f"lag{i - 1}.y", f"lag{i}.u")
    return diagram


PATHS = ("member", "step group", "python")
"""How our runs step the FMUs: members of the compiled group (``cosim.fmi.native_member``), in a
step group (``cosim.fmi.step_group``), or through their blocks' Python calls."""


def take_path(blocks, path: str) -> None:
    """Make these FmuBlock instances take ``path`` (one of ``PATHS``)."""
    for block in blocks:
        if path != "member":
            block.native_member = lambda: None  # this instance stays out of the compiled group
        if path == "python":
            block.step_group = lambda: None


def on_path(sim: Simulation, path: str) -> bool:
    """Whether ``sim``'s master steps its FMUs as ``path`` says."""
    fmus = {name for name, block in sim.diagram.blocks.items() if isinstance(block, FmuBlock)}
    members = set() if sim.master.fast is None else set(sim.master.fast.group.members)
    return (fmus <= members, bool(sim.master.step_groups)) == (path == "member", path == "step group")


def lag_master_us(path: Path, n: int, steps: int, kind: str, h: float = 1e-3) -> tuple[float, Any]:
    """Microseconds per FMU step of ``Simulation.run`` on a chain of ``n`` lag FMUs, recording every
    output, the FMUs on path ``kind`` (``PATHS``); and the result."""
    diagram = lag_diagram(path, n)
    take_path(diagram.blocks.values(), kind)
    sim = Simulation(diagram, step=h)
    try:
        assert on_path(sim, kind), kind
        start = time.perf_counter()
        result = sim.run(steps * h)
        return (time.perf_counter() - start) / steps / n * 1e6, result
    finally:
        sim.terminate()


def lag_group_us(path: Path, n: int, steps: int, h: float = 1e-3) -> float:
    """Microseconds per FMU step of the step group's own two calls per point (``do_step``, then
    ``run``: the kernels, the staging and the publishing of the outputs) in a plain loop, without
    the rest of ``Simulation``'s step (recording, the finiteness check, the run loop)."""
    diagram = lag_diagram(path, n)
    take_path(diagram.blocks.values(), "step group")
    sim = Simulation(diagram, step=h)
    try:
        (group,) = sim.master.step_groups
        start = time.perf_counter()
        for k in range(steps):
            group.do_step(k * h, h)
            group.run((k + 1) * h, k + 1)
        return (time.perf_counter() - start) / steps / n * 1e6
    finally:
        sim.terminate()


def lag_plain_us(path: Path, n: int, steps: int, h: float = 1e-3) -> float:
    """Microseconds per FMU step of a plain loop over fmpy's FMU2Slave objects of a chain of ``n``
    lag FMUs: per step and FMU getReal of its output, setReal of it into the next one's input
    (Jacobi: all outputs first), doStep."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    reference = {v.name: v.valueReference for v in md.modelVariables}
    y, u = [reference["y"]], [reference["u"]]
    folders, fmus = [], []
    try:
        for i in range(n):
            folders.append(extract(str(path)))
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=folders[-1],
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"lag{i}",
            )
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmus.append(fmu)
        fmus[0].setReal(u, [1.0])
        start = time.perf_counter()
        for k in range(steps):
            outputs = [fmu.getReal(y) for fmu in fmus]
            for fmu, value in zip(fmus[1:], outputs):
                fmu.setReal(u, value)
            for fmu in fmus:
                fmu.doStep(k * h, h)
        return (time.perf_counter() - start) / steps / n * 1e6
    finally:
        for fmu in fmus:
            fmu.terminate()
            fmu.freeInstance()
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)


def write_lag_chain_osp(folder: Path, path: Path, n: int, h: float) -> Path:
    """An OSP system of ``n`` lag FMUs in a chain (lag{i-1}.y -> lag{i}.u) in ``folder``: its
    OspSystemStructure.xml, which libcosim and ``cosim.ssp.read.read_system`` both read."""
    shutil.copy(path, folder / "lag.fmu")
    simulators = "".join(f'<Simulator name="lag{i}" source="lag.fmu"/>' for i in range(n))
    connections = "".join(
        f'<VariableConnection><Variable simulator="lag{i - 1}" name="y"/><Variable simulator="lag{i}" name="u"/>'
        "</VariableConnection>"
        for i in range(1, n)
    )
    structure = folder / "OspSystemStructure.xml"
    structure.write_text(
        '<?xml version="1.0" encoding="utf-8"?><OspSystemStructure '
        'xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
        f"<StartTime>0.0</StartTime><BaseStepSize>{h!r}</BaseStepSize><Algorithm>fixedStep</Algorithm>"
        f"<Simulators>{simulators}</Simulators><Connections>{connections}</Connections></OspSystemStructure>"
    )
    return structure


def libcosim_execution(folder: Path) -> Any:
    """libcosim's execution of the OSP system in ``folder``, or None without libcosimpy."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return None
    log_output_level(CosimLogLevel.ERROR)
    return CosimExecution.from_osp_config_file(str(folder))


def lag_libcosim_us(path: Path, n: int, steps: int, h: float = 1e-3) -> float | None:
    """Microseconds per FMU step of DNV's libcosim (libcosimpy, fixed-step algorithm, its worker
    threads) on the same chain of ``n`` lag FMUs, or None when libcosimpy is not installed."""
    with tempfile.TemporaryDirectory() as folder:
        execution = libcosim_execution(write_lag_chain_osp(Path(folder), path, n, h).parent)
        if execution is None:
            return None
        execution.simulate_until(round(10 * h * 1e9))  # the first steps start its threads: not timed
        start = time.perf_counter()
        execution.simulate_until(round((steps + 10) * h * 1e9))
        return (time.perf_counter() - start) / steps / n * 1e6


def bench_system(folder: Path, t_end: float, repeats: int) -> None:
    """Wall time of a whole OSP system (``folder``/OspSystemStructure.xml, e.g. DNV's dp-ship) over
    ``t_end`` [s]: ours (``read_system``, on each of ``PATHS``) against
    libcosim on the same file, interleaved, min of the repeats (reading and instantiating not timed)."""
    from cosim.ssp.read import read_system

    def ours(kind: str) -> float:
        system = read_system(folder / "OspSystemStructure.xml")
        take_path(system.components.values(), kind)
        options = {key: value for key, value in system.simulation.items() if key != "t_end"}
        sim = Simulation(system.diagram, **options)
        try:
            start = time.perf_counter()
            sim.run(t_end)
            return time.perf_counter() - start
        finally:
            sim.terminate()

    def theirs() -> float | None:
        execution = libcosim_execution(folder)
        if execution is None:
            return None
        start = time.perf_counter()
        execution.simulate_until(round(t_end * 1e9))
        return time.perf_counter() - start

    walls: dict[str, list[float]] = {kind: [] for kind in (*PATHS, "libcosim")}
    for _ in range(repeats):
        for kind in PATHS:
            walls[kind].append(ours(kind))
        libcosim = theirs()
        if libcosim is not None:
            walls["libcosim"].append(libcosim)
    best = {kind: min(values) for kind, values in walls.items() if values}
    print(f"OSP system {folder.name}, {t_end:g} s, wall time of the run, min of {repeats} interleaved runs:")
    print("  " + ", ".join(f"{kind} {wall:.3f} s" for kind, wall in best.items()))
    if "libcosim" in best:
        for kind in ("member", "step group"):
            print(
                f"  {kind} / libcosim {best[kind] / best['libcosim']:.2f}x, target < 1x: "
                f"{verdict(best[kind] < best['libcosim'])}"
            )


ECOS_US = 0.26
"""NTNU's ecos on a one-state FMU, as issue 26 quotes it (not measured here): the moonshot is 2x that."""


def bench_lag(repeats: int, steps: int = LAG_STEPS) -> None:
    """Overhead per FMU step, one lag FMU alone and a chain of ``CHAIN``: ours on each of ``PATHS``
    (members, step group, Python path), a plain fmpy loop, libcosim; interleaved, min of the repeats."""
    from fmus.testmodels import build_fmu

    kinds = (*PATHS, "group calls", "fmpy", "libcosim")
    with tempfile.TemporaryDirectory() as folder:
        path = build_fmu("lag", "2.0", "cs", folder)
        for n in (1, CHAIN):
            for kind in PATHS:
                lag_master_us(path, n, 200, kind)
            lag_plain_us(path, n, 200)
            costs: dict[str, list[float]] = {kind: [] for kind in kinds}
            for _ in range(repeats):
                results = {}
                for kind in PATHS:
                    cost, results[kind] = lag_master_us(path, n, steps, kind)
                    costs[kind].append(cost)
                for kind in PATHS[:2]:
                    difference = first_difference(results[kind], results["python"])
                    if difference:
                        raise SystemExit(f"the {kind} path differs from the Python path: {difference}")
                costs["group calls"].append(lag_group_us(path, n, steps))
                costs["fmpy"].append(lag_plain_us(path, n, steps))
                libcosim = lag_libcosim_us(path, n, steps)
                if libcosim is not None:
                    costs["libcosim"].append(libcosim)
            report_lag(n, steps, repeats, {kind: values for kind, values in costs.items() if values})


def report_lag(n: int, steps: int, repeats: int, costs: dict[str, list[float]]) -> None:
    best = {kind: min(values) for kind, values in costs.items()}
    what = "one FMU" if n == 1 else f"a chain of {n} FMUs (each output into the next one's input)"
    print(f"C lag FMU (FMI 2.0, CS), {what}, {steps} steps, us per FMU step, min of {repeats} interleaved runs:")
    names = {
        "member": "Simulation + FmuBlock, member of the compiled group",
        "step group": "Simulation + FmuBlock, compiled step group",
        "group calls": "  of which the step group's calls alone",
        "python": "Simulation + FmuBlock, Python path",
        "fmpy": "plain fmpy loop (getReal, doStep; setReal in a chain)",
        "libcosim": "DNV libcosim (libcosimpy, fixedStep)",
    }
    for kind, values in costs.items():
        print(f"  {names[kind]:<52} {best[kind]:6.2f} us (median {statistics.median(values):.2f})")
    for kind in ("member", "step group"):
        ours = best[kind]
        print(
            f"  {kind}: / Python path {ours / best['python']:.2f}x; / fmpy loop {ours / best['fmpy']:.2f}x, "
            f"target <= 0.5x: {verdict(ours <= 0.5 * best['fmpy'])}"
            + (
                f"; / libcosim {ours / best['libcosim']:.2f}x, target < 1x: {verdict(ours < best['libcosim'])}"
                if "libcosim" in best
                else ""
            )
            + f"; moonshot, within 2x of ecos's {ECOS_US} us (quoted): {ours / ECOS_US:.1f}x, "
            f"{verdict(ours <= 2 * ECOS_US)}"
        )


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
    parser.add_argument(
        "--osp",
        type=Path,
        help="a folder with an OspSystemStructure.xml (e.g. DNV's dp-ship, not shipped here) to time "
        "against libcosim; default: a chain of 10 lag FMUs written as one",
    )
    parser.add_argument(
        "--system-t-end", type=float, default=pick(full=20.0, tiny=0.05), help="simulated time of the OSP system [s]"
    )
    args = parser.parse_args()
    bench_lag(args.repeats)
    if args.osp is not None:
        bench_system(args.osp, args.system_t_end, args.repeats)
    else:
        from fmus.testmodels import build_fmu

        with tempfile.TemporaryDirectory() as folder:
            lag = build_fmu("lag", "2.0", "cs", folder)
            system = Path(folder) / "lag_chain"
            system.mkdir()
            bench_system(write_lag_chain_osp(system, lag, CHAIN, 1e-3).parent, args.system_t_end, args.repeats)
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
