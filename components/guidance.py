"""Guidance (thesis 5.2, (5.1)-(5.8)): the reference direction of the end-effector towards the
path (the inertial x-axis), its derivatives, the reference angular velocity (5.5) and the
angular-acceleration feed-forward of (5.9) and (5.21).

With ``K = diag(0, k_e,y, k_e,z)`` and the end-effector position ``p_e_I``:

* (5.1) ``mu = u_d e1 - K p_e_I``; (5.2) ``x_ref_I = mu / |mu|``;
* ``p_dot = R_I_e v_e``, ``mu_dot = -K p_dot``; (5.4) ``mu_dot / |mu|``;
* (5.8), erratum fixed (SPEC 4): ``d/dt (1/|mu|) = -(mu' mu_dot) / |mu|^3
  = -(k_e,y^2 p_y p_y_dot + k_e,z^2 p_z p_z_dot) / |mu|^3`` (the text prints k_e, not k_e^2);
* (5.7), errata fixed: ``p_ddot = R_I_e (omega_e x v_e + v_e_dot)`` (the text prints a minus sign)
  and ``2 d/dt(1/|mu|) mu_dot + mu_ddot / |mu|`` (the text drops the 1/|mu| of the second term).

The terms of (5.3) and (5.6) parallel to ``mu`` are dropped, as the thesis does; the outputs are
the parts perpendicular to ``x_ref_I``. For the first derivative that is the exact derivative of
``x_ref_I`` (a unit vector's derivative is perpendicular to it); for the second it is the exact
perpendicular part. Only ``x_ref_I x x_ref_ddot_I`` enters the controllers.

General paths (``components.paths``, docs/controllers.md): with the path point ``p_p(s)``
and frame ``R_I_p`` turning at ``omega_p = kappa_p s_dot`` (path frame), the error in the path frame
``e_p = R_I_p' (p_e_I - p_p(s))`` (along-track first; ``p_e_I`` itself on the x-axis) and an
optional bias ``e_bias_p`` (held constant in the derivatives):

* ``m = u_d e1 - K (e_p + e_bias_p)``, ``mu_I = R_I_p m``: (5.1) in the path frame;
* ``e_p_dot = -omega_p x e_p + R_I_p' p_dot - e1 s_dot``;
* ``e_p_ddot = -omega_p_dot x e_p - omega_p x e_p_dot + (-omega_p x R_I_p' p_dot + R_I_p' p_ddot) - e1 s_ddot``;
* ``mu_dot = R_I_p (omega_p x m + m_dot)``, ``mu_ddot = R_I_p (omega_p x (omega_p x m) + 2 omega_p x
  m_dot + omega_p_dot x m + m_ddot)``, ``m_dot = -K e_p_dot``, ``m_ddot = -K e_p_ddot``;
* the path parameter of a smooth curve moves by the update law of Breivik & Fossen (2005,
  "Principles of guidance-based path following in 2D and 3D", CDC-ECC; there ``s_dot = U cos chi_r
  cos upsilon_r + gamma x_e``, the speed projected on the tangent plus a gain on the along-track
  error): ``s_dot = t' p_dot + k_s e_x``, ``s_ddot = e1' (-omega_p x R_I_p' p_dot + R_I_p' p_ddot) +
  k_s e_x_dot``, ``omega_p_dot = kappa_rate_p s_dot^2 + kappa_p s_ddot``; a straight segment keeps
  its start as path point (``s_dot = 0``, ``omega_p = 0``).

Then (5.2)-(5.8) turn ``mu``, ``mu_dot``, ``mu_ddot`` into the outputs as above
(``direction_derivatives_kernel``, shared with the x-axis formula).
"""

from __future__ import annotations

from typing import Any, Mapping, NamedTuple

import math

import numpy as np
from numba import njit

from cosim.core.block import Block
from cosim.core.native import MemberContext, MemberKind, NativeMember, state_element, struct_at
from cosim.errors import BlockError
from cosim.portable import matvec, matvec_transposed
from components.paths import PathPoint, PathSpecError, StraightLine, make_path
from components.usm.so3 import cross, rotation_of_quaternion


