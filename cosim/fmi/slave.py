"""The run-time side of an exported FMU: one of our blocks behind pythonfmu's ``Fmi2Slave``.

``cosim export-fmu`` (``cosim.fmi.export``) writes a two-line slave script into the FMU; its class
derives from ``BlockSlave``. At ``fmi2Instantiate`` pythonfmu creates that class with the FMU's
``resources`` folder, where ``block_spec.txt`` names the block (``MODULE:CLASS``) and the constructor
arguments fixed at export; ``BlockSlave`` builds the block and exposes it as FMI variables:

==========================  ==================================================================
block                       FMI 2.0 variables (value references in this order)
==========================  ==================================================================
input port ``u`` (size n)   ``u[1]`` .. ``u[n]``, causality input, start = the default
output port ``y``           ``y[1]`` .. ``y[n]``, causality output (a size-1 port: ``y``)
port type                   real / integer / boolean: Real / Integer (32 bits) / Boolean
parameter, float/int/bool   Real / Integer / Boolean, causality parameter, variability fixed
parameter, str              String parameter
parameter, array            one scalar per element: ``p[i]`` (1-D) or ``p[i,j]`` (n-D), 1-based
other parameters            not exposed (fixed at export; listed in the model description)
``direct_dependencies``     ModelStructure/Outputs ``dependencies`` (exact, per output element)
``get_state/set_state``     fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate (JSON, exact floats)
==========================  ==================================================================

Parameters set through FMI are applied with ``Block.set_parameter`` when initialization mode is
entered (only those that differ from the block's value), then ``Block.initialize(t0)`` runs. Outputs
are computed lazily: after an input was set or a step was taken, the first ``fmi2GetReal`` of an
output calls ``compute_outputs`` at the slave's time (the end of the last step, FMI semantics).
"""

from __future__ import annotations

import ast
import importlib
import json
import sys
from pathlib import Path
from typing import Any, NamedTuple, NoReturn
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.variables import Boolean, Integer, Real, String

from cosim.core.block import PORT_TYPES, Block, snapshot
from cosim.fmi.runtime import keep_module_alive as keep_module_alive  # FMUs exported before runtime.py import it here
from cosim.fmi.runtime import add_bundled_packages, fail_for_missing, read_requirements

BLOCK_SPEC_FILE = "block_spec.txt"
"""Name of the file in the FMU's resources that names the block and its constructor arguments."""


class SlaveError(RuntimeError):
    """A misuse of the exported FMU (pythonfmu turns it into an fmi2Error with this message)."""


# ----- naming -------------------------------------------------------------------------------------
def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """FMI names of the elements of an array called ``name``: ``name`` for a single value of a
    size-1 port (shape ``()``), else ``name[i]`` / ``name[i,j]`` with 1-based indices, C order."""
    if shape == ():
        return [name]
    return [f"{name}[{','.join(str(i + 1) for i in index)}]" for index in np.ndindex(*shape)]


def port_shape(size: int) -> tuple[int, ...]:
    """A port of size 1 is one scalar ``y``; a larger one is ``y[1]`` .. ``y[n]``."""
    return () if size == 1 else (size,)


# ----- block specification -------------------------------------------------------------------------
def is_literal(value: Any) -> bool:
    """True when ``repr(value)`` reads back as an equal value with ``ast.literal_eval``."""
    try:
        return ast.literal_eval(repr(value)) == value
    except (ValueError, SyntaxError):
        return False


def write_block_spec(path: Path, target: str, arguments: dict[str, Any]) -> None:
    """Write the block's ``MODULE:CLASS`` and its constructor ``arguments`` (Python literals)."""
    spec = {"target": target, "arguments": arguments}
    if not is_literal(spec):
        raise ValueError(f"the arguments of {target} are not plain Python literals: {arguments!r}")
    path.write_text(repr(spec) + "\n", encoding="utf-8")


def read_block_spec(path: Path) -> tuple[str, dict[str, Any]]:
    spec = ast.literal_eval(path.read_text(encoding="utf-8"))
    return spec["target"], spec["arguments"]


