"""System files out: a diagram as an SSP archive of FMUs.

    write_system(build(), "build/first_order.ssp", step=0.01, osp=True)

``cosim export-ssp FILE.py`` (``cosim.runs.export.export_ssp``) does this with a diagram file's
diagram, built as ``cosim run`` builds it, and its run defaults. Every block
is exported as an FMI 2.0 co-simulation FMU by ``cosim.fmi.export`` (an ``FmuBlock``'s FMU is
copied as it is), and the archive gets ``SystemStructure.ssd`` (SSP 1.0) and ``resources/NAME.fmu``.
With ``osp=True`` the folder ``SYSTEM/`` beside ``SYSTEM.ssp`` gets the same FMUs and an
``OspSystemStructure.xml`` (libcosim's own format, ``CosimExecution.from_osp_config_file``).

==============================  ==================================================================
diagram                         SystemStructure.ssd (SSP 1.0)
==============================  ==================================================================
block ``k``                     ``Component name="k" source="resources/k.fmu"``
output port ``y`` of size n     ``Connector`` ``y[1]`` .. ``y[n]`` kind output, ``ssc:Real`` (size
                                1: ``y``), the FMU's variable names (docs/fmu.md)
input port ``u``                a ``Connector`` per connected element (an unconnected input keeps
                                the FMU's start value, the port default: fmpy's SSP simulation
                                sets every input connector and needs each to be connected)
``connect("a.y", "b.u")``       one ``Connection`` per element, ``a.y[i] -> b.u[i]``
parameters                      one inline ``ParameterBinding`` per component with every FMI
                                parameter of the block (structural ones excepted) at its value:
                                the FMU starts with the same values, the SSD shows and can change
                                them; for a copied FMU only those that differ from its starts
``SIMULATION["step"]``          ``DefaultExperiment`` annotation ``com.opensimulationplatform``:
                                ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` (libcosim)
``block.period``                component annotation ``osp:StepSizeHint value`` (libcosim)
``t0``, ``t_end``               ``DefaultExperiment startTime``, ``stopTime``; OSP: ``StartTime``,
                                ``EndTime``
==============================  ==================================================================

SSP 1.0 has no element for the master step or a component's rate (``SimulationInformation`` is not
in the 1.0 schema that fmpy validates against), hence the annotations libcosim reads; fmpy's
``simulate_ssp`` reads neither: it takes the step as an argument and steps every component at it.
Units stay in the FMUs (our unit strings such as "m/s, rad/s" have no SSP unit definition).

Rebuilding a block inside its FMU
---------------------------------
An FMU rebuilds its block from ``MODULE:CLASS`` and constructor arguments (``block_spec.txt``).
The arguments of a block are found so:

1. the call that made it: while ``build`` runs, the arguments of the first ``__init__`` that runs
   for each block are what it records itself (``Block.constructor_arguments``;
   ``JointControl.for_mode(1, "joints", params=model, ...)`` records the ``JointControl.__init__``
   call it makes);
2. every constructor keyword named like a block parameter takes the parameter's *current* value,
   structural parameters included (so ``set_parameter`` after construction is kept); keywords that
   ``**kwargs`` passes on are followed up the classes' ``__init__`` (``Integrator``'s
   ``integrator``, ``substeps``, ... reach ``ContinuousBlock``); ``period`` takes ``block.period``;
3. every other argument keeps its recorded value, else the constructor's default; the values must
   be plain literals (numbers, strings, lists, ...; arrays become lists); a dataclass of literals
   (a ``UsmParams``) is written field by field and rebuilt through ``Rebuild``;
4. a parameter that is no constructor keyword starts at the rebuilt block's value and is bound in
   the SSD to its current value (the FMU applies it at initialization).

The rule is checked, not trusted: the block is rebuilt here from those arguments (and bindings)
and every attribute of the rebuilt block (parameters, ports, period, model data, state) must equal
the original's; else the export is refused naming the block and the attributes that differ. Also
refused, each naming its block: a ``Subsystem`` (an SSD of FMUs has no nested FMU for it; flatten
it), a class defined in the diagram file or inside a function (an FMU imports its class by name),
arguments that are not literals (callables, objects), typed ports, and model-exchange or FMI 3.0
``FmuBlock``s (libcosim's and fmpy's SSP masters run co-simulation FMUs, fmpy only FMI 1.0/2.0).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Mapping
from xml.etree import ElementTree

import numpy as np

from cosim.core.block import CONSTRUCTOR_ARGUMENTS, Block
from cosim.core.clock import whole_steps
from cosim.core.diagram import Diagram, split_element, split_port
from cosim.errors import CosimError, ProblemsError

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_ANNOTATIONS_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_FILE = "SystemStructure.ssd"
OSP_FILE = "OspSystemStructure.xml"
_PREFIXES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_ANNOTATIONS_NS}
_DATACLASS = "__dataclass__"


class SspExportError(ProblemsError):
    """A diagram that cannot be exported as a system of FMUs; ``problems`` names every block and why."""

    def __init__(self, subject: str, problems: list[str]):
        super().__init__(subject, problems)


# ----- the public functions --------------------------------------------------------------------
def write_system(
    diagram: Diagram,
    out: str | Path,
    *,
    step: float | None,
    t0: float = 0.0,
    t_end: float | None = None,
    osp: bool = False,
    subject: str | None = None,
) -> Path:
    """Write ``diagram`` (validated) as the SSP archive ``out`` with master step ``step`` [s]; each
    block's FMU is rebuilt from the arguments it was made with (``Block.constructor_arguments``).
    See the module docstring."""
    out = Path(out)
    subject = subject or f"export of diagram '{diagram.name}'"
    if out.suffix != ".ssp":
        raise CosimError(f"output path '{out}' must end in .ssp")
    problems: list[str] = []
    if step is None:
        problems.append("no master step: give the diagram file SIMULATION = {'step': ...}")
    else:
        problems.extend(_nanosecond_problems("the master step", float(step)))
    components: dict[str, _Component] = {}
    for name, block in diagram.blocks.items():
        try:
            components[name] = _plan(block, step)
        except _Refused as exc:
            problems.extend(exc.reasons)
    connections = _connections(diagram, components, problems)
    if problems:
        raise SspExportError(subject, problems)
    out.parent.mkdir(parents=True, exist_ok=True)
    # not cosim_ssp_<pid>_*, the extraction folders that cosim.fmi.archive removes when <pid> is dead
    with tempfile.TemporaryDirectory(prefix="cosim_ssp_export_") as staging:
        staging = Path(staging)
        resources = staging / "resources"
        resources.mkdir()
        for component in components.values():
            component.write_fmu(resources / f"{component.name}.fmu")
        ssd = _system_description(diagram, components, connections, float(step), t0, t_end)
        (staging / SSD_FILE).write_bytes(ssd)
        partial = out.with_name(out.name + ".partial")
        with zipfile.ZipFile(partial, "w") as archive:
            archive.write(staging / SSD_FILE, SSD_FILE, compress_type=zipfile.ZIP_DEFLATED)
            for component in components.values():  # FMUs are zip files already: stored
                archive.write(resources / f"{component.name}.fmu", f"resources/{component.name}.fmu")
        partial.replace(out)
        if osp:
            folder = out.with_suffix("")
            folder.mkdir(parents=True, exist_ok=True)
            for component in components.values():
                shutil.copyfile(resources / f"{component.name}.fmu", folder / f"{component.name}.fmu")
            (folder / OSP_FILE).write_bytes(_osp_structure(components, connections, float(step), t0, t_end))
    return out


# ----- one component ---------------------------------------------------------------------------
class _Refused(Exception):
    def __init__(self, reasons: list[str]):
        self.reasons = reasons


@dataclasses.dataclass
class _Component:
    """A block as it goes into the system file: how its FMU is made, its connectors (port ->
    FMI names, their SSP type), its parameter bindings and its step size."""

    name: str
    block: Block
    target: str | None = None  # MODULE:CLASS for cosim.fmi.export (None: copy fmu_file)
    arguments: dict = dataclasses.field(default_factory=dict)
    model_name: str | None = None
    fmu_file: Path | None = None
    inputs: dict[str, list[str]] = dataclasses.field(default_factory=dict)
    outputs: dict[str, list[str]] = dataclasses.field(default_factory=dict)
    types: dict[str, str] = dataclasses.field(default_factory=dict)  # port -> Real/Integer/Boolean
    bindings: list[tuple[str, str, str]] = dataclasses.field(default_factory=list)  # (variable, type, text)
    period: float | None = None

    def write_fmu(self, path: Path) -> None:
        if self.fmu_file is not None:
            shutil.copyfile(self.fmu_file, path)
            return
        from cosim.fmi.export import export_fmu

        try:
            export_fmu(self.target, path, self.arguments, model_name=self.model_name)
        except CosimError as exc:
            raise CosimError(f"block '{self.name}': {exc}") from exc


def _plan(block: Block, step: float | None) -> _Component:
    from cosim.fmi.block import FmuBlock
    from cosim.master.subsystem import Subsystem

    name = block.name
    reasons: list[str] = []
    if block.period is not None and step is not None:
        try:
            whole_steps(block.period, step, f"block '{name}' period")
        except CosimError as exc:
            reasons.append(str(exc))
        reasons.extend(_nanosecond_problems(f"block '{name}' period", block.period))
    if isinstance(block, Subsystem):
        raise _Refused(
            [
                f"block '{name}' is a Subsystem: an SSD of FMUs has no FMU for a diagram inside a "
                "block; flatten it into the diagram (or export its blocks as a system of their own)"
            ]
        )
    if isinstance(block, FmuBlock):
        component = _copied_fmu(block, reasons)
    else:
        component = _exported_block(block, reasons)
    if reasons:
        raise _Refused(reasons)
    component.period = block.period
    return component


def _copied_fmu(block: Any, reasons: list[str]) -> _Component:
    """An ``FmuBlock``: its FMU file as it is, connectors named as its variables, bindings for the
    parameters set away from the FMU's start values."""
    name = block.name
    version, kind = block.fmi_version, block.kind
    if kind != "cs":
        reasons.append(
            f"block '{name}' runs FMU '{block.path}' as model exchange: libcosim and fmpy run "
            "co-simulation FMUs in a system"
        )
    if version not in ("1.0", "2.0"):
        reasons.append(
            f"block '{name}' is an FMI {version} FMU ('{block.path}'): SSP 1.0 systems are "
            "exported with FMI 1.0 and 2.0 FMUs (fmpy's SSP simulation runs no others)"
        )
    if reasons:
        raise _Refused(reasons)
    component = _Component(name, block, fmu_file=Path(block.path))
    for ports, mapping in ((block.input_ports, component.inputs), (block.output_ports, component.outputs)):
        for port in ports.values():
            names = list(block.port_variables(port.name))
            if len(names) != port.size:
                reasons.append(f"block '{name}': port '{port.name}' is not made of scalar FMI variables")
            mapping[port.name] = names
            component.types[port.name] = {"real": "Real", "integer": "Integer", "boolean": "Boolean"}[port.type]
    for parameter, fmi_type, variables, values in block.changed_parameters():
        ssv = _SSV_OF_FMI.get(fmi_type)
        if ssv is None or len(values) != len(variables):
            reasons.append(f"block '{name}': parameter '{parameter}' ({fmi_type}) cannot be bound in an SSD")
            continue
        component.bindings.extend((variable, ssv, _value_text(ssv, v)) for variable, v in zip(variables, values))
    if reasons:
        raise _Refused(reasons)
    return component


