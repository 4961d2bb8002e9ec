"""The Python description of a test model: ONE spec per model, from which both the
modelDescription.xml of every FMI version and the C header of the model are generated.

Value references are assigned in the order of ``ModelSpec.variables``, starting at 1, and are the
same in every FMI version that has the variable (FMI 3.0 adds the independent variable ``time``
with value reference 0).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Callable

VERSIONS = ("1.0", "2.0", "3.0")

# Types a spec may use. "Real" and "Integer" are Float64 and Int32 in FMI 3.0; the others
# after "Enumeration" exist only in FMI 3.0.
TYPES = (
    "Real",
    "Integer",
    "Boolean",
    "String",
    "Enumeration",
    "Float32",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "UInt32",
    "Int64",
    "UInt64",
    "Binary",
    "Clock",
)
FMI3_ONLY_TYPES = {"Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64", "UInt64", "Binary", "Clock"}

# SI exponents of the units the models use (for <UnitDefinitions>).
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
}

# FMI 2.0/3.0 default of the "initial" attribute, by variability and causality.
INITIAL_DEFAULTS = {
    "constant": {"output": "exact", "local": "exact"},
    "fixed": {"parameter": "exact", "calculatedParameter": "calculated", "local": "calculated"},
    "tunable": {"parameter": "exact", "calculatedParameter": "calculated", "local": "calculated"},
    "discrete": {"input": "exact", "output": "calculated", "local": "calculated"},
    "continuous": {"input": "exact", "output": "calculated", "local": "calculated", "independent": None},
}


def c_name(name: str) -> str:
    """The C identifier of a variable name: ``der(h)`` -> ``der_h``, ``u.real`` -> ``u_real``."""
    ident = re.sub(r"[^0-9A-Za-z_]+", "_", name).strip("_")
    if not ident or ident[0].isdigit():
        ident = "v_" + ident
    return ident


@dataclass
class Var:
    """One model variable.

    depends: for outputs and state derivatives, the names of the inputs and states the value
        depends on directly (FMI 2 ``dependencies``, FMI 3 ``dependencies``, FMI 1
        ``DirectDependency``); ``()`` declares no dependency, ``None`` declares nothing.
    derivative: the name of the state this variable is the derivative of (makes a state).
    nominal: the nominal value of a Real state (the ``nominal`` attribute; None: 1).
    start: a scalar, or for arrays (``dims``, FMI 3 only) a flat row-major sequence.
    """

    name: str
    type: str
    causality: str = "local"
    variability: str | None = None
    start: Any = None
    description: str = ""
    unit: str | None = None
    dims: tuple[int, ...] = ()
    depends: tuple[str, ...] | None = None
    initial: str | None = None
    derivative: str | None = None
    declared_type: str | None = None
    event_indicator: bool = False
    nominal: float | None = None
    clocks: tuple[str, ...] = ()
    interval_variability: str | None = None
    versions: tuple[str, ...] = VERSIONS
    vr: int = 0  # assigned by ModelSpec

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type}")
        if self.variability is None:
            if self.causality in ("parameter", "calculatedParameter"):
                self.variability = "fixed"
            elif self.type in ("Real", "Float32"):
                self.variability = "continuous"
            else:
                self.variability = "discrete"
        if (self.type in FMI3_ONLY_TYPES or self.dims) and self.versions != ("3.0",):
            self.versions = tuple(v for v in self.versions if v == "3.0")

    @property
    def c(self) -> str:
        return c_name(self.name)

    @property
    def size(self) -> int:
        n = 1
        for d in self.dims:
            n *= d
        return n

    def effective_initial(self) -> str | None:
        """The FMI 2.0/3.0 value of "initial" (given or default)."""
        if self.initial is not None:
            return self.initial
        return INITIAL_DEFAULTS.get(self.variability, {}).get(self.causality)

    def has_start(self) -> bool:
        return self.causality == "input" or self.effective_initial() in ("exact", "approx")

    def starts(self) -> list:
        """The start values as a flat list (one element for scalars)."""
        if self.start is None:
            return []
        if self.dims:
            values = list(self.start)
            if len(values) != self.size:
                raise ValueError(f"{self.name}: {len(values)} start values for dims {self.dims}")
            return values
        return [self.start]


@dataclass(frozen=True)
class OspGroup:
    """One variable group of the model's ``<model>_OspModelDescription.xml`` (the OSP interface
    specification): ``type`` is its element (``Force``, ``LinearVelocity``,
    ``LinearMechanicalPort``, ``Generic`` ...), ``members`` the names of its variables or its
    nested groups, in order."""

    type: str
    name: str
    members: tuple["str | OspGroup", ...]

    def variables(self) -> list[str]:
        """The variable names of this group and of its nested groups, depth first."""
        return [n for m in self.members for n in ([m] if isinstance(m, str) else m.variables())]


@dataclass
class ModelSpec:
    """The description of one test model (see the module docstring)."""

    name: str
    description: str
    variables: list[Var]
    versions: tuple[str, ...] = VERSIONS
    enums: dict[str, tuple[tuple[str, str], ...]] = field(default_factory=dict)
    cs_step: float = 1e-3  # internal step of the C engine's co-simulation integrator (RK4)
    start_time: float = 0.0  # <DefaultExperiment>
    stop_time: float = 1.0
    step_size: float = 0.01
    cs_event_mode: bool = False  # FMI 3 CoSimulation hasEventMode
    interfaces: tuple[str, ...] = ("cs", "me")  # ("me",): model exchange only, like the reference Feedthrough
    log_categories: tuple[tuple[str, str], ...] = ()  # (name, description): <LogCategories>, FMI 2.0/3.0
    notes: str = ""  # the model's behaviour, in words
    expected: Callable | None = None  # analytic behaviour (see the model's docstring)
    osp_groups: tuple[OspGroup, ...] = ()  # the variable groups of its OspModelDescription.xml
    interpolates_inputs: bool = False  # FMI 2.0 CS canInterpolateInputs: fmi2SetRealInputDerivatives, order 1-2

    def __post_init__(self):
        names = set()
        for i, v in enumerate(self.variables, start=1):
            if v.name in names:
                raise ValueError(f"{self.name}: duplicate variable {v.name}")
            names.add(v.name)
            v.vr = i
        if self.interpolates_inputs and self.versions != ("2.0",):
            raise ValueError(f"{self.name}: interpolates_inputs is for FMI 2.0 (FMI 3.0 has no input derivatives)")
        by_name = {v.name: v for v in self.variables}
        for v in self.variables:
            for ref in (v.depends or ()) + v.clocks + ((v.derivative,) if v.derivative else ()):
                if ref not in by_name:
                    raise ValueError(f"{self.name}.{v.name}: unknown variable {ref}")
            if v.has_start() and v.start is None and v.type != "Clock":
                raise ValueError(f"{self.name}.{v.name}: needs a start value")
            if v.effective_initial() == "calculated" and v.start is not None:
                raise ValueError(f"{self.name}.{v.name}: initial=calculated with a start value")
            if v.type == "Enumeration" and v.declared_type not in self.enums:
                raise ValueError(f"{self.name}.{v.name}: unknown enumeration {v.declared_type}")
        for group in self.osp_groups:
            for ref in group.variables():
                if ref not in by_name:
                    raise ValueError(f"{self.name}: OSP variable group {group.name} names an unknown variable {ref}")

    # --- queries -------------------------------------------------------------------------------

    def var(self, name: str) -> Var:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variable {name!r}")

    def __getitem__(self, name: str) -> Var:
        return self.var(name)

    def start(self, name: str) -> Any:
        return self.var(name).start

    def starts(self) -> dict[str, Any]:
        """Start values of all variables that have one."""
        return {v.name: v.start for v in self.variables if v.start is not None}

    def vars_for(self, version: str) -> list[Var]:
        return [v for v in self.variables if version in v.versions]

    def derivatives(self, version: str) -> list[Var]:
        """The state derivatives, in the order of the state vector."""
        return [v for v in self.vars_for(version) if v.derivative]

    def states(self, version: str) -> list[Var]:
        return [self.var(d.derivative) for d in self.derivatives(version)]

    def event_indicators(self, version: str) -> list[Var]:
        return [v for v in self.vars_for(version) if v.event_indicator]

    def kinds(self, version: str) -> tuple[str, ...]:
        """The values of build_fmu's ``kind`` that exist for a version."""
        if version not in self.versions:
            return ()
        if len(self.interfaces) == 1:
            return self.interfaces
        return ("cs", "me") if version == "1.0" else ("both", "cs", "me")
