"""Physical parameters of an underwater swimming manipulator (thesis Appendix C, SPEC sections 1-3).

``UsmParams()`` is the 9-link robot of Appendix C with the SPEC defaults; ``UsmParams.heavy()`` the
Appendix E variant; ``load_params(path, **overrides)`` reads a TOML file of field names and/or
keyword overrides. Every field is validated on construction and a bad one is named in the error.

Any odd number of links works: joints alternate z (odd joints) and y (even joints), SPEC section 1,
unless ``joint_axis_names`` says otherwise. Thrusters sit on any link (1-based link numbers, position
and direction in that link's frame). A robot file (docs/robots.md) is such a TOML file, which may
also give the thrusters as a table (``[[thrusters]]`` with ``link``, ``direction``, ``position``)
and a ``name`` and ``description``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from cosim.portable import norm
from components.usm.state import StateLayout

Z_AXIS, Y_AXIS = 2, 1


class UsmParamsError(ValueError):
    """A parameter of the USM model is invalid; the message names the field.

    A plain ``ValueError``: the model library ``components.usm`` does not import the framework. The
    blocks that load parameters (``SnakeModel``, ``JointControl``, ...) turn it into ``cosim.BlockError``."""


def _meta(unit: str, source: str, doc: str) -> dict[str, str]:
    return {"unit": unit, "source": source, "doc": doc}


@dataclass(frozen=True)
class UsmParams:
    """The USM model's parameters. Read-only; use ``dataclasses.replace`` or ``load_params`` to vary.

    Each field's unit, source and meaning are in ``UsmParams.describe()`` (and in the field metadata).
    """

    link_masses: tuple[float, ...] = field(
        default=(14.3, 6.0, 12.7, 6.0, 9.8, 6.0, 12.7, 6.0, 7.8),
        metadata=_meta("kg", "thesis Table C.1", "mass m_i of each link, tail (1) to head (n)"),
    )
    link_lengths: tuple[float, ...] = field(
        default=(0.62, 0.104, 0.584, 0.104, 0.726, 0.104, 0.584, 0.104, 0.37),
        metadata=_meta("m", "thesis Table C.1", "length l_i of each link, tail to head"),
    )
    radius: float | tuple[float, ...] = field(
        default=0.085,
        metadata=_meta(
            "m", "thesis Table C.1", "radius r_i of the links: one number for every link, or one per link tail to head"
        ),
    )
    cg_below_cb: float = field(
        default=0.0425,
        metadata=_meta(
            "m",
            "SPEC 2.1 (r/2)",
            "depth of the centre of gravity below the centre of buoyancy "
            "r_b = [l/2, 0, 0] of each link; at most each link's radius",
        ),
    )
    volume_per_mass: float | None = field(
        default=None,
        metadata=_meta(
            "m^3/kg", "SPEC 2.1", "link volume V_i = volume_per_mass * m_i; None means neutral buoyancy, 1/rho"
        ),
    )
    rho: float = field(default=1000.0, metadata=_meta("kg/m^3", "SPEC 3", "density of water"))
    gravity: float = field(default=9.81, metadata=_meta("m/s^2", "SPEC 3", "gravitational acceleration g"))
    gamma0: tuple[float, float, float] = field(
        default=(0.0, 0.0, -1.0),
        metadata=_meta("1", "SPEC 1", "unit direction of gravity in the inertial frame (z up)"),
    )
    C_a: float = field(default=1.0, metadata=_meta("1", "SPEC 3, (4.17)", "added-mass coefficient"))
    alpha: float = field(default=0.2, metadata=_meta("1", "SPEC 3, (4.17)", "surge added-mass factor"))
    C_d1: float = field(default=0.2, metadata=_meta("1", "SPEC 2.3", "quadratic surge drag coefficient"))
    C_d4: float = field(default=0.1, metadata=_meta("1", "SPEC 2.3", "quadratic roll drag coefficient"))
    C_dC: float = field(default=0.5, metadata=_meta("1", "SPEC 2.3", "cross-flow drag coefficient"))
    C_dL: float = field(default=0.1, metadata=_meta("1", "SPEC 2.3", "linear (skin) drag coefficient"))
    linear_beta: float = field(default=0.1, metadata=_meta("1", "SPEC 2.3", "surge factor beta of linear drag"))
    linear_gamma: float = field(default=0.1, metadata=_meta("1", "SPEC 2.3", "roll factor gamma of linear drag"))
    v_ref: float = field(default=1.0, metadata=_meta("m/s", "SPEC 2.3", "reference speed of linear drag"))
    quadrature_nodes: int = field(
        default=10, metadata=_meta("1", "SPEC 2.3", "trapezoid nodes along each link for cross-flow drag")
    )
    thruster_links: tuple[int, ...] = field(
        default=(3, 3, 5, 5, 5, 7, 7),
        metadata=_meta("1", "thesis Table C.2", "1-based number of the link each thruster sits on"),
    )
    thruster_directions: tuple[tuple[float, float, float], ...] = field(
        default=((0, 0, 1), (0, 1, 0), (1, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)),
        metadata=_meta("1", "thesis Table C.2", "unit thrust direction beta of each thruster, link frame"),
    )
    thruster_positions: tuple[tuple[float, float, float], ...] = field(
        default=(
            (0.237, 0, 0),
            (0.347, 0, 0),
            (0.278, -0.1, 0),
            (0.278, 0.1, 0),
            (0.488, 0, 0),
            (0.237, 0, 0),
            (0.347, 0, 0),
        ),
        metadata=_meta("m", "thesis Table C.2", "point of attack r_t of each thruster, link frame"),
    )
    joint_axis_names: str | None = field(
        default=None,
        metadata=_meta(
            "-",
            "SPEC 1",
            "axis of each joint tail to head, one letter z or y per joint (a list of letters is accepted); "
            "None means alternating z, y from joint 1",
        ),
    )
    rigid_inertia_scale: float = field(default=1.0, metadata=_meta("1", "SPEC 7", "factor s in M_i = s M_R,i + M_A,i"))
    damping: bool = field(default=True, metadata=_meta("-", "project", "hydrodynamic damping D on/off"))
    hydrostatics: bool = field(default=True, metadata=_meta("-", "project", "gravity and buoyancy g on/off"))
    current_I: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0),
        metadata=_meta(
            "m/s",
            "project (Fossen 2011 sec. 10.3)",
            "constant irrotational ocean current v_c, inertial frame; damping and added mass see the relative velocity",
        ),
    )

    # ----- construction ------------------------------------------------------------------
    def __post_init__(self) -> None:
        as_tuple = {
            "link_masses": lambda v: tuple(float(a) for a in v),
            "link_lengths": lambda v: tuple(float(a) for a in v),
            "gamma0": lambda v: tuple(float(a) for a in v),
            "current_I": lambda v: tuple(float(a) for a in v),
            "thruster_links": lambda v: tuple(int(a) if float(a) == int(a) else a for a in v),
            "thruster_directions": lambda v: tuple(tuple(float(a) for a in d) for d in v),
            "thruster_positions": lambda v: tuple(tuple(float(a) for a in d) for d in v),
        }
        for name, convert in as_tuple.items():
            try:
                object.__setattr__(self, name, convert(getattr(self, name)))
            except (TypeError, ValueError) as exc:
                raise UsmParamsError(f"UsmParams.{name}: not a sequence of numbers ({exc})") from None
        if isinstance(self.radius, (list, tuple)):
            object.__setattr__(self, "radius", tuple(self.radius))
        object.__setattr__(self, "joint_axis_names", self._axis_letters())
        self._validate()

    def _axis_letters(self) -> str:
        """``joint_axis_names`` as a string of n - 1 letters z/y (None: alternating z, y, SPEC 1)."""
        names = self.joint_axis_names
        if names is None:
            return "".join("z" if j % 2 == 0 else "y" for j in range(len(self.link_masses) - 1))
        letters = names if isinstance(names, str) else "".join(str(a) for a in names)
        if len(letters) != len(self.link_masses) - 1 or set(letters) - {"z", "y"}:
            raise UsmParamsError(
                f"UsmParams.joint_axis_names: expected {len(self.link_masses) - 1} letters z or y "
                f"(one per joint, tail to head), got {names!r}"
            )
        return letters

    @classmethod
    def heavy(cls, **overrides: Any) -> "UsmParams":
        """The Appendix E variant: ten times the Table C.1 link masses (rigid-body inertia and
        hydrostatics), ten times the volumes (still neutrally buoyant), added mass and drag of the true
        dimensions. ``overrides`` are applied on top (a given ``link_masses`` is taken as is)."""
        masses = tuple(10.0 * m for m in cls.__dataclass_fields__["link_masses"].default)
        return cls(**{"link_masses": masses, **overrides})

    @classmethod
    def chain(cls, n_links: int, **overrides: Any) -> "UsmParams":
        """A robot of any odd ``n_links`` for scaling studies: the Appendix C links continued
        periodically (links 1..9 as in Table C.1, then links 2..9 again, ...), the Table C.2
        thrusters, each on link min(its link, n_links)."""
        if isinstance(n_links, bool) or not isinstance(n_links, int) or n_links < 1 or n_links % 2 == 0:
            raise UsmParamsError(f"UsmParams.chain: n_links must be a positive odd integer, got {n_links!r}")
        default = cls.__dataclass_fields__
        masses, lengths = default["link_masses"].default, default["link_lengths"].default
        pattern = [0] + [1 + (i - 1) % 8 for i in range(1, n_links)]
        values = {
            "link_masses": tuple(masses[k] for k in pattern),
            "link_lengths": tuple(lengths[k] for k in pattern),
            "thruster_links": tuple(min(k, n_links) for k in default["thruster_links"].default),
        }
        return cls(**{**values, **overrides})

    @classmethod
    def describe(cls) -> str:
        """One line per field: name, default, unit, source and meaning."""
        return "\n".join(
            f"{f.name} = {f.default!r} [{f.metadata['unit']}] ({f.metadata['source']}): {f.metadata['doc']}"
            for f in fields(cls)
        )

    # ----- derived sizes -----------------------------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links n."""
        return len(self.link_masses)

    @property
    def n_joints(self) -> int:
        """Number of joints n - 1."""
        return self.n_links - 1

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters."""
        return len(self.thruster_links)

    @property
    def n_dof(self) -> int:
        """Size of the generalized velocity zeta = [nu_1; theta_dot], n + 5."""
        return self.n_links + 5

    @property
    def n_state(self) -> int:
        """Size of the plant state x = [p_1_I, q, theta, nu_1, theta_dot], 2 n + 11."""
        return 2 * self.n_links + 11

    @cached_property
    def state_layout(self) -> StateLayout:
        """Where p, q, theta, nu, theta_dot (and zeta) sit in the plant state x."""
        return StateLayout(self.n_links)

    @property
    def link_radii(self) -> tuple[float, ...]:
        """Radius r_i [m] of each link, tail to head: ``radius`` repeated if it is one number."""
        if isinstance(self.radius, tuple):
            return self.radius * self.n_links if len(self.radius) == 1 else self.radius
        return (self.radius,) * self.n_links

    @property
    def joint_axes(self) -> tuple[int, ...]:
        """Axis index (2 = z, 1 = y) of each joint, from ``joint_axis_names`` (default: odd joints z,
        even joints y, SPEC 1)."""
        return tuple(Z_AXIS if a == "z" else Y_AXIS for a in self.joint_axis_names)

    @cached_property
    def arrays(self):
        """The per-link matrices the compiled kernels use (``components.usm.link_model.LinkModel``)."""
        from components.usm.link_model import build_link_model

        return build_link_model(self)

    # ----- validation --------------------------------------------------------------------
    def _validate(self) -> None:
        def bad(name: str, why: str) -> UsmParamsError:
            return UsmParamsError(f"UsmParams.{name}: {why}")

        n = self.n_links
        if n < 1 or n % 2 == 0:
            raise bad("link_masses", f"the number of links must be odd (z/y joint pairs), got {n}")
        if len(self.link_lengths) != n:
            raise bad("link_lengths", f"expected {n} values (one per link), got {len(self.link_lengths)}")
        for name in ("link_masses", "link_lengths"):
            for i, v in enumerate(getattr(self, name), start=1):
                if not (np.isfinite(v) and v > 0):
                    raise bad(name, f"link {i} has {v!r}; it must be a positive number")
        positive = ("rho", "gravity", "v_ref", "rigid_inertia_scale")  # s = 0 leaves no roll inertia
        non_negative = ("C_a", "alpha", "C_d1", "C_d4", "C_dC", "C_dL", "linear_beta", "linear_gamma", "cg_below_cb")
        for name in positive + non_negative:
            v = getattr(self, name)
            if not _is_finite_number(v):
                raise bad(name, f"must be a finite number, got {v!r}")
            if name in positive and v <= 0:
                raise bad(name, f"must be positive, got {v!r}")
            if v < 0:
                raise bad(name, f"must not be negative, got {v!r}")
        self._validate_radius(bad)
        if self.volume_per_mass is not None and not (np.isfinite(self.volume_per_mass) and self.volume_per_mass >= 0):
            raise bad("volume_per_mass", f"must be None or a non-negative number, got {self.volume_per_mass!r}")
        if len(self.gamma0) != 3 or abs(norm(np.asarray(self.gamma0, dtype=float)) - 1.0) > 1e-9:
            raise bad("gamma0", f"must be a unit 3-vector, got {self.gamma0!r}")
        if len(self.current_I) != 3 or not np.all(np.isfinite(self.current_I)):
            raise bad("current_I", f"must be 3 finite numbers [m/s], got {self.current_I!r}")
        if (
            isinstance(self.quadrature_nodes, bool)
            or not isinstance(self.quadrature_nodes, int)
            or self.quadrature_nodes < 2
        ):
            raise bad("quadrature_nodes", f"must be an integer >= 2, got {self.quadrature_nodes!r}")
        for name in ("damping", "hydrostatics"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, f"must be True or False, got {getattr(self, name)!r}")
        m = self.n_thrusters
        for name in ("thruster_directions", "thruster_positions"):
            vectors = getattr(self, name)
            if len(vectors) != m:
                raise bad(name, f"expected {m} vectors (one per thruster in thruster_links), got {len(vectors)}")
            for k, vec in enumerate(vectors, start=1):
                if len(vec) != 3 or not np.all(np.isfinite(vec)):
                    raise bad(name, f"thruster {k} has {vec!r}; expected 3 finite numbers")
        for k, link in enumerate(self.thruster_links, start=1):
            if not isinstance(link, int) or not 1 <= link <= n:
                raise bad("thruster_links", f"thruster {k} is on link {link!r}, but the links are 1..{n}")
        for k, d in enumerate(self.thruster_directions, start=1):
            if abs(norm(np.asarray(d, dtype=float)) - 1.0) > 1e-9:
                raise bad("thruster_directions", f"thruster {k} direction {d!r} is not a unit vector")

    def _validate_radius(self, bad) -> None:
        """``radius``: one positive finite number, or a list of 1 or n of them; ``cg_below_cb`` at most
        each link's radius (SPEC 2.1's rod lies on the bottom line z = -r_i)."""
        n, radius = self.n_links, self.radius
        values = radius if isinstance(radius, tuple) else (radius,)
        if isinstance(radius, tuple) and len(radius) not in (1, n):
            raise bad("radius", f"expected 1 or n_links = {n} values (one per link, tail to head), got {len(radius)}")
        for i, v in enumerate(values, start=1):
            where = f"link {i} has {v!r}" if len(values) > 1 else f"got {v!r}"
            if not _is_finite_number(v):
                raise bad("radius", f"must be a finite number [m] or a list of them, {where}")
            if v <= 0:
                raise bad("radius", f"must be positive, {where}")
        for i, r in enumerate(self.link_radii, start=1):
            if self.cg_below_cb > r:
                of = f"link {i}'s radius" if isinstance(radius, tuple) else "the radius"
                raise bad("cg_below_cb", f"{self.cg_below_cb} m is deeper than {of} {r} m")


def _is_finite_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return not isinstance(v, bool) and isinstance(v, (int, float)) and bool(np.isfinite(v))


FIELD_NAMES = tuple(f.name for f in fields(UsmParams))

DOCUMENTATION_KEYS = ("name", "description")
"""Keys of a parameter file that describe the robot for people; the model does not read them."""

THRUSTER_TABLE_KEYS = ("link", "direction", "position")
"""Keys of one ``[[thrusters]]`` entry: the thruster's link, direction and position (Table C.2)."""