class ReferenceDirection(NamedTuple):
    """The guidance quantities at one instant (inertial frame I unless named _e)."""

    x_ref_I: np.ndarray
    """(5.2) unit reference direction."""
    x_ref_dot_I: np.ndarray
    """(5.4) projected onto the plane normal to x_ref_I: the derivative of x_ref_I [1/s]."""
    x_ref_ddot_I: np.ndarray
    """(5.7) with the errata fixed, projected onto that plane [1/s^2]."""
    omega_ref_e: np.ndarray
    """(5.5) reference angular velocity in frame e [rad/s]."""
    alpha_ref_e: np.ndarray
    """R_I_e' (x_ref_I x x_ref_ddot_I), the feed-forward term of (5.9), (5.21), frame e [rad/s^2]."""


def cross_track_gains(k_e: Any) -> np.ndarray:
    """``diag(K)`` = [0, k_e,y, k_e,z] [1/s] from a scalar ``k_e`` or two values (y, z)."""
    k = np.asarray(k_e, dtype=float).reshape(-1)
    if k.size == 1:
        k = np.repeat(k, 2)
    if k.size != 2 or not np.all(np.isfinite(k)) or np.any(k < 0.0):
        raise ValueError(f"k_e: expected one or two (y, z) non-negative gains [1/s], got {np.asarray(k_e).tolist()}")
    return np.concatenate([[0.0], k])


E1 = np.array([1.0, 0.0, 0.0])
NO_BIAS = np.zeros(3)


@njit(cache=True)
def direction_derivatives_kernel(mu, mu_dot, mu_ddot, R_I_e, out):
    """(5.2)-(5.8) into ``out[0:15]`` = [x_ref_I, x_ref_dot_I, x_ref_ddot_I, omega_ref_e, alpha_ref_e]
    (the fields of ``ReferenceDirection``) from ``mu`` [m/s] (frame I) and its first two time
    derivatives, for the end-effector orientation R_I_e."""
    mu_norm = math.sqrt(mu[0] * mu[0] + mu[1] * mu[1] + mu[2] * mu[2])
    inv_norm_dot = -(mu[0] * mu_dot[0] + mu[1] * mu_dot[1] + mu[2] * mu_dot[2]) / (
        mu_norm * mu_norm * mu_norm
    )  # (5.8); not ** 3, which calls the C library's pow
    x_ref_I, x_dot, x_ddot = np.empty(3), np.empty(3), np.empty(3)
    for a in range(3):
        x_ref_I[a] = mu[a] / mu_norm  # (5.2)
        x_dot[a] = mu_dot[a] / mu_norm  # (5.4)
        x_ddot[a] = 2.0 * inv_norm_dot * mu_dot[a] + mu_ddot[a] / mu_norm  # (5.7)
    along_dot = x_ref_I[0] * x_dot[0] + x_ref_I[1] * x_dot[1] + x_ref_I[2] * x_dot[2]
    along_ddot = x_ref_I[0] * x_ddot[0] + x_ref_I[1] * x_ddot[1] + x_ref_I[2] * x_ddot[2]
    turn_I = cross(x_ref_I, x_dot)  # (5.5) in frame I
    alpha_I = cross(x_ref_I, x_ddot)
    for a in range(3):
        out[a] = x_ref_I[a]
        out[3 + a] = x_dot[a] - along_dot * x_ref_I[a]  # (I - x_ref x_ref') x_dot
        out[6 + a] = x_ddot[a] - along_ddot * x_ref_I[a]
        out[9 + a] = R_I_e[0, a] * turn_I[0] + R_I_e[1, a] * turn_I[1] + R_I_e[2, a] * turn_I[2]
        out[12 + a] = R_I_e[0, a] * alpha_I[0] + R_I_e[1, a] * alpha_I[1] + R_I_e[2, a] * alpha_I[2]


