"""System files in: an SSP archive (``.ssp``), an SSD with its FMUs beside it (``.ssd``) or an
Open Simulation Platform ``OspSystemStructure.xml``, read into a ``Diagram`` plus run defaults.

    system = read_system("DP-Ship.ssp")          # or "SystemStructure.ssd", "OspSystemStructure.xml"
    sim = Simulation(system.diagram, **system.simulation)

==================================  ===============================================================
system file                         diagram
==================================  ===============================================================
Component / Simulator (an FMU)      ``FmuBlock`` (name made an identifier: ``Hull-1`` -> ``Hull_1``)
connector / variable ``x[2]``       element 1 of the port ``x`` (``"hull.x[1]"``); a scalar or an
                                    FMI 3.0 array variable: the whole port
Connection / VariableConnection     ``connect`` from the output to the input, element by element
SSP LinearTransformation            an ``Affine`` block on the connection: y = factor u + offset
connectors of different units       an ``Affine`` block converting through the SSD's unit
                                    definitions (factor and offset to SI); units of different
                                    dimensions, or undefined, are an error
                                    (``suppressUnitConversion="true"`` keeps the value as it is)
ParameterBinding (inline or .ssv)   ``FmuBlock.set_variable`` per parameter (with its ``prefix``)
OSP InitialValue                    ``FmuBlock.set_variable``: a parameter, an input's start or
                                    a state's start (also what an SSD binding of one does)
OSP variable groups, functions,     ``cosim.ssp.osp`` (its docstring): groups from each model's
proxyfmu sources, Algorithm         OspModelDescription.xml, ``Affine`` / ``Sum`` blocks,
                                    ``FmuBlock(..., isolate=True)``, fixedStep only
nested System                       a ``Subsystem``; its connectors are ``Identity`` blocks inside
DefaultExperiment start, stop       ``simulation["t0"]``, ``simulation["t_end"]``
OSP annotations (libcosim's):       ``simulation["step"]``; an SSD component's ``osp:StepSizeHint``
FixedStepAlgorithm baseStepSize     or an OSP simulator's ``stepSize``: the block's ``period``
(or SimulationInformation/          (OSP: ``BaseStepSize``)
FixedStepMaster stepSize)
==================================  ===============================================================

Every problem of the file (a missing FMU, an unknown connector, a type or size mismatch, a unit
mismatch without a conversion, duplicate names, an algebraic loop, unsupported elements) is
collected and raised at once as ``SystemFileError``, naming the file, the element and the
connector. fmpy's SSD reader (``fmpy.ssp.ssd.read_ssd``) is not used: it reads only zipped
archives, drops the default experiment, the connectors' types and units and the step size, and
applies no unit conversions; the SSD is small enough to read here with ``xml.etree``.
"""

from __future__ import annotations

import weakref
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree

from cosim.core.diagram import Diagram
from cosim.errors import AlgebraicLoopError, CosimError, DiagramError, ProblemsError, did_you_mean
from cosim.fmi.archive import SSP_PREFIX, check_expanded_size, extract_archive, remove_folder
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuError
from cosim.fmi.variables import port_name
from cosim.core.graph import evaluation_order, port_graph
from cosim.library import Affine, Identity
from cosim.master.subsystem import Subsystem
from cosim.ssp.osp import OspReader, osp_algorithm

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
OSP = "{http://opensimulationplatform.com/MSMI/OSPSystemStructure}"
OSPA = "{http://opensimulationplatform.com/SSP/OSPAnnotations}"
"""The OSP annotations of an SSD that libcosim reads: the master step, and a component's step."""
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
VALUE_TAGS = ("Real", "Float64", "Float32", "Integer", "Int64", "Int32", "Boolean", "String", "Enumeration")


class SystemFileError(ProblemsError):
    """A system file that cannot become a diagram; ``problems`` lists every problem found."""

    def __init__(self, path: str | Path, problems: list[str]):
        self.path = str(path)
        super().__init__(f"system file '{path}'", problems)


@dataclass
class System:
    """A system file read: the diagram, the run defaults (``step``, ``t0``, ``t_end`` where the
    file gives them) and the FMU blocks by their names in the file."""

    diagram: Diagram
    simulation: dict[str, Any]
    components: dict[str, FmuBlock] = field(default_factory=dict)


