"""Import an FMI 2.0 co-simulation FMU as a block, run through fmpy. FMI spelling stays in here.

    plant = FmuBlock("plant", "fmus/build/SnakeModel.fmu", parameters={"p0": [0.0, 10.0, -5.0]})

==========================  ==================================================================
FMI 2.0                     ``FmuBlock``
==========================  ==================================================================
Real input ``u[1]``..``u[n]``  input port ``u`` of size n (a lone ``u``: size 1); default = start
Real output ``y[1]``..        output port ``y``; ``depends_on`` from ModelStructure/Outputs
                            (all inputs where ``dependencies`` is absent)
parameter ``k``, ``K[i,j]``    block parameter ``k`` (scalar), ``K`` (array); value = start
fmi2Instantiate             the constructor (the archive is extracted to a private folder)
fmi2Setup/Enter/ExitInit    ``initialize(t0)`` (after ``fmi2Reset`` on a second run)
fmi2SetReal/GetReal         ``compute_outputs``: one call each for all inputs / all outputs
fmi2DoStep                  ``do_step``
fmi2Get/SetFMUstate         ``get_state`` / ``set_state`` (serialised to bytes when the FMU can)
fmi2Terminate/FreeInstance  ``terminate()``, which also removes the extracted folder
==========================  ==================================================================

Variable names that are not identifiers (``body.v``) become port names with ``_`` for the
offending characters. Every failed FMI call raises ``FmuCallError`` naming the FMU file, the
instance and the call; every unusable file raises ``FmuFileError``.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import tempfile
import weakref
import zipfile
from collections import defaultdict, deque
from pathlib import Path, PurePosixPath
from typing import Any, Callable, Mapping
from xml.etree import ElementTree

import numpy as np

from cosim.block import Block, Signals
from cosim.errors import CosimError

FMI2_WARNING = 1
FMI2_FATAL = 4
"""fmi2Fatal: after it, no FMI function of the FMU may be called (FMI 2.0, 2.1.3), not even fmi2FreeInstance."""

_ELEMENT = re.compile(r"^(?P<base>.+?)\[(?P<index>\d+(?:,\d+)*)\]$")


class FmuError(CosimError):
    """A problem with an FMU; ``fmu`` is the file and ``instance`` the block (instance) name."""

    def __init__(self, message: str, *, fmu: str | Path, instance: str):
        self.fmu = str(fmu)
        self.instance = instance
        super().__init__(f"FMU '{self.fmu}' (instance '{instance}'): {message}")


class FmuFileError(FmuError):
    """The file is not a usable FMI 2.0 co-simulation FMU (no zip, no modelDescription.xml, wrong
    FMI version, model exchange only, unsafe archive entries, ...)."""


class FmuVariableError(FmuError):
    """A variable or parameter that was asked for does not exist in the FMU, or has the wrong size."""


class FmuCallError(FmuError):
    """An FMI function failed; ``call`` is its name (e.g. ``fmi2DoStep``), ``status`` the FMI status
    it returned (3 error, 4 fatal; None when it failed before returning one)."""

    def __init__(self, message: str, *, fmu: str | Path, instance: str, call: str, status: int | None = None):
        self.call = call
        self.status = status
        super().__init__(f"{call} failed: {message}", fmu=fmu, instance=instance)


# ----- the archive ----------------------------------------------------------------------------------
def _unsafe_entry(name: str) -> bool:
    path = PurePosixPath(name.replace("\\", "/"))
    return path.is_absolute() or ".." in path.parts or re.match(r"^[A-Za-z]:", name) is not None


def extract_fmu(path: Path, instance: str) -> Path:
    """Extract the FMU at ``path`` into a new private temporary folder and return the folder.

    Nothing is extracted when any entry has an absolute path or ``..``; on any error the folder is
    removed before the error is raised.
    """
    if not path.is_file():
        raise FmuFileError("no such file", fmu=path, instance=instance)
    if not zipfile.is_zipfile(path):
        raise FmuFileError("the file is not a zip archive (an FMU is a zip file)", fmu=path, instance=instance)
    folder = Path(tempfile.mkdtemp(prefix="cosim_fmu_"))
    try:
        with zipfile.ZipFile(path) as archive:
            unsafe = [n for n in archive.namelist() if _unsafe_entry(n)]
            if unsafe:
                raise FmuFileError(f"archive entries with absolute paths or '..' are refused: {unsafe[:5]}",
                                   fmu=path, instance=instance)
            if "modelDescription.xml" not in archive.namelist():
                raise FmuFileError("the archive has no modelDescription.xml at its top level",
                                   fmu=path, instance=instance)
            archive.extractall(folder)
    except FmuError:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, OSError) as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise FmuFileError(f"cannot extract the archive: {exc}", fmu=path, instance=instance) from exc
    return folder


def check_fmi2_cosimulation(xml_path: Path, fmu: Path, instance: str) -> None:
    """Raise ``FmuFileError`` unless ``xml_path`` describes an FMI 2.0 co-simulation FMU."""
    try:
        root = ElementTree.parse(xml_path).getroot()
    except ElementTree.ParseError as exc:
        raise FmuFileError(f"modelDescription.xml is not valid XML: {exc}", fmu=fmu, instance=instance) from exc
    version = root.get("fmiVersion")
    if version != "2.0":
        raise FmuFileError(f"FMI version {version!r}: only FMI 2.0 FMUs are supported", fmu=fmu, instance=instance)
    if root.find("CoSimulation") is None:
        kinds = "model exchange only" if root.find("ModelExchange") is not None else "neither interface declared"
        raise FmuFileError(f"the FMU has no co-simulation interface ({kinds}); co-simulation is required",
                           fmu=fmu, instance=instance)


# ----- variables to ports ---------------------------------------------------------------------------
def port_name(base: str) -> str:
    """An FMI name (without index) as a port or parameter name: non-identifier characters -> '_'."""
    name = re.sub(r"\W", "_", base)
    return f"_{name}" if name[0].isdigit() else name


def group_variables(variables: list, fmu: Path, instance: str) -> dict[str, tuple[tuple[int, ...], list]]:
    """Group scalar variables ``x[1]``.. ``x[n]`` (or ``K[i,j]``) by base name.

    Returns name -> (shape, variables in C order); a lone ``x`` has shape ``()``. Index sets must be
    complete (1..n in every dimension).
    """
    groups: dict[str, list[tuple[tuple[int, ...], Any]]] = defaultdict(list)
    for variable in variables:
        match = _ELEMENT.match(variable.name)
        base, index = (match["base"], tuple(int(i) for i in match["index"].split(","))) if match else (variable.name, ())
        groups[port_name(base)].append((index, variable))
    grouped = {}
    for name, members in groups.items():
        indices = [index for index, _ in members]
        if len({len(i) for i in indices}) != 1 or (indices[0] == () and len(members) > 1):
            raise FmuFileError(f"variables {[v.name for _, v in members]} mix scalar and array names",
                               fmu=fmu, instance=instance)
        shape = tuple(max(i[d] for i in indices) for d in range(len(indices[0])))
        expected = {tuple(d + 1 for d in index) for index in np.ndindex(*shape)}
        if set(indices) != expected or len(indices) != len(expected):
            raise FmuFileError(f"array variables of '{name}' do not cover the indices 1..{shape} exactly once",
                               fmu=fmu, instance=instance)
        members.sort(key=lambda member: member[0])
        grouped[name] = (shape, [variable for _, variable in members])
    return grouped


def _start_value(variable: Any) -> Any:
    if variable.start is None:
        return None
    if variable.type == "Real":
        return float(variable.start)
    if variable.type in ("Integer", "Enumeration"):
        return int(variable.start)
    if variable.type == "Boolean":
        return variable.start in ("true", "1", True)
    return variable.start


def _value_references(vrs_by_port: Mapping[str, np.ndarray]) -> tuple[ctypes.Array, dict[str, slice]]:
    """All value references of the ports, in port order, as one ctypes array; each port's slice of it."""
    vrs = [int(vr) for port_vrs in vrs_by_port.values() for vr in port_vrs]
    slices, offset = {}, 0
    for port, port_vrs in vrs_by_port.items():
        slices[port] = slice(offset, offset + port_vrs.size)
        offset += port_vrs.size
    return (ctypes.c_uint * len(vrs))(*vrs), slices


