"""FMI model variables as block ports and parameters: grouping, types, shapes, starts, dependencies.

Scalar variables that form a proper array -- ``x[1]`` .. ``x[n]`` or ``x[0]`` .. ``x[n-1]``
(``K[i,j]``: a full box from 1 or from 0), one type -- are one group named ``x`` of that shape;
an FMI 3.0 array variable (``<Dimension>``) is a group of its own shape; any other variable is a
scalar group of its own: a lone ``k``, and each of indexed names that are no proper array (a gap
``x[1]``, ``x[3]``; mixed types): ``x_1_``, ``x_3_``. Names that are not identifiers (``body.v``)
get ``_`` for the offending characters (a name taken already: ``_2``, ...). A group keeps the FMI
names of its values (``Group.element_names``): ports carry them (``Port.element_names``), so
results, ``--set``, plots and connections use the FMU's own names (docs/fmu.md, "Names").

=========================================  ============  ====================================
FMI type                                   port type     values
=========================================  ============  ====================================
Real (1.0, 2.0), Float64, Float32 (3.0)    ``real``      float64 (a Float32 exactly)
Integer, Enumeration, Int8 .. UInt64       ``integer``   int64 (a UInt64 above 2**63 - 1 is an
                                                         error when it is read)
Boolean                                    ``boolean``   bool
String, Binary (3.0)                       --            parameters only (``str``, ``bytes``);
                                                         inputs and outputs of these types are
                                                         left at their start values, not ports
Clock (3.0)                                --            unsupported: ``FmuUnsupportedError``
=========================================  ============  ====================================
"""

from __future__ import annotations

import dataclasses
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from cosim.fmi.errors import FmuFileError

PORT_TYPE = {
    "Real": "real",
    "Float64": "real",
    "Float32": "real",
    "Boolean": "boolean",
    "Integer": "integer",
    "Enumeration": "integer",
    **{f"{sign}Int{bits}": "integer" for sign in ("", "U") for bits in (8, 16, 32, 64)},
}
"""FMI variable type -> the type of the port it becomes."""

VALUE_TYPES = ("String", "Binary")
"""FMI types that are parameters only (the framework's ports carry numbers)."""

FEEDTHROUGH = ("declared", "none", "all")

_ELEMENT = re.compile(r"^(?P<base>.+?)\[(?P<index>\d+(?:,\d+)*)\]$")


def port_name(base: str) -> str:
    """An FMI name (without index) as a port or parameter name: non-identifier characters -> '_'."""
    name = re.sub(r"\W", "_", base)
    return f"_{name}" if name[0].isdigit() else name