def is_system_file(path: str | Path) -> bool:
    """True for ``.ssp`` and ``.ssd`` files and for an XML file whose root is an OspSystemStructure."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        return True
    if path.suffix.lower() != ".xml" or not path.is_file():
        return False
    try:
        return ElementTree.parse(path).getroot().tag.endswith("OspSystemStructure")
    except ElementTree.ParseError:
        return False


def read_system(path: str | Path, overrides: Mapping[str, Any] | None = None, **fmu_options: Any) -> System:
    """Read the system file ``path`` (see the module docstring). ``overrides`` maps
    "component.parameter" (a block parameter or an FMI variable name) to values set after the
    file's own; ``fmu_options`` go to every ``FmuBlock`` (e.g. ``isolate=True``)."""
    path = Path(path)
    if not path.exists():
        raise SystemFileError(path, ["no such file"])
    reader = _Reader(path, fmu_options)
    try:
        system = reader.read()
        reader.apply_overrides(system, dict(overrides or {}))
        reader.check(system.diagram)
    except BaseException:
        reader.close()
        raise
    if reader.problems:
        reader.close()
        raise SystemFileError(path, reader.problems)
    return system


def system_defaults(path: str | Path) -> dict[str, Any]:
    """The run defaults of a system file (``step``, ``t0``, ``t_end`` where given), without its FMUs;
    of an OSP file with ``<Algorithm>ecco``, also the ecco settings and power bonds, for which the
    file is read with its FMUs (a bond's variables are named by the FMUs' ports)."""
    root = system_root(path)
    if not root.tag.endswith("OspSystemStructure"):
        return _ssd_defaults(root)
    if osp_algorithm(root).lower() != "ecco":
        return _osp_defaults(root)
    system = read_system(path)
    for block in system.components.values():
        block.terminate()
    return system.simulation


