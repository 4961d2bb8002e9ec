"""Diagram files: Python files that the CLI runs.

A diagram file defines

* ``build(**params) -> cosim.Diagram`` (required): keyword arguments with defaults are its parameters;
* ``SIMULATION`` (optional): a dict of defaults for the run -- ``step`` [s], ``t_end`` [s], ``t0`` [s],
  ``method``, ``record`` (list of "block.port" glob patterns), ``record_interval`` [s];
* ``load_scenario(name) -> dict`` and ``list_scenarios() -> list[str]`` (optional): named parameter sets;
* ``report(result, out_dir, params, scenario)`` (optional): writes figures and files after a run
  (``scenario`` is the scenario's name, or None); returns entries for summary.json.

While the file is imported its folder is first on ``sys.path``, so it can import modules beside it
(as ``python FILE.py`` could). A scenario name must be one of ``list_scenarios()`` when the file
defines it, so ``--scenario ../../x`` cannot reach files outside the scenarios.
"""

from __future__ import annotations

import ast
import importlib.util
import inspect
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from cosim.errors import CosimError, brief, one_line

SIMULATION_KEYS = ("step", "t_end", "t0", "method", "record", "record_interval")


def load_diagram_file(path: str | Path) -> ModuleType:
    """Import the diagram file at ``path`` as a module; it must define ``build``. A system file
    (``.ssp``, ``.ssd``, ``OspSystemStructure.xml``) comes as one too (``cosim.ssp.read``)."""
    from cosim.ssp.read import as_diagram_file, is_system_file

    path = Path(path)
    if is_system_file(path):
        return as_diagram_file(path)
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
    if not callable(getattr(module, "build", None)):
        raise CosimError(f"diagram file '{path}' defines no build(**params) function")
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


def parse_assignments(pairs: list[str] | None) -> dict[str, Any]:
    """``["k=2", "name=fast"]`` -> ``{"k": 2, "name": "fast"}``; a pair without '=' is an error."""
    params: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise CosimError(f"--set expects name=value, got {brief(pair)}")
        params[key.strip()] = parse_value(value.strip())
    return params


def build_parameters(module: ModuleType) -> dict[str, Any]:
    """The parameters ``build`` accepts, with their defaults (``inspect.Parameter.empty`` if none)."""
    sig = inspect.signature(module.build)
    return {name: p.default for name, p in sig.parameters.items()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


def accepts_any_keyword(module: ModuleType) -> bool:
    return any(p.kind == p.VAR_KEYWORD for p in inspect.signature(module.build).parameters.values())


def build_diagram(module: ModuleType, params: dict[str, Any]):
    """Call ``build(**params)``, first checking every name against its signature."""
    known = build_parameters(module)
    unknown = [k for k in params if k not in known]
    if unknown and not accepts_any_keyword(module):
        raise CosimError(f"unknown parameter(s) {', '.join(k if k.isidentifier() else brief(k) for k in unknown)} for build() of "
                         f"'{module.__file__}'; it accepts: {', '.join(known) or 'none'}")
    try:
        return module.build(**params)
    except CosimError:
        raise
    except Exception as exc:
        raise CosimError(f"build() of '{module.__file__}' failed with {brief(params)}: {type(exc).__name__}: "
                         f"{one_line(exc)}") from exc


def scenario_parameters(module: ModuleType, name: str | None) -> dict[str, Any]:
    """The parameters of scenario ``name`` (an empty dict when ``name`` is None)."""
    if name is None:
        return {}
    loader = getattr(module, "load_scenario", None)
    if loader is None:
        raise CosimError(f"diagram file '{module.__file__}' defines no scenarios (no load_scenario function)")
    lister = getattr(module, "list_scenarios", None)
    if lister is not None:
        known = list(lister())
        if name not in known:
            raise CosimError(f"unknown scenario {brief(name)} of '{module.__file__}'; known: {', '.join(known)}")
    try:
        return dict(loader(name))
    except CosimError:
        raise
    except Exception as exc:
        raise CosimError(f"load_scenario({brief(name)}) of '{module.__file__}' failed: {type(exc).__name__}: "
                         f"{one_line(exc)}") from exc


def simulation_defaults(module: ModuleType) -> dict[str, Any]:
    """The ``SIMULATION`` dict of a diagram file, checked for unknown keys."""
    defaults = dict(getattr(module, "SIMULATION", {}) or {})
    unknown = [k for k in defaults if k not in SIMULATION_KEYS]
    if unknown:
        raise CosimError(f"SIMULATION of '{module.__file__}' has unknown key(s) {unknown}; "
                         f"allowed: {', '.join(SIMULATION_KEYS)}")
    return defaults