@njit(cache=True)
def x_axis_reference_kernel(p_e_I, R_I_e, nu_e, v_e_dot, u_d, K_diag, e_bias_p, out):
    """(5.1)-(5.8) for the x-axis path into ``out[0:15]`` (``direction_derivatives_kernel``); the
    arguments as ``reference_direction``'s."""
    omega_x_v = cross(nu_e[3:6], nu_e[0:3])
    mu, mu_dot, mu_ddot = np.empty(3), np.empty(3), np.empty(3)
    for a in range(3):
        p_dot = R_I_e[a, 0] * nu_e[0] + R_I_e[a, 1] * nu_e[1] + R_I_e[a, 2] * nu_e[2]  # R_I_e v_e
        p_ddot = (  # R_I_e (omega_e x v_e + v_e_dot), (5.7) with the sign erratum fixed
            R_I_e[a, 0] * (omega_x_v[0] + v_e_dot[0])
            + R_I_e[a, 1] * (omega_x_v[1] + v_e_dot[1])
            + R_I_e[a, 2] * (omega_x_v[2] + v_e_dot[2])
        )
        mu[a] = (u_d if a == 0 else 0.0) - K_diag[a] * (p_e_I[a] + e_bias_p[a])  # (5.1)
        mu_dot[a] = -K_diag[a] * p_dot
        mu_ddot[a] = -K_diag[a] * p_ddot
    direction_derivatives_kernel(mu, mu_dot, mu_ddot, R_I_e, out)


def reference_direction(
    p_e_I: np.ndarray,
    R_I_e: np.ndarray,
    nu_e: np.ndarray,
    v_e_dot: np.ndarray,
    u_d: float,
    K_diag: np.ndarray,
    e_bias_p: np.ndarray = NO_BIAS,
) -> ReferenceDirection:
    """(5.1)-(5.8) for the x-axis path from the end-effector position p_e_I [m], orientation R_I_e,
    twist nu_e = [v_e; omega_e] [m/s, rad/s] and acceleration v_e_dot [m/s^2] (both in frame e),
    the desired surge u_d [m/s], the gains diag(K) [1/s] and the bias e_bias_p [m] added to the
    error (zero: the thesis's law). ``x_axis_reference_kernel``."""
    out = np.empty(15)
    arrays = (np.ascontiguousarray(a, dtype=float) for a in (p_e_I, R_I_e, nu_e, v_e_dot, K_diag, e_bias_p))
    p_e_I, R_I_e, nu_e, v_e_dot, K_diag, e_bias_p = arrays
    x_axis_reference_kernel(p_e_I, R_I_e, nu_e, v_e_dot, float(u_d), K_diag, e_bias_p, out)
    return ReferenceDirection(*out.reshape(5, 3))


@njit(cache=True)
def check_input_sizes(p_e_I, nu_e, e_bias_p):
    """``ValueError`` naming the block's inputs unless p_e, nu_e, e_bias_p have 3, 6, 3 values (the
    kernels do not check their indices; q_e is checked by ``rotation_of_quaternion``)."""
    if p_e_I.size != 3 or nu_e.size != 6 or e_bias_p.size != 3:
        raise ValueError("inputs: p_e and e_bias_p must have 3 values, nu_e 6")


@njit(cache=True)
def velocity_derivative(v_e, v_e_prev, t, t_prev, has_prev):
    """Backward difference (v_e(t) - v_e(t_prev)) / (t - t_prev) [m/s^2] of the first 3 values of
    ``v_e`` (a twist's linear part); 0 without a previous sample (``has_prev`` 0) or for t <= t_prev."""
    v_e_dot = np.zeros(3)
    if has_prev and t > t_prev:
        for a in range(3):
            v_e_dot[a] = (v_e[a] - v_e_prev[a]) / (t - t_prev)
    return v_e_dot


@njit(cache=True)
def x_axis_guidance_kernel(p_e_I, q_e, nu_e, e_bias_p, v_e_prev, t, t_prev, has_prev, u_d, K_diag, out):
    """The outputs of ``Guidance`` on the x-axis into ``out`` (22) = [x_ref_I, x_ref_dot_I, x_ref_ddot_I,
    omega_ref_e, alpha_ref_e, v_e_dot, e_p, s]: ``x_axis_reference_kernel`` with the orientation of
    the quaternion q_e and the backward difference of v_e (``velocity_derivative``); e_p = p_e_I and
    s = its x [m]. ``ValueError`` naming the inputs if one has the wrong size."""
    check_input_sizes(p_e_I, nu_e, e_bias_p)
    v_e_dot = velocity_derivative(nu_e, v_e_prev, t, t_prev, has_prev)
    x_axis_reference_kernel(p_e_I, rotation_of_quaternion(q_e), nu_e, v_e_dot, u_d, K_diag, e_bias_p, out)
    for a in range(3):
        out[15 + a] = v_e_dot[a]
        out[18 + a] = p_e_I[a]
    out[21] = p_e_I[0]