class FmuBlock(Block):
    """An FMI 2.0 co-simulation FMU as a block (see the module docstring).

    ``parameters`` overrides start values of FMU parameters by their grouped name (an array for
    ``K[i]``/``K[i,j]``); ``period`` is the block's sample period [s] (None: every master step).
    """

    def __init__(self, name: str, path: str | Path, parameters: Mapping[str, Any] | None = None, *,
                 period: float | None = None):
        super().__init__(name, period=period)
        self.path = Path(path)
        self._fmu = None
        self._running = False
        self._saved_states: list[Any] = []
        self._log: deque[str] = deque(maxlen=5)
        self._fatal = False
        self._folder = extract_fmu(self.path, name)
        self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._folder), True)
        try:
            check_fmi2_cosimulation(self._folder / "modelDescription.xml", self.path, name)
            self._read_description()
            for key, value in (parameters or {}).items():
                self.set_parameter(key, value)
            self._instantiate()
        except BaseException:
            self._cleanup()
            raise

    # ----- description -------------------------------------------------------------------------
    def _read_description(self) -> None:
        from fmpy import read_model_description

        try:
            md = read_model_description(str(self._folder), validate=False)
        except Exception as exc:
            raise FmuFileError(f"cannot read modelDescription.xml: {exc}", fmu=self.path, instance=self.name) from exc
        self.model_description = md
        self.can_get_set_state = bool(md.coSimulation.canGetAndSetFMUstate)
        self.can_serialize_state = bool(md.coSimulation.canSerializeFMUstate)
        by_causality = defaultdict(list)
        for variable in md.modelVariables:
            by_causality[variable.causality].append(variable)
        self._input_vrs = self._declare_ports("input", by_causality["input"])
        deps = self._dependencies(md)
        self._output_vrs = self._declare_ports("output", by_causality["output"], deps)
        self._declare_parameters(by_causality["parameter"])
        self._in_vr, self._in_slices = _value_references(self._input_vrs)
        self._out_vr, self._out_slices = _value_references(self._output_vrs)
        self._u_buf = (ctypes.c_double * len(self._in_vr))()
        self._y_buf = (ctypes.c_double * len(self._out_vr))()
        self._u_view = np.ctypeslib.as_array(self._u_buf) if len(self._in_vr) else np.zeros(0)
        for port, part in self._in_slices.items():
            default = self.input_ports[port].default
            self._u_view[part] = 0.0 if default is None else default
        self._inputs_sent = False
        """True while the FMU holds the input values of ``_u_view`` (the last inputs given)."""
        self._y_view = np.ctypeslib.as_array(self._y_buf) if len(self._out_vr) else np.zeros(0)

    def _declare_ports(self, causality: str, variables: list,
                       dependencies: Mapping[str, tuple[str, ...] | None] | None = None) -> dict[str, np.ndarray]:
        non_real = [v.name for v in variables if v.type != "Real"]
        if non_real:
            raise FmuFileError(f"{causality} variables of a type other than Real are not supported: {non_real}",
                               fmu=self.path, instance=self.name)
        vrs = {}
        for name, (shape, members) in group_variables(variables, self.path, self.name).items():
            if len(shape) > 1:
                raise FmuFileError(f"{causality} '{name}' has more than one index; ports are vectors",
                                   fmu=self.path, instance=self.name)
            size = len(members)
            if causality == "input":
                starts = [v.start for v in members]
                default = None if any(s is None for s in starts) else [float(s) for s in starts]
                self.add_input(name, size, unit=members[0].unit or "1", description=members[0].description or "",
                               default=default)
            else:
                self.add_output(name, size, unit=members[0].unit or "1", description=members[0].description or "",
                                depends_on=dependencies.get(name) if dependencies else None)
            vrs[name] = np.array([v.valueReference for v in members], dtype=np.int64)
        return vrs

    def _dependencies(self, md: Any) -> dict[str, tuple[str, ...] | None]:
        """Output port -> the input ports it depends on directly (None: all), from ModelStructure."""
        port_of = {}
        for variable in md.modelVariables:
            match = _ELEMENT.match(variable.name)
            port_of[variable.name] = port_name(match["base"] if match else variable.name)
        deps: dict[str, set[str] | None] = {}
        listed = set()
        for unknown in md.outputs:
            port = port_of[unknown.variable.name]
            listed.add(unknown.variable.name)
            if unknown.dependencies is None or deps.get(port, set()) is None:
                deps[port] = None
                continue
            inputs = {port_of[v.name] for v in unknown.dependencies if v.causality == "input"}
            deps[port] = deps.get(port, set()) | inputs
        for variable in md.modelVariables:
            if variable.causality == "output" and variable.name not in listed:
                deps[port_of[variable.name]] = None
        return {port: None if d is None else tuple(p for p in self.input_ports if p in d)
                for port, d in deps.items()}

    def _declare_parameters(self, variables: list) -> None:
        self._parameter_groups: dict[str, tuple[tuple[int, ...], list]] = {}
        self._parameter_starts: dict[str, Any] = {}
        for name, (shape, members) in group_variables(variables, self.path, self.name).items():
            starts = [_start_value(v) for v in members]
            value = starts[0] if shape == () else np.array(starts).reshape(shape)
            self.add_parameter(name, value, unit=members[0].unit or "1", description=members[0].description or "")
            self._parameter_groups[name] = (shape, members)
            self._parameter_starts[name] = value

    def set_parameter(self, name: str, value: Any) -> None:
        if name not in self.parameters:
            raise FmuVariableError(f"no parameter '{name}' (it has: {', '.join(self.parameters) or 'none'})",
                                   fmu=self.path, instance=self.name)
        shape, _ = self._parameter_groups[name]
        if shape and np.shape(value) != shape:
            raise FmuVariableError(f"parameter '{name}' needs shape {shape}, got {np.shape(value)}",
                                   fmu=self.path, instance=self.name)
        super().set_parameter(name, value)

    def check_ports(self, inputs: Mapping[str, int], outputs: Mapping[str, int]) -> None:
        """Raise ``FmuVariableError`` naming every FMI variable that a diagram needs and the FMU lacks:
        ``inputs``/``outputs`` map port names to sizes (e.g. those of the native block it replaces)."""
        problems = []
        for kind, wanted, have in (("input", inputs, self.input_ports), ("output", outputs, self.output_ports)):
            for port, size in wanted.items():
                names = [port] if size == 1 else [f"{port}[{i + 1}]" for i in range(size)]
                if port not in have:
                    problems.append(f"no {kind} variable(s) {', '.join(names[:3])}{', ...' if size > 3 else ''}")
                elif have[port].size != size:
                    problems.append(f"{kind} '{port}' has {have[port].size} element(s), {size} needed")
        if problems:
            raise FmuVariableError("; ".join(problems), fmu=self.path, instance=self.name)

    def check_replaces(self, block: Block) -> None:
        """Check that this FMU has every port of ``block`` (the native block it stands in for)."""
        self.check_ports({p.name: p.size for p in block.input_ports.values()},
                         {p.name: p.size for p in block.output_ports.values()})

    # ----- FMI calls ---------------------------------------------------------------------------
    def _call(self, call: str, function: Callable, *args: Any) -> Any:
        """Call an FMI function through fmpy; on failure raise ``FmuCallError`` with what the FMU logged."""
        try:
            return function(*args)
        except Exception as exc:
            raise self._failure(call, str(exc), getattr(exc, "status", None)) from exc
        finally:
            self._log.clear()

    def _call_raw(self, call: str, *args: Any) -> None:
        """Call the FMI function ``call`` of the binary directly (the per-step calls: no fmpy layer)."""
        status = self._raw[call](*args)
        if status > FMI2_WARNING:
            raise self._failure(call, f"status {status}", status)

    def _failure(self, call: str, message: str, status: int | None) -> FmuCallError:
        self._fatal = self._fatal or status == FMI2_FATAL
        logged = "; ".join(self._log)
        self._log.clear()
        return FmuCallError(f"{message}{f' (the FMU logged: {logged})' if logged else ''}", fmu=self.path,
                            instance=self.name, call=call, status=status)

    def _logger(self, env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        self._log.append(" ".join(message.decode("utf-8", "replace").split()))

    def _instantiate(self) -> None:
        from fmpy import calloc, free, platform, sharedLibraryExtension
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        md = self.model_description
        binary = self._folder / "binaries" / platform / f"{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
        if not binary.is_file():
            raise FmuFileError(f"no binary for this platform ({binary.relative_to(self._folder)})",
                               fmu=self.path, instance=self.name)
        self._fmu = self._call("fmi2Instantiate", lambda: FMU2Slave(
            guid=md.guid, modelIdentifier=md.coSimulation.modelIdentifier, unzipDirectory=str(self._folder),
            instanceName=self.name))
        self._call("fmi2Instantiate", self._fmu.instantiate, False, self._callbacks, True)
        self._c = self._fmu.component
        # the ctypes functions fmpy typed when it loaded the binary (ctypes caches them on the library)
        self._raw = {call: getattr(self._fmu.dll, call) for call in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")}

    def _push_parameters(self) -> None:
        setters = {"Real": self._fmu.setReal, "Integer": self._fmu.setInteger, "Enumeration": self._fmu.setInteger,
                   "Boolean": self._fmu.setBoolean, "String": self._fmu.setString}
        for name, (shape, members) in self._parameter_groups.items():
            value = self.parameter(name)
            if np.array_equal(np.asarray(value, dtype=object), np.asarray(self._parameter_starts[name], dtype=object)):
                continue
            values = [value] if shape == () else np.asarray(value).reshape(-1).tolist()
            kind = members[0].type
            self._call(f"fmi2Set{'Integer' if kind == 'Enumeration' else kind}", setters[kind],
                       [v.valueReference for v in members], values)

    # ----- the block contract ------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        if self._fmu is None:
            raise FmuError("initialize after terminate", fmu=self.path, instance=self.name)
        if self._fatal:
            raise FmuError("the FMU reported a fatal error before; it cannot be used again", fmu=self.path,
                           instance=self.name)
        if self._running:
            self._call("fmi2Reset", self._fmu.reset)
        self._push_parameters()
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, None, float(t0))
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self._running = True
        self._inputs_sent = False

    def _set_inputs(self, u: Signals) -> None:
        """One fmi2SetReal for all inputs, skipped when they equal what the FMU holds already.

        ``_u_view`` (the value buffer of the call) holds the last inputs given; ports missing from
        ``u`` keep theirs (at first: the defaults). Values are compared bit for bit (as bytes: a
        tenth of the cost of an element-wise comparison of these short vectors).
        """
        view, changed = self._u_view, not self._inputs_sent
        for port, part in self._in_slices.items():
            value = u.get(port)
            if value is not None and (changed or view[part].tobytes() != value.tobytes()):
                view[part] = value
                changed = True
        if changed and view.size:
            self._inputs_sent = False
            self._call_raw("fmi2SetReal", self._c, self._in_vr, len(self._in_vr), self._u_buf)
        self._inputs_sent = True

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        self._require_running("compute_outputs")
        self._set_inputs(u)
        if self._y_view.size:
            self._call_raw("fmi2GetReal", self._c, self._out_vr, len(self._out_vr), self._y_buf)
        y = self._y_view.copy()
        return {port: y[part] for port, part in self._out_slices.items()}

    def do_step(self, t: float, h: float, u: Signals) -> None:
        self._require_running("do_step")
        self._set_inputs(u)
        self._call_raw("fmi2DoStep", self._c, float(t), float(h), 1)

    def get_state(self) -> dict[str, Any]:
        self._require_running("get_state")
        if not self.can_get_set_state:
            raise FmuCallError("the FMU cannot get and set its state (canGetAndSetFMUstate is false)",
                               fmu=self.path, instance=self.name, call="fmi2GetFMUstate")
        handle = self._call("fmi2GetFMUstate", self._fmu.getFMUstate)
        if not self.can_serialize_state:
            self._saved_states.append(handle)
            return {"fmu_state_handle": len(self._saved_states) - 1, "inputs": self._u_view.copy()}
        try:
            data = self._call("fmi2SerializeFMUstate", self._fmu.serializeFMUstate, handle)
        finally:
            self._call("fmi2FreeFMUstate", self._fmu.freeFMUstate, handle)
        return {"fmu_state": np.frombuffer(data, dtype=np.uint8).copy(), "inputs": self._u_view.copy()}

    def set_state(self, state: Mapping[str, Any]) -> None:
        self._require_running("set_state")
        if "fmu_state" in state:
            data = np.asarray(state["fmu_state"], dtype=np.uint8).tobytes()
            handle = self._call("fmi2DeSerializeFMUstate", self._fmu.deSerializeFMUstate, data)
            try:
                self._call("fmi2SetFMUstate", self._fmu.setFMUstate, handle)
            finally:
                self._call("fmi2FreeFMUstate", self._fmu.freeFMUstate, handle)
        elif "fmu_state_handle" in state:
            self._call("fmi2SetFMUstate", self._fmu.setFMUstate, self._saved_states[int(state["fmu_state_handle"])])
        else:
            raise FmuError(f"not a state of an FMU block: keys {sorted(state)}", fmu=self.path, instance=self.name)
        self._u_view[:] = np.asarray(state["inputs"], dtype=float)
        self._inputs_sent = True

    def terminate(self) -> None:
        """fmi2Terminate, fmi2FreeInstance and removal of the extracted folder (safe to call twice)."""
        fmu, self._fmu = self._fmu, None
        try:
            if fmu is not None and not self._fatal:
                for handle in self._saved_states:
                    self._call("fmi2FreeFMUstate", fmu.freeFMUstate, handle)
                self._saved_states.clear()
                if self._running:
                    self._call("fmi2Terminate", fmu.terminate)
                self._running = False
                self._call("fmi2FreeInstance", fmu.freeInstance)
        finally:
            self._cleanup()

    def _require_running(self, what: str) -> None:
        if self._fatal:
            raise FmuError(f"{what} after the FMU reported a fatal error", fmu=self.path, instance=self.name)
        if not self._running or self._fmu is None:
            raise FmuError(f"{what} before initialize (or after terminate)", fmu=self.path, instance=self.name)


def swap_block(diagram: Any, name: str, path: str | Path, parameters: Mapping[str, Any] | None = None, *,
               copy_parameters: tuple[str, ...] = ()) -> FmuBlock:
    """Put an ``FmuBlock`` of the FMU at ``path`` in place of the block ``name`` of ``diagram``.

    The FMU must have every port of the block it replaces, with the same sizes (else
    ``FmuVariableError`` names the missing FMI variables; the ports are checked before the
    parameters). ``copy_parameters`` names parameters of
    the replaced block whose values are passed on to the FMU (e.g. a scenario's initial state);
    ``parameters`` then sets further FMU parameters. The connections stay as they are; the block
    keeps its place in ``diagram.blocks``. Returns the new block.
    """
    native = diagram.blocks[name]
    values = {key: native.parameter(key) for key in copy_parameters}
    values.update(parameters or {})
    block = FmuBlock(name, path, period=native.period)
    try:
        block.check_replaces(native)
        for key, value in values.items():
            block.set_parameter(key, value)
    except FmuError:
        block.terminate()
        raise
    diagram.blocks[name] = block
    return block
