"""An Open Simulation Platform ``OspSystemStructure.xml`` read into a ``Diagram``, as libcosim
(``cosim::load_osp_config``) reads it; ``cosim.ssp.read.read_system`` calls ``read_osp``.

==========================================  ======================================================
OspSystemStructure.xml                      diagram
==========================================  ======================================================
``<StartTime>``, ``<EndTime>``              ``simulation["t0"]``, ``simulation["t_end"]`` [s]
``<BaseStepSize>``                          ``simulation["step"]`` [s]
``<Algorithm>``                             ``fixedStep`` or ``ecco`` (case as libcosim: any);
                                            anything else is an error naming the file and it
``<Algorithm>ecco`` with                    ``simulation["method"] = "ecco"`` (``cosim.master.ecco``):
``<EccoConfiguration>``                     ``StepSize`` -> ``step`` (``BaseStepSize`` is then unused,
                                            as in libcosim), ``SafetyFactor`` -> ``safety_factor``,
                                            ``Minimum/MaximumStepSize`` -> ``min_step``/``max_step``,
                                            ``Minimum/MaximumChangeRate`` -> ``min_change_rate``/
                                            ``max_change_rate``, ``Proportional/IntegralGain`` ->
                                            ``p_gain``/``i_gain``, ``Relative/AbsoluteTolerance`` ->
                                            ``rtol``/``atol``; all ten required, as libcosim's schema
                                            asks; another element is an error naming it
``powerBond="name"`` on two                 ``simulation["power_bonds"]``: a ``PowerBond`` of the two
``<VariableConnection>`` (or                connections of that name. The first one's input is side
``<VariableGroupConnection>``)              a's input and its output side b's output; the second's
                                            input is b's, its output a's (libcosim's assignment). A
                                            ``causality`` attribute must match the FMU's; libcosim
                                            requires it on both variables of a VariableConnection
                                            and cannot read group bonds (ours: optional, and groups
                                            pair element by element); libcosim 0.0.6 refuses a file
                                            with more than one bond, ours reads any number
``<Simulator source= stepSize=>``           ``FmuBlock`` (``period`` = ``stepSize`` [s]); source a
                                            path relative to the file, a ``file:`` URI, or
                                            ``proxyfmu://localhost?file=X.fmu``: hosted out of
                                            process (``FmuBlock(..., isolate=True)``)
``<InitialValue variable=>``                ``FmuBlock.set_variable``: a parameter, an input's
                                            start, a state's start
``<VariableConnection>``                    ``connect`` output -> input (either order in the file)
``<VariableGroupConnection>``               a ``connect`` per variable pair of the two groups
``<LinearTransformation factor offset>``    ``Affine`` (signals ``in``, ``out``)
``<Sum inputCount>``                        ``Sum`` (signals ``in[0]`` .. ``in[n-1]``, ``out``)
``<VectorSum inputCount dimension>``        ``Sum`` of vectors (signal groups ``in[i]``, ``out``;
                                            signals ``in[i][j]``, ``out[j]``); numericType real
``<SignalConnection>``                      ``connect`` between a signal and a variable
``<SignalGroupConnection>``                 ``connect`` between a signal group and a variable group
==========================================  ======================================================

Variable groups come from each model's ``<modelName>_OspModelDescription.xml`` (the OSP interface
specification, osp-is), looked up as libcosim does: beside the FMU, else beside the system file.
A group is an element named by its type (``<Force name="...">``, ``<LinearVelocity>``,
``<LinearMechanicalPort>``, ``<Generic>`` ...) holding ``<Variable ref=...>`` and nested groups; a
connection or a signal group names a top-level group or, failing that, a nested one (depth
first, as libcosim). Two connected groups must be of the same type and size: their variables pair
in order, their nested groups by type (in order within a type; libcosim pairs nested groups by
position only, which is the same where both files list them alike). A pair joins an output to an
input, in whichever direction the FMUs declare.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable
from urllib.parse import parse_qs, unquote, urlparse
from xml.etree import ElementTree

from cosim.core.diagram import Diagram
from cosim.fmi.block import FmuBlock
from cosim.master.ecco import PowerBond
from cosim.fmi.errors import FmuError
from cosim.fmi.variables import port_name
from cosim.library import Affine, Sum

LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
ECCO_ELEMENTS = {
    "SafetyFactor": "safety_factor",
    "StepSize": "step",
    "MinimumStepSize": "min_step",
    "MaximumStepSize": "max_step",
    "MinimumChangeRate": "min_change_rate",
    "MaximumChangeRate": "max_change_rate",
    "ProportionalGain": "p_gain",
    "IntegralGain": "i_gain",
    "RelativeTolerance": "rtol",
    "AbsoluteTolerance": "atol",
}
"""``<EccoConfiguration>``'s elements (libcosim's schema: each once) -> the ``Simulation`` keys."""


def local(tag: str) -> str:
    """An XML tag without its namespace."""
    return tag.rsplit("}", 1)[-1]


# ----- variable groups (OspModelDescription.xml) -----------------------------------------------------
@dataclass
class VariableGroup:
    """One OSP variable group: its ``type`` (the element's name), ``name``, its variables in
    order and its nested groups."""

    type: str
    name: str
    variables: list[str] = field(default_factory=list)
    groups: list["VariableGroup"] = field(default_factory=list)


class GroupMismatch(ValueError):
    """Two variable groups that cannot be connected (the message names both)."""


def read_variable_groups(path: Path) -> dict[str, VariableGroup]:
    """The top-level variable groups of an OspModelDescription.xml, by name."""
    root = ElementTree.parse(path).getroot()
    container = next((child for child in root if local(child.tag) == "VariableGroups"), None)
    return {} if container is None else {g.name: g for g in map(_group, container)}


def _group(element: ElementTree.Element) -> VariableGroup:
    group = VariableGroup(local(element.tag), element.get("name", ""))
    for child in element:
        if local(child.tag) == "Variable":
            group.variables.append(child.get("ref", ""))
        else:
            group.groups.append(_group(child))
    return group


def find_group(groups: dict[str, VariableGroup], name: str) -> VariableGroup | None:
    """The group ``name``: a top-level one, else the first nested one found depth first."""
    if name in groups:
        return groups[name]
    for group in groups.values():
        found = find_group({g.name: g for g in group.groups}, name)
        if found is not None:
            return found
    return None


def pair_variables(a: VariableGroup, b: VariableGroup, label_a: str, label_b: str) -> list[tuple[str, str]]:
    """The variable pairs (a's, b's) that connect group ``a`` to group ``b``; ``GroupMismatch``
    naming both (``label_a``, ``label_b``) when their types or sizes differ, here or nested."""
    if a.type != b.type:
        raise GroupMismatch(f"'{label_a}' is a {a.type} and '{label_b}' a {b.type}: groups of different types")
    if len(a.variables) != len(b.variables):
        raise GroupMismatch(
            f"'{label_a}' has {len(a.variables)} variable(s) and '{label_b}' {len(b.variables)}: "
            f"{a.type} groups of different sizes"
        )
    pairs = list(zip(a.variables, b.variables))
    for kind in dict.fromkeys(g.type for g in a.groups + b.groups):
        nested_a = [g for g in a.groups if g.type == kind]
        nested_b = [g for g in b.groups if g.type == kind]
        if len(nested_a) != len(nested_b):
            raise GroupMismatch(
                f"'{label_a}' has {len(nested_a)} nested {kind} group(s) and '{label_b}' {len(nested_b)}: "
                f"{a.type} groups of different structure"
            )
        for x, y in zip(nested_a, nested_b):
            pairs += pair_variables(x, y, f"{label_a}.{x.name}", f"{label_b}.{y.name}")
    return pairs


# ----- functions ---------------------------------------------------------------------------------------
@dataclass
class Function:
    """A libcosim function as a block: its signals and signal groups as diagram ports
    (``"block.port"`` or ``"block.port[j]"``) with their causality."""

    block: Any
    signals: dict[str, tuple[str, str]]
    groups: dict[str, list[tuple[str, str]]] = field(default_factory=dict)


def make_function(element: ElementTree.Element, name: str) -> Function:
    """The block ``name`` of a ``<Functions>`` child; ``ValueError`` naming what is wrong."""
    kind = local(element.tag)
    if kind == "LinearTransformation":
        block = Affine(name, factor=_number(element, "factor", 1.0), offset=_number(element, "offset", 0.0))
        return Function(block, {"in": (f"{name}.u", "input"), "out": (f"{name}.y", "output")})
    if kind not in ("Sum", "VectorSum"):
        raise ValueError(f"unknown function type <{kind}> (libcosim's: LinearTransformation, Sum, VectorSum)")
    count = _count(element, "inputCount")
    if kind == "Sum":
        block = Sum(name, "+" * count)
        signals = {f"in[{i}]": (f"{name}.u{i + 1}", "input") for i in range(count)}
        return Function(block, {**signals, "out": (f"{name}.y", "output")})
    if element.get("numericType", "real") != "real":
        raise ValueError(f"numericType '{element.get('numericType')}' is not supported (real only)")
    dimension = _count(element, "dimension")
    block = Sum(name, "+" * count, size=dimension)
    ports = {f"in[{i}]": (f"u{i + 1}", "input") for i in range(count)} | {"out": ("y", "output")}
    groups = {
        signal: [(f"{name}.{port}" if dimension == 1 else f"{name}.{port}[{j}]", causality) for j in range(dimension)]
        for signal, (port, causality) in ports.items()
    }
    signals = {f"{signal}[{j}]": end for signal, ends in groups.items() for j, end in enumerate(ends)}
    return Function(block, signals, groups)


def _number(element: ElementTree.Element, attribute: str, default: float) -> float:
    text = element.get(attribute)
    try:
        return default if text is None else float(text)
    except ValueError:
        raise ValueError(f"{attribute}='{text}' is not a number") from None


def _count(element: ElementTree.Element, attribute: str) -> int:
    text = element.get(attribute)
    if text is None or not text.strip().isdigit() or int(text) < 1:
        raise ValueError(f"{attribute}='{text}' must be a whole number of at least 1")
    return int(text)


# ----- sources -----------------------------------------------------------------------------------------
def simulator_source(source: str, base: Path) -> tuple[Path, bool]:
    """The FMU file of a simulator's ``source`` and whether it is hosted out of process
    (``proxyfmu://localhost?file=X.fmu``); ``ValueError`` for what cannot be run here."""
    parsed = urlparse(source)
    if parsed.scheme in ("", "file") or len(parsed.scheme) == 1:  # a path (also C:\\...), a file: URI
        return (Path(unquote(parsed.path)) if parsed.scheme == "file" else base / unquote(source)), False
    if parsed.scheme != "proxyfmu":
        raise ValueError(
            f"source '{source}': scheme '{parsed.scheme}' is not supported "
            "(a path, a file: URI or proxyfmu://localhost?file=X.fmu)"
        )
    if (parsed.hostname or "") not in LOCAL_HOSTS:
        raise ValueError(
            f"source '{source}': a proxy on host '{parsed.hostname}' is not supported "
            "(proxyfmu://localhost only: the FMU is hosted here, in a child process)"
        )
    files = parse_qs(parsed.query).get("file")
    if not files:
        raise ValueError(f"source '{source}': no file=... in the query")
    if files[0].startswith("file:"):
        return Path(unquote(urlparse(files[0]).path)), True
    return base / unquote(files[0]), True


def model_name(fmu: Path) -> str:
    """The ``modelName`` of an FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu) as archive:
        return ElementTree.fromstring(archive.read("modelDescription.xml")).get("modelName", "")


# ----- the system ----------------------------------------------------------------------------------------
@dataclass
class OspSystem:
    """An OspSystemStructure read: the diagram, the run defaults and the FMU blocks by name."""

    diagram: Diagram
    simulation: dict[str, Any]
    components: dict[str, FmuBlock]


class OspReader:
    """Reads one OspSystemStructure with the services of ``cosim.ssp.read``'s reader: ``fmu``
    (an ``FmuBlock`` or None), ``add``, ``set`` (a start value) and ``problem``;
    ``parameter_value`` reads an ``<InitialValue>``'s typed value."""

    def __init__(self, reader: Any, path: Path, parameter_value: Callable[[ElementTree.Element], Any]):
        self.reader, self.path, self.parameter_value = reader, path, parameter_value
        self.components: dict[str, FmuBlock] = {}
        self.sources: dict[str, Path] = {}
        self.functions: dict[str, Function] = {}
        self.groups: dict[str, dict[str, VariableGroup] | None] = {}
        self.ns, self.base = "", path.parent  # the file's namespace ("{...}"), the folder of its sources
        self.bond_ends: dict[str, list[tuple[str, list[str], list[str]]]] = {}
        """Power bond name -> per connection of that name: (label, its inputs, its outputs)."""

    def read(self, root: ElementTree.Element, base: Path, simulation: dict[str, Any]) -> OspSystem:
        self.ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
        self.base = base
        ecco = self.check_algorithm(root)
        diagram = Diagram("osp_system")
        for simulator in root.findall(f"{self.ns}Simulators/{self.ns}Simulator"):
            self.simulator(diagram, simulator)
        for element in self.children(root, "Functions"):
            name = element.get("name", "")
            where = f"function <{local(element.tag)} name='{name}'>"
            try:
                function = make_function(element, port_name(name))
            except ValueError as exc:
                self.reader.problem(where, str(exc))
                continue
            if self.reader.add(diagram, function.block, where):
                self.functions[name] = function
        for connection in self.children(root, "Connections"):
            self.connection(diagram, connection)
        self.check_function_inputs(diagram)
        if ecco:
            simulation = {**simulation, **self.ecco_configuration(root), "power_bonds": self.power_bonds()}
        return OspSystem(diagram, simulation, self.components)

    def check_function_inputs(self, diagram: Diagram) -> None:
        """Every input signal of a function is connected (libcosim refuses the file otherwise)."""
        fed = {destination for _, destination in diagram.connections}
        for name, function in self.functions.items():
            missing = [
                s for s, (port, causality) in function.signals.items() if causality == "input" and port not in fed
            ]
            if missing:
                self.reader.problem(f"function '{name}'", f"input signal(s) {', '.join(missing)} not connected")

    def children(self, root: ElementTree.Element, tag: str) -> list[ElementTree.Element]:
        """The children of ``root``'s element ``tag`` (none when it is missing)."""
        found = root.find(f"{self.ns}{tag}")
        return [] if found is None else list(found)

    def check_algorithm(self, root: ElementTree.Element) -> bool:
        """True for ``ecco``, False for ``fixedStep`` (and, after a problem, for anything else)."""
        name = osp_algorithm(root)
        if name.lower() not in ("fixedstep", "ecco"):
            self.reader.problem("<Algorithm>", f"unknown algorithm '{name}' (libcosim's: fixedStep, ecco)")
        return name.lower() == "ecco"

    def ecco_configuration(self, root: ElementTree.Element) -> dict[str, Any]:
        """The ``Simulation`` settings of ``<EccoConfiguration>`` (see the module docstring)."""
        where = "<EccoConfiguration>"
        element = root.find(f"{self.ns}EccoConfiguration")
        if element is None:
            self.reader.problem(where, "missing: <Algorithm>ecco</Algorithm> needs its ten settings (as libcosim does)")
            return {"method": "ecco"}
        settings: dict[str, Any] = {"method": "ecco"}
        for child in element:
            tag, text = local(child.tag), (child.text or "").strip()
            if tag not in ECCO_ELEMENTS:
                self.reader.problem(where, f"unknown element <{tag}> (libcosim's: {', '.join(ECCO_ELEMENTS)})")
            elif ECCO_ELEMENTS[tag] in settings:
                self.reader.problem(where, f"<{tag}> is given more than once")
            else:
                try:
                    settings[ECCO_ELEMENTS[tag]] = float(text)
                except ValueError:
                    self.reader.problem(where, f"<{tag}> '{text}' is not a number")
                    settings[ECCO_ELEMENTS[tag]] = None
        missing = [tag for tag, key in ECCO_ELEMENTS.items() if key not in settings]
        if missing:
            self.reader.problem(where, f"missing {', '.join(f'<{t}>' for t in missing)} (libcosim requires all ten)")
        return {key: value for key, value in settings.items() if value is not None}

    def power_bonds(self) -> list[dict[str, Any]]:
        """The bonds of the ``powerBond`` connections, as plain mappings (``PowerBond.plain``)."""
        bonds = []
        for name, connections in self.bond_ends.items():
            where = f"power bond '{name}'"
            if len(connections) != 2:
                self.reader.problem(
                    where,
                    f"named on {len(connections)} connection(s) ({'; '.join(c[0] for c in connections)}); a bond is "
                    "exactly two: the effort one way and the flow the other",
                )
                continue
            (_, inputs_1, outputs_1), (_, inputs_2, outputs_2) = connections
            bonds.append(PowerBond(name, (inputs_1, outputs_2), (inputs_2, outputs_1)).plain())
        if not bonds and not self.bond_ends:
            self.reader.problem(
                "<Algorithm>",
                "ecco needs power bonds: no connection has a powerBond attribute (two connections of one bond "
                "name, with the causality of each variable)",
            )
        return bonds

    def simulator(self, diagram: Diagram, element: ElementTree.Element) -> None:
        name = element.get("name", "")
        where = f"simulator '{name}'"
        try:
            fmu, isolate = simulator_source(element.get("source", ""), self.base)
        except ValueError as exc:
            self.reader.problem(where, str(exc))
            return
        step = element.get("stepSize")
        try:
            period = float(step) if step else None
        except ValueError:
            self.reader.problem(where, f"stepSize='{step}' is not a number [s]")
            return
        block = self.reader.fmu(fmu, name, where, period, isolate=isolate or None)
        if block is None or not self.reader.add(diagram, block, where):
            return
        self.components[name], self.sources[name] = block, fmu
        for initial in element.findall(f"{self.ns}InitialValues/{self.ns}InitialValue"):
            self.reader.set(block, initial.get("variable", ""), self.parameter_value(initial), where)

    # ----- connections -----------------------------------------------------------------------------
    def connection(self, diagram: Diagram, element: ElementTree.Element) -> None:
        kind = local(element.tag)
        ends = [(child.get("simulator") or child.get("function") or "", child.get("name", "")) for child in element]
        label = f"<{kind}> " + " -- ".join(".".join(e) for e in ends)
        tags = [local(child.tag) for child in element]
        expected = {
            "VariableConnection": ["Variable", "Variable"],
            "VariableGroupConnection": ["VariableGroup", "VariableGroup"],
            "SignalConnection": ["Signal", "Variable"],
            "SignalGroupConnection": ["SignalGroup", "VariableGroup"],
        }
        if kind not in expected:
            self.reader.problem(label, f"<{kind}> is not a connection (libcosim's: {', '.join(expected)})")
            return
        if sorted(tags) != sorted(expected[kind]):
            self.reader.problem(label, f"needs {' and '.join(f'<{t}>' for t in expected[kind])}, has {tags}")
            return
        if kind in ("SignalConnection", "SignalGroupConnection"):
            signal = ends[tags.index(expected[kind][0])]
            variable = ends[tags.index(expected[kind][1])]
            if kind == "SignalConnection":
                pairs = [(self.signal_end(*signal, label), self.variable_end(*variable, label))]
            else:
                pairs = self.signal_group_pairs(signal, variable, label)
        elif kind == "VariableConnection":
            pairs = [(self.variable_end(*ends[0], label), self.variable_end(*ends[1], label))]
        else:
            pairs = self.group_pairs(ends[0], ends[1], label)
        for a, b in pairs:
            self.join(diagram, a, b, label)
        bond = element.get("powerBond")
        if bond is not None and kind in ("VariableConnection", "VariableGroupConnection"):
            self.bond_connection(bond, element, pairs, label)

    def bond_connection(self, bond: str, element: ElementTree.Element, pairs: list, label: str) -> None:
        """Keep the inputs and outputs of a ``powerBond`` connection; its ``causality`` attributes
        checked against the FMUs (the variables of a pair are in the order of the file)."""
        if any(a is None or b is None for a, b in pairs) or not pairs:
            return  # a problem is already reported
        given = [child.get("causality") for child in element]
        wrong = [
            f"'{c}' given for {ends[0]} ({ends[1]})"
            for c, ends in zip(given, pairs[0])
            if c is not None and c not in ("input", "output")
        ]
        if wrong:
            self.reader.problem(label, f"power bond '{bond}': causality {'; '.join(wrong)}: input or output only")
            return
        mismatch = [f"{e[0]} is an {e[1]}, not an {c}" for c, e in zip(given, pairs[0]) if c is not None and c != e[1]]
        if mismatch:
            self.reader.problem(label, f"power bond '{bond}': {'; '.join(mismatch)}")
            return
        inputs = [a[0] if a[1] == "input" else b[0] for a, b in pairs]
        outputs = [a[0] if a[1] == "output" else b[0] for a, b in pairs]
        sides = {(x.split(".", 1)[0], y.split(".", 1)[0]) for x, y in zip(inputs, outputs)}
        if len(sides) != 1:
            self.reader.problem(
                label, f"power bond '{bond}': the group's pairs do not all run from one simulator to the other"
            )
            return
        self.bond_ends.setdefault(bond, []).append((label, inputs, outputs))

    def join(self, diagram: Diagram, a: tuple[str, str] | None, b: tuple[str, str] | None, label: str) -> None:
        """Connect the output of the two ends to the input."""
        if a is None or b is None:
            return
        if {a[1], b[1]} != {"input", "output"}:
            self.reader.problem(label, f"{a[0]} ({a[1]}) -- {b[0]} ({b[1]}) does not join an output to an input")
            return
        source, destination = (a, b) if a[1] == "output" else (b, a)
        diagram.connect(source[0], destination[0])

    def variable_end(self, simulator: str, variable: str, label: str) -> tuple[str, str] | None:
        block = self.components.get(simulator)
        if block is None:
            self.reader.problem(label, f"unknown simulator '{simulator}' (variable '{variable}')")
            return None
        try:
            port, index, causality = block.variable_port(variable)
        except FmuError:
            self.reader.problem(label, f"simulator '{simulator}' has no input or output variable '{variable}'")
            return None
        return (f"{block.name}.{port}" if index is None else f"{block.name}.{port}[{index}]"), causality

    def signal_end(self, function: str, signal: str, label: str) -> tuple[str, str] | None:
        if function not in self.functions:
            self.reader.problem(label, f"unknown function '{function}' (signal '{signal}')")
            return None
        signals = self.functions[function].signals
        if signal not in signals:
            self.reader.problem(label, f"function '{function}' has no signal '{signal}' (it has: {', '.join(signals)})")
            return None
        return signals[signal]

    def group(self, simulator: str, name: str, label: str) -> VariableGroup | None:
        """The variable group ``name`` of ``simulator`` from its OspModelDescription.xml."""
        if simulator not in self.components:
            self.reader.problem(label, f"unknown simulator '{simulator}' (variable group '{name}')")
            return None
        if simulator not in self.groups:
            self.groups[simulator] = self.model_groups(simulator, label)
        groups = self.groups[simulator]
        if groups is None:
            return None
        found = find_group(groups, name)
        if found is None:
            known = ", ".join(_names(groups)) or "none"
            self.reader.problem(label, f"simulator '{simulator}' has no variable group '{name}' (its groups: {known})")
        return found

    def model_groups(self, simulator: str, label: str) -> dict[str, VariableGroup] | None:
        fmu = self.sources[simulator]
        try:
            file_name = f"{model_name(fmu)}_OspModelDescription.xml"
        except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as exc:
            self.reader.problem(label, f"simulator '{simulator}': cannot read the model name of '{fmu}': {exc}")
            return None
        for folder in (fmu.parent, self.path.parent):
            if (folder / file_name).is_file():
                try:
                    return read_variable_groups(folder / file_name)
                except (OSError, ElementTree.ParseError) as exc:
                    self.reader.problem(
                        label, f"simulator '{simulator}': '{folder / file_name}' is not readable: {exc}"
                    )
                    return None
        self.reader.problem(
            label,
            f"simulator '{simulator}' has no {file_name} (looked beside '{fmu.name}' and beside the system file) "
            "to define its variable groups",
        )
        return None

    def group_pairs(self, a: tuple[str, str], b: tuple[str, str], label: str) -> list:
        group_a, group_b = self.group(*a, label), self.group(*b, label)
        if group_a is None or group_b is None:
            return []
        try:
            pairs = pair_variables(group_a, group_b, ".".join(a), ".".join(b))
        except GroupMismatch as exc:
            self.reader.problem(label, str(exc))
            return []
        return [(self.variable_end(a[0], x, label), self.variable_end(b[0], y, label)) for x, y in pairs]

    def signal_group_pairs(self, signal: tuple[str, str], variable: tuple[str, str], label: str) -> list:
        function, name = signal
        if function not in self.functions:
            self.reader.problem(label, f"unknown function '{function}' (signal group '{name}')")
            return []
        if name not in self.functions[function].groups:
            known = ", ".join(self.functions[function].groups) or "none: only a VectorSum has signal groups"
            self.reader.problem(label, f"function '{function}' has no signal group '{name}' (it has: {known})")
            return []
        group = self.group(*variable, label)
        if group is None:
            return []
        ends = self.functions[function].groups[name]
        variables = group.variables if not group.groups else []
        if len(variables) != len(ends):
            self.reader.problem(
                label,
                f"signal group '{function}.{name}' has {len(ends)} signal(s) and variable group "
                f"'{'.'.join(variable)}' ({group.type}) {len(group.variables)} variable(s)"
                + (f" and {len(group.groups)} nested group(s)" if group.groups else ""),
            )
            return []
        return [(end, self.variable_end(variable[0], v, label)) for end, v in zip(ends, variables)]


def osp_algorithm(root: ElementTree.Element) -> str:
    """The ``<Algorithm>`` of an OspSystemStructure root, as written ("fixedStep" when absent)."""
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    algorithm = root.find(f"{ns}Algorithm")
    return (algorithm.text or "").strip() if algorithm is not None else "fixedStep"


def _names(groups: dict[str, VariableGroup]) -> list[str]:
    return [n for g in groups.values() for n in (g.name, *_names({x.name: x for x in g.groups}))]