_SSV_OF_FMI = {
    "Real": "Real",
    "Float64": "Real",
    "Integer": "Integer",
    "Enumeration": "Integer",
    "Int32": "Integer",
    "Boolean": "Boolean",
    "String": "String",
}


def _exported_block(block: Block, reasons: list[str]) -> _Component:
    """One of our blocks: ``MODULE:CLASS``, constructor arguments by the rule of the module
    docstring, checked by rebuilding the block here."""
    from cosim.fmi.slave import element_names, exposed_value, port_shape

    name, cls = block.name, type(block)
    target = f"{cls.__module__}:{cls.__qualname__}"
    typed = [
        f"{p.name} ({p.type})" for p in (*block.input_ports.values(), *block.output_ports.values()) if p.type != "real"
    ]
    if typed:
        reasons.append(
            f"block '{name}' ({cls.__name__}): ports {', '.join(typed)} are not real; the SSP export "
            "connects the Real ports of our blocks only (cosim export-fmu exports the block alone)"
        )
    if "<locals>" in cls.__qualname__ or cls.__module__ in ("__main__",) or cls.__module__.startswith("cosim_diagram_"):
        where = "inside a function" if "<locals>" in cls.__qualname__ else f"in '{cls.__module__}'"
        raise _Refused(
            reasons
            + [
                f"block '{name}': its class {cls.__qualname__} is defined {where}, which an "
                "FMU cannot import by name; define it in an importable module (e.g. in components/)"
            ]
        )
    try:
        if getattr(importlib.import_module(cls.__module__), cls.__qualname__, None) is not cls:
            raise ImportError(f"module '{cls.__module__}' has no class '{cls.__qualname__}' at its top level")
    except ImportError as exc:
        raise _Refused(reasons + [f"block '{name}': its class cannot be imported by name: {exc}"]) from None
    arguments, passed = _arguments(block, reasons)
    if reasons:
        raise _Refused(reasons)
    try:
        literal = {key: _literal(value, f"argument '{key}'") for key, value in arguments.items()}
    except _NotLiteral as exc:
        raise _Refused(
            [
                f"block '{name}' ({cls.__name__}): {exc}; an FMU rebuilds its block from plain "
                "literals (numbers, strings, lists, dataclasses of them)"
            ]
        ) from None
    factory = any(_has_dataclass(v) for v in literal.values())
    try:
        candidate = Rebuild(name, target=target, arguments=literal) if factory else cls(name, **literal)
    except Exception as exc:
        raise _Refused(
            [
                f"block '{name}' ({cls.__name__}) cannot be rebuilt from its arguments "
                f"{_summary(literal)}: {type(exc).__name__}: {exc}"
            ]
        ) from None
    for parameter in block.parameters.values():  # parameters that are no constructor argument
        if parameter.name in passed:
            continue
        value = block.parameter(parameter.name)
        if _same(value, candidate.parameter(parameter.name)):
            continue
        if parameter.structural or exposed_value(value) is None:
            reasons.append(
                f"block '{name}': parameter '{parameter.name}' = {value!r} is no constructor argument "
                "and cannot be set in the FMU (structural or not an FMI value)"
            )
            continue
        try:
            candidate.set_parameter(parameter.name, value)
        except Exception as exc:
            reasons.append(f"block '{name}': parameter '{parameter.name}' cannot be set to {value!r}: {exc}")
    differences = _differences(block, candidate)
    if differences:
        reasons.append(
            f"block '{name}' ({cls.__name__}) rebuilt from {_summary(literal)} differs from the "
            f"block in the diagram in: {', '.join(differences)}; it cannot be exported faithfully"
        )
    if reasons:
        raise _Refused(reasons)
    component = _Component(name, block, model_name=cls.__name__)
    if factory:
        component.target, component.arguments = f"{__name__}:Rebuild", {"target": target, "arguments": literal}
    else:
        component.target, component.arguments = target, literal
    for ports, mapping in ((block.input_ports, component.inputs), (block.output_ports, component.outputs)):
        for port in ports.values():
            mapping[port.name] = element_names(port.name, port_shape(port.size))
            component.types[port.name] = "Real"
    for parameter in block.parameters.values():
        array = exposed_value(parameter.value)
        if parameter.structural or array is None:
            continue
        kind = "String" if array.dtype == object else {"b": "Boolean", "f": "Real"}.get(array.dtype.kind, "Integer")
        for variable, value in zip(element_names(parameter.name, array.shape), array.reshape(-1)):
            component.bindings.append((variable, kind, _value_text(kind, value)))
    return component


