"""Paths for the guidance of thesis 5.2 beyond its inertial x-axis.

A path gives, at its parameter ``s`` (arc length [m]), a ``PathPoint``: the point ``p_p(s)`` in I,
the path frame ``R_I_p = [t, n, b]`` (tangent, normal, binormal as columns) and the frame's rate
per unit arc length, the Darboux vector ``kappa_p`` in the path frame: ``dR_I_p/ds = R_I_p
S(kappa_p)``, so the frame turns at ``omega_p = kappa_p s_dot`` (path frame) when the path point
moves at ``s_dot``.

* ``StraightLine``: the thesis's path, the inertial x-axis (frame I itself). The guidance keeps
  its original code for it (``components.guidance.reference_direction``).
* ``Waypoints``: straight segments w_k -> w_k+1, each with a constant frame (``segment_frame``: the
  normal is horizontal, to the left of the tangent, the binormal t x n points up; a vertical segment
  takes n = y of I). The path point of segment k is its start w_k, fixed (s_dot = 0), so the
  along-track error is the distance travelled along the segment, as x is on the x-axis.
  Switching (Fossen 2011, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 10.3.2):
  circle of acceptance ``|p - w_k+1| <= R`` or along-track distance ``t_k'(p - w_k) >= L_k - d``;
  after the last waypoint the last segment goes on.
* ``Helix``: radius r, pitch h [m per turn] along the unit ``axis`` through ``centre``, travelled
  counter-clockwise about the axis (negative pitch descends). With c = h / 2 pi, L = sqrt(r^2 + c^2)
  and phi = phase + s / L: ``p_p = centre + r (cos phi u + sin phi v) + c phi a`` (u the x-axis of
  I, or its y-axis, made normal to a; v = a x u) and the Serret-Frenet frame with constant
  curvature kappa = r / L^2 and torsion tau = c / L^2: ``kappa_p = [tau, 0, kappa]`` (the normal
  points at the axis). Its path point moves by the update law of the guidance (Breivik & Fossen).

``make_path(spec)`` builds one from a scenario's ``path`` table (None: the x-axis), raising
``PathSpecError`` with every problem, each naming its key (``path.points``, ...).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

import numpy as np

from cosim.portable import atan2, dot, hypot, norm, sincos

E3 = np.array([0.0, 0.0, 1.0])
ONE_SWITCHING_RULE = "path: give exactly one of acceptance_radius and along_track_distance [m]"


class PathPoint(NamedTuple):
    """The path at one parameter value."""

    p_I: np.ndarray
    """p_p(s), the point of the path [m], frame I."""
    R_I_p: np.ndarray
    """The path frame: columns tangent, normal, binormal."""
    kappa_p: np.ndarray
    """Darboux vector [1/m], path frame: dR_I_p/ds = R_I_p S(kappa_p)."""
    kappa_rate_p: np.ndarray
    """d kappa_p / ds [1/m^2]."""


class PathSpecError(ValueError):
    """A bad ``path`` table; ``problems`` lists every problem, each naming its key."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / norm(vector)


def segment_frame(tangent_I: np.ndarray) -> np.ndarray:
    """R_I_p of a straight segment with unit ``tangent_I``: n = e3 x t normalised (horizontal, to the
    left), b = t x n (up); a vertical tangent takes n = e2. For t = e1 this is the identity."""
    normal = np.cross(E3, tangent_I)
    if dot(normal, normal) < 1e-18:
        normal = np.array([0.0, 1.0, 0.0])
    normal = _unit(normal)
    return np.column_stack([tangent_I, normal, np.cross(tangent_I, normal)])


class StraightLine:
    """The inertial x-axis, travelled towards +x (the thesis's path, SPEC 1)."""

    kind = "line"

    def sample(self, s_from: float, s_to: float, n: int = 2) -> np.ndarray:
        """(n, 3) points of the path for s in [s_from, s_to] [m]."""
        return np.column_stack([np.linspace(s_from, s_to, n), np.zeros(n), np.zeros(n)])


