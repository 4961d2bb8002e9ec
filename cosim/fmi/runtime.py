"""The first code an exported FMU runs, standard library only: it loads the slave class and, when the
importer's Python lacks a module the block needs, says which, through the importer's FMI logger.

The slave script that ``cosim export-fmu`` writes reads::

    from cosim.fmi.runtime import keep_module_alive, missing_module_slave
    keep_module_alive(globals())
    try:
        from cosim.fmi.slave import BlockSlave as Fmi2Slave
    except ModuleNotFoundError as exc:
        Fmi2Slave = missing_module_slave(exc.name)
    class Integrator(Fmi2Slave): ...

When an installed module is missing (numpy), the class is a slave whose instantiation reports
every missing module that ``python_requirements.txt`` (written at export, ``cosim.fmi.bundle``)
names, with the versions of the export, and fails. ``BlockSlave`` reports the same way when building the block hits a
missing module (``numba`` for the USM plant).

Reporting: pythonfmu 0.7.0 passes no message to the importer's logger unless debug logging is on
(its ``PyLogger::log`` drops everything when ``loggingOn`` is false, errors included), and the
Python exception of a failed instantiation goes the same way: fmpy said only "Failed to
instantiate model". ``report`` therefore calls the importer's ``fmi2CallbackLogger`` itself, at
status fmi2Error, reaching it through the logger object whose address pythonfmu passes as the
``logger`` argument (its ``fmi2CallbackFunctions`` pointer, at a fixed offset for this build:
checked by finding the instance name where the layout puts it; on any mismatch, or off Linux
x86_64, the message goes to stderr instead).
"""

from __future__ import annotations

import ast
import ctypes
import importlib.util
import sys
from pathlib import Path
from typing import Any

REQUIREMENTS_FILE = "python_requirements.txt"
"""Name of the file in the FMU's resources that lists the installed modules the FMU imports."""

FMI2_ERROR = 3
"""fmi2Status fmi2Error."""

_LOADER_REFERENCES: list[dict] = []


def keep_module_alive(module_globals: dict) -> None:
    """Hold one more reference to a slave script's module dict.

    pythonfmu 0.7.0 loads the slave class (``findClass`` in its binary) by executing the script in
    the module's dict and then releases a reference to that dict it never owned
    (``Py_DECREF(PyModule_GetDict(...))``). After a few instantiations the dict is freed while the
    module still uses it: "module has no attribute", then a segmentation fault. The slave script
    calls this at its top level, so every execution adds the reference the loader will drop.
    """
    _LOADER_REFERENCES.append(module_globals)


# ----- requirements ------------------------------------------------------------------------------
def write_requirements(path: Path, required: list[tuple[str, str]], optional: list[tuple[str, str]]) -> None:
    """Write the ``(module, pip requirement)`` pairs the FMU needs (``required``) or may need."""
    path.write_text(repr({"required": required, "optional": optional}) + "\n", encoding="utf-8")


def read_requirements(resources: str | Path) -> dict[str, list[tuple[str, str]]]:
    """The requirements written at export (no file: none known)."""
    path = Path(resources) / REQUIREMENTS_FILE
    return parse_requirements(path.read_text("utf-8") if path.is_file() else "{}")


def parse_requirements(text: str) -> dict[str, list[tuple[str, str]]]:
    """The text of a requirements file as ``{"required": [...], "optional": [...]}``."""
    listed = ast.literal_eval(text)
    return {key: [tuple(pair) for pair in listed.get(key, [])] for key in ("required", "optional")}


def missing_message(resources: str | Path, model: str, missing: str | None = None) -> str | None:
    """What the FMU ``model`` says when modules it needs cannot be imported: every required module
    of the export (and ``missing``, the one an import just failed on) that this Python cannot find,
    with its pip requirement and the Python that lacks it. None when nothing is missing."""
    listed = read_requirements(resources)
    required = dict(listed["required"])
    absent = [module for module in required if importlib.util.find_spec(module) is None]
    if missing is not None and missing.split(".")[0] not in absent:
        absent.append(missing.split(".")[0])
    if not absent:
        return None
    unbundled = [m for m in absent if (Path(resources) / m).is_dir() or (Path(resources) / f"{m}.py").is_file()]
    if unbundled:  # a project package the FMU carries, but not that module of it
        return (
            f"FMU '{model}' cannot import {missing}: it carries only the modules that import statements of "
            "its block name (cosim.fmi.bundle), and this one is imported by name at run time; import it "
            "in the block's module"
        )
    known = {**dict(listed["optional"]), **required}
    pins = [known.get(module, module) for module in absent]
    return (
        f"FMU '{model}' needs the Python module(s) {', '.join(absent)}, which the Python running it "
        f"({sys.executable}, {sys.version.split()[0]}) cannot import: pip install {' '.join(pins)}"
    )