def load_block_class(target: str) -> type[Block]:
    """The block class named ``MODULE:CLASS``."""
    module_name, sep, class_name = target.partition(":")
    if not sep or not module_name or not class_name:
        raise ValueError(f"block class {target!r} must be given as MODULE:CLASS, e.g. cosim.library:Integrator")
    module = importlib.import_module(module_name)
    try:
        cls = getattr(module, class_name)
    except AttributeError:
        raise ValueError(f"module '{module_name}' has no class '{class_name}'") from None
    if not (isinstance(cls, type) and issubclass(cls, Block)):
        raise ValueError(f"{target} is not a subclass of cosim.Block")
    return cls


def build_block(target: str, arguments: dict[str, Any]) -> Block:
    """The block ``MODULE:CLASS`` built with ``arguments`` (its name is the class name, in lower case)."""
    cls = load_block_class(target)
    return cls(cls.__name__.lower(), **arguments)


# ----- state serialisation ----------------------------------------------------------------------
def _encode(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return {"__ndarray__": value.tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, dict):
        return {"__dict__": [[_encode(k), _encode(v)] for k, v in value.items()]}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "__ndarray__" in value:
            return np.array(value["__ndarray__"], dtype=np.dtype(value["dtype"])).reshape(value["shape"])
        return {_decode(k): _decode(v) for k, v in value["__dict__"]}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def state_to_bytes(state: dict[str, Any]) -> bytes:
    """JSON bytes of a slave state; floats are written by ``repr`` and so read back bit for bit."""
    return json.dumps(_encode(state), allow_nan=True).encode("utf-8")


def state_from_bytes(data: bytes) -> dict[str, Any]:
    return _decode(json.loads(data.decode("utf-8")))


# ----- exposed parameters -------------------------------------------------------------------------
_FMI_TYPES = {"b": Boolean, "i": Integer, "u": Integer, "f": Real}


def exposed_value(value: Any) -> np.ndarray | None:
    """``value`` as an array that FMI can carry element by element, or None when it cannot."""
    if isinstance(value, str):
        return np.array(value, dtype=object)
    if value is None or isinstance(value, (dict, set)):
        return None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return None
    if arr.dtype.kind not in _FMI_TYPES or arr.size == 0:
        return None
    return arr


_PORT_VARIABLES = {"real": Real, "integer": Integer, "boolean": Boolean}
"""Port type -> the FMI 2.0 variable type of its elements."""

INT32 = (-(2**31), 2**31 - 1)
"""The range of an FMI 2.0 Integer (fmi2Integer is a C int)."""


def _fmi_value(kind: type, value: Any, name: str) -> int | bool:
    """``value`` as the Python value of an FMI Integer or Boolean called ``name``."""
    if kind is Boolean:
        return bool(value)
    number = int(value)
    if not INT32[0] <= number <= INT32[1]:
        raise SlaveError(f"{name} = {number} does not fit an FMI 2.0 Integer (32 bits)")
    return number


def _span(vrs: np.ndarray) -> slice:
    return slice(int(vrs[0]), int(vrs[-1]) + 1)


class Selection(NamedTuple):
    """Value references checked for one type: their index array, whether any of them is an
    output, and whether all of them are inputs."""

    idx: np.ndarray
    any_output: bool
    all_inputs: bool


class BlockSlave(Fmi2Slave):
    """An FMI 2.0 co-simulation slave that runs one block (see the module docstring)."""

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self._host = dict(kwargs)  # the importer's logger, for the missing modules (cosim.fmi.runtime)
        target, arguments = read_block_spec(Path(self.resources) / BLOCK_SPEC_FILE)
        fail_for_missing(kwargs, type(self).__name__)  # before the block's module imports them
        add_bundled_packages(self.resources)
        try:
            self.block = build_block(target, arguments)
        except ModuleNotFoundError as exc:  # one the block imports only when it is built (scipy)
            self._missing(exc)
        self.time = 0.0
        self.initialized = False
        self._outputs_stale = True
        self._parameters_stale = True
        self._reals: list[float] = []
        self._others: dict[int, Any] = {}
        self._units: dict[int, str] = {}
        self._register_ports()
        self._register_parameters()
        self._reals_array = np.array(self._reals, dtype=float)
        self._index_variables()
        self._requirements = read_requirements(self.resources)
        fixed = [n for n in self.block.parameters if n not in self._parameter_layout]
        needs = [pin for _, pin in self._requirements["required"]]
        self.description = (
            f"{target} exported by usm-cosim as an FMI 2.0 co-simulation FMU; runs in the importer's Python "
            f"(exported with {sys.version_info.major}.{sys.version_info.minor})"
            + (f" with {', '.join(needs)}" if needs else "")
            + (f"; fixed at export: {', '.join(fixed)}" if fixed else "")
        )

    # ----- variables -----------------------------------------------------------------------
    def _new_vr(self) -> int:
        return len(self.vars)

    def _register_ports(self) -> None:
        """One variable per port element, of the port's type; Real values live in the value array
        (a port's value references are consecutive: slices for the per-step copies), Integer and
        Boolean ones in ``_others``."""
        self._inputs: dict[str, np.ndarray] = {}
        for port in self.block.input_ports.values():
            start = np.zeros(port.size, dtype=port.dtype) if port.default is None else port.default
            self._inputs[port.name] = self._register_port(port, Fmi2Causality.input, start)
        self._outputs: dict[str, np.ndarray] = {}
        for port in self.block.output_ports.values():
            self._outputs[port.name] = self._register_port(port, Fmi2Causality.output, np.zeros(port.size, port.dtype))
        real_in = {name for name, port in self.block.input_ports.items() if port.type == "real"}
        real_out = {name for name, port in self.block.output_ports.items() if port.type == "real"}
        self._input_slices = {name: _span(vrs) for name, vrs in self._inputs.items() if name in real_in}
        self._output_slices = {name: _span(vrs) for name, vrs in self._outputs.items() if name in real_out}
        self._typed_inputs = {name: vrs for name, vrs in self._inputs.items() if name not in real_in}
        self._typed_outputs = {name: vrs for name, vrs in self._outputs.items() if name not in real_out}

    def _register_port(self, port: Any, causality: Fmi2Causality, start: np.ndarray) -> np.ndarray:
        kind = _PORT_VARIABLES[port.type]
        vrs = []
        for name, value in zip(element_names(port.name, port_shape(port.size)), start):
            vr = self._new_vr()
            vrs.append(vr)
            if kind is Real:
                self._units[vr] = port.unit
                self._reals.append(float(value))
            else:
                self._reals.append(0.0)
                self._others[vr] = _fmi_value(kind, value, name)
            setter = {"setter": lambda v: None} if causality == Fmi2Causality.input else {}
            self.register_variable(
                kind(
                    name,
                    causality=causality,
                    variability=Fmi2Variability.continuous if kind is Real else Fmi2Variability.discrete,
                    description=port.description,
                    getter=lambda: None,
                    **setter,
                )
            )
        return np.array(vrs, dtype=np.intp)

    def _register_parameters(self) -> None:
        self._parameter_layout: dict[str, tuple[np.ndarray, tuple[int, ...], np.dtype]] = {}
        for parameter in self.block.parameters.values():
            arr = exposed_value(parameter.value)
            if arr is None:
                continue
            vrs = []
            for name, value in zip(element_names(parameter.name, arr.shape), arr.reshape(-1)):
                vr = self._new_vr()
                vrs.append(vr)
                kind = String if arr.dtype == object else _FMI_TYPES[arr.dtype.kind]
                if kind is Real:
                    self._reals.append(float(value))
                    self._units[vr] = parameter.unit
                else:
                    self._reals.append(0.0)
                    self._others[vr] = value.item() if isinstance(value, np.generic) else value
                self.register_variable(
                    kind(
                        name,
                        causality=Fmi2Causality.parameter,
                        variability=Fmi2Variability.fixed,
                        initial=Fmi2Initial.exact,
                        description=parameter.description,
                        getter=lambda: None,
                        setter=lambda v: None,
                    )
                )
            self._parameter_layout[parameter.name] = (np.array(vrs, dtype=np.intp), arr.shape, arr.dtype)

    def _parameter_value(self, name: str) -> Any:
        vrs, shape, dtype = self._parameter_layout[name]
        if dtype.kind == "O":  # Python objects (strings, ...)
            return self._others[int(vrs[0])]
        if dtype.kind == "f":
            values = self._reals_array[vrs]
        else:
            values = np.array([self._others[int(v)] for v in vrs], dtype=dtype)
        return values.reshape(shape) if shape else values.reshape(()).item()

    # ----- model description ------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's description with exact start values (``repr``, 17 digits, where pythonfmu writes
        16), the units of Real variables and an honest ModelStructure: per output, the inputs it
        depends on directly."""
        root = super().to_xml(model_options)
        index_of = {vr: vr + 1 for vr in self.vars}
        for vr, node in zip(self.vars, root.find("ModelVariables")):
            real = node.find("Real")
            if real is not None and "start" in real.attrib:
                real.set("start", repr(float(self._reals_array[vr])))
            if real is not None and self._units.get(vr, "1") != "1":
                real.set("unit", self._units[vr])
        units = sorted({unit for unit in self._units.values() if unit != "1"})
        if units:
            definitions = Element("UnitDefinitions")
            for unit in units:
                SubElement(definitions, "Unit", {"name": unit})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
        root.insert(list(root).index(root.find("ModelVariables")), self._vendor_annotations())
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        if self._outputs:
            outputs = SubElement(structure, "Outputs")
            initial = SubElement(structure, "InitialUnknowns")
            for port, vrs in self._outputs.items():
                deps = sorted(index_of[int(v)] for u in self.block.direct_dependencies(port) for v in self._inputs[u])
                for vr in vrs:
                    attrib = {"index": str(index_of[int(vr)]), "dependencies": " ".join(map(str, deps))}
                    if deps:
                        attrib["dependenciesKind"] = " ".join("dependent" for _ in deps)
                    SubElement(outputs, "Unknown", attrib)
                    SubElement(initial, "Unknown", {"index": str(index_of[int(vr)])})
        return root

    def _vendor_annotations(self) -> Element:
        """``<VendorAnnotations><Tool name="usm-cosim"><Python version=...>``: the interpreter version
        of the export and one ``<Module>`` per installed module the FMU imports, ``needed`` "always"
        (at instantiation) or "on use" (by some code paths only), with its pip requirement."""
        annotations = Element("VendorAnnotations")
        tool = SubElement(annotations, "Tool", {"name": "usm-cosim"})
        python = SubElement(tool, "Python", {"version": "%d.%d" % sys.version_info[:2]})
        for key, needed in (("required", "always"), ("optional", "on use")):
            for module, pin in self._requirements[key]:
                SubElement(python, "Module", {"name": module, "requirement": pin, "needed": needed})
        return annotations

    # ----- values -------------------------------------------------------------------------------
    def _index_variables(self) -> None:
        """Per value reference: its type code and causality, as arrays for vectorised checks."""
        kinds = (Real, Integer, Boolean, String)
        self._type_code = np.array(
            [next(i for i, k in enumerate(kinds) if isinstance(v, k)) for v in self.vars.values()]
        )
        causality = [v.causality for v in self.vars.values()]
        self._is_input = np.array([c == Fmi2Causality.input for c in causality], dtype=bool)
        self._is_output = np.array([c == Fmi2Causality.output for c in causality], dtype=bool)
        self._checked: dict[tuple[type, int, int], tuple[list[int], Selection]] = {}

    def _indices(self, vrs: list[int], kind: type) -> Selection:
        """``vrs`` as an index array, checked to be variables of type ``kind``. The master asks for
        the same lists at every step (all inputs, all outputs): checked lists are remembered by type,
        length and first element, with their causalities."""
        key = (kind, len(vrs), vrs[0] if vrs else -1)
        last_vrs, last = self._checked.get(key, (None, None))
        if vrs == last_vrs:
            return last
        idx = np.asarray(vrs, dtype=np.intp)
        code = (Real, Integer, Boolean, String).index(kind)
        if idx.size and (idx.min() < 0 or idx.max() >= self._type_code.size or (self._type_code[idx] != code).any()):
            wrong = [vr for vr in vrs if not (0 <= vr < self._type_code.size and self._type_code[vr] == code)]
            names = [self.vars[vr].name if vr in self.vars else f"#{vr}" for vr in wrong]
            raise SlaveError(f"variable(s) {', '.join(names)} are not of type {kind.__name__}")
        selection = Selection(idx, bool(self._is_output[idx].any()), bool(self._is_input[idx].all()))
        self._checked[key] = (list(vrs), selection)
        return selection

    def _check_settable(self, selection: Selection) -> None:
        idx = selection.idx
        if selection.any_output:
            outputs = [self.vars[int(vr)].name for vr in idx if self._is_output[vr]]
            raise SlaveError(f"output variable(s) {', '.join(outputs)} cannot be set")
        if not self.initialized:
            self._parameters_stale = True
        elif not selection.all_inputs:
            fixed = [self.vars[int(vr)].name for vr in idx if not self._is_input[vr]]
            raise SlaveError(f"parameter(s) {', '.join(fixed)} are fixed after initialization")

    def get_real(self, vrs: list[int]) -> list[float]:
        selection = self._indices(vrs, Real)
        if self._outputs_stale and selection.any_output:
            self._update_outputs()
        return self._reals_array[selection.idx].tolist()

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        selection = self._indices(vrs, Real)
        self._check_settable(selection)
        self._reals_array[selection.idx] = values
        self._outputs_stale = True

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get_other(vrs, Integer)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get_other(vrs, Boolean)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get_other(vrs, String)

    def _get_other(self, vrs: list[int], kind: type) -> list[Any]:
        selection = self._indices(vrs, kind)
        if self._outputs_stale and selection.any_output:
            self._update_outputs()
        return [self._others[int(vr)] for vr in selection.idx]

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_other(vrs, values, Integer, int)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_other(vrs, values, Boolean, bool)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set_other(vrs, values, String, str)

    def _set_other(self, vrs: list[int], values: list[Any], kind: type, convert: type) -> None:
        selection = self._indices(vrs, kind)
        self._check_settable(selection)
        for vr, value in zip(selection.idx, values):
            self._others[int(vr)] = convert(value)
        self._outputs_stale = True

    # ----- lifecycle ----------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None):
        self.time = float(start_time)

    def enter_initialization_mode(self) -> None:
        self._apply_parameters()

    def exit_initialization_mode(self) -> None:
        self._apply_parameters()
        self.initialized = True

    def _apply_parameters(self) -> None:
        if not self._parameters_stale:
            return
        for name in self._parameter_layout:
            value = self._parameter_value(name)
            if not np.array_equal(np.asarray(value), np.asarray(self.block.parameter(name))):
                self.block.set_parameter(name, value)
        try:
            self.block.initialize(self.time)
        except ModuleNotFoundError as exc:
            self._missing(exc)
        self._parameters_stale = False
        self._outputs_stale = True

    def _input_signals(self) -> dict[str, np.ndarray]:
        signals = {name: self._reals_array[part].copy() for name, part in self._input_slices.items()}
        for name, vrs in self._typed_inputs.items():
            dtype = PORT_TYPES[self.block.input_ports[name].type]
            signals[name] = np.array([self._others[int(vr)] for vr in vrs], dtype=dtype)
        return signals

    def _update_outputs(self) -> None:
        if self._parameters_stale:
            self._apply_parameters()
        try:
            outputs = self.block.compute_outputs(self.time, self._input_signals())
        except ModuleNotFoundError as exc:
            self._missing(exc)
        for name, part in self._output_slices.items():
            self._reals_array[part] = outputs[name]
        for name, vrs in self._typed_outputs.items():
            kind = _PORT_VARIABLES[self.block.output_ports[name].type]
            for vr, value in zip(vrs, np.asarray(outputs[name]).reshape(-1)):
                self._others[int(vr)] = _fmi_value(kind, value, self.vars[int(vr)].name)
        self._outputs_stale = False

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            self.block.do_step(current_time, step_size, self._input_signals())
        except ModuleNotFoundError as exc:
            self._missing(exc)
        self.time = current_time + step_size
        self._outputs_stale = True
        return True

    def terminate(self) -> None:
        self.block.terminate()

    def _missing(self, exc: ModuleNotFoundError) -> NoReturn:
        """A module the block imports on use (``needed="on use"``) is missing: name it, and every
        missing required one, to the importer (pythonfmu would pass the exception on only with
        debug logging on)."""
        fail_for_missing(self._host, type(self).__name__, exc.name or str(exc))
        raise exc

    # ----- FMU state ----------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return snapshot(
            {
                "block": self.block.get_state(),
                "time": self.time,
                "reals": self._reals_array,
                "others": self._others,
                "initialized": self.initialized,
                "parameters_stale": self._parameters_stale,
            }
        )

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        state = snapshot(state)
        self.block.set_state(state["block"])
        self.time = state["time"]
        self._reals_array = np.asarray(state["reals"], dtype=float)
        self._others = {int(k): v for k, v in state["others"].items()}
        self.initialized = state["initialized"]
        self._parameters_stale = state["parameters_stale"]
        self._outputs_stale = True

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        return state_from_bytes(state)