class Waypoints:
    """Straight segments between ``points`` ((N, 3) [m], N >= 2, no two consecutive equal), switched
    by a circle of acceptance ``acceptance_radius`` [m] or, if that is None, at the along-track
    distance ``along_track_distance`` [m] before the segment's end (exactly one of the two)."""

    kind = "waypoints"

    def __init__(self, points, acceptance_radius: float | None = None, along_track_distance: float | None = None):
        self.points = np.asarray(points, dtype=float)
        if (acceptance_radius is None) == (along_track_distance is None):
            raise PathSpecError([ONE_SWITCHING_RULE])
        self.acceptance_radius = acceptance_radius
        self.along_track_distance = along_track_distance
        steps = np.diff(self.points, axis=0)
        self.lengths = np.sqrt(np.sum(steps**2, axis=1))
        self.starts_s = np.concatenate([[0.0], np.cumsum(self.lengths)[:-1]])
        self.frames = [segment_frame(step / length) for step, length in zip(steps, self.lengths)]

    @property
    def n_segments(self) -> int:
        return len(self.lengths)

    def segment(self, k: int) -> PathPoint:
        """Segment k's path point: its start w_k, its constant frame."""
        return PathPoint(self.points[k], self.frames[k], np.zeros(3), np.zeros(3))

    def reached_end(self, k: int, p_I: np.ndarray) -> bool:
        """Whether ``p_I`` [m] has reached the end of segment k by the switching rule."""
        if self.acceptance_radius is not None:
            gap = p_I - self.points[k + 1]
            return bool(norm(gap) <= self.acceptance_radius)
        along = dot(self.frames[k][:, 0], p_I - self.points[k])
        return bool(along >= self.lengths[k] - self.along_track_distance)

    def active_segment(self, k: int, p_I: np.ndarray) -> int:
        """The segment to follow at ``p_I`` having followed k: k, or later ones whose ends are reached
        (the last segment is never left)."""
        while k < self.n_segments - 1 and self.reached_end(k, p_I):
            k += 1
        return k

    def sample(self, s_to: float) -> np.ndarray:
        """The waypoints, with the last segment prolonged to arc length ``s_to`` [m] if beyond."""
        end = self.starts_s[-1] + self.lengths[-1]
        points = [self.points]
        if s_to > end:
            points.append(self.points[-1] + (s_to - end) * self.frames[-1][:, 0])
        return np.vstack(points)


