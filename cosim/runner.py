"""Run a diagram file: build it with parameters, simulate, and write results, figures and a summary.

Output folder layout (``out``):

* ``result.npz``, ``result.csv`` -- every recorded signal (see ``cosim.result``);
* ``summary.json`` -- ``t_end``; ``setup_s`` [s], the wall time of initialising and of the first
  step (where compiled kernels are compiled on a fresh machine); ``wall_time_s`` [s], that of the
  rest of the run, and ``real_time_factor``, the simulated time of the rest over it; the scenario
  and parameters, plus whatever the diagram file's ``report`` returns;
* figures -- those of the file's ``report(result, out, params, scenario)``, or ``signals.png``
  without one.

A run that fails part way still writes what it computed (``result.*`` and a summary with the
error) before the error is raised.

Block swaps (``swaps={"plant": "SnakeModel.fmu"}``, ``cosim run --swap plant=SnakeModel.fmu`` or
``--plant SnakeModel.fmu``) replace blocks of the built diagram by ``cosim.fmi.FmuBlock``s of the
same name through ``cosim.fmi.swap_block``, before anything is simulated. The diagram file's
optional ``SWAP_PARAMETERS`` (block name -> parameter names, e.g. the scenario's initial state)
says which parameters of the native block are passed on to the FMU; every other parameter is the
FMU's own (an FMU exported with ``--set variant=heavy`` stays heavy under any scenario).

``isolate_fmus=True`` (``--isolate-fmus``; or ``COSIM_ISOLATE_FMUS=1`` in the environment, which is
how ``cosim sweep`` reaches its workers) hosts each swapped-in FMU in a child process
(``FmuBlock(..., isolate=True)``): a crash in the FMU is an error with the partial result written.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Mapping

from cosim.diagram_file import (build_diagram, load_diagram_file, scenario_parameters,
                                simulation_defaults)
from cosim.errors import CosimError, SimulationError
from cosim.result import Result

ISOLATE_ENV = "COSIM_ISOLATE_FMUS"
"""``COSIM_ISOLATE_FMUS=1`` in the environment: swapped-in FMUs are isolated (as ``isolate_fmus=True``)."""


def run_file(path: str | Path, *, scenario: str | None = None, overrides: dict[str, Any] | None = None,
             t_end: float | None = None, step: float | None = None, out: str | Path | None = None,
             progress: Callable[[float, float], None] | None = None,
             swaps: Mapping[str, str | Path] | None = None,
             isolate_fmus: bool = False) -> tuple[Result, dict[str, Any]]:
    """Simulate the diagram file ``path``; returns the result and the summary (also written to ``out``).

    ``swaps`` maps block names to FMU files that replace those blocks (see the module docstring).
    """
    from cosim.master import Simulation

    module = load_diagram_file(path)
    params = scenario_parameters(module, scenario)
    params.update(overrides or {})
    options = simulation_defaults(module)
    t_end = float(t_end if t_end is not None else options.pop("t_end", None) or 0.0)
    options.pop("t_end", None)
    if step is not None:
        options["step"] = step
    if t_end <= 0:
        raise CosimError(f"no run length: pass --t-end or set SIMULATION['t_end'] in '{path}'")
    if "step" not in options:
        raise CosimError(f"no step: pass --step or set SIMULATION['step'] in '{path}'")
    diagram = build_diagram(module, params)
    swapped = swap_blocks(diagram, module, swaps or {}, isolate=isolate_fmus)
    summary: dict[str, Any] = {"diagram": str(path), "scenario": scenario, "params": params,
                               "step": options["step"], "t_end": t_end}
    if swapped:
        summary["swaps"] = {name: str(block.path) for name, block in swapped.items()}
    start = time.perf_counter()
    warm = start
    simulation = None
    try:
        simulation = Simulation(diagram, **options)
        simulation.run(min(simulation.t0 + simulation.step, t_end))  # compiles the blocks' kernels
        warm = time.perf_counter()
        result = simulation.run(t_end, progress=progress)
    except SimulationError as exc:
        summary.update(setup_s=warm - start, wall_time_s=time.perf_counter() - warm, error=str(exc))
        if out is not None and exc.result is not None:
            write_outputs(exc.result, summary, Path(out))
        raise
    finally:  # let every block release what it holds (FMU instances and their folders)
        if simulation is not None:
            simulation.terminate()
        else:
            for block in swapped.values():
                block.terminate()
    wall = time.perf_counter() - warm
    stepped = t_end - simulation.step
    summary.update(setup_s=warm - start, wall_time_s=wall,
                   real_time_factor=stepped / wall if wall > 0 else float("inf"))
    if out is not None:
        out = Path(out)
        write_outputs(result, summary, out)
        report = getattr(module, "report", None)
        if report is not None:
            summary.update(report(result, out, params, scenario) or {})
        else:
            _default_figure(result, out / "signals.png")
        _write_summary(summary, out)
    return result, summary


def swap_parameters(module: ModuleType) -> dict[str, tuple[str, ...]]:
    """The diagram file's ``SWAP_PARAMETERS`` (block name -> parameter names), checked."""
    declared = getattr(module, "SWAP_PARAMETERS", {}) or {}
    if not isinstance(declared, Mapping) or not all(
            isinstance(names, (list, tuple)) and all(isinstance(n, str) for n in names) for names in declared.values()):
        raise CosimError(f"SWAP_PARAMETERS of '{module.__file__}' must map block names to lists of parameter "
                         f"names, got {declared!r}")
    return {block: tuple(names) for block, names in declared.items()}


def swap_blocks(diagram, module: ModuleType, swaps: Mapping[str, str | Path],
                isolate: bool = False) -> dict[str, Any]:
    """Replace each block named in ``swaps`` by an ``FmuBlock`` of its FMU file (``swap_block``),
    copying the parameters the file's ``SWAP_PARAMETERS`` names; returns the new blocks by name.

    Every block and parameter name is checked before any FMU is opened; when one swap fails, the FMUs opened before it
    are terminated and the error (naming block, port and file) is raised. ``isolate`` (or
    ``COSIM_ISOLATE_FMUS=1``) hosts each FMU in a child process.
    """
    if not swaps:
        return {}
    from cosim.fmi import swap_block

    unknown = [name for name in swaps if name not in diagram.blocks]
    if unknown:
        raise CosimError(f"--swap: diagram '{diagram.name}' of '{module.__file__}' has no block(s) "
                         f"{', '.join(unknown)}; its blocks: {', '.join(diagram.blocks)}")
    copied = swap_parameters(module)
    missing = [f"'{name}.{key}'" for name in swaps for key in copied.get(name, ())
               if key not in diagram.blocks[name].parameters]
    if missing:
        raise CosimError(f"SWAP_PARAMETERS of '{module.__file__}' names parameters the native blocks do not "
                         f"have: {', '.join(missing)}")
    isolated = isolate or os.environ.get(ISOLATE_ENV) == "1"
    options = {"isolate": True} if isolated else {}
    swapped: dict[str, Any] = {}
    try:
        for name, fmu in swaps.items():
            swapped[name] = swap_block(diagram, name, fmu, copy_parameters=copied.get(name, ()), **options)
    except BaseException:
        for block in swapped.values():
            block.terminate()
        raise
    return swapped


def write_outputs(result: Result, summary: dict[str, Any], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "result.npz")
    result.save(out / "result.csv")
    _write_summary(summary, out)


def _write_summary(summary: dict[str, Any], out: Path) -> None:
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def _default_figure(result: Result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = result.plot()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
