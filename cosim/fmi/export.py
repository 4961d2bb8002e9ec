"""Export a block as an FMI 2.0 co-simulation FMU through pythonfmu (``cosim export-fmu``).

    cosim export-fmu cosim.library:Integrator --out fmus/build/Integrator.fmu --set x0=[1.0,2.0]

The FMU holds, in ``resources/``: a slave script whose class derives from
``cosim.fmi.slave.BlockSlave``, ``block_spec.txt`` (``MODULE:CLASS`` and the constructor arguments
given with ``--set``, as Python literals), and clean copies of the source packages the block needs:
``cosim``, the top package of ``MODULE``, and every project package that those import, found by
reading their import statements (``bundled_packages``; a project package is one that is neither in
the standard library nor installed in site-packages, e.g. ``components`` for
``components.snake_model:SnakeModel``). Nothing names the model packages here. pythonfmu puts
``resources/`` first on ``sys.path`` when it instantiates the FMU, so the FMU runs the code it was
exported with, whatever is installed, in any Python that has numpy, scipy, numba and networkx
(``cosim``'s imports; matplotlib only for plotting, which an FMU does not do).
In a process that has imported ``cosim`` already (our own ``FmuBlock``), that copy is used instead.
See docs/fmu.md.
"""

from __future__ import annotations

import ast
import importlib.util
import shutil
import site
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cosim.errors import CosimError
from cosim.fmi.slave import BLOCK_SPEC_FILE, build_block, is_literal, load_block_class, write_block_spec

FRAMEWORK_PACKAGE = "cosim"
"""Copied into every FMU: the slave script derives from ``cosim.fmi.slave.BlockSlave``."""

_NOT_BUNDLED = shutil.ignore_patterns("__pycache__", "*.pyc", "build", "*.fmu", ".pytest_cache")


class FmuExportError(CosimError):
    """A block could not be exported; the message names the block class and the reason."""


def export_fmu(
    target: str, out: str | Path, arguments: Mapping[str, Any] | None = None, *, model_name: str | None = None
) -> Path:
    """Export the block ``MODULE:CLASS`` built with ``arguments`` as the FMU file ``out``.

    ``model_name`` (default: the class name) becomes the FMU's model identifier. Returns the path of
    the FMU written.
    """
    arguments = {name: _literal(value) for name, value in (arguments or {}).items()}
    if not is_literal(arguments):
        raise FmuExportError(
            f"cannot export {target}: its arguments must be plain Python literals "
            f"(numbers, strings, lists, ...), got {arguments!r}"
        )
    try:
        cls = load_block_class(target)
        block = build_block(target, arguments)  # fail here, with the block's own message, not inside pythonfmu
    except (ImportError, ValueError, TypeError, CosimError) as exc:
        raise FmuExportError(f"cannot export {target} with {arguments}: {exc}") from exc
    typed = [
        f"{p.name} ({p.type})" for p in (*block.input_ports.values(), *block.output_ports.values()) if p.type != "real"
    ]
    if typed:
        raise FmuExportError(
            f"cannot export {target}: its ports {', '.join(typed)} are not real; the exporter "
            "writes Real variables only (FmuBlock imports Integer and Boolean ones)"
        )
    model_name = model_name or cls.__name__
    if not model_name.isidentifier():
        raise FmuExportError(f"model name {model_name!r} must be an identifier (it names the FMU's binary)")
    out = Path(out)
    if out.suffix != ".fmu":
        raise FmuExportError(f"output path {str(out)!r} must end in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim_export_") as staging:
        staging = Path(staging)
        project_files = [_stage_package(package, staging) for package in _packages_of(target)]
        spec = staging / BLOCK_SPEC_FILE
        write_block_spec(spec, target, arguments)
        script = staging / "slave" / f"{model_name}_slave.py"
        script.parent.mkdir()
        script.write_text(_slave_script(target, model_name), encoding="utf-8")
        return _build(script, out, [spec, *project_files])


def _literal(value: Any) -> Any:
    """Arrays become (nested) lists, so that the arguments can be written as Python literals."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def _packages_of(target: str) -> list[str]:
    return bundled_packages(target.partition(":")[0].split(".")[0])


def bundled_packages(top: str) -> list[str]:
    """The source packages an FMU of a block from package ``top`` carries: ``cosim``, ``top`` and,
    transitively, every project package that an ``import`` statement in them names (module-level or
    not; relative imports stay inside their package). Installed and standard-library packages are
    the FMU's environment, not its contents."""
    found: list[str] = []
    pending = [FRAMEWORK_PACKAGE, top]
    while pending:
        package = pending.pop(0)
        if package in found:
            continue
        found.append(package)
        pending += [name for name in _imported_top_packages(package) if name not in found and _is_project_package(name)]
    return found


def _package_files(package: str) -> list[Path]:
    spec = importlib.util.find_spec(package)
    if spec is None:
        return []
    if spec.submodule_search_locations:
        return sorted(Path(list(spec.submodule_search_locations)[0]).rglob("*.py"))
    return [Path(spec.origin)] if spec.origin and spec.origin.endswith(".py") else []


def _imported_top_packages(package: str) -> list[str]:
    names: dict[str, None] = {}
    for path in _package_files(package):
        try:
            tree = ast.parse(path.read_text(encoding="utf-8"))
        except (OSError, SyntaxError, UnicodeDecodeError):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(dict.fromkeys(alias.name.split(".")[0] for alias in node.names))
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names[node.module.split(".")[0]] = None
    return list(names)


def _is_project_package(name: str) -> bool:
    """A package of this project's source tree: importable, and neither built in, nor in the standard
    library, nor installed into site-packages."""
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


def _stage_package(package: str, staging: Path) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None:
        raise FmuExportError(f"package '{package}' cannot be found, so it cannot be bundled into the FMU")
    dest = staging / "packages" / package
    if spec.submodule_search_locations:
        shutil.copytree(list(spec.submodule_search_locations)[0], dest, ignore=_NOT_BUNDLED)
    else:  # a single-file module
        dest = dest.with_suffix(".py")
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(spec.origin, dest)
    return dest


def _slave_script(target: str, model_name: str) -> str:
    # pythonfmu's loader looks for a class whose bases include one named Fmi2Slave, hence the
    # alias; keep_module_alive works around its reference-count bug (see cosim.fmi.slave).
    return (
        f'"""FMI 2.0 slave of {target}, written by cosim export-fmu."""\n\n'
        "from cosim.fmi.slave import BlockSlave as Fmi2Slave\n"
        "from cosim.fmi.slave import keep_module_alive\n\n"
        "keep_module_alive(globals())\n\n\n"
        f"class {model_name}(Fmi2Slave):\n"
        f'    """{target} as an FMU; the block and its arguments are read from {BLOCK_SPEC_FILE}."""\n'
    )


def _build(script: Path, out: Path, project_files: list[Path]) -> Path:
    from pythonfmu.builder import FmuBuilder

    path_before = list(sys.path)
    try:
        return Path(
            FmuBuilder.build_FMU(
                script, dest=out, project_files=project_files, canGetAndSetFMUstate=True, canSerializeFMUstate=True
            )
        )
    except Exception as exc:
        raise FmuExportError(f"pythonfmu failed to build {out}: {type(exc).__name__}: {exc}") from exc
    finally:
        # pythonfmu imports the slave script by its file name and leaves it in sys.path/sys.modules
        sys.path[:] = path_before
        sys.modules.pop(script.stem, None)