def system_root(path: str | Path) -> ElementTree.Element:
    """The XML root of a system file (an archive's ``SystemStructure.ssd``), without its FMUs."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".ssp":
            with zipfile.ZipFile(path) as archive:
                check_expanded_size(archive, lambda message: SystemFileError(path, [message]))
                root = ElementTree.fromstring(archive.read("SystemStructure.ssd"))
        else:
            root = ElementTree.parse(path).getroot()
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise SystemFileError(path, [f"cannot read it: {exc}"]) from None
    return root


def _ssd_defaults(root: ElementTree.Element) -> dict[str, Any]:
    simulation: dict[str, Any] = {}
    experiment = root.find(f"{SSD}DefaultExperiment")
    if experiment is not None:
        for key, attribute in (("t0", "startTime"), ("t_end", "stopTime")):
            if experiment.get(attribute) is not None:
                simulation[key] = float(experiment.get(attribute))
    algorithm = root.find(
        f"{SSD}DefaultExperiment/{SSD}Annotations/{SSC}Annotation/{OSPA}Algorithm/{OSPA}FixedStepAlgorithm"
    )
    master = root.find(f"{SSD}System/{SSD}SimulationInformation/{SSD}FixedStepMaster")
    if algorithm is not None and algorithm.get("baseStepSize") is not None:
        simulation["step"] = float(algorithm.get("baseStepSize"))
    elif master is not None and master.get("stepSize") is not None:
        simulation["step"] = float(master.get("stepSize"))
    return simulation


def _osp_defaults(root: ElementTree.Element) -> dict[str, Any]:
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    simulation: dict[str, Any] = {}
    for key, tag in (("t0", "StartTime"), ("t_end", "EndTime"), ("step", "BaseStepSize")):
        found = root.find(f"{ns}{tag}")
        if found is not None and (found.text or "").strip():
            simulation[key] = float(found.text)
    return simulation


class _Reader:
    def __init__(self, path: Path, fmu_options: Mapping[str, Any]):
        self.path, self.fmu_options = path, dict(fmu_options)
        self.problems: list[str] = []
        self.blocks: list[FmuBlock] = []
        self.folder: Path | None = None
        self.transforms = 0

    def close(self) -> None:
        for block in self.blocks:
            block.terminate()
        if self.folder is not None:
            remove_folder(self.folder)

    def problem(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    # ----- entry -------------------------------------------------------------------------------
    def read(self) -> System:
        suffix = self.path.suffix.lower()
        if suffix == ".ssp":
            return self.read_ssp()
        root = self.parse(self.path)
        if root is None:
            return System(Diagram("system"), {})
        if root.tag == f"{SSD}SystemStructureDescription":
            return self.read_ssd(root, self.path.parent)
        if root.tag.endswith("OspSystemStructure"):
            return self.read_osp(root, self.path.parent)
        raise SystemFileError(
            self.path,
            [f"root element <{root.tag}> is neither an SSP SystemStructureDescription nor an OspSystemStructure"],
        )

    def parse(self, path: Path) -> ElementTree.Element | None:
        try:
            return ElementTree.parse(path).getroot()
        except (ElementTree.ParseError, OSError) as exc:
            raise SystemFileError(self.path, [f"'{path.name}' is not readable XML: {exc}"]) from None

    def read_ssp(self) -> System:
        self.folder = extract_archive(
            self.path,
            SSP_PREFIX,
            "SystemStructure.ssd",
            "an .ssp file",
            lambda message: SystemFileError(self.path, [message]),
        )
        system = self.read_ssd(self.parse(self.folder / "SystemStructure.ssd"), self.folder)
        # the blocks extract their FMUs again; the archive's folder lives as long as the diagram
        weakref.finalize(system.diagram, remove_folder, self.folder)
        return system

    # ----- SSP ---------------------------------------------------------------------------------
    def read_ssd(self, root: ElementTree.Element, base: Path) -> System:
        self.units = {u.get("name"): u.find(f"{SSC}BaseUnit") for u in root.iter(f"{SSC}Unit")}
        system_element = root.find(f"{SSD}System")
        if system_element is None:
            raise SystemFileError(self.path, ["no <ssd:System> element"])
        simulation = _ssd_defaults(root)
        components: dict[str, FmuBlock] = {}
        diagram = self.read_ssd_system(system_element, base, simulation.get("step"), components, root_level=True)
        return System(diagram, simulation, components)

    def read_ssd_system(
        self,
        element: ElementTree.Element,
        base: Path,
        step: float | None,
        components: dict[str, FmuBlock],
        root_level: bool = False,
    ) -> Diagram:
        system_name = element.get("name", "system")
        diagram = Diagram(_identifier(system_name))
        where = f"system '{system_name}'"
        ends: dict[str, dict[str, tuple[str, str]]] = {}  # element -> connector -> (endpoint, kind)
        connector_units: dict[tuple[str, str], str | None] = {}
        for child in element.findall(f"{SSD}Elements/*"):
            name = child.get("name", "")
            if child.tag == f"{SSD}Component":
                block = self.component(child, base, f"{where}, component '{name}'")
                if block is None:
                    continue
                if not self.add(diagram, block, f"{where}, component '{name}'"):
                    continue
                components[name if root_level else f"{system_name}.{name}"] = block
                ends[name] = {}
                for connector in child.findall(f"{SSD}Connectors/{SSD}Connector"):
                    connector_units[(name, connector.get("name"))] = _unit(connector)
                    self.check_connector(block, connector, f"{where}, component '{name}'")
                self.bind_parameters(block, child, base, f"{where}, component '{name}'")
            elif child.tag == f"{SSD}System":
                inner = self.read_ssd_system(child, base, step, components)
                inputs = {
                    _identifier(c.get("name")): f"in_{_identifier(c.get('name'))}.u"
                    for c in child.findall(f"{SSD}Connectors/{SSD}Connector")
                    if c.get("kind") == "input"
                }
                outputs = {
                    _identifier(c.get("name")): f"out_{_identifier(c.get('name'))}.y"
                    for c in child.findall(f"{SSD}Connectors/{SSD}Connector")
                    if c.get("kind") == "output"
                }
                for c in child.findall(f"{SSD}Connectors/{SSD}Connector"):
                    connector_units[(name, c.get("name"))] = _unit(c)
                try:
                    self.add(
                        diagram,
                        Subsystem(_identifier(name), inner, inputs=inputs, outputs=outputs, step=step),
                        f"{where}, system '{name}'",
                    )
                except DiagramError as exc:
                    self.problems.extend(f"{where}, system '{name}': {p}" for p in exc.problems)
                ends[name] = "system"
            else:
                self.problem(where, f"element <{child.tag.split('}')[-1]} name='{name}'> is not supported")
        if not root_level:  # a nested system's own connectors: Identity blocks inside it
            for connector in element.findall(f"{SSD}Connectors/{SSD}Connector"):
                kind, name = connector.get("kind"), _identifier(connector.get("name"))
                if kind in ("input", "output"):
                    self.add(diagram, Identity(f"{'in' if kind == 'input' else 'out'}_{name}"), where)
                connector_units[("", connector.get("name"))] = _unit(connector)
        for connection in element.findall(f"{SSD}Connections/{SSD}Connection"):
            self.connect_ssd(diagram, connection, ends, connector_units, where, root_level)
        return diagram

    def component(self, element: ElementTree.Element, base: Path, where: str) -> FmuBlock | None:
        source = element.get("source")
        kind = element.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            self.problem(where, f"component type '{kind}' is not supported (FMUs only)")
            return None
        if not source:
            self.problem(where, "no source attribute")
            return None
        hint = element.find(f"{SSD}Annotations/{SSC}Annotation/{OSPA}StepSizeHint")
        period = float(hint.get("value")) if hint is not None and hint.get("value") else None
        return self.fmu(_source_path(source, base), element.get("name", ""), where, period)

    def fmu(
        self, path: Path, name: str, where: str, period: float | None = None, isolate: bool | None = None
    ) -> FmuBlock | None:
        """The FMU block ``name`` of ``path`` (``isolate``: True hosts it out of process whatever
        the reader's options say), or None with the problem noted."""
        if not path.is_file():
            self.problem(where, f"FMU '{path}' does not exist")
            return None
        options = self.fmu_options if isolate is None else {**self.fmu_options, "isolate": isolate}
        try:
            block = FmuBlock(_identifier(name), path, period=period, **options)
        except (FmuError, CosimError) as exc:
            self.problem(where, str(exc))
            return None
        self.blocks.append(block)
        return block

    def add(self, diagram: Diagram, block: Any, where: str) -> bool:
        if block.name in diagram.blocks:
            self.problem(where, f"duplicate name '{block.name}' in the system")
            if isinstance(block, FmuBlock):
                block.terminate()
            return False
        diagram.add(block)
        return True

    def check_connector(self, block: FmuBlock, connector: ElementTree.Element, where: str) -> None:
        name, kind = connector.get("name"), connector.get("kind")
        if kind in ("input", "output"):
            try:
                port, _, causality = block.variable_port(name)
            except FmuError:
                self.problem(where, f"connector '{name}' names no {kind} variable of the FMU")
                return
            if causality != kind:
                self.problem(where, f"connector '{name}' is declared {kind} but the FMU's variable is {causality}")
            declared = next((t.tag.split("}")[-1] for t in connector if t.tag.split("}")[-1] in VALUE_TAGS), None)
            ports = block.input_ports if causality == "input" else block.output_ports
            expected = {
                "Real": "real",
                "Float64": "real",
                "Float32": "real",
                "Integer": "integer",
                "Int64": "integer",
                "Int32": "integer",
                "Enumeration": "integer",
                "Boolean": "boolean",
            }
            if declared is not None and expected.get(declared) not in (None, ports[port].type):
                self.problem(
                    where, f"connector '{name}' is declared {declared} but the FMU's variable is {ports[port].type}"
                )

    def bind_parameters(self, block: FmuBlock, element: ElementTree.Element, base: Path, where: str) -> None:
        for binding in element.findall(f"{SSD}ParameterBindings/{SSD}ParameterBinding"):
            prefix = binding.get("prefix") or ""
            sets = binding.findall(f"{SSD}ParameterValues/{SSV}ParameterSet")
            if binding.get("source"):
                source = _source_path(binding.get("source"), base)
                root = self.parse(source) if source.is_file() else None
                if root is None:
                    self.problem(where, f"parameter set '{binding.get('source')}' does not exist")
                    continue
                sets.append(root)
            for parameter_set in sets:
                for parameter in parameter_set.findall(f"{SSV}Parameters/{SSV}Parameter"):
                    name = parameter.get("name", "")
                    value = _parameter_value(parameter)
                    if name.startswith(prefix):
                        name = name[len(prefix) :]
                    self.set(block, name, value, where)

    def set(self, block: FmuBlock, name: str, value: Any, where: str) -> None:
        try:
            if name in block.parameters:
                block.set_parameter(name, value)
            else:
                block.set_variable(name, value)
        except (FmuError, CosimError) as exc:
            self.problem(where, f"parameter '{name}': {exc}")

    def endpoint(
        self, diagram: Diagram, ends: dict, element: str, connector: str, where: str, root_level: bool
    ) -> tuple[str, str] | None:
        """The diagram port (with element) for a connection end, and its causality; None to skip."""
        if not element:
            if root_level:
                return None  # the top-level system's own connectors lead nowhere here
            name = _identifier(connector)
            for prefix, kind in (("in_", "output"), ("out_", "input")):  # seen from inside
                if f"{prefix}{name}" in diagram.blocks:
                    return f"{prefix}{name}.{'y' if kind == 'output' else 'u'}", kind
            self.problem(where, f"the system has no connector '{connector}'")
            return None
        if element not in ends:
            self.problem(where, f"connection names an unknown element '{element}'")
            return None
        if ends[element] == "system":
            sub = diagram.blocks[_identifier(element)]
            port = _identifier(connector)
            if port in sub.input_ports:
                return f"{sub.name}.{port}", "input"
            if port in sub.output_ports:
                return f"{sub.name}.{port}", "output"
            self.problem(where, f"system '{element}' has no connector '{connector}'")
            return None
        block = diagram.blocks[_identifier(element)]
        try:
            port, index, causality = block.variable_port(connector)
        except FmuError:
            self.problem(
                where,
                f"element '{element}' has no connector '{connector}' (no such input or output variable in its FMU)",
            )
            return None
        return (f"{block.name}.{port}" if index is None else f"{block.name}.{port}[{index}]"), causality

    def connect_ssd(
        self, diagram: Diagram, connection: ElementTree.Element, ends: dict, units: dict, where: str, root_level: bool
    ) -> None:
        start = (connection.get("startElement") or "", connection.get("startConnector") or "")
        end = (connection.get("endElement") or "", connection.get("endConnector") or "")
        label = f"{where}, connection {'.'.join(filter(None, start))} -> {'.'.join(filter(None, end))}"
        source = self.endpoint(diagram, ends, *start, label, root_level)
        destination = self.endpoint(diagram, ends, *end, label, root_level)
        if source is None or destination is None:
            return
        if source[1] != "output" or destination[1] != "input":
            self.problem(
                label, f"runs from an {source[1]} to an {destination[1]}; a connection runs from an output to an input"
            )
            return
        transform = None
        for tag in (f"{SSC}LinearTransformation", f"{SSD}LinearTransformation"):
            found = connection.find(tag)
            if found is not None:
                transform = (float(found.get("factor", 1.0)), float(found.get("offset", 0.0)))
        if transform is None and connection.get("suppressUnitConversion") not in ("true", "1"):
            transform = self.unit_conversion(units.get(start), units.get(end), label)
        self.connect(diagram, source[0], destination[0], transform)

    def unit_conversion(self, unit_from: str | None, unit_to: str | None, where: str) -> tuple[float, float] | None:
        if unit_from is None or unit_to is None or unit_from == unit_to:
            return None
        a, b = self.units.get(unit_from), self.units.get(unit_to)
        if a is None or b is None:
            missing = [u for u, d in ((unit_from, a), (unit_to, b)) if d is None]
            self.problem(
                where,
                f"unit mismatch ({unit_from} -> {unit_to}) without a conversion: no unit "
                f"definition for {', '.join(missing)}",
            )
            return None
        if any(int(a.get(k, 0)) != int(b.get(k, 0)) for k in BASE_UNITS):
            self.problem(where, f"unit mismatch ({unit_from} -> {unit_to}): the units have different dimensions")
            return None
        fa, oa = float(a.get("factor", 1.0)), float(a.get("offset", 0.0))
        fb, ob = float(b.get("factor", 1.0)), float(b.get("offset", 0.0))
        return fa / fb, (oa - ob) / fb  # SI = f x + o, both ways

    def connect(self, diagram: Diagram, source: str, destination: str, transform: tuple[float, float] | None) -> None:
        if transform is None:
            diagram.connect(source, destination)
            return
        self.transforms += 1
        name = f"transform_{self.transforms}"
        diagram.add(Affine(name, factor=transform[0], offset=transform[1]))
        diagram.connect(source, f"{name}.u")
        diagram.connect(f"{name}.y", destination)

    # ----- OSP ---------------------------------------------------------------------------------
    def read_osp(self, root: ElementTree.Element, base: Path) -> System:
        osp = OspReader(self, self.path, _parameter_value).read(root, base, _osp_defaults(root))
        return System(osp.diagram, osp.simulation, osp.components)

    # ----- after reading -----------------------------------------------------------------------
    def apply_overrides(self, system: System, overrides: dict[str, Any]) -> None:
        for key, value in overrides.items():
            problem = override_problem(key, system.components)
            if problem is not None:
                self.problem("--set", problem)
                continue
            component, parameter = split_override(key, system.components)
            self.set(system.components[component], parameter, value, f"--set {key}")

    def check(self, diagram: Diagram) -> None:
        try:
            diagram.validate()
        except DiagramError as exc:
            self.problems.extend(exc.problems)
            return
        try:
            evaluation_order(port_graph(diagram), diagram.name, allow_loops=False)
        except AlgebraicLoopError as exc:
            self.problems.extend(exc.problems)


def split_override(key: str, components: Mapping[str, FmuBlock]) -> tuple[str, str]:
    """The component and the parameter (or FMI variable) of the key "component.parameter": the
    longest component name the key starts with, so that a dotted variable (``body.p.x``) or a
    dotted component name splits right; else at the first dot."""
    for name in sorted(components, key=len, reverse=True):
        if key.startswith(name + ".") and len(key) > len(name) + 1:
            return name, key[len(name) + 1 :]
    component, _, parameter = key.partition(".")
    return component, parameter


def override_problem(key: str, components: Mapping[str, FmuBlock]) -> str | None:
    """What is wrong with the override key ``key`` of a system of ``components`` (None: nothing):
    no such component, or no such block parameter or FMI variable, with the closest keys."""
    component, parameter = split_override(key, components)
    block = components.get(component)
    hint = did_you_mean(key, (f"{c}.{n}" for c, b in components.items() for n in _settable_names(b)))
    if block is None:
        return f"'{key}': no component '{component}' (components: {', '.join(components) or 'none'}){hint}"
    if parameter not in _settable_names(block):
        return f"'{key}': component '{component}' has no parameter or variable '{parameter}'{hint}"
    return None


def _settable_names(block: FmuBlock) -> list[str]:
    """The block's parameters and its FMU's variable names (which of these take a value is for
    ``FmuBlock.set_variable`` to say)."""
    names = list(block.parameters)
    return names + [v.name for v in block.model_description.modelVariables if v.name not in names]


def _identifier(name: str | None) -> str:
    return port_name(name or "_")


def _unit(connector: ElementTree.Element) -> str | None:
    real = connector.find(f"{SSC}Real")
    return None if real is None else real.get("unit")


def _source_path(source: str, base: Path) -> Path:
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    return base / unquote(source)


def _parameter_value(element: ElementTree.Element) -> Any:
    for child in element:
        tag = child.tag.split("}")[-1]
        text = child.get("value")
        if text is None:
            continue
        if tag in ("Real", "Float64", "Float32"):
            return float(text)
        if tag in ("Integer", "Int64", "Int32", "Enumeration"):
            return int(text)
        if tag == "Boolean":
            return text.strip().lower() in ("true", "1")
        return text
    return None