@dataclass(frozen=True)
class Group:
    """FMI variables that form one port or parameter ``name``: ``variables`` in row-major order,
    their values ``shape`` (``()`` for a scalar), ``n_values`` in all."""

    name: str
    fmi_type: str
    shape: tuple[int, ...]
    variables: tuple[Any, ...]

    @property
    def value_references(self) -> tuple[int, ...]:
        return tuple(v.valueReference for v in self.variables)

    @property
    def element_names(self) -> tuple[str, ...] | None:
        """The FMI names of the values, row-major (``("q[1]", "q[2]")``, ``("body.v",)``); None
        for an FMI 3.0 array variable, whose elements have no names of their own."""
        if len(self.variables) == 1 and self.first.shape:
            return None
        return tuple(v.name for v in self.variables)

    @property
    def n_values(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    @property
    def port_type(self) -> str | None:
        return PORT_TYPE.get(self.fmi_type)

    @property
    def first(self) -> Any:
        return self.variables[0]

    @property
    def variability(self) -> str:
        return self.first.variability

    @property
    def unit(self) -> str:
        return variable_unit(self.first) or "1"

    @property
    def description(self) -> str:
        return self.first.description or ""

    def starts(self) -> list[Any] | None:
        """The start values, flat, as Python values of the FMI type (None when any is missing)."""
        values: list[Any] = []
        for variable in self.variables:
            if variable.start is None:
                return None
            text = variable.start
            parts = text.split() if variable.shape and self.fmi_type not in ("String",) else [text]
            values.extend(parse_value(self.fmi_type, part) for part in parts)
        return values if len(values) == self.n_values else None


def variable_unit(variable: Any) -> str | None:
    """The unit of an FMI variable (fmpy's): its own, else its declared type's; None if neither."""
    return variable.unit or getattr(variable.declaredType, "unit", None)


def parse_value(fmi_type: str, text: Any) -> Any:
    """A start value as written in modelDescription.xml, as a Python value of its FMI type."""
    if not isinstance(text, str):
        return text
    if fmi_type in ("Real", "Float64", "Float32"):
        return float(text)
    if PORT_TYPE.get(fmi_type) == "integer":
        return int(text)
    if fmi_type == "Boolean":
        return text.strip() in ("true", "1")
    if fmi_type == "Binary":
        return bytes.fromhex(text.strip())
    return text


def group_variables(variables: Iterable[Any], fmu: Path, instance: str) -> dict[str, Group]:
    """Group the FMI ``variables`` by base name (see the module docstring), in order of appearance.

    Scalars ``x[i]`` (``K[i,j]``) of one type whose indices fill a box from 0 or from 1 in every
    dimension, each index once, form the array group ``x``; any other set of indexed names (a
    gap, mixed origins or types, a plain ``x`` beside them) stays one scalar group per variable,
    named ``port_name`` of its whole name (``x[3]`` -> ``x_3_``). Names that collide after that
    get ``_2``, ``_3``, ... No valid FMU is refused for its names.
    """
    members: dict[str, list[tuple[tuple[int, ...], Any]]] = defaultdict(list)
    for variable in variables:
        match = None if variable.shape else _ELEMENT.match(variable.name)
        if match:
            members[match["base"]].append((tuple(int(i) for i in match["index"].split(",")), variable))
        else:
            members[variable.name].append(((), variable))
    groups: dict[str, Group] = {}
    for base, entries in members.items():
        array = _array_group(entries)
        if array is not None:
            shape, ordered = array
            _add_group(groups, Group(port_name(base), ordered[0].type, shape, tuple(ordered)))
            continue
        for _, variable in entries:
            shape = tuple(int(n) for n in variable.shape) if variable.shape else ()
            if not all(n >= 1 for n in shape):
                raise FmuFileError(
                    f"array variable '{variable.name}' has an empty dimension {shape}", fmu=fmu, instance=instance
                )
            _add_group(groups, Group(port_name(variable.name), variable.type, shape, (variable,)))
    return groups


def _array_group(entries: list[tuple[tuple[int, ...], Any]]) -> tuple[tuple[int, ...], list[Any]] | None:
    """(shape, variables in row-major order) when ``entries`` (index, variable) are a proper
    array: indexed scalars of one type and one number of dimensions that fill a box from 0 or from
    1, each index once; else None."""
    indices = [index for index, _ in entries]
    if not indices[0] or len({len(i) for i in indices}) != 1 or len({v.type for _, v in entries}) != 1:
        return None
    origin = min(min(index) for index in indices)
    if origin not in (0, 1):
        return None
    shape = tuple(max(i[d] for i in indices) - origin + 1 for d in range(len(indices[0])))
    expected = {tuple(d + origin for d in index) for index in np.ndindex(*shape)}
    if len(indices) != len(expected) or set(indices) != expected:
        return None
    return shape, [v for _, v in sorted(entries, key=lambda entry: entry[0])]


def _add_group(groups: dict[str, Group], group: Group) -> None:
    """Add ``group`` under its name, or under ``name_2``, ``name_3``, ... when that is taken."""
    name, n = group.name, 1
    while name in groups:
        n += 1
        name = f"{group.name}_{n}"
    groups[name] = dataclasses.replace(group, name=name)


def output_dependencies(
    md: Any, inputs: dict[str, Group], outputs: dict[str, Group], feedthrough: str
) -> tuple[dict[str, tuple[str, ...]], list[str]]:
    """Output port -> the input ports it depends on directly, and the outputs without dependency
    information in the FMU.

    ``feedthrough``: "declared" takes the FMU's ModelStructure where an output declares its
    dependencies and no direct feedthrough where it does not (FMI 1.0; FMI 2.0/3.0 outputs without a
    ``dependencies`` attribute: their values come from the last doStep, as other masters take
    them); "none" declares no feedthrough at all; "all" makes every output depend on every input
    (FMI 2.0's reading of a missing attribute).
    """
    if feedthrough not in FEEDTHROUGH:
        raise ValueError(f"feedthrough must be one of {', '.join(FEEDTHROUGH)}, got {feedthrough!r}")
    port_of_input = {id(v): name for name, group in inputs.items() for v in group.variables}
    declared: dict[int, list | None] = {id(unknown.variable): unknown.dependencies for unknown in md.outputs}
    deps, undeclared = {}, []
    for name, group in outputs.items():
        lists = [declared.get(id(v)) for v in group.variables]
        if any(d is None for d in lists):
            undeclared.append(name)
        if feedthrough == "all":
            deps[name] = tuple(inputs)
        elif feedthrough == "none" or any(d is None for d in lists):
            deps[name] = ()
        else:
            needed = {port_of_input[id(v)] for d in lists for v in d if id(v) in port_of_input}
            deps[name] = tuple(p for p in inputs if p in needed)
    return deps, undeclared
