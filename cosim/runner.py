"""Run a diagram file: build it with parameters, simulate, and write results, figures and a summary.

Output folder layout (``out``):

* ``result.npz``, ``result.csv`` -- every recorded signal (see ``cosim.result``);
* ``summary.json`` -- ``t_end``, ``wall_time_s``, ``real_time_factor``, the scenario and parameters,
  plus whatever the diagram file's ``report`` returns;
* figures -- those of the file's ``report(result, out, params)``, or ``signals.png`` without one.

A run that fails part way still writes what it computed (``result.*`` and a summary with the
error) before the error is raised.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

from cosim.diagram_file import (build_diagram, load_diagram_file, scenario_parameters,
                                simulation_defaults)
from cosim.errors import CosimError, SimulationError
from cosim.result import Result


def run_file(path: str | Path, *, scenario: str | None = None, overrides: dict[str, Any] | None = None,
             t_end: float | None = None, step: float | None = None, out: str | Path | None = None,
             progress: Callable[[float, float], None] | None = None) -> tuple[Result, dict[str, Any]]:
    """Simulate the diagram file ``path``; returns the result and the summary (also written to ``out``)."""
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
    summary: dict[str, Any] = {"diagram": str(path), "scenario": scenario, "params": params,
                               "step": options["step"], "t_end": t_end}
    start = time.perf_counter()
    try:
        result = Simulation(diagram, **options).run(t_end, progress=progress)
    except SimulationError as exc:
        summary.update(wall_time_s=time.perf_counter() - start, error=str(exc))
        if out is not None and exc.result is not None:
            write_outputs(exc.result, summary, Path(out))
        raise
    wall = time.perf_counter() - start
    summary.update(wall_time_s=wall, real_time_factor=t_end / wall if wall > 0 else float("inf"))
    if out is not None:
        out = Path(out)
        write_outputs(result, summary, out)
        report = getattr(module, "report", None)
        if report is not None:
            summary.update(report(result, out, params) or {})
        else:
            _default_figure(result, out / "signals.png")
        _write_summary(summary, out)
    return result, summary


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
