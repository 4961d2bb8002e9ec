"""The centre of mass (CM) of the whole USM and the locked-joint matrices about it (thesis 7.4,
7.5, 8.1: "the mass and thrust configuration matrices should be derived with respect to the CM,
or a fixed point which can be assumed to be reasonably close to the CM").

Frame c has its origin at a point near the CM and the base's orientation, so the transform from
the base is the translation H_1_c = (I, p_c_1) and, with the joints held, the base twist is
``nu_1 = Ad(H_1_c) nu_c`` (4.4). The matrices of (5.19), (5.18) about c are then the base ones
moved there, as (4.31) moves them to the end-effector:

    M_11^c = Ad' M_11^1 Ad,    B_nu^c = Ad' B_nu^1,    Ad = Ad(H_1_c).

Two points (``POINTS``):

* ``"cm"``: the CM of the current configuration, ``p_c_1 = sum_i m_i (p_i_1 + R_1_i r_g,i) /
  sum_i m_i`` [m] over the links' rigid-body masses (SPEC 2.1's r_g,i; the added mass is not a
  mass with a centre, and ``rigid_inertia_scale`` scales every m_i alike, so it does not move the
  CM). About it the rigid-body part of M_11^c has no force-moment coupling.
* ``"cm-straight"``: the thesis's compromise, "the CM of the USM in an outstretched
  configuration", carried by the middle link (link (n+1)/2): fixed in that link, it stays near
  the true CM while the body bends about its middle, where a point fixed in the base would be left
  behind at the tail.

The orientation of c does not matter to the allocation: for F' = F rotated by R, Ad(R) is
orthogonal, and with a_c rotated alike (as ``ThrustAllocation`` rotates it) ``u`` of (5.18) is the
same. Only the origin, about which the moments are taken, changes the thrusts.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim.portable import matvec, matvec_transposed
from components.usm.dynamics import actuation_matrix, mass_matrix
from components.usm.kinematics import link_poses
from components.usm.link_model import centre_of_gravity
from components.usm.so3 import adjoint

POINTS = ("cm", "cm-straight")
IDENTITY_QUATERNION = np.array([1.0, 0.0, 0.0, 0.0])


def link_centres_of_gravity(P) -> np.ndarray:
    """r_g,i [m] of every link in its own frame, shape (n, 3)."""
    return np.array([centre_of_gravity(length, P.cg_below_cb) for length in P.link_lengths])


def _link_poses_in_base(P, theta) -> tuple[np.ndarray, np.ndarray]:
    """(R_1_i, p_i_1 [m]) of every link seen from the base frame (4.2)."""
    return link_poses(P, np.zeros(3), IDENTITY_QUATERNION, theta)


def centre_of_mass(P, theta) -> np.ndarray:
    """p_c_1 [m]: the CM of the whole USM in the base frame, configuration ``theta`` [rad]."""
    R_1, p_1 = _link_poses_in_base(P, theta)
    p_c_1 = np.empty(3)
    weighted_point_kernel(R_1, p_1, *point_weights(P, "cm"), p_c_1)
    return p_c_1


def middle_link(P) -> int:
    """0-based index of the middle link, (n+1)/2 counted from 1."""
    return P.n_links // 2


def straight_offset(P) -> np.ndarray:
    """r_k [m]: the straight robot's CM in the frame of the middle link k (R_1_k = I when straight)."""
    k = middle_link(P)
    R_1_straight, p_1_straight = _link_poses_in_base(P, np.zeros(P.n_joints))
    return matvec_transposed(R_1_straight[k], centre_of_mass(P, np.zeros(P.n_joints)) - p_1_straight[k])


def straight_centre_of_mass(P, theta) -> np.ndarray:
    """p_c_1 [m] of the point fixed in the middle link where the CM of the straight robot is."""
    k = middle_link(P)
    R_1, p_1 = _link_poses_in_base(P, theta)
    return p_1[k] + matvec(R_1[k], straight_offset(P))


def reference_point(P, theta, point: str) -> np.ndarray:
    """p_c_1 [m] of ``point`` ("cm" or "cm-straight", see the module docstring)."""
    if point == "cm":
        return centre_of_mass(P, theta)
    if point == "cm-straight":
        return straight_centre_of_mass(P, theta)
    raise ValueError(f"point must be one of {', '.join(POINTS)}, got {point!r}")


def point_weights(P, point: str) -> tuple[np.ndarray, np.ndarray]:
    """(w (n,), r (n, 3) [m]) of ``point`` ("cm" or "cm-straight") for ``weighted_point_kernel``:
    p_c_1 = sum_i w_i (p_i_1 + R_1_i r_i). "cm": w_i = m_i / sum m, r_i = r_g,i; "cm-straight":
    w = 1 on the middle link k, 0 elsewhere, r_k = ``straight_offset``."""
    if point == "cm":
        masses = np.asarray(P.link_masses, dtype=float)
        return masses / masses.sum(), link_centres_of_gravity(P)
    if point == "cm-straight":
        k = middle_link(P)
        weights, offsets = np.zeros(P.n_links), np.zeros((P.n_links, 3))
        weights[k], offsets[k] = 1.0, straight_offset(P)
        return weights, offsets
    raise ValueError(f"point must be one of {', '.join(POINTS)}, got {point!r}")


@njit(cache=True)
def weighted_point_kernel(R_1, p_1, weights, offsets, out):
    """out = sum_i w_i (p_i_1 + R_1_i r_i) [m] (``point_weights``), from the link poses (R_1_i, p_i_1)
    in the base frame (``kinematics.link_poses_kernel`` from the identity); links of weight 0 add 0."""
    for a in range(3):
        out[a] = 0.0
    for i in range(weights.shape[0]):
        if weights[i] == 0.0:
            continue
        r, R = offsets[i], R_1[i]
        for a in range(3):
            out[a] += weights[i] * (p_1[i, a] + (R[a, 0] * r[0] + R[a, 1] * r[1] + R[a, 2] * r[2]))


def locked_matrices_about(P, theta, point: str) -> tuple[np.ndarray, np.ndarray]:
    """(M_11^c (6, 6) [kg, kg m, kg m^2], B_nu^c (6, m) [1, m]) about ``point``, frame c with the
    base's orientation: the base's M_11 and B_nu (4.15), (4.24) moved by Ad(H_1_c)."""
    Ad = adjoint(np.eye(3), reference_point(P, theta, point))
    M_11 = mass_matrix(P, theta, "base")[:6, :6]
    B_nu = actuation_matrix(P, theta, "base")[:6]
    return Ad.T @ M_11 @ Ad, Ad.T @ B_nu