def fail_for_missing(kwargs: dict[str, Any], model: str, missing: str | None = None) -> None:
    """Report the missing modules (``missing_message``) to the importer and raise
    ``ModuleNotFoundError`` with the same message; do nothing when none is missing."""
    message = missing_message(kwargs.get("resources") or ".", model, missing)
    if message is not None:
        report(kwargs, message)
        raise ModuleNotFoundError(message, name=missing)


# ----- several FMUs in one process ----------------------------------------------------------------
def add_bundled_packages(resources: str | Path) -> None:
    """Let the packages already imported in this process find their modules in this FMU's copy too.

    Python imports a package once per process: after a first FMU of ours, ``cosim`` is the copy in
    that FMU's resources (or the installed one), and its submodules are searched in that copy only
    (``cosim.__path__``), not on ``sys.path``. Each FMU carries only the modules its block imports,
    and an importer may have removed the first FMU's folder already (fmpy does after a run), so a
    second FMU would miss the modules the first did not carry. Appending this FMU's package folders
    to the ``__path__`` of each imported package (``cosim``, ``cosim.core``, ...) finds them; a
    module imported already stays the one in use, as before.
    """
    root = Path(resources)
    for name, module in list(sys.modules.items()):
        search = getattr(module, "__path__", None)
        folder = root.joinpath(*name.split("."))
        if isinstance(search, list) and (folder / "__init__.py").is_file() and str(folder) not in search:
            search.append(str(folder))


# ----- loading the slave class -------------------------------------------------------------------
def missing_module_slave(missing: str) -> type:
    """A slave class that, at instantiation, reports the missing modules (``missing``, the one the
    import of ``cosim.fmi.slave`` failed on, and the other required ones) and fails."""
    from pythonfmu.fmi2slave import Fmi2Slave  # bundled by pythonfmu: standard library only

    class MissingModuleSlave(Fmi2Slave):
        def __init__(self, **kwargs: Any):
            super().__init__(**kwargs)
            fail_for_missing(kwargs, type(self).__name__, missing)

    return MissingModuleSlave


# ----- reporting to the importer ------------------------------------------------------------------
class _Callbacks(ctypes.Structure):
    _fields_ = [
        ("logger", ctypes.c_void_p),
        ("allocateMemory", ctypes.c_void_p),
        ("freeMemory", ctypes.c_void_p),
        ("stepFinished", ctypes.c_void_p),
        ("componentEnvironment", ctypes.c_void_p),
    ]


_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)

_NAME, _CALLBACKS = 16, 72
"""Byte offsets in pythonfmu 0.7.0's ``Fmi2Logger`` (GCC, libstdc++, 64 bit): after the vtable
pointer and ``bool debugLogging_``, ``std::string instanceName_`` (data pointer, length, 16-byte
buffer), ``std::vector<std::string> categories_`` (three pointers), then
``const fmi2CallbackFunctions* f_``."""


def report(kwargs: dict[str, Any], message: str) -> None:
    """Pass ``message`` to the importer's logger at fmi2Error (stderr when it cannot be reached)."""
    callbacks = _host_callbacks(kwargs.get("logger"), str(kwargs.get("instance_name", "")))
    if callbacks is None or not callbacks.logger:
        print(f"[ERROR] {message}", file=sys.stderr, flush=True)
        return
    name = str(kwargs["instance_name"]).encode("utf-8")
    text = message.replace("%", "%%").encode("utf-8")  # the logger reads a printf format
    _LOGGER(callbacks.logger)(callbacks.componentEnvironment, name, FMI2_ERROR, b"logStatusError", text)


def _host_callbacks(address: Any, instance_name: str) -> _Callbacks | None:
    """The importer's callback functions behind pythonfmu's logger object at ``address``, if the
    object has the layout this module knows (the instance name where it belongs), else None."""
    if not isinstance(address, int) or not address or sys.platform != "linux" or ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    expected = instance_name.encode("utf-8")
    data = ctypes.c_void_p.from_address(address + _NAME).value
    length = ctypes.c_size_t.from_address(address + _NAME + 8).value
    if length != len(expected) or not data or (length < 16 and data != address + _NAME + 16):
        return None
    if ctypes.string_at(data, length) != expected:
        return None
    pointer = ctypes.c_void_p.from_address(address + _CALLBACKS).value
    return _Callbacks.from_address(pointer) if pointer else None