class Helix:
    """See the module docstring; ``radius`` [m] > 0, ``pitch`` [m per turn], ``centre`` [m] (3),
    ``axis`` (3, nonzero, normalised here), ``phase_deg`` [deg] the angle phi at s = 0,
    ``along_track_gain`` [1/s] the gain of the path-parameter update law."""

    kind = "helix"

    def __init__(self, radius, pitch, centre, axis, phase_deg=0.0, along_track_gain=1.0):
        self.radius, self.pitch = float(radius), float(pitch)
        self.centre = np.asarray(centre, dtype=float)
        self.axis = _unit(np.asarray(axis, dtype=float))
        self.phase = math.radians(phase_deg)
        self.along_track_gain = float(along_track_gain)
        reference = np.array([1.0, 0.0, 0.0]) if abs(self.axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        self.u = _unit(reference - dot(reference, self.axis) * self.axis)
        self.v = np.cross(self.axis, self.u)
        self.c = self.pitch / (2.0 * math.pi)
        self.L = hypot(self.radius, self.c)
        self.curvature = self.radius / (self.L * self.L)
        self.torsion = self.c / (self.L * self.L)

    def angle(self, s: float) -> float:
        return self.phase + s / self.L

    def point(self, s: float) -> PathPoint:
        """p_p(s) and the Serret-Frenet frame at arc length s [m]."""
        phi = self.angle(s)
        s, c = sincos(phi)
        radial = c * self.u + s * self.v
        around = -s * self.u + c * self.v
        p_I = self.centre + self.radius * radial + self.c * phi * self.axis
        tangent = (self.radius * around + self.c * self.axis) / self.L
        binormal = (-self.c * around + self.radius * self.axis) / self.L
        R_I_p = np.column_stack([tangent, -radial, binormal])
        return PathPoint(p_I, R_I_p, np.array([self.torsion, 0.0, self.curvature]), np.zeros(3))

    def closest(self, p_I: np.ndarray) -> float:
        """The arc length s [m] of the point of the helix closest to ``p_I`` [m]: Newton's method on
        t(s)'(p - p_p(s)) = 0 from the angle of p about the axis on the three nearest turns."""
        offset = np.asarray(p_I, dtype=float) - self.centre
        psi = atan2(dot(offset, self.v), dot(offset, self.u))
        turn = round((dot(offset, self.axis) / self.c - psi) / (2.0 * math.pi)) if self.c != 0.0 else 0
        best = (math.inf, 0.0)
        for j in (-1, 0, 1):
            s = (psi + 2.0 * math.pi * (turn + j) - self.phase) * self.L
            for _ in range(50):
                point = self.point(s)
                gap = p_I - point.p_I
                g = dot(point.R_I_p[:, 0], gap)
                slope = 1.0 - self.curvature * dot(point.R_I_p[:, 1], gap)  # -dg/ds
                step = g / slope if slope > 0.1 else g
                s += step
                if abs(step) < 1e-13 * max(1.0, abs(s)):
                    break
            distance = norm(p_I - self.point(s).p_I)
            best = min(best, (distance, s))
        return best[1]

    def sample(self, s_from: float, s_to: float, n: int = 400) -> np.ndarray:
        return np.array([self.point(s).p_I for s in np.linspace(s_from, s_to, n)])


# ----- from a scenario's table ---------------------------------------------------------------------
def _vector(spec, key: str, problems: list[str], length: int | None = 3, default=None) -> np.ndarray | None:
    value = spec.get(key, default)
    if value is None:
        problems.append(f"path.{key} is missing")
        return None
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        problems.append(f"path.{key} must be numbers, got {value!r:.60}")
        return None
    if not np.all(np.isfinite(array)) or array.size == 0:
        problems.append(f"path.{key} must be finite numbers, got {value!r:.60}")
        return None
    if length is not None and array.shape != (length,):
        problems.append(f"path.{key} must be {length} numbers, got {value!r:.60}")
        return None
    return array


def _number(spec, key: str, problems: list[str], *, default=None, positive=False, low=None) -> float | None:
    value = spec.get(key, default)
    if value is None:
        problems.append(f"path.{key} is missing")
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        problems.append(f"path.{key} must be a finite number, got {value!r:.60}")
        return None
    if positive and value <= 0.0:
        problems.append(f"path.{key} = {value!r} must be positive")
    if low is not None and value < low:
        problems.append(f"path.{key} = {value!r} is below the minimum {low!r}")
    return float(value)


KEYS = {
    "line": ("type",),
    "waypoints": ("type", "points", "acceptance_radius", "along_track_distance"),
    "helix": ("type", "radius", "pitch", "centre", "axis", "phase_deg", "along_track_gain"),
}
"""The keys of a ``path`` table by its ``type``."""


def make_path(spec: Mapping[str, Any] | None) -> StraightLine | Waypoints | Helix:
    """The path of a scenario's ``path`` table (None: the x-axis); see the module docstring."""
    if spec is None:
        return StraightLine()
    if not isinstance(spec, Mapping):
        raise PathSpecError([f"path must be a table, got {type(spec).__name__} {spec!r:.60}"])
    kind = spec.get("type")
    if kind not in KEYS:
        raise PathSpecError([f"path.type = {kind!r:.60} is not one of {', '.join(map(repr, KEYS))}"])
    allowed = ", ".join(KEYS[kind])
    problems = [
        f"path: unknown key {key!r} for type {kind!r} (allowed: {allowed})" for key in spec if key not in KEYS[kind]
    ]
    if kind == "line":
        path = StraightLine()
    elif kind == "waypoints":
        path = _waypoints(spec, problems)
    else:
        path = _helix(spec, problems)
    if problems:
        raise PathSpecError(problems)
    return path


def path_problems(spec: Mapping[str, Any]) -> list[str]:
    """The problems ``make_path`` finds in ``spec`` (none: a good table), for ``cosim.runs.schema.Field``."""
    try:
        make_path(spec)
    except PathSpecError as exc:
        return exc.problems
    return []


def _waypoints(spec, problems: list[str]) -> Waypoints | None:
    points = _vector(spec, "points", problems, length=None)
    if points is not None and (points.ndim != 2 or points.shape[1] != 3 or len(points) < 2):
        problems.append(f"path.points must be at least two points [x, y, z] [m], got shape {points.shape}")
        points = None
    if points is not None:
        short = np.flatnonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) < 1e-6)
        problems += [f"path.points {k} and {k + 1} coincide (a segment needs a length)" for k in short]
    switching = [key for key in ("acceptance_radius", "along_track_distance") if key in spec]
    if len(switching) != 1:
        problems.append(ONE_SWITCHING_RULE)
    radius = _number(spec, switching[0], problems, low=0.0) if len(switching) == 1 else None
    if problems:
        return None
    if switching[0] == "acceptance_radius":
        return Waypoints(points, acceptance_radius=radius)
    return Waypoints(points, along_track_distance=radius)


def _helix(spec, problems: list[str]) -> Helix | None:
    radius = _number(spec, "radius", problems, positive=True)
    pitch = _number(spec, "pitch", problems)
    centre = _vector(spec, "centre", problems)
    axis = _vector(spec, "axis", problems, default=(0.0, 0.0, 1.0))
    if axis is not None and dot(axis, axis) < 1e-18:
        problems.append("path.axis must not be zero")
    phase = _number(spec, "phase_deg", problems, default=0.0)
    gain = _number(spec, "along_track_gain", problems, default=1.0, positive=True)
    if problems:
        return None
    return Helix(radius, pitch, centre, axis, phase, gain)
