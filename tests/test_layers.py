"""The layers of ``cosim/``: imports between its packages run one way, no two modules import each
other (also through others), and every ``cosim`` name the sources and docs write resolves.

``LAYERS`` is the one place the order is written down, lowest first. A module may import modules of
its own layer and of the layers below it, never above; read from each module's syntax tree, so
deferred imports inside functions count as much as those at the top. ``cosim`` imports nothing of
the project's other folders (the model library and the USM blocks build on the framework, not the
other way round), and nothing inside ``cosim`` imports a package's facade (``cosim/__init__.py``,
``cosim/fmi/__init__.py``, ...): a module names the module it needs, so that this table sees the
real arrow.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]

LAYERS = (
    "cosim.facade",  # first-use imports of the facades cosim and cosim.fmi (exported FMUs import little)
    "cosim.errors",  # the exception hierarchy
    "cosim.files",  # atomic writes
    "cosim.portable",  # same-bits numerics; components/usm may import it, it imports nothing of cosim's
    "cosim.core",  # what a diagram is
    "cosim.master",  # how it is stepped, and what a run records
    "cosim.library_native",  # the library blocks' compiled members (imported by cosim.library when used)
    "cosim.library",  # generic blocks (exported FMUs name cosim.library:CLASS)
    "cosim.testing",  # helpers for users' tests
    "cosim.fmi",  # FMUs as blocks, blocks as FMUs
    "cosim.ssp",  # system files <-> Diagram
    "cosim.runs",  # diagram files and what is done with them
    "cosim.cli",  # the command line
    "cosim",  # the facade, cosim/__init__.py: what users import; nothing inside cosim imports it
)
"""The layers of ``cosim``, lowest first: a module or a package each."""

NOT_FOR_COSIM = ("components", "diagrams", "fmus", "tests", "benchmarks")
"""The project's other top-level folders: they build on ``cosim``, ``cosim`` imports none of them."""


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def layer(name: str) -> int | None:
    """The index in ``LAYERS`` of the module ``name`` (of cosim), None if it is in no layer."""
    if name == "cosim":
        return LAYERS.index("cosim")
    inside = [i for i, entry in enumerate(LAYERS[:-1]) if name == entry or name.startswith(entry + ".")]
    return inside[0] if inside else None


def imports(path: Path) -> list[tuple[int, str]]:
    """``(line, module)`` for every import statement of the file, wherever it stands: ``from a
    import b`` imports ``a.b`` when that is a module of this tree, else ``a``."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the file's package, up level - 1
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((node.lineno, sub if is_module(sub) else base))
    return found


COSIM_FILES = sorted((ROOT / "cosim").rglob("*.py"))
EDGES = [
    (module_name(path), target, f"{path.relative_to(ROOT)}:{line}")
    for path in COSIM_FILES
    for line, target in imports(path)
    if target.split(".")[0] in ("cosim", *NOT_FOR_COSIM)
]


def test_the_table_knows_every_module_of_cosim():
    unplaced = [str(path.relative_to(ROOT)) for path in COSIM_FILES if layer(module_name(path)) is None]
    assert not unplaced, f"in no layer of LAYERS (add the module or its package): {unplaced}"
    assert LAYERS[-1] == "cosim"  # the facade on top: layer() reads the others as packages
    assert len(EDGES) > 200  # the reading of imports works: cosim imports itself a few hundred times


def test_imports_run_down_the_layers_only():
    wrong = []
    for importer, target, where in EDGES:
        if target.split(".")[0] in NOT_FOR_COSIM:
            wrong.append(f"{where}: {importer} imports {target}, which builds on cosim")
        elif ROOT.joinpath(*target.split("."), "__init__.py").is_file():  # cosim, cosim.fmi, cosim.ssp, ...
            wrong.append(f"{where}: {importer} imports the facade {target}: import the module that defines the name")
        elif layer(target) is None:
            wrong.append(f"{where}: {importer} imports {target}, which is no module of cosim")
        elif layer(target) > layer(importer):
            wrong.append(f"{where}: {importer} ({LAYERS[layer(importer)]}) imports {target} ({LAYERS[layer(target)]})")
    assert not wrong, "imports against the layers (lowest first: " + " -> ".join(LAYERS) + "):\n" + "\n".join(wrong)


def test_no_modules_import_each_other():
    graph = nx.DiGraph((importer, target) for importer, target, _ in EDGES if importer != target)
    cycles = [cycle for cycle in nx.simple_cycles(graph)]
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join([*c, c[0]]) for c in sorted(cycles))


# ----- names written as text -----------------------------------------------------------------------
DOTTED = re.compile(r"(?<![\w./-])cosim(?:\.[A-Za-z_]\w*)+(?::[A-Za-z_]\w*)?")
"""``cosim.runs.study.Study``, ``cosim.library:Integrator``: a module, then attributes."""
SLASHED = re.compile(r"(?<![\w./-])cosim/[\w/]*\w\.py\b")
"""``cosim/runs/runner.py``: a file."""
TEXTS = sorted(
    {
        *COSIM_FILES,
        *(ROOT / "components").rglob("*.py"),
        *(ROOT / "diagrams").rglob("*.py"),
        *(ROOT / "fmus").glob("*.py"),
        *(ROOT / "fmus" / "testmodels").glob("*.py"),
        *(ROOT / "benchmarks").glob("*.py"),
        *(ROOT / "docs").rglob("*.md"),
        ROOT / "README.md",
        ROOT / "pyproject.toml",
        ROOT / "Makefile",
    }
)
"""Where module paths are written as text too: docstrings, module names handed to importlib or to
``python -m``, ``MODULE:CLASS`` examples, the docs. Not tests/, which name missing ones on purpose."""


def resolves(reference: str) -> bool:
    dotted, _, attribute = reference.partition(":")
    parts = dotted.split(".")
    k = len(parts)
    while k > 1 and not is_module(".".join(parts[:k])):
        k -= 1
    found = importlib.import_module(".".join(parts[:k]))
    for name in [*parts[k:], *([attribute] if attribute else [])]:
        if not hasattr(found, name):
            return False
        found = getattr(found, name)
    return True


def test_every_cosim_name_written_in_the_sources_and_docs_resolves():
    stale = []
    for path in TEXTS:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            where = f"{path.relative_to(ROOT)}:{number}"
            stale += [f"{where}: {m.group()}" for m in DOTTED.finditer(line) if not resolves(m.group())]
            stale += [f"{where}: {m.group()}" for m in SLASHED.finditer(line) if not (ROOT / m.group()).is_file()]
    assert not stale, "names of what does not exist (moved?):\n" + "\n".join(stale)


LONGEST_FUNCTION = 100
"""Lines a function of ``cosim/`` may take at most (docstring included): past that it does more
than one job, and its jobs want names."""


def test_no_function_of_cosim_is_longer_than_the_limit():
    longer = [
        f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
        for path in COSIM_FILES
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        and node.end_lineno - node.lineno + 1 > LONGEST_FUNCTION
    ]
    assert not longer, f"functions over {LONGEST_FUNCTION} lines: {', '.join(longer)}"