def load_params(path: str | Path | None = None, *, variant: str | None = None, **overrides: Any) -> UsmParams:
    """Parameters from an optional TOML file (top-level keys are ``UsmParams`` field names, plus an
    optional ``variant``, ``name`` and ``description``, and the thrusters either as the three
    ``thruster_*`` lists or as a ``[[thrusters]]`` table), then keyword ``overrides``. ``variant``
    "standard" (Appendix C, the default) or "heavy" (Appendix E) sets the base; the argument wins
    over the file, as the overrides do. Unknown names and bad values raise ``UsmParamsError`` naming
    them (and the file). docs/robots.md describes the file."""
    values: dict[str, Any] = {}
    where = f" in {str(path)!r}" if path else ""
    if path is not None and str(path) != "":
        try:
            with open(path, "rb") as fh:
                values = tomllib.load(fh)
        except OSError as exc:
            raise UsmParamsError(f"cannot read USM parameter file {str(path)!r}: {exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise UsmParamsError(f"USM parameter file {str(path)!r} is not valid TOML: {exc}") from None
    for key in DOCUMENTATION_KEYS:
        if not isinstance(values.pop(key, ""), str):
            raise UsmParamsError(f"USM parameter '{key}'{where} must be a string")
    if "thrusters" in values:
        values.update(_thruster_table(values.pop("thrusters"), values, where))
    file_variant = values.pop("variant", "standard")
    variant = file_variant if variant is None else variant
    values.update(overrides)
    unknown = sorted(set(values) - set(FIELD_NAMES))
    if unknown:
        raise UsmParamsError(f"unknown USM parameter(s){where}: {', '.join(unknown)} (known: {', '.join(FIELD_NAMES)})")
    try:
        if variant == "standard":
            return UsmParams(**values)
        if variant == "heavy":
            return UsmParams.heavy(**values)
    except UsmParamsError as exc:
        raise UsmParamsError(f"{exc}{where}") from None
    raise UsmParamsError(f"USM parameter 'variant'{where} must be 'standard' or 'heavy', got {variant!r}")


def _thruster_table(table: Any, values: dict[str, Any], where: str) -> dict[str, tuple]:
    """The ``thruster_links``, ``thruster_directions`` and ``thruster_positions`` of a
    ``[[thrusters]]`` table (one entry per thruster, with exactly the keys ``THRUSTER_TABLE_KEYS``)."""
    flat = [name for name in ("thruster_links", "thruster_directions", "thruster_positions") if name in values]
    if flat:
        raise UsmParamsError(f"USM parameters{where}: give the thrusters as [[thrusters]] or as {flat[0]}, not both")
    if not isinstance(table, list) or not all(isinstance(entry, dict) for entry in table):
        raise UsmParamsError(f"USM parameter 'thrusters'{where} must be an array of tables ([[thrusters]])")
    for k, entry in enumerate(table, start=1):
        if set(entry) != set(THRUSTER_TABLE_KEYS):
            raise UsmParamsError(
                f"USM parameter 'thrusters'{where}: thruster {k} has the keys {sorted(entry)}, "
                f"expected exactly {', '.join(THRUSTER_TABLE_KEYS)}"
            )
    return {
        "thruster_links": tuple(entry["link"] for entry in table),
        "thruster_directions": tuple(tuple(entry["direction"]) for entry in table),
        "thruster_positions": tuple(tuple(entry["position"]) for entry in table),
    }