def _arguments(block: Block, reasons: list[str]) -> tuple[dict[str, Any], set[str]]:
    """The constructor arguments of ``block`` by the rule, and the parameter names among them."""
    cls = type(block)
    signature = inspect.signature(cls.__init__)
    arguments: dict[str, Any] = {}
    recorded = block.constructor_arguments
    if recorded is not None:
        for index, (key, parameter) in enumerate(signature.parameters.items()):
            if index < 2 or key not in recorded:
                continue  # self and the name
            value = recorded[key]
            if parameter.kind is inspect.Parameter.VAR_POSITIONAL:
                if value:
                    reasons.append(
                        f"block '{block.name}': positional arguments {value!r} of *{key} cannot be passed by keyword"
                    )
            elif parameter.kind is inspect.Parameter.VAR_KEYWORD:
                arguments.update(value)
            else:
                arguments[key] = value
    keywords = _keywords(cls)
    passed = set()
    for name in block.parameters:
        if name in keywords:
            arguments[name] = block.parameter(name)
            passed.add(name)
    if "period" in keywords and "period" not in block.parameters:
        arguments["period"] = block.period
    return arguments, passed


def _keywords(cls: type) -> set[str]:
    """The keywords the constructor of ``cls`` takes besides the name, following ``**kwargs`` to the
    next ``__init__`` up the classes (where it is assumed to be passed on)."""
    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None or klass is object:
            continue
        parameters = list(inspect.signature(init).parameters.values())[2:]
        names.update(
            p.name
            for p in parameters
            if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        )
        if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
            break
    return names


