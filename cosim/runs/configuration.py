"""The configuration of one run: what it was built from, as summary.json records it and ``--resume``
(``cosim run --resume``, ``cosim sweep --resume``) compares it.

``config`` holds the diagram file's path and SHA-256, the scenario and its parameters with the
overrides applied, the end time, the simulation options (the file's ``SIMULATION`` with the step,
and ``record`` from ``--record`` when given), the loop solver's settings, the swapped FMUs with their
SHA-256, FMU isolation, extra plots and the result file formats; and, only when a run has them
(so that the configs of runs without them stay as they were), ``input`` (the input file's path
and SHA-256), ``events`` (the scenario's ``[[events]]`` and those of ``scenario_events``, whose
path and SHA-256 are ``events_file``), ``starts`` (start values of inputs, the scenario's with
``--start`` over them) and, for a system file with a sidecar (``cosim.runs.system_study``),
``sidecar_sha256``, since its metrics are the run's.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Mapping

from cosim.core.clock import whole_steps
from cosim.errors import CosimError
from cosim.files import json_default
from cosim.runs.diagram_file import load_study
from cosim.runs.events import read_libcosim_events
from cosim.runs.options import RunOptions, seconds
from cosim.runs.scenarios import Scenario
from cosim.runs.study import Study, as_study
from cosim.runs.system_study import sidecar_path


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def loop_solver_settings(loop_solver) -> dict[str, Any] | None:
    if loop_solver is None:
        return None
    return {
        "tol": loop_solver.tol,
        "max_iter": loop_solver.max_iter,
        "relaxation": loop_solver.relaxation,
        "method": loop_solver.method,
    }


def comparable(config: Mapping[str, Any]) -> Any:
    """``config`` as it reads back from summary.json, for comparing a stored one with a new one."""
    return json.loads(json.dumps(config, default=json_default))


def run_config(
    path: str | Path, options: RunOptions | None = None, *, study: Study | None = None, **changes: Any
) -> tuple[Study, dict[str, Any], Scenario | None]:
    """The diagram file's ``Study`` (``study``: the file's, already loaded), the checked
    configuration of a run with ``options`` (and ``changes`` to them), and the loaded ``Scenario``
    (None without one). Every option is checked here, before any output is touched."""
    options = RunOptions.of(options, changes)
    study = as_study(study) if study is not None else load_study(path)
    loaded = study.scenario(options.scenario)
    params = dict(loaded.params) if loaded is not None else {}
    params.update(options.overrides)
    simulation = study.simulation_defaults()
    t_end = _t_end(path, options, simulation.pop("t_end", None))
    simulation["step"] = _step(path, options, simulation.get("step"))
    if options.record is not None:
        simulation["record"] = list(options.record)
    steps = whole_steps(t_end, simulation["step"], f"t_end (--t-end {t_end:g})")
    if steps < 1:
        raise CosimError(
            f"t_end = {t_end!r} s is shorter than one step ({simulation['step']!r} s): nothing to simulate"
        )
    swaps = {name: str(Path(fmu).resolve()) for name, fmu in options.swaps.items()}
    config = {
        "diagram": str(Path(path).resolve()),
        "diagram_sha256": file_sha256(path),
        "scenario": options.scenario,
        "params": params,
        "t_end": t_end,
        "options": simulation,
        "loop_solver": loop_solver_settings(options.loop_solver),
        "swaps": swaps,
        "isolate_fmus": bool(options.isolate_fmus),
        "plot": list(options.plot) if options.plot is not None else None,
        "formats": list(options.formats),
        "swaps_sha256": {  # None for a missing FMU: the FMU layer names it
            name: file_sha256(fmu) if Path(fmu).is_file() else None for name, fmu in swaps.items()
        },
    }
    config.update(_inputs_config(options, loaded, simulation))
    sidecar = sidecar_path(path)
    if Path(path).suffix.lower() in (".ssp", ".ssd", ".xml") and sidecar.is_file():
        config["sidecar_sha256"] = file_sha256(sidecar)  # its metrics are the run's
    return study, config, loaded


def _inputs_config(options: RunOptions, loaded: Scenario | None, simulation: Mapping[str, Any]) -> dict[str, Any]:
    """The input file, events and start values of a run, the keys only when there are any."""
    config: dict[str, Any] = {}
    if options.inputs is not None:
        if not options.inputs.is_file():
            raise CosimError(f"input file '{options.inputs}' (--input) does not exist")
        config["input"] = {"path": str(options.inputs.resolve()), "sha256": file_sha256(options.inputs)}
    events = list(loaded.events) if loaded is not None else []
    if options.scenario_events is not None:
        if not options.scenario_events.is_file():
            raise CosimError(f"scenario events file '{options.scenario_events}' (--scenario-events) does not exist")
        events += read_libcosim_events(options.scenario_events, float(simulation.get("t0", 0.0)), simulation["step"])
        config["events_file"] = {
            "path": str(options.scenario_events.resolve()),
            "sha256": file_sha256(options.scenario_events),
        }
    if events:
        config["events"] = [event.as_config() for event in events]
    starts = {**(loaded.starts if loaded is not None else {}), **options.starts}
    if starts:
        config["starts"] = starts
    return config


def _t_end(path, options: RunOptions, default: Any) -> float:
    if options.t_end is not None:
        return options.t_end
    if default is None:
        suffix = Path(path).suffix.lower()
        if suffix == ".xml":  # an OspSystemStructure: libcosim too takes the end time from its caller
            raise CosimError(f"no run length: pass --t-end ('{path}' is an OSP system structure, which holds none)")
        where = "the stopTime of its DefaultExperiment" if suffix in (".ssp", ".ssd") else "SIMULATION['t_end']"
        raise CosimError(f"no run length: pass --t-end or set {where} in '{path}'")
    return seconds(f"t_end in SIMULATION of '{path}'", default)


def _step(path, options: RunOptions, default: Any) -> float:
    if options.step is not None:
        return options.step
    if default is None:
        raise CosimError(f"no step: pass --step or set SIMULATION['step'] in '{path}'")
    return seconds(f"step in SIMULATION of '{path}'", default)