class PathError(NamedTuple):
    """The end-effector's error from a path point and how fast the path point moves."""

    e_p: np.ndarray
    """R_I_p' (p_e_I - p_p(s)) [m], path frame, along-track first."""
    p_dot_p: np.ndarray
    """R_I_p' p_dot [m/s]: the end-effector velocity in the path frame."""
    s_dot: float
    """[m/s] the update law t' p_dot + k_s e_x (0 for a fixed path point)."""


@njit(cache=True)
def path_error_kernel(p_p_I, R_I_p, p_e_I, p_dot_I, k_s, moving):
    """(e_p [m], p_dot_p [m/s], s_dot [m/s]) of ``PathError`` at the path point p_p_I with frame R_I_p;
    ``moving`` False: the path point is fixed (s_dot = 0), else the update law with gain k_s [1/s]."""
    e_p = matvec_transposed(R_I_p, p_e_I - p_p_I)
    p_dot_p = matvec_transposed(R_I_p, p_dot_I)
    s_dot = p_dot_p[0] + k_s * e_p[0] if moving else 0.0
    return e_p, p_dot_p, s_dot


def path_error(point: PathPoint, p_e_I: np.ndarray, p_dot_I: np.ndarray, k_s: float | None) -> PathError:
    """``e_p`` and ``s_dot`` of the module docstring (``path_error_kernel``); ``k_s`` [1/s] None: the
    path point is fixed."""
    p_e_I, p_dot_I = (np.ascontiguousarray(a, dtype=float) for a in (p_e_I, p_dot_I))
    return PathError(*path_error_kernel(point.p_I, point.R_I_p, p_e_I, p_dot_I, float(k_s or 0.0), k_s is not None))


@njit(cache=True)
def path_reference_kernel(
    p_p_I, R_I_p, kappa_p, kappa_rate_p, k_s, moving, p_e_I, R_I_e, nu_e, v_e_dot, u_d, K_diag, e_bias_p, out
):
    """(5.1)-(5.8) for a general path into ``out[0:15]`` (``direction_derivatives_kernel``), returning
    the ``path_error_kernel`` of the path point (p_p_I, R_I_p, kappa_p, kappa_rate_p of ``PathPoint``;
    ``k_s``, ``moving`` as there); the other arguments as ``path_reference_direction``'s."""
    v_e, omega_e = nu_e[:3].copy(), nu_e[3:].copy()
    e_p, p_dot_p, s_dot = path_error_kernel(p_p_I, R_I_p, p_e_I, matvec(R_I_e, v_e), k_s, moving)
    omega_p = kappa_p * s_dot
    e_dot = -cross(omega_p, e_p) + p_dot_p - E1 * s_dot
    p_ddot_p = -cross(omega_p, p_dot_p) + matvec_transposed(R_I_p, matvec(R_I_e, cross(omega_e, v_e) + v_e_dot))
    s_ddot = p_ddot_p[0] + k_s * e_dot[0] if moving else 0.0
    omega_p_dot = kappa_rate_p * s_dot**2 + kappa_p * s_ddot
    e_ddot = -cross(omega_p_dot, e_p) - cross(omega_p, e_dot) + p_ddot_p - E1 * s_ddot
    m = u_d * E1 - K_diag * (e_p + e_bias_p)
    m_dot, m_ddot = -K_diag * e_dot, -K_diag * e_ddot
    mu = matvec(R_I_p, m)
    mu_dot = matvec(R_I_p, cross(omega_p, m) + m_dot)
    mu_ddot = matvec(
        R_I_p, cross(omega_p, cross(omega_p, m)) + 2.0 * cross(omega_p, m_dot) + cross(omega_p_dot, m) + m_ddot
    )
    direction_derivatives_kernel(mu, mu_dot, mu_ddot, R_I_e, out)
    return e_p, p_dot_p, s_dot


