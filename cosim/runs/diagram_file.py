"""Diagram files: Python files that the CLI runs.

A diagram file defines ``STUDY = cosim.runs.study.Study(build=..., ...)``: the diagram's ``build(**params)
-> cosim.Diagram`` (its keyword arguments with defaults are the parameters), the run defaults, the
scenarios (``cosim.runs.scenarios``), metrics, report, comparison and FMU swaps; see ``cosim.runs.study``.
A file of the older contract (module attributes ``build``, ``SIMULATION``, ``load_scenario``,
``list_scenarios``, ``report``, ``compare``, ``SWAP_PARAMETERS``) is read as the same ``Study``.

``load_study(path)`` gives the ``Study`` of a file (a system file, ``.ssp``, ``.ssd`` or
``OspSystemStructure.xml``, too: ``cosim.ssp.read``; an FMU, ``.fmu``: ``cosim.fmi.single``);
``load_diagram_file(path)`` the module.
While the file is imported its folder is first on ``sys.path``, so it can import modules beside it
(as ``python FILE.py`` could). The helpers below take a ``Study`` or a diagram file's module.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from cosim.errors import CosimError, brief, one_line
from cosim.runs.study import Study, as_study

__all__ = [
    "build_diagram",
    "build_parameters",
    "load_diagram_file",
    "load_study",
    "parse_assignments",
    "parse_value",
    "scenario_parameters",
    "simulation_defaults",
    "system_file_module",
    "fmu_file_module",
]


def load_diagram_file(path: str | Path) -> ModuleType:
    """Import the diagram file at ``path`` as a module; it must define ``build``. A system file
    (``.ssp``, ``.ssd``, ``OspSystemStructure.xml``) comes as one too (``cosim.ssp.read``)."""
    path = Path(path)
    if path.suffix.lower() == ".fmu":
        return fmu_file_module(path)
    if path.suffix.lower() != ".py":  # a Python file is no system file: no need to import the SSP reader
        from cosim.ssp.read import is_system_file

        if is_system_file(path):
            return system_file_module(path)
    if not path.is_file():
        raise CosimError(f"diagram file '{path}' does not exist")
    name = f"cosim_diagram_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise CosimError(f"'{path}' is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # lets worker processes and pickling find it
    folder = str(path.resolve().parent)
    sys.path.insert(0, folder)  # modules beside the file
    try:
        spec.loader.exec_module(module)
    except CosimError:
        raise
    except Exception as exc:
        raise CosimError(f"importing diagram file '{path}' failed: {type(exc).__name__}: {one_line(exc)}") from exc
    finally:
        try:
            sys.path.remove(folder)
        except ValueError:  # the file took it off itself
            pass
    Study.from_module(module)  # it defines STUDY or build
    return module


def system_file_module(path: str | Path) -> ModuleType:
    """A system file (``cosim.ssp.read``) in the shape of a diagram file: its ``STUDY``
    (``cosim.runs.system_study``) builds the diagram with "component.parameter" overrides and holds
    the file's run defaults and its sidecar's metrics; so ``cosim run``, ``cosim graph`` and ``cosim
    sweep`` take system files as they take diagram files. ``build`` and ``SIMULATION`` are the
    study's, for code that reads them off the module. Here and not in ``cosim.ssp``, which
    converts system files <-> ``Diagram`` and knows no ``Study``."""
    from cosim.runs.system_study import system_study

    path = Path(path).resolve()
    module = ModuleType("cosim_system_" + re.sub(r"\W", "_", path.stem))
    module.__file__ = str(path)
    module.STUDY = system_study(path)
    module.build, module.SIMULATION = module.STUDY.build, module.STUDY.simulation
    return module


def fmu_file_module(path: str | Path) -> ModuleType:
    """An FMU in the shape of a diagram file: its ``STUDY`` builds the FMU alone
    (``cosim.fmi.single``; ``--input`` feeds it as any run's inputs), with the FMU's default
    experiment as its run defaults; so ``cosim run X.fmu`` runs it as ``fmpy simulate`` does and
    writes the outputs of any run."""
    from cosim.fmi.errors import FmuError
    from cosim.fmi.inspect import default_experiment, read
    from cosim.fmi.single import fmu_diagram

    path = Path(path).resolve()
    try:
        simulation = default_experiment(read(path))
    except FmuError as exc:
        raise CosimError(str(exc)) from exc
    module = ModuleType("cosim_fmu_" + re.sub(r"\W", "_", path.stem))
    module.__file__ = str(path)

    def build(**overrides: Any):
        return fmu_diagram(path, overrides)

    module.STUDY = Study(build=build, simulation=simulation, worker_preload=("cosim.fmi.single",), source=str(path))
    module.build, module.SIMULATION = module.STUDY.build, module.STUDY.simulation
    return module


def parse_value(text: str) -> Any:
    """A --set value: a Python literal (1, 2.5, True, [1, 2], 'x'), true/false, or else the text itself."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        lowered = text.strip().lower()
        if lowered in ("true", "false"):
            return lowered == "true"
        return text


def parse_assignments(pairs: list[str] | None, flag: str = "--set") -> dict[str, Any]:
    """``["k=2", "name=fast"]`` -> ``{"k": 2, "name": "fast"}``; a pair without '=' is an error
    naming ``flag``."""
    params: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise CosimError(f"{flag} expects name=value, got {brief(pair)}")
        params[key.strip()] = parse_value(value.strip())
    return params


def load_study(path: str | Path) -> Study:
    """The ``Study`` of the diagram (or system) file at ``path``."""
    return Study.from_module(load_diagram_file(path))


def build_parameters(diagram_file: Study | ModuleType) -> dict[str, Any]:
    """The parameters ``build`` accepts, with their defaults (``inspect.Parameter.empty`` if none)."""
    return as_study(diagram_file).parameters()


def build_diagram(diagram_file: Study | ModuleType, params: dict[str, Any]):
    """Call ``build(**params)``, first checking every name against its signature."""
    return as_study(diagram_file).build_diagram(params)


def scenario_parameters(diagram_file: Study | ModuleType, name: str | None) -> dict[str, Any]:
    """The parameters of scenario ``name`` (an empty dict when ``name`` is None)."""
    scenario = as_study(diagram_file).scenario(name)
    return {} if scenario is None else dict(scenario.params)


def simulation_defaults(diagram_file: Study | ModuleType) -> dict[str, Any]:
    """The run defaults (``SIMULATION``) of a diagram file, checked for unknown keys."""
    return as_study(diagram_file).simulation_defaults()
