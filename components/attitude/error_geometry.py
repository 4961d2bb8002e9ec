"""Reduced-attitude error geometry (thesis 3.1.2), shared by the chapter 3 law (3.9), the base
angles of direction control (5.9) and the angular acceleration of thrust allocation (5.21).

The body's unactuated axis is ``e1``; the reference direction ``x_ref_b`` is a unit vector in the
body frame b (for the USM, b is the end-effector frame e). Conventions (SPEC section 4):

* ``phi = angle(e1, x_ref_b)`` in [0, pi] by atan2(|x_ref_b x e1|, e1' x_ref_b) (3.6): accurate
  at both ends, where arccos loses half the digits;
* ``R_tilde`` rotates ``x_ref_b`` onto ``e1`` (3.7)-(3.8); it is ``I`` when the vectors are
  parallel, phi = 0 or pi (Remark 2);
* ``phi / sin(phi) (x_ref_b x e1)`` is 0 when they are parallel (Remark 3).
"""

from __future__ import annotations

from typing import NamedTuple

import math

import numpy as np
from numba import njit

from cosim.portable import atan2, dot, hypot, matvec
from components.usm.so3 import cross, skew

E1 = np.array([1.0, 0.0, 0.0])


class ReducedAttitudeError(NamedTuple):
    """The error between the body x-axis and a reference direction, both in the body frame."""

    phi: float
    """(3.6) the error angle [rad], in [0, pi]."""
    R_tilde: np.ndarray
    """(3.8) the 3x3 rotation taking x_ref_b to e1 (I when parallel, Remark 2)."""
    axis_scaled: np.ndarray
    """phi / sin(phi) (x_ref_b x e1) [rad]: the rotation axis scaled by the error angle (0 when parallel)."""
    x_ref_b: np.ndarray
    """The reference direction, normalised."""


@njit(cache=True)
def reduced_attitude_error_kernel(x_ref_b):
    """(phi, R_tilde, axis_scaled, x_ref_b normalised): the fields of ``ReducedAttitudeError``, compiled,
    for callers inside compiled code (``reduced_attitude_error`` is its checked public form).

    ``x_ref_b`` [1] (a 3-vector) is normalised first; a zero or non-finite vector raises ``ValueError``.
    (3.6) phi = atan2(|x_ref_b x e1|, e1' x_ref_b); (3.8) ``R_tilde = I + S + (1 - cos phi) / sin^2 phi
    S^2`` with ``S = S(x_ref_b x e1)``; the factor equals 1 / (1 + cos phi): that form is used for
    phi < pi/2 (no cancellation near 0), the original one for phi >= pi/2 (no cancellation near pi).
    """
    norm = math.sqrt(x_ref_b[0] * x_ref_b[0] + x_ref_b[1] * x_ref_b[1] + x_ref_b[2] * x_ref_b[2])
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError("x_ref_b must be a finite non-zero direction")
    x = np.empty(3)
    for a in range(3):
        x[a] = x_ref_b[a] / norm
    cos_phi, x_1, x_2 = x[0], x[1], x[2]
    sin_phi = hypot(x_1, x_2)
    phi = atan2(sin_phi, cos_phi)
    R_tilde = np.eye(3)
    axis_scaled = np.zeros(3)
    if sin_phi == 0.0:  # Remarks 2 and 3
        return phi, R_tilde, axis_scaled, x
    factor = 1.0 / (1.0 + cos_phi) if cos_phi > 0.0 else (1.0 - cos_phi) / sin_phi**2
    axis = np.array([0.0, x_2, -x_1])  # x_ref_b x e1
    S = skew(axis)
    for a in range(3):
        for b in range(3):
            R_tilde[a, b] += S[a, b] + factor * (S[a, 0] * S[0, b] + S[a, 1] * S[1, b] + S[a, 2] * S[2, b])
    scale = phi / sin_phi
    for a in range(3):
        axis_scaled[a] = scale * axis[a]
    return phi, R_tilde, axis_scaled, x