# ----- literals and dataclasses ----------------------------------------------------------------
class _NotLiteral(Exception):
    pass


def _literal(value: Any, where: str) -> Any:
    """``value`` as a plain literal for ``block_spec.txt``: arrays -> lists, numpy scalars -> Python
    numbers, dataclasses -> ``{"__dataclass__": "MODULE:CLASS", "fields": {...}}``."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise _NotLiteral(f"{where} = {value!r} is not finite")
        return value
    if isinstance(value, np.generic):
        return _literal(value.item(), where)
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise _NotLiteral(f"{where} is an array of {value.dtype}")
        return _literal(value.tolist(), where)
    if isinstance(value, (list, tuple)):
        items = [_literal(v, f"{where}[{i}]") for i, v in enumerate(value)]
        return items if isinstance(value, list) else tuple(items)
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise _NotLiteral(f"{where} is a dict with keys that are not strings")
        return {k: _literal(v, f"{where}[{k!r}]") for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if "<locals>" in cls.__qualname__:
            raise _NotLiteral(f"{where} is a {cls.__qualname__}, a dataclass defined inside a function")
        fields = {
            f.name: _literal(getattr(value, f.name), f"{where}.{f.name}") for f in dataclasses.fields(value) if f.init
        }
        return {_DATACLASS: f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    raise _NotLiteral(f"{where} is a {type(value).__name__} ({value!r:.60}), not a literal")


def _has_dataclass(value: Any) -> bool:
    if isinstance(value, dict):
        return _DATACLASS in value or any(_has_dataclass(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_has_dataclass(v) for v in value)
    return False


def decode_arguments(value: Any) -> Any:
    """The inverse of the dataclass encoding of ``_literal``: encoded dataclasses are built again."""
    if isinstance(value, dict):
        if _DATACLASS in value:
            cls = _load(value[_DATACLASS])
            return cls(**{k: decode_arguments(v) for k, v in value["fields"].items()})
        return {k: decode_arguments(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode_arguments(v) for v in value]
    if isinstance(value, tuple):
        return tuple(decode_arguments(v) for v in value)
    return value


def _load(target: str) -> Any:
    module, _, qualname = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


class Rebuild(Block):
    """A factory the FMU's ``block_spec.txt`` can name when a constructor argument is a dataclass:
    ``Rebuild(name, target="MODULE:CLASS", arguments={...})`` decodes the arguments
    (``decode_arguments``) and returns ``CLASS(name, **arguments)`` itself, not a ``Rebuild``."""

    def __new__(cls, name: str, *, target: str, arguments: Mapping[str, Any]):
        block_class = _load(target)
        if not (isinstance(block_class, type) and issubclass(block_class, Block)):
            raise CosimError(f"{target} is not a block class")
        return block_class(name, **decode_arguments(dict(arguments)))


def _summary(arguments: Mapping[str, Any]) -> str:
    text = ", ".join(f"{k}={v!r}" for k, v in arguments.items())
    return "(" + (text if len(text) <= 200 else text[:200] + "...") + ")"


# ----- comparing a rebuilt block with the original ---------------------------------------------
def _differences(original: Block, rebuilt: Block) -> list[str]:
    """The attributes of ``rebuilt`` that differ from those of ``original`` (deep comparison), but for
    the arguments each was made with (the rebuilt one's are literals: how it was made, not what it is)."""
    ours, theirs = ({k: v for k, v in vars(b).items() if k != CONSTRUCTOR_ARGUMENTS} for b in (original, rebuilt))
    seen: set[tuple[int, int]] = {(id(original), id(rebuilt))}
    return [
        key
        for key in sorted(set(ours) | set(theirs))
        if key not in ours or key not in theirs or not _same(ours[key], theirs[key], seen)
    ]


def _same(a: Any, b: Any, seen: set[tuple[int, int]] | None = None) -> bool:
    """Deep equality: arrays by dtype, shape and values (NaN equals NaN), containers and objects
    by their contents, functions by identity, bound methods by function and owner."""
    seen = set() if seen is None else seen
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (int, str, bytes, bool, complex, type(None))):
        return a == b
    if isinstance(a, np.ndarray):
        if a.dtype != b.dtype or a.shape != b.shape:
            return False
        if a.dtype == object:
            return all(_same(x, y, seen) for x, y in zip(a.reshape(-1), b.reshape(-1)))
        return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, np.generic):
        return _same(a.item(), b.item(), seen)
    key = (id(a), id(b))
    if key in seen:
        return True
    seen.add(key)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y, seen) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k], seen) for k in a)
    if isinstance(a, (set, frozenset)):
        return a == b
    if inspect.ismethod(a):
        return a.__func__ is b.__func__ and _same(a.__self__, b.__self__, seen)
    if callable(a) and not hasattr(a, "__dict__") or inspect.isfunction(a) or inspect.isbuiltin(a):
        return False  # distinct functions
    if dataclasses.is_dataclass(a):
        return all(_same(getattr(a, f.name), getattr(b, f.name), seen) for f in dataclasses.fields(a))
    if hasattr(a, "__dict__") and vars(a).keys() == vars(b).keys():
        if not all(_same(vars(a)[k], vars(b)[k], seen) for k in vars(a)):
            return False
        slots = [s for klass in type(a).__mro__ for s in getattr(klass, "__slots__", ())]
        return all(_same(getattr(a, s, None), getattr(b, s, None), seen) for s in slots if s != "__dict__")
    try:
        return bool(a == b)
    except Exception:
        return False


