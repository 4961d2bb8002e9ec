"""What an exported FMU carries and what it needs: the project modules its slave can import, and the
installed Python modules (with versions) that the host's interpreter must provide.

Both are read from the ``import`` statements of the sources, starting at the slave's modules
(``cosim.fmi.slave``, ``cosim.fmi.runtime``) and the block's module:

* **bundled**: every project module (neither standard library nor installed) that an import
  statement names, module-level or inside a function, transitively, with the ``__init__.py`` of
  each package on the way. ``from P import name`` of a facade's name (``from cosim import Block``)
  bundles the module that defines ``name``.
* **required**: the installed top-level modules imported at module level by the bundled modules
  that load when the slave loads (those reached through module-level imports only): without them
  the FMU cannot be instantiated.
* **optional**: the installed modules imported only inside functions (``scipy`` for a
  ``ContinuousBlock`` with ``integrator="scipy:..."``) or by bundled modules that load only
  from such places: needed only by the code paths that import them.

``pythonfmu`` is no requirement: its builder copies it into every FMU.
"""

from __future__ import annotations

import ast
import functools
import importlib
import importlib.metadata
import importlib.util
import site
import sys
import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

EMBEDDED = frozenset({"pythonfmu"})
"""Installed packages that pythonfmu's builder copies into the FMU itself."""


@dataclass(frozen=True)
class Requirement:
    """An installed top-level module the FMU imports: ``module`` (``yaml``), its distribution
    (``PyYAML``, None if unknown) and the distribution's version at export."""

    module: str
    distribution: str | None
    version: str | None

    def pin(self) -> str:
        """``PyYAML==6.0.2``, as pip reads it (the module name when the distribution is unknown)."""
        name = self.distribution or self.module
        return f"{name}=={self.version}" if self.version else name


@dataclass
class Bundle:
    """``modules``: project module name -> source file; ``required`` / ``optional``: installed
    modules (see the module docstring)."""

    modules: dict[str, Path] = field(default_factory=dict)
    required: list[Requirement] = field(default_factory=list)
    optional: list[Requirement] = field(default_factory=list)


@dataclass(frozen=True)
class _Import:
    module: str  # absolute dotted name
    names: tuple[str, ...]  # for ``from module import names``; () for ``import module``
    at_load: bool  # module-level (runs when the importing module loads), not inside a function


def bundle(roots: list[str]) -> Bundle:
    """The bundle of the project modules ``roots`` (dotted names) and what they import."""
    result = Bundle()
    at_load: set[str] = set()
    pending = [(name, True) for name in roots]
    third_party: dict[str, bool] = {}
    while pending:
        name, loads = pending.pop(0)
        if name in result.modules and (name in at_load or not loads):
            continue
        path = _source(name)
        if path is None:
            continue
        result.modules[name] = path
        if loads:
            at_load.add(name)
        for parent in _parents(name):
            pending.append((parent, loads))
        for imp in _imports(name, path):
            chained = loads and imp.at_load
            for target in _project_targets(imp):
                pending.append((target, chained))
            top = imp.module.split(".")[0]
            if top not in sys.stdlib_module_names and top not in EMBEDDED and not _is_project(top):
                third_party[top] = third_party.get(top, False) or chained
    for top, needed in sorted(third_party.items()):
        (result.required if needed else result.optional).append(_requirement(top))
    return result


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _source(name: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _imports(name: str, path: Path) -> list[_Import]:
    """The import statements of the module ``name`` (file ``path``), relative ones made absolute."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found: list[_Import] = []

    def visit(node: ast.AST, at_load: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                found.extend(_Import(alias.name, (), at_load) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module != "__future__":
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    base = ".".join([*anchor, *([base] if base else [])])
                found.append(_Import(base, tuple(alias.name for alias in child.names), at_load))
            visit(child, at_load and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, True)
    return found


def _project_targets(imp: _Import) -> list[str]:
    """The project modules an import statement loads: the module itself, and for ``from P import n``
    the submodule ``P.n`` or, for a name of a facade, the module that defines it."""
    if not _is_project(imp.module.split(".")[0]):
        return []
    targets = [imp.module]
    for name in imp.names:
        sub = f"{imp.module}.{name}"
        if _source(sub) is not None:
            targets.append(sub)
        elif name != "*":
            home = getattr(getattr(importlib.import_module(imp.module), name, None), "__module__", None)
            if isinstance(home, str) and _is_project(home.split(".")[0]):
                targets.append(home)
    return targets


@functools.cache
def _requirement(module: str) -> Requirement:
    distributions = _distributions().get(module, [])
    if not distributions:
        return Requirement(module, None, None)
    return Requirement(module, distributions[0], importlib.metadata.version(distributions[0]))


@functools.cache
def _distributions() -> dict[str, list[str]]:
    return importlib.metadata.packages_distributions()


@functools.cache
def _is_project(name: str) -> bool:
    """A top-level package of this project's source tree: importable, and neither built in, nor in
    the standard library, nor installed into site-packages."""
    if name in sys.builtin_module_names or name in sys.stdlib_module_names:
        return False
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return False
    if spec is None or (spec.origin in (None, "built-in", "frozen") and not spec.submodule_search_locations):
        return False
    location = Path(list(spec.submodule_search_locations)[0] if spec.submodule_search_locations else spec.origin)
    installed = {sysconfig.get_paths()[key] for key in ("stdlib", "platstdlib", "purelib", "platlib")}
    installed.update(site.getsitepackages() + [site.getusersitepackages()])
    location = location.resolve()
    return not any(location.is_relative_to(Path(root).resolve()) for root in installed if root)
