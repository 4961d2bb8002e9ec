"""The ``<model>_OspModelDescription.xml`` of a test model with OSP variable groups
(``ModelSpec.osp_groups``), as the OSP interface specification (osp-is) lays it out: one element
per group named by its type (``<Force name="force">``), top-level groups in the schema's order of
types, nested groups inside, ``<Variable ref=... unit=...>`` for the variables, and the units used
under ``<UnitDefinitions>``."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .spec import UNITS, ModelSpec, OspGroup

NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPModelDescription"
SCHEMA_ORDER = (
    "Generic",
    "Force",
    "Torque",
    "Voltage",
    "Pressure",
    "LinearVelocity",
    "AngularVelocity",
    "Current",
    "VolumeFlowRate",
    "LinearDisplacement",
    "AngularDisplacement",
    "Charge",
    "Volume",
    "LinearMechanicalPort",
    "AngularMechanicalPort",
    "ElectromagneticPort",
    "HydraulicPort",
)
"""The order of the group types in the schema's ``<VariableGroups>`` sequence (OspModelDescription.xsd)."""


def osp_model_description(spec: ModelSpec) -> bytes:
    """The OspModelDescription.xml of ``spec`` (which has ``osp_groups``)."""
    if not spec.osp_groups:
        raise ValueError(f"test model {spec.name!r} has no OSP variable groups")
    root = ET.Element("OspModelDescription", xmlns=NAMESPACE, version="0.1")
    units = sorted({spec.var(n).unit for g in spec.osp_groups for n in g.variables()} - {None})
    definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in units:
        ET.SubElement(
            ET.SubElement(definitions, "Unit", name=unit), "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()}
        )
    groups = ET.SubElement(root, "VariableGroups")
    for group in sorted(spec.osp_groups, key=lambda g: SCHEMA_ORDER.index(g.type)):
        _group(groups, group, spec)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def _group(parent: ET.Element, group: OspGroup, spec: ModelSpec) -> None:
    element = ET.SubElement(parent, group.type, name=group.name)
    for member in group.members:
        if isinstance(member, OspGroup):
            _group(element, member, spec)
        else:
            unit = spec.var(member).unit
            ET.SubElement(element, "Variable", {"ref": member, **({"unit": unit} if unit else {})})