# ----- values and times in the files -----------------------------------------------------------
def _value_text(kind: str, value: Any) -> str:
    if kind == "Real":
        value = float(value)
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "INF" if value > 0 else "-INF"
        return repr(value)
    if kind == "Boolean":
        return "true" if bool(value) else "false"
    if kind == "Integer":
        return str(int(value))
    return str(value)


def _nanosecond_problems(what: str, seconds: float) -> list[str]:
    """libcosim counts time in whole nanoseconds."""
    ns = seconds * 1e9
    if not (math.isfinite(ns) and ns >= 1 and abs(ns - round(ns)) <= 1e-6 * max(1.0, ns)):
        return [f"{what} = {seconds!r} s is not a whole number of nanoseconds, which libcosim's time needs"]
    return []


def seconds_for_libcosim(seconds: float) -> str:
    """``seconds`` as text that libcosim reads as the intended whole number of nanoseconds: it
    truncates ``double * 1e9`` (``cosim::to_duration``), so where the product falls just below the
    integer the next double up is written (the difference is below 1e-16 relative)."""
    target = round(seconds * 1e9)
    value = seconds
    while int(value * 1e9) < target:
        value = math.nextafter(value, math.inf)
    return repr(value)


# ----- connections -----------------------------------------------------------------------------
def _endpoint(text: str) -> tuple[str, str, int | None]:
    """``"block.port"`` or ``"block.port[i]"`` (0-based element) -> (block, port, i or None)."""
    whole, index = split_element(text)
    block, port = split_port(whole)
    return block, port, index


