"""Facades that import on first use: ``cosim`` and ``cosim.fmi`` name what users import, and import
the module that defines a name only when the name is first read.

Why deferred: an exported FMU runs ``cosim.fmi.slave`` in the importer's Python (fmpy, a Simulink
or OSP host), which must not need what the slave does not use. Importing ``cosim.fmi.slave`` runs
``cosim/__init__.py`` and ``cosim/fmi/__init__.py`` first; if they imported ``Simulation`` and
``FmuBlock`` eagerly, every FMU would need networkx, scipy and fmpy. ``from cosim import Block`` and
``cosim.Block`` work as before (PEP 562 module ``__getattr__``).
"""

from __future__ import annotations

import importlib
from typing import Any, Callable


def lazy_names(package: str, home: dict[str, str], namespace: dict[str, Any]) -> Callable[[str], Any]:
    """The module ``__getattr__`` of the facade ``package``: the name ``n`` of ``home`` is read from
    the module ``home[n]`` at its first use and then kept in ``namespace`` (the facade's globals)."""

    def __getattr__(name: str) -> Any:
        if name not in home:
            raise AttributeError(f"module '{package}' has no attribute '{name}'")
        value = getattr(importlib.import_module(home[name]), name)
        namespace[name] = value
        return value

    return __getattr__
