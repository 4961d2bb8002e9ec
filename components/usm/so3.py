"""Rotations, quaternions and twist transforms shared by the plant and the controllers (thesis 4.1).

Every function is compiled with numba (``cache=True``) and callable from Python and from other
compiled kernels alike. Conventions (SPEC section 1): quaternion ``q = [eta, eps1, eps2, eps3]``
scalar first; twists ``nu = [v; omega]`` linear part first, in the body's own frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim.portable import sincos


@njit(cache=True)
def skew(a):
    """S(a), the 3x3 skew matrix with S(a) b = a x b."""
    S = np.empty((3, 3))
    fill_skew(a, S)
    return S


@njit(cache=True)
def fill_skew(a, S_out):
    """S_out = S(a) (3, 3) without allocating."""
    for i in range(3):
        S_out[i, i] = 0.0
    S_out[0, 1] = -a[2]
    S_out[0, 2] = a[1]
    S_out[1, 0] = a[2]
    S_out[1, 2] = -a[0]
    S_out[2, 0] = -a[1]
    S_out[2, 1] = a[0]


@njit(cache=True)
def quat_to_rot(q):
    """R(q) = I + 2 eta S(eps) + 2 S(eps)^2 (4.11), for a unit quaternion q = [eta, eps]."""
    R = np.empty((3, 3))
    quat_to_rot_into(q, np.empty((2, 3, 3)), R)
    return R


@njit(cache=True)
def quat_to_rot_into(q, work, R_out):
    """``quat_to_rot`` into R_out (3, 3) without allocating; ``work`` (2, 3, 3) receives S(eps) and
    S(eps)^2. S^2 is summed left to right in plain multiplies and adds, not by BLAS (whose kernels,
    and so whose last bits, depend on the machine's OpenBLAS build and CPU), then
    (I + (2 eta) S) + 2 S^2 entry by entry."""
    S, SS = work[0], work[1]
    fill_skew(q[1:4], S)
    for a in range(3):
        for b in range(3):
            SS[a, b] = S[a, 0] * S[0, b] + S[a, 1] * S[1, b] + S[a, 2] * S[2, b]
    two_eta = 2.0 * q[0]
    for a in range(3):
        for b in range(3):
            R_out[a, b] = ((1.0 if a == b else 0.0) + two_eta * S[a, b]) + 2.0 * SS[a, b]


@njit(cache=True)
def unit_quaternion(q):
    """q / |q| with |q|^2 summed left to right (no BLAS: the same bits on every machine)."""
    return q / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit(cache=True)
def rotation_of_quaternion(q):
    """R = R(q / |q|) (4.11) of a quaternion input q = [eta, eps] (4 values), for compiled and Python
    callers alike; ``ValueError`` naming q when it is not 4 finite values or has zero norm."""
    if q.size != 4:
        raise ValueError("q: a quaternion must have 4 values")
    norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not np.isfinite(norm):
        raise ValueError("q: the quaternion contains non-finite values")
    if norm < 1e-12:
        raise ValueError("q: the quaternion has zero norm")
    unit = np.empty(4)
    for a in range(4):
        unit[a] = q[a] / norm
    return quat_to_rot(unit)


@njit(cache=True)
def quat_rate(q, omega):
    """q_dot = T_q(q) omega (4.12), omega [rad/s] in the body frame."""
    eta = q[0]
    eps = q[1:4]
    qd = np.empty(4)
    qd[0] = -0.5 * (eps[0] * omega[0] + eps[1] * omega[1] + eps[2] * omega[2])
    qd[1:4] = 0.5 * (eta * omega + np.cross(eps, omega))
    return qd


@njit(cache=True)
def rot_to_quat(R):
    """The unit quaternion [eta, eps] with eta >= 0 of a rotation matrix (Shepperd's method)."""
    q = np.empty(4)
    rot_to_quat_into(R, q)
    return q


@njit(cache=True)
def rot_to_quat_into(R, q):
    """``rot_to_quat`` into q (4,) without allocating."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for a in range(4):
            q[a] = -q[a]
    norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])  # as unit_quaternion
    for a in range(4):
        q[a] = q[a] / norm


@njit(cache=True)
def axis_rotation(axis, angle):
    """Rotation by ``angle`` [rad] about coordinate axis ``axis`` (0 = x, 1 = y, 2 = z)."""
    s, c = sincos(angle)
    R = np.eye(3)
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    R[i, i] = c
    R[i, j] = -s
    R[j, i] = s
    R[j, j] = c
    return R


@njit(cache=True)
def adjoint(R, p):
    """Ad(H) = [R, S(p) R; 0, R] (4.4) of the homogeneous transform H = (R, p)."""
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = skew(p) @ R
    Ad[3:, 3:] = R
    return Ad


@njit(cache=True)
def adjoint_inverse(R, p):
    """Ad^-1(H) = [R', -R' S(p); 0, R'] (4.5) of H = (R, p)."""
    Ai = np.zeros((6, 6))
    Rt = R.T.copy()
    Ai[:3, :3] = Rt
    Ai[:3, 3:] = -Rt @ skew(p)
    Ai[3:, 3:] = Rt
    return Ai


@njit(cache=True)
def cross(a, b):
    """a x b of two 3-vectors (np.cross costs about 10 us a call on 3-vectors; this about 0.3 us)."""
    c = np.empty(3)
    c[0] = a[1] * b[2] - a[2] * b[1]
    c[1] = a[2] * b[0] - a[0] * b[2]
    c[2] = a[0] * b[1] - a[1] * b[0]
    return c