def _connections(
    diagram: Diagram, components: Mapping[str, _Component], problems: list[str]
) -> list[tuple[str, str, str, str]]:
    """The element connections ``(start component, start connector, end component, end connector)``;
    marks the connected inputs of each component (only those get connectors)."""
    pairs: list[tuple[str, str, str, str]] = []
    used: dict[str, set[str]] = {name: set() for name in components}
    for source, destination in diagram.connections:
        try:
            (sb, sp, si), (db, dp, di) = _endpoint(source), _endpoint(destination)
        except ValueError as exc:
            problems.append(f"connection {source} -> {destination}: {exc}")
            continue
        if sb not in components or db not in components:
            continue  # the block itself was refused
        start, end = components[sb], components[db]
        outs = start.outputs[sp] if si is None else [start.outputs[sp][si]]
        ins = end.inputs[dp] if di is None else [end.inputs[dp][di]]
        if start.types[sp] != end.types[dp]:
            problems.append(
                f"connection {source} -> {destination}: {start.types[sp]} into {end.types[dp]}; "
                "system files connect variables of one type"
            )
            continue
        for out, into in zip(outs, ins):
            pairs.append((sb, out, db, into))
            used[db].add(into)
    for name, component in components.items():
        component.inputs = {port: [n for n in names if n in used[name]] for port, names in component.inputs.items()}
    return pairs