def path_reference_direction(
    point: PathPoint,
    k_s: float | None,
    p_e_I: np.ndarray,
    R_I_e: np.ndarray,
    nu_e: np.ndarray,
    v_e_dot: np.ndarray,
    u_d: float,
    K_diag: np.ndarray,
    e_bias_p: np.ndarray = NO_BIAS,
) -> tuple[ReferenceDirection, PathError]:
    """(5.1)-(5.8) for a general path at the path point ``point`` (module docstring), its path
    parameter moved by the update law with gain ``k_s`` [1/s] (None: fixed, a straight segment);
    other arguments as ``reference_direction``'s. ``path_reference_kernel``."""
    out = np.empty(15)
    arrays = (np.ascontiguousarray(a, dtype=float) for a in (p_e_I, R_I_e, nu_e, v_e_dot, K_diag, e_bias_p))
    p_e_I, R_I_e, nu_e, v_e_dot, K_diag, e_bias_p = arrays
    error = path_reference_kernel(
        *point, float(k_s or 0.0), k_s is not None, p_e_I, R_I_e, nu_e, v_e_dot, float(u_d), K_diag, e_bias_p, out
    )
    return ReferenceDirection(*out.reshape(5, 3)), PathError(*error)


class Guidance(Block):
    """The guidance law of thesis 5.2 as a sampled block; see the module docstring for the
    equations and errata.

    ``v_e_dot`` is the backward difference of the end-effector velocity between this sample and
    the previous one (thesis 5.2.1: "the numerical derivative of v^e"), zero at the first sample.
    The block's state is that previous sample (``v_e_prev`` [m/s], ``t_prev`` [s], ``has_prev``);
    on a path other than the x-axis also the active segment (``segment``) or the path parameter
    (``s`` [m], moved by forward Euler over the period), ``has_path`` once they are set: at the first
    sample the closest point of the path, on waypoints the first segment. A waypoint switch
    happens at the first sample that reaches the segment's end (``Waypoints.active_segment``).

    Inputs: ``p_e`` (3, m) end-effector position in I; ``q_e`` (4) its orientation quaternion;
    ``nu_e`` (6, m/s, rad/s) its twist in frame e; ``e_bias_p`` (3, m, default 0) added to the
    error in (5.1) (a compensation's estimate, path frame).
    Outputs (depending directly on all inputs): ``x_ref_I`` (3), ``x_ref_dot_I`` (3, 1/s),
    ``x_ref_ddot_I`` (3, 1/s^2), ``omega_ref_e`` (3, rad/s), ``alpha_ref_e`` (3, rad/s^2),
    ``v_e_dot`` (3, m/s^2, frame e); on ``p_e`` only: ``e_p`` (3, m) the error in the path frame
    (along-track, normal, binormal; ``p_e`` on the x-axis) and ``s`` (1, m) the path parameter
    (arc length at the path point plus the along-track error of a segment; x on the x-axis).
    Parameters: ``u_d`` (m/s, Table 6.1: 0.5), ``k_e`` (1/s, scalar or (y, z); Table 6.1:
    u_d/15), ``period`` (s; None: every master step), ``path`` (structural: a ``path`` table of
    ``components.paths.make_path``, None: the x-axis).
    """

    def __init__(
        self,
        name: str = "guidance",
        *,
        u_d: float = 0.5,
        k_e: Any = 0.5 / 15.0,
        period: float | None = 0.01,
        path: Mapping[str, Any] | None = None,
    ):
        super().__init__(name, period=period)
        self.add_parameter("u_d", float(u_d), unit="m/s", description="desired surge speed (5.1)")
        self.add_parameter("k_e", k_e, unit="1/s", description="cross-track gain (5.1): scalar or (y, z)")
        self.add_parameter("path", path, description="the path (components.paths); None: the x-axis", structural=True)
        try:
            self.path = make_path(path)
        except PathSpecError as exc:
            raise BlockError(f"block '{self.name}' parameter {exc}") from None
        self.add_input("p_e", 3, unit="m", description="end-effector position, inertial frame")
        self.add_input("q_e", 4, description="end-effector quaternion [eta, eps]", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("nu_e", 6, unit="m/s, rad/s", description="end-effector twist [v; omega], frame e")
        self.add_input(
            "e_bias_p", 3, unit="m", description="bias added to the error in (5.1), path frame", default=NO_BIAS
        )
        for port, unit, text in (
            ("x_ref_I", "1", "reference direction (5.2)"),
            ("x_ref_dot_I", "1/s", "its derivative (5.4), perpendicular part"),
            ("x_ref_ddot_I", "1/s2", "its second derivative (5.7), perpendicular part"),
            ("omega_ref_e", "rad/s", "reference angular velocity (5.5), frame e"),
            ("alpha_ref_e", "rad/s2", "feed-forward R_I_e'(x_ref x x_ref_ddot), frame e"),
            ("v_e_dot", "m/s2", "numerical derivative of v_e, frame e"),
        ):
            self.add_output(port, 3, unit=unit, description=text)
        self.add_output("e_p", 3, unit="m", description="end-effector error, path frame", depends_on=("p_e",))
        self.add_output("s", 1, unit="m", description="path parameter (arc length)", depends_on=("p_e",))
        self.v_e_prev = np.zeros(3)
        self.previous = np.zeros(2)
        """[t_prev [s], has_prev] (the ``t_prev`` and ``has_prev`` of the state, written in place)."""
        self.declare_state("v_e_prev", "t_prev", "has_prev")
        if not isinstance(self.path, StraightLine):
            self.segment, self.s, self.has_path = 0, 0.0, 0
            self.declare_state("segment", "s", "has_path")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        u_d = self.parameter("u_d")
        if not (np.isfinite(u_d) and u_d > 0.0):
            raise BlockError(f"block '{self.name}': u_d must be a positive speed [m/s], got {u_d!r}")
        try:
            self.K_diag = cross_track_gains(self.parameter("k_e"))
        except ValueError as exc:
            raise BlockError(f"block '{self.name}' parameter {exc}") from None
        self.u_d = float(u_d)

    t_prev = state_element("previous", 0)
    has_prev = state_element("previous", 1, int)

    def initialize(self, t0: float) -> None:
        self.v_e_prev = np.zeros(3)
        self.t_prev = float(t0)
        self.has_prev = 0
        if not isinstance(self.path, StraightLine):
            self.segment, self.s, self.has_path = 0, 0.0, 0

    def path_position(self, p_e_I: np.ndarray) -> tuple[int, float]:
        """(segment, s [m]) the path point of this sample: the stored ones, a waypoint switch applied,
        or at the first sample the first segment / the closest point of a curve."""
        if self.path.kind == "waypoints":
            return self.path.active_segment(self.segment if self.has_path else 0, p_e_I), 0.0
        return 0, self.s if self.has_path else self.path.closest(p_e_I)

    def path_point(self, segment: int, s: float) -> tuple[PathPoint, float | None]:
        """The path point and the gain of its update law (None for a fixed segment start)."""
        if self.path.kind == "waypoints":
            return self.path.segment(segment), None
        return self.path.point(s), self.path.along_track_gain

    def native_member(self) -> NativeMember | None:
        """The guidance on the x-axis path from compiled code (``guidance_outputs``, ``guidance_step``:
        ``x_axis_guidance_kernel`` as ``compute_outputs`` calls it); None on another path."""
        if not isinstance(self.path, StraightLine):
            return None
        out = np.empty(22)

        def context(inputs):  # the state arrays and gains of the block when bound
            ports = (inputs[p] for p in ("p_e", "q_e", "nu_e", "e_bias_p"))
            return guidance_member_context(*ports, self.v_e_prev, self.previous, self.u_d, self.K_diag, out)

        return NativeMember({port: out[part] for port, part in OUTPUT_PARTS.items()}, context, GUIDANCE_MEMBER)

    def compute_outputs(self, t, u):
        t, t_prev, has_prev = float(t), float(self.t_prev), int(self.has_prev)
        e_bias_p = u.get("e_bias_p", NO_BIAS)
        out = np.empty(22)
        if isinstance(self.path, StraightLine):
            x_axis_guidance_kernel(
                u["p_e"], u["q_e"], u["nu_e"], e_bias_p, self.v_e_prev, t, t_prev, has_prev, self.u_d, self.K_diag, out
            )
        else:
            check_input_sizes(u["p_e"], u["nu_e"], e_bias_p)
            v_e_dot = velocity_derivative(u["nu_e"], self.v_e_prev, t, t_prev, has_prev)
            segment, s = self.path_position(u["p_e"])
            point, k_s = self.path_point(segment, s)
            R_I_e = rotation_of_quaternion(u["q_e"])
            moving = k_s is not None
            e_p, _, _ = path_reference_kernel(
                *point,
                float(k_s or 0.0),
                moving,
                u["p_e"],
                R_I_e,
                u["nu_e"],
                v_e_dot,
                self.u_d,
                self.K_diag,
                e_bias_p,
                out,
            )
            out[15:18] = v_e_dot
            out[18:21] = e_p
            out[21] = s if moving else self.path.starts_s[segment] + e_p[0]
        return {port: out[part] for port, part in OUTPUT_PARTS.items()}

    def do_step(self, t, h, u):
        if not isinstance(self.path, StraightLine):
            self.segment, s = self.path_position(u["p_e"])
            point, k_s = self.path_point(self.segment, s)
            if k_s is not None:
                p_dot_I = matvec(rotation_of_quaternion(u["q_e"]), u["nu_e"][:3])
                s += h * path_error(point, u["p_e"], p_dot_I, k_s).s_dot
            self.s, self.has_path = float(s), 1
        self.v_e_prev = np.array(u["nu_e"][:3], dtype=float)
        self.t_prev = float(t)
        self.has_prev = 1


OUTPUT_PARTS = {
    "x_ref_I": slice(0, 3),
    "x_ref_dot_I": slice(3, 6),
    "x_ref_ddot_I": slice(6, 9),
    "omega_ref_e": slice(9, 12),
    "alpha_ref_e": slice(12, 15),
    "v_e_dot": slice(15, 18),
    "e_p": slice(18, 21),
    "s": slice(21, 22),
}
"""Each output of ``Guidance`` in its buffer of 22 values (``x_axis_guidance_kernel``'s ``out``)."""


@njit(cache=True)
def guidance_member_context(p_e, q_e, nu_e, e_bias_p, v_e_prev, previous, u_d, K_diag, out):
    """The ``MemberContext`` of an x-axis guidance: the input buffers, the state arrays ``v_e_prev``
    and ``previous`` = [t_prev, has_prev], the gains and the output buffer."""
    return MemberContext((p_e, q_e, nu_e, e_bias_p, v_e_prev, previous, u_d, K_diag, out))


GUIDANCE_CONTEXT = None
"""The numba type of the guidance's context (set by ``GUIDANCE_MEMBER`` before it compiles)."""


def guidance_outputs(address, t, h):
    """out <- ``x_axis_guidance_kernel`` at t [s]; 0."""
    p_e, q_e, nu_e, e_bias_p, v_e_prev, previous, u_d, K_diag, out = struct_at(address, GUIDANCE_CONTEXT).data
    x_axis_guidance_kernel(p_e, q_e, nu_e, e_bias_p, v_e_prev, t, previous[0], int(previous[1]), u_d, K_diag, out)
    return 0


def guidance_step(address, t, h):
    """The sample at t [s] kept for the next backward difference (``Guidance.do_step``); 0."""
    nu_e, _, v_e_prev, previous = struct_at(address, GUIDANCE_CONTEXT).data[2:6]
    for a in range(3):
        v_e_prev[a] = nu_e[a]
    previous[0] = t
    previous[1] = 1.0
    return 0


GUIDANCE_MEMBER = MemberKind(guidance_step, guidance_outputs, "GUIDANCE_CONTEXT")
"""The x-axis guidance's native member."""
