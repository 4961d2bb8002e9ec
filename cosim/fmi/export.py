"""Export a block as an FMI 2.0 co-simulation FMU through pythonfmu (``cosim export-fmu``).

    cosim export-fmu cosim.library:Integrator --out fmus/build/Integrator.fmu --set x0=[1.0,2.0]

The FMU holds, in ``resources/``: a slave script whose class derives from
``cosim.fmi.slave.BlockSlave`` (``cosim.fmi.runtime.missing_module_slave`` when that cannot be
imported), ``block_spec.txt`` (``MODULE:CLASS`` and the constructor arguments given with ``--set``, as Python literals),
``python_requirements.txt`` (the installed modules it imports, pinned to the versions of the
export), and clean copies of the project modules the slave and the block's module import, found by
reading their import statements (``cosim.fmi.bundle``): not whole packages, and nothing the block
does not import. pythonfmu puts ``resources/`` first on ``sys.path`` when it instantiates the FMU,
so the FMU runs the code it was exported with, in any Python that has the modules it names (its
model description lists them in ``VendorAnnotations``, and a missing one is reported by name
through the importer's FMI logger). In a process that has imported ``cosim`` already (our own
``FmuBlock``), that copy is used instead. The archive is compressed (pythonfmu stores its files
uncompressed). See docs/fmu.md.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cosim.errors import CosimError
from cosim.fmi.bundle import Bundle, bundle
from cosim.fmi.runtime import REQUIREMENTS_FILE, parse_requirements, write_requirements
from cosim.fmi.slave import BLOCK_SPEC_FILE, build_block, is_literal, load_block_class, write_block_spec

SLAVE_MODULES = ["cosim.fmi.runtime", "cosim.fmi.slave"]
"""Bundled into every FMU with what they import: the slave script loads its class from them."""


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
        build_block(target, arguments)  # fail here, with the block's own message, not inside pythonfmu
    except (ImportError, ValueError, TypeError, CosimError) as exc:
        raise FmuExportError(f"cannot export {target} with {arguments}: {exc}") from exc
    model_name = model_name or cls.__name__
    if not model_name.isidentifier():
        raise FmuExportError(f"model name {model_name!r} must be an identifier (it names the FMU's binary)")
    out = Path(out)
    if out.suffix != ".fmu":
        raise FmuExportError(f"output path {str(out)!r} must end in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    contents = bundle([*SLAVE_MODULES, target.partition(":")[0]])
    with tempfile.TemporaryDirectory(prefix="cosim_export_") as staging:
        staging = Path(staging)
        spec = staging / BLOCK_SPEC_FILE
        write_block_spec(spec, target, arguments)
        requirements = staging / REQUIREMENTS_FILE
        write_requirements(
            requirements,
            [(r.module, r.pin()) for r in contents.required],
            [(r.module, r.pin()) for r in contents.optional],
        )
        script = staging / "slave" / f"{model_name}_slave.py"
        script.parent.mkdir()
        script.write_text(_slave_script(target, model_name), encoding="utf-8")
        built = _build(script, staging / "built.fmu", [spec, requirements, *_stage_modules(contents, staging)])
        return _compress(built, out)


def export_summary(path: str | Path) -> str:
    """What ``cosim export-fmu`` prints of the FMU at ``path``: its size [kB] and the Python modules it
    needs, e.g. ``245 kB; needs numpy==2.4.6 (on use: scipy==1.17.1)``."""
    path = Path(path)
    with zipfile.ZipFile(path) as fmu:
        listed = parse_requirements(fmu.read(f"resources/{REQUIREMENTS_FILE}").decode("utf-8"))
    needs = ", ".join(pin for _, pin in listed["required"]) or "the standard library only"
    optional = ", ".join(pin for _, pin in listed["optional"])
    return f"{path.stat().st_size / 1000:.0f} kB; needs {needs}" + (f" (on use: {optional})" if optional else "")


def _literal(value: Any) -> Any:
    """Arrays become (nested) lists, so that the arguments can be written as Python literals."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def _stage_modules(contents: Bundle, staging: Path) -> list[Path]:
    """Copy the bundled modules under ``staging/packages``, in their package folders; the top-level
    folders and single-file modules there, for pythonfmu's ``project_files``."""
    root = staging / "packages"
    for name, source in contents.modules.items():
        parts = name.split(".")
        dest = (
            root.joinpath(*parts, "__init__.py")
            if source.name == "__init__.py"
            else root.joinpath(*parts[:-1], f"{parts[-1]}.py")
        )
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, dest)
    return sorted(root.iterdir())


def _compress(built: Path, out: Path) -> Path:
    """``built`` (pythonfmu writes its archive uncompressed) rewritten to ``out``, deflated."""
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as dst:
        for item in src.infolist():
            dst.writestr(item.filename, src.read(item))
    return out


def _slave_script(target: str, model_name: str) -> str:
    # pythonfmu's loader looks for a class whose bases include one named Fmi2Slave, hence the
    # name; keep_module_alive works around its reference-count bug (see cosim.fmi.runtime).
    return (
        f'"""FMI 2.0 slave of {target}, written by cosim export-fmu."""\n\n'
        "from cosim.fmi.runtime import keep_module_alive, missing_module_slave\n\n"
        "keep_module_alive(globals())\n"
        "try:\n"
        "    from cosim.fmi.slave import BlockSlave as Fmi2Slave\n"
        "except ModuleNotFoundError as exc:  # a slave that names the modules this Python lacks\n"
        "    Fmi2Slave = missing_module_slave(exc.name)\n\n\n"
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