# ----- the files -------------------------------------------------------------------------------
def _q(prefix: str, tag: str) -> str:
    return f"{{{_PREFIXES[prefix]}}}{tag}"


def _system_description(
    diagram: Diagram,
    components: Mapping[str, _Component],
    connections: list[tuple[str, str, str, str]],
    step: float,
    t0: float,
    t_end: float | None,
) -> bytes:
    for prefix, uri in _PREFIXES.items():
        ElementTree.register_namespace(prefix, uri)
    Sub = ElementTree.SubElement
    root = ElementTree.Element(
        _q("ssd", "SystemStructureDescription"), {"version": "1.0", "name": diagram.name, "generationTool": "usm-cosim"}
    )
    system = Sub(
        root, _q("ssd", "System"), {"name": diagram.name, "description": "exported by usm-cosim (cosim export-ssp)"}
    )
    elements = Sub(system, _q("ssd", "Elements"))
    for component in components.values():
        node = Sub(
            elements,
            _q("ssd", "Component"),
            {
                "name": component.name,
                "type": "application/x-fmu-sharedlibrary",
                "source": f"resources/{component.name}.fmu",
            },
        )
        connectors = Sub(node, _q("ssd", "Connectors"))
        for kind, mapping in (("input", component.inputs), ("output", component.outputs)):
            for port, names in mapping.items():
                for variable in names:
                    connector = Sub(connectors, _q("ssd", "Connector"), {"name": variable, "kind": kind})
                    Sub(connector, _q("ssc", component.types[port]))
        if not len(connectors):
            node.remove(connectors)
        if component.bindings:
            binding = Sub(Sub(node, _q("ssd", "ParameterBindings")), _q("ssd", "ParameterBinding"))
            values = Sub(binding, _q("ssd", "ParameterValues"))
            parameter_set = Sub(values, _q("ssv", "ParameterSet"), {"version": "1.0", "name": "default"})
            parameters = Sub(parameter_set, _q("ssv", "Parameters"))
            for variable, kind, text in component.bindings:
                Sub(Sub(parameters, _q("ssv", "Parameter"), {"name": variable}), _q("ssv", kind), {"value": text})
        if component.period is not None:
            annotation = Sub(Sub(node, _q("ssd", "Annotations")), _q("ssc", "Annotation"), {"type": OSP_ANNOTATION})
            Sub(annotation, _q("osp", "StepSizeHint"), {"value": seconds_for_libcosim(component.period)})
    if connections:
        links = Sub(system, _q("ssd", "Connections"))
        for start, out, end, into in connections:
            Sub(
                links,
                _q("ssd", "Connection"),
                {"startElement": start, "startConnector": out, "endElement": end, "endConnector": into},
            )
    experiment = {"startTime": repr(float(t0))}
    if t_end is not None:
        experiment["stopTime"] = repr(float(t_end))
    experiment_node = Sub(root, _q("ssd", "DefaultExperiment"), experiment)
    annotation = Sub(Sub(experiment_node, _q("ssd", "Annotations")), _q("ssc", "Annotation"), {"type": OSP_ANNOTATION})
    Sub(
        Sub(annotation, _q("osp", "Algorithm")),
        _q("osp", "FixedStepAlgorithm"),
        {"baseStepSize": seconds_for_libcosim(step)},
    )
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)