def reduced_attitude_error(x_ref_b: np.ndarray) -> ReducedAttitudeError:
    """Error angle (3.6), rotation (3.8) and scaled axis of a reference direction ``x_ref_b`` [1]
    (``reduced_attitude_error_kernel``); ``ValueError`` naming x_ref_b unless it is a finite non-zero
    3-vector."""
    x_ref_b = np.ascontiguousarray(x_ref_b, dtype=float).reshape(-1)
    if x_ref_b.shape != (3,):
        raise ValueError(f"x_ref_b: expected a 3-vector, got shape {x_ref_b.shape}")
    return ReducedAttitudeError(*reduced_attitude_error_kernel(x_ref_b))


@njit(cache=True)
def pd_command_kernel(R_tilde, axis_scaled, omega_b, omega_ref_b, k_P, k_D):
    """``-k_P axis_scaled - k_D (omega_b - R_tilde omega_ref_b)`` (``pd_command``), compiled."""
    command = np.empty(3)
    for a in range(3):
        tracked = R_tilde[a, 0] * omega_ref_b[0] + R_tilde[a, 1] * omega_ref_b[1] + R_tilde[a, 2] * omega_ref_b[2]
        command[a] = -k_P * axis_scaled[a] - k_D * (omega_b[a] - tracked)
    return command


def pd_command(
    error: ReducedAttitudeError, omega_b: np.ndarray, omega_ref_b: np.ndarray, k_P: float, k_D: float
) -> np.ndarray:
    """The feedback part of (3.9), (5.9) and (5.21), in the body frame:
    ``-k_P phi/sin(phi) (x_ref_b x e1) - k_D (omega_b - R_tilde omega_ref_b)``.

    ``omega_b``, ``omega_ref_b`` [rad/s] are the body's and the reference's angular velocities
    (3.4), both relative to the inertial frame and expressed in the body frame.
    """
    return pd_command_kernel(
        error.R_tilde,
        error.axis_scaled,
        np.ascontiguousarray(omega_b, dtype=float),
        np.ascontiguousarray(omega_ref_b, dtype=float),
        float(k_P),
        float(k_D),
    )


def velocity_error(error: ReducedAttitudeError, omega_b: np.ndarray, omega_ref_b: np.ndarray) -> np.ndarray:
    """The velocity tracking error ``w~ = H'(omega_b - R_tilde omega_ref_b)`` [rad/s] of Theorem 1."""
    return (omega_b - matvec(error.R_tilde, omega_ref_b))[1:3]


def reference_angular_velocity(x_ref_b: np.ndarray, x_ref_dot_b: np.ndarray) -> np.ndarray:
    """(3.4) ``omega_ref_b = x_ref_b x (R_I_b x_ref_dot_I)`` [rad/s]; both arguments already in frame b."""
    return cross(x_ref_b, x_ref_dot_b)


def error_rotation_twist(error: ReducedAttitudeError, omega_b: np.ndarray, omega_ref_b: np.ndarray) -> float:
    """The rate ``c`` [rad/s] in ``R_tilde_dot = R_tilde S(omega_b - omega_ref_b + c x_ref_b)``.

    The thesis's proof takes c = 0 (B.7). But R_tilde is the minimal rotation of x_ref_b onto e1,
    so its rate about x_ref_b is fixed by x_ref_b's motion alone; differentiating (3.8) gives
    ``c = -(omega_b - omega_ref_b)' (e1 + x_ref_b) / (1 + cos phi)``, zero only when the relative
    rate has no component along e1 + x_ref_b. ``1 + cos phi`` is computed as
    ``sin^2 phi / (1 - cos phi)`` for phi >= pi/2 (no cancellation near pi); c = 0 where R_tilde
    is taken to be I (phi = 0, pi; Remark 2).
    """
    x = error.x_ref_b
    sin_sq = x[1] ** 2 + x[2] ** 2
    if sin_sq == 0.0:
        return 0.0
    one_plus_cos = 1.0 + x[0] if x[0] > 0.0 else sin_sq / (1.0 - x[0])
    return float(-dot(omega_b - omega_ref_b, E1 + x) / one_plus_cos)
