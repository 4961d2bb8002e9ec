"""modelDescription.xml of a test model for FMI 1.0, 2.0 and 3.0, from its ModelSpec."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .spec import UNITS, ModelSpec, Var

GENERATION_TOOL = "usm-cosim fmus.testmodels"

_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32"}
_FMI1_VARIABILITY = {"fixed": "parameter", "tunable": "parameter"}


def fmi_type(var: Var, version: str) -> str:
    """The XML element (FMI 3) or type element (FMI 1/2) of a variable."""
    return _FMI3_TYPE.get(var.type, var.type) if version == "3.0" else var.type


def literal(value, type_: str) -> str:
    if isinstance(value, bool) or type_ in ("Boolean",):
        return "true" if value else "false"
    if type_ == "Binary":
        return bytes(value).hex()
    if type_ in ("Real", "Float32", "Float64"):
        return repr(float(value))
    return str(value)


def _start_text(var: Var) -> str:
    return " ".join(literal(x, var.type) for x in var.starts())


def _nominal(v: Var) -> str | None:
    return None if v.nominal is None else repr(float(v.nominal))


def _attrs(el: ET.Element, **attrs) -> ET.Element:
    for k, v in attrs.items():
        if v is not None:
            el.set(k, v)
    return el


def model_description(spec: ModelSpec, version: str, kind: str, guid: str) -> bytes:
    """The modelDescription.xml (UTF-8 bytes). kind: "cs", "me" or "both" (2.0/3.0 only)."""
    if version not in spec.versions:
        raise ValueError(f"model {spec.name!r} does not exist for FMI {version}")
    if kind not in spec.kinds(version):
        raise ValueError(f"model {spec.name!r}, FMI {version}: kind must be one of {spec.kinds(version)}, not {kind!r}")
    build = {"1.0": _fmi1, "2.0": _fmi2, "3.0": _fmi3}[version]
    root = build(spec, kind, guid)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _used_units(variables: list[Var]) -> list[str]:
    return sorted({v.unit for v in variables if v.unit})


def _experiment(root: ET.Element, spec: ModelSpec, version: str) -> None:
    """<LogCategories> (FMI 2.0/3.0, where the spec has categories), then <DefaultExperiment>."""
    if spec.log_categories and version != "1.0":
        categories = ET.SubElement(root, "LogCategories")
        for name, description in spec.log_categories:
            ET.SubElement(categories, "Category", name=name, description=description)
    _attrs(
        ET.SubElement(root, "DefaultExperiment"),
        startTime=repr(spec.start_time),
        stopTime=repr(spec.stop_time),
        stepSize=None if version == "1.0" else repr(spec.step_size),
    )


# --- FMI 1.0 -------------------------------------------------------------------------------------


def _fmi1(spec: ModelSpec, kind: str, guid: str) -> ET.Element:
    variables = spec.vars_for("1.0")
    root = _attrs(
        ET.Element("fmiModelDescription"),
        fmiVersion="1.0",
        modelName=spec.name,
        modelIdentifier=spec.name,
        guid=guid,
        description=spec.description,
        generationTool=GENERATION_TOOL,
        variableNamingConvention="structured",
        numberOfContinuousStates=str(len(spec.states("1.0"))),
        numberOfEventIndicators=str(len(spec.event_indicators("1.0"))),
    )
    units = _used_units(variables)
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ud, "BaseUnit", unit=u)
    if spec.enums:
        td = ET.SubElement(root, "TypeDefinitions")
        for name, items in spec.enums.items():
            t = ET.SubElement(ET.SubElement(td, "Type", name=name), "EnumerationType")
            for item, desc in items:
                ET.SubElement(t, "Item", name=item, description=desc)
    _experiment(root, spec, "1.0")
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        causality = {"parameter": "internal", "calculatedParameter": "internal", "local": "internal"}.get(
            v.causality, v.causality
        )
        sv = _attrs(
            ET.SubElement(mv, "ScalarVariable"),
            name=v.name,
            valueReference=str(v.vr),
            description=v.description or None,
            variability=_FMI1_VARIABILITY.get(v.variability, v.variability),
            causality=causality,
        )
        te = _attrs(ET.SubElement(sv, v.type), declaredType=v.declared_type, unit=v.unit, nominal=_nominal(v))
        if v.has_start():
            te.set("start", _start_text(v))
            if v.causality != "input":
                te.set("fixed", "true")
        if v.causality == "output" and v.depends is not None:
            dd = ET.SubElement(sv, "DirectDependency")
            for name in v.depends:
                if spec.var(name).causality == "input":
                    ET.SubElement(dd, "Name").text = name
    if kind == "cs":
        impl = ET.SubElement(ET.SubElement(root, "Implementation"), "CoSimulation_StandAlone")
        ET.SubElement(
            impl,
            "Capabilities",
            canHandleVariableCommunicationStepSize="true",
            canHandleEvents="true",
            canRejectSteps="false",
            canInterpolateInputs="false",
            maxOutputDerivativeOrder="0",
            canRunAsynchronuously="false",
            canSignalEvents="false",
            canBeInstantiatedOnlyOncePerProcess="false",
            canNotUseMemoryManagementFunctions="true",
        )
    return root


# --- FMI 2.0 -------------------------------------------------------------------------------------


def _unit_definitions(root: ET.Element, variables: list[Var]) -> None:
    units = _used_units(variables)
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ET.SubElement(ud, "Unit", name=u), "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})


def _fmi2(spec: ModelSpec, kind: str, guid: str) -> ET.Element:
    variables = spec.vars_for("2.0")
    index = {v.name: i for i, v in enumerate(variables, start=1)}
    root = _attrs(
        ET.Element("fmiModelDescription"),
        fmiVersion="2.0",
        modelName=spec.name,
        guid=guid,
        description=spec.description,
        generationTool=GENERATION_TOOL,
        variableNamingConvention="structured",
        numberOfEventIndicators=str(len(spec.event_indicators("2.0"))),
    )
    common = dict(
        modelIdentifier=spec.name,
        canNotUseMemoryManagementFunctions="false",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
    )
    if kind in ("me", "both"):
        ET.SubElement(root, "ModelExchange", **common, completedIntegratorStepNotNeeded="true")
    if kind in ("cs", "both"):
        interpolation = {"canInterpolateInputs": "true"} if spec.interpolates_inputs else {}
        ET.SubElement(root, "CoSimulation", **common, canHandleVariableCommunicationStepSize="true", **interpolation)
    _unit_definitions(root, variables)
    if spec.enums:
        td = ET.SubElement(root, "TypeDefinitions")
        for name, items in spec.enums.items():
            e = ET.SubElement(ET.SubElement(td, "SimpleType", name=name), "Enumeration")
            for i, (item, desc) in enumerate(items, start=1):
                ET.SubElement(e, "Item", name=item, value=str(i), description=desc)
    _experiment(root, spec, "2.0")
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        sv = _attrs(
            ET.SubElement(mv, "ScalarVariable"),
            name=v.name,
            valueReference=str(v.vr),
            description=v.description or None,
            causality=v.causality,
            variability=v.variability,
            initial=v.initial if v.causality != "input" else None,
        )
        te = _attrs(ET.SubElement(sv, v.type), declaredType=v.declared_type, unit=v.unit, nominal=_nominal(v))
        if v.has_start():
            te.set("start", _start_text(v))
        if v.derivative:
            te.set("derivative", str(index[v.derivative]))
    ms = ET.SubElement(root, "ModelStructure")

    def unknowns(tag: str, vs: list[Var], with_deps: bool) -> None:
        if not vs:
            return
        parent = ET.SubElement(ms, tag)
        for v in vs:
            u = ET.SubElement(parent, "Unknown", index=str(index[v.name]))
            if with_deps and v.depends is not None:
                u.set("dependencies", " ".join(str(index[d]) for d in v.depends))

    unknowns("Outputs", [v for v in variables if v.causality == "output"], True)
    unknowns("Derivatives", spec.derivatives("2.0"), True)
    unknowns("InitialUnknowns", _initial_unknowns(spec, "2.0"), False)
    return root


def _initial_unknowns(spec: ModelSpec, version: str) -> list[Var]:
    names = set()
    for v in spec.vars_for(version):
        if (
            v.causality == "output" and v.effective_initial() in ("approx", "calculated") and not v.clocks
        ) or v.causality == "calculatedParameter":
            names.add(v.name)
    for d in spec.derivatives(version):
        for v in (d, spec.var(d.derivative)):
            if v.effective_initial() in ("approx", "calculated"):
                names.add(v.name)
    return [v for v in spec.vars_for(version) if v.name in names]


# --- FMI 3.0 -------------------------------------------------------------------------------------


def _fmi3(spec: ModelSpec, kind: str, guid: str) -> ET.Element:
    variables = spec.vars_for("3.0")
    vr = {v.name: v.vr for v in variables}
    root = _attrs(
        ET.Element("fmiModelDescription"),
        fmiVersion="3.0",
        modelName=spec.name,
        instantiationToken=guid,
        description=spec.description,
        generationTool=GENERATION_TOOL,
        variableNamingConvention="structured",
    )
    common = dict(modelIdentifier=spec.name, canGetAndSetFMUState="true", canSerializeFMUState="true")
    if kind in ("me", "both"):
        ET.SubElement(root, "ModelExchange", **common)
    if kind in ("cs", "both"):
        _attrs(
            ET.SubElement(root, "CoSimulation", **common, canHandleVariableCommunicationStepSize="true"),
            hasEventMode="true" if spec.cs_event_mode else None,
        )
    _unit_definitions(root, variables)
    if spec.enums:
        td = ET.SubElement(root, "TypeDefinitions")
        for name, items in spec.enums.items():
            e = ET.SubElement(td, "EnumerationType", name=name)
            for i, (item, desc) in enumerate(items, start=1):
                ET.SubElement(e, "Item", name=item, value=str(i), description=desc)
    _experiment(root, spec, "3.0")
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        mv,
        "Float64",
        name="time",
        valueReference="0",
        causality="independent",
        variability="continuous",
        description="simulation time",
    )
    for v in variables:
        el = _attrs(
            ET.SubElement(mv, fmi_type(v, "3.0")),
            name=v.name,
            valueReference=str(v.vr),
            description=v.description or None,
            causality=v.causality,
            variability=v.variability,
            initial=v.initial if v.causality != "input" else None,
            declaredType=v.declared_type,
            unit=v.unit,
            nominal=_nominal(v),
            intervalVariability=v.interval_variability,
            clocks=" ".join(str(vr[c]) for c in v.clocks) or None,
            derivative=str(vr[v.derivative]) if v.derivative else None,
        )
        if v.has_start() and v.type != "Clock":
            if v.type in ("String", "Binary"):
                for x in v.starts():
                    ET.SubElement(el, "Start", value=literal(x, v.type))
            else:
                el.set("start", _start_text(v))
        for d in v.dims:
            ET.SubElement(el, "Dimension", start=str(d))
    ms = ET.SubElement(root, "ModelStructure")

    def unknowns(tag: str, vs: list[Var], with_deps: bool) -> None:
        for v in vs:
            u = ET.SubElement(ms, tag, valueReference=str(v.vr))
            if with_deps and v.depends is not None:
                u.set("dependencies", " ".join(str(vr[d]) for d in v.depends))

    unknowns("Output", [v for v in variables if v.causality == "output"], True)
    unknowns("ContinuousStateDerivative", spec.derivatives("3.0"), True)
    unknowns("InitialUnknown", _initial_unknowns(spec, "3.0"), False)
    unknowns("EventIndicator", spec.event_indicators("3.0"), False)
    return root