def _osp_structure(
    components: Mapping[str, _Component],
    connections: list[tuple[str, str, str, str]],
    step: float,
    t0: float,
    t_end: float | None,
) -> bytes:
    Sub = ElementTree.SubElement

    def q(tag: str) -> str:  # the default namespace is written as an attribute (ElementTree cannot
        return tag  # write a default namespace with unqualified attributes)

    root = ElementTree.Element(q("OspSystemStructure"), {"xmlns": OSP_NS, "version": "0.1"})
    Sub(root, q("StartTime")).text = repr(float(t0))
    if t_end is not None:  # optional in the OSP schema, which libcosim validates against
        Sub(root, q("EndTime")).text = repr(float(t_end))
    Sub(root, q("BaseStepSize")).text = seconds_for_libcosim(step)
    Sub(root, q("Algorithm")).text = "fixedStep"  # libcosim 0.11 needs it (its schema default is not applied)
    simulators = Sub(root, q("Simulators"))
    for component in components.values():
        attributes = {"name": component.name, "source": f"{component.name}.fmu"}
        if component.period is not None:
            attributes["stepSize"] = seconds_for_libcosim(component.period)
        simulator = Sub(simulators, q("Simulator"), attributes)
        if component.bindings:
            initial = Sub(simulator, q("InitialValues"))
            for variable, kind, text in component.bindings:
                Sub(Sub(initial, q("InitialValue"), {"variable": variable}), q(kind), {"value": text})
    if connections:
        links = Sub(root, q("Connections"))
        for start, out, end, into in connections:
            link = Sub(links, q("VariableConnection"))
            Sub(link, q("Variable"), {"simulator": start, "name": out})
            Sub(link, q("Variable"), {"simulator": end, "name": into})
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
