"""Kinematics of the USM chain, thesis 4.1 and 4.3: poses (4.1)-(4.3), (4.26)-(4.27), Jacobians
(4.8), (4.31), Jacobian rates (4.9) and twists (4.6), (4.28).

Public functions take the parameter object ``P`` (``UsmParams``) first; the ``*_kernel`` functions
are the numba kernels underneath, taking ``P.arrays`` fields, for callers inside compiled code.
Indices: links i = 0..n-1 (tail to head), joints j = 0..n-2 (joint j joins link j to link j+1),
generalized velocity zeta = [nu_1 (6); theta_dot (n-1)], so joint j is column 6 + j.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from components.usm.so3 import (
    quat_to_rot_into,
    rot_to_quat_into,
    rotation_of_quaternion,
)
from components.usm.spatial import fill_axis_rotation, joint_twist_to_child, twist_to_child, twist_to_parent


# ----- kernels -------------------------------------------------------------------------------
@njit(cache=True)
def joint_rotations_kernel(axes, theta, R_joint):
    """R_joint[j] = Rot(lambda_j, theta_j) (4.3) for every joint."""
    for j in range(axes.shape[0]):
        fill_axis_rotation(axes[j], theta[j], R_joint[j])


@njit(cache=True)
def link_poses_kernel(lengths, axes, p_1_I, R_I_1, theta):
    """H_i = (R_I_i, p_i_I) of every link by H_{i+1} = H_i A_i(theta_i) (4.2)-(4.3). Units m."""
    n = lengths.shape[0]
    R_I = np.empty((n, 3, 3))
    p_I = np.empty((n, 3))
    R_j = np.empty((3, 3))
    for a in range(3):  # element loops, not R_I[0] = R_I_1: a shape-checked copy costs ~5 s of compiling
        p_I[0, a] = p_1_I[a]
        for b in range(3):
            R_I[0, a, b] = R_I_1[a, b]
    for j in range(n - 1):
        fill_axis_rotation(axes[j], theta[j], R_j)
        for a in range(3):
            p_I[j + 1, a] = p_I[j, a] + lengths[j] * R_I[j, a, 0]
            for b in range(3):
                R_I[j + 1, a, b] = R_I[j, a, 0] * R_j[0, b] + R_I[j, a, 1] * R_j[1, b] + R_I[j, a, 2] * R_j[2, b]
    return R_I, p_I


@njit(cache=True)
def end_effector_pose_kernel(lengths, axes, p_1_I, R_I_1, theta):
    """(R_I_e, p_e_I) of H_e = H_n A_e, A_e = (I, l_n e1) (4.26)-(4.27). Units m."""
    R_I, p_I = link_poses_kernel(lengths, axes, p_1_I, R_I_1, theta)
    n = lengths.shape[0]
    p_e_I = p_I[n - 1] + lengths[n - 1] * R_I[n - 1, :, 0]
    return R_I[n - 1].copy(), p_e_I


@njit(cache=True)
def end_effector_twist_kernel(lengths, axes, theta, zeta):
    """nu_e = Ad^-1(A_e) nu_n (4.28), in frame e [m/s, rad/s]."""
    n = lengths.shape[0]
    R_joint = np.empty((n - 1, 3, 3))
    joint_rotations_kernel(axes, theta, R_joint)
    nu = np.empty((n, 6))
    Jdot_zeta = np.empty((n, 6))
    chain_twists_kernel(lengths, R_joint, axes, zeta, nu, Jdot_zeta)
    nu_e = np.empty(6)
    twist_to_child(np.eye(3), lengths[n - 1], nu[n - 1], nu_e)
    return nu_e


@njit(cache=True)
def plant_outputs_kernel(lengths, axes, x, out):
    """out = [x, p_e_I, q_e, nu_e] (2n+11 + 13 values): the plant state and its end-effector position
    and quaternion (eta >= 0) of H_e (4.27) and twist (4.28), in one buffer, so that the plant's
    outputs are views of one fresh array made by one compiled call."""
    plant_outputs_into(lengths, axes, x, plant_outputs_work(lengths.shape[0]), out)


@njit(cache=True)
def plant_outputs_work(n):
    """Work arrays of ``plant_outputs_into`` for n links: q/|q| (4,), R_I of a link and of the next
    (also the work of ``quat_to_rot_into``) (3, 3, 3), p_I of a link and of the next (2, 3), R_joint
    (n-1, 3, 3), the twists and Jdot zeta (n, 6) each."""
    R_joint, nu, Jdot_zeta = np.empty((n - 1, 3, 3)), np.empty((n, 6)), np.empty((n, 6))
    return np.empty(4), np.empty((3, 3, 3)), np.empty((2, 3)), R_joint, nu, Jdot_zeta


@njit(cache=True, error_model="numpy")  # q / |q| of a zero q: NaN, as the array division gave
def plant_outputs_into(lengths, axes, x, work, out):
    """``plant_outputs_kernel`` without allocating (``work`` is ``plant_outputs_work(n)``): the operations
    of ``end_effector_pose_kernel``, ``rot_to_quat`` and ``end_effector_twist_kernel`` in the same
    order, with only the current link's pose kept."""
    n = lengths.shape[0]
    nj = n - 1
    q, R, p, R_joint, nu, Jdot_zeta = work
    norm = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])  # as unit_quaternion
    for a in range(4):
        q[a] = x[3 + a] / norm
    quat_to_rot_into(q, R[1:3], R[0])
    joint_rotations_kernel(axes, x[7 : 7 + nj], R_joint)
    for a in range(3):  # link_poses_kernel with one pose at a time: (R[0], p[0]) -> (R[1], p[1])
        p[0, a] = x[a]
    for j in range(nj):
        R_j = R_joint[j]
        for a in range(3):
            p[1, a] = p[0, a] + lengths[j] * R[0, a, 0]
            for b in range(3):
                R[1, a, b] = R[0, a, 0] * R_j[0, b] + R[0, a, 1] * R_j[1, b] + R[0, a, 2] * R_j[2, b]
        for a in range(3):
            p[0, a] = p[1, a]
            for b in range(3):
                R[0, a, b] = R[1, a, b]
    m = x.shape[0]
    for i in range(m):
        out[i] = x[i]
    for a in range(3):  # p_e_I = p_n + l_n R_I_n e1 (4.27)
        out[m + a] = p[0, a] + lengths[n - 1] * R[0, a, 0]
    rot_to_quat_into(R[0], out[m + 3 : m + 7])
    chain_twists_kernel(lengths, R_joint, axes, x[7 + nj :], nu, Jdot_zeta)
    eye = R[1]
    for a in range(3):
        for b in range(3):
            eye[a, b] = 1.0 if a == b else 0.0
    twist_to_child(eye, lengths[n - 1], nu[n - 1], out[m + 7 : m + 13])  # nu_e (4.28)


@njit(cache=True)
def link_jacobians_kernel(lengths, axes, theta):
    """J_i (4.8): J_1 = [I_6, 0], J_{i+1} = Ad^-1(A_i) J_i + [0 .. xi_i .. 0], xi_i = [0; lambda_i]."""
    n = lengths.shape[0]
    nz = n + 5
    J = np.zeros((n, 6, nz))
    R_j = np.empty((3, 3))
    col = np.empty(6)
    out = np.empty(6)
    for a in range(6):
        J[0, a, a] = 1.0
    for j in range(n - 1):
        fill_axis_rotation(axes[j], theta[j], R_j)
        for c in range(6 + j):
            for a in range(6):
                col[a] = J[j, a, c]
            twist_to_child(R_j, lengths[j], col, out)
            for a in range(6):
                J[j + 1, a, c] = out[a]
        J[j + 1, 3 + axes[j], 6 + j] = 1.0
    return J


@njit(cache=True)
def end_effector_jacobians_kernel(lengths, axes, theta):
    """J_end,i (4.31): J_end,n = [Ad(A_e), 0], J_end,i = Ad(A_i) J_end,i+1 - [0 .. Ad(A_i) xi_i .. 0],
    for the generalized velocity [nu_e; theta_dot], A_e = (I, l_n e1) (4.26)."""
    n = lengths.shape[0]
    nz = n + 5
    J = np.zeros((n, 6, nz))
    R_j = np.empty((3, 3))
    eye = np.eye(3)
    col = np.zeros(6)
    out = np.empty(6)
    for c in range(6):
        col[:] = 0.0
        col[c] = 1.0
        twist_to_parent(eye, lengths[n - 1], col, out)
        for a in range(6):
            J[n - 1, a, c] = out[a]
    for j in range(n - 2, -1, -1):
        fill_axis_rotation(axes[j], theta[j], R_j)
        for c in range(nz):
            for a in range(6):
                col[a] = J[j + 1, a, c]
            if c == 6 + j:
                col[3 + axes[j]] -= 1.0
            twist_to_parent(R_j, lengths[j], col, out)
            for a in range(6):
                J[j, a, c] = out[a]
    return J


@njit(cache=True)
def chain_twists_kernel(lengths, R_joint, axes, zeta, nu, Jdot_zeta):
    """Link twists nu_i = J_i zeta (4.6)-(4.7) and Jdot_i zeta (4.9) by the forward recursion
    nu_{i+1} = Ad^-1(A_i) nu_i + xi_i theta_dot_i,
    Jdot_{i+1} zeta = Ad^-1(A_i) Jdot_i zeta - ad(xi_i) nu_{i+1} theta_dot_i   (ad: 4.10).
    With xi = [0; e_k]: -ad(xi) nu = [v x e_k; omega x e_k]. Fills nu, Jdot_zeta (n, 6);
    R_joint[j] = Rot(axes[j], theta_j) (``joint_rotations_kernel``)."""
    n = lengths.shape[0]
    for a in range(6):
        nu[0, a] = zeta[a]
        Jdot_zeta[0, a] = 0.0
    for j in range(n - 1):
        k = axes[j]
        joint_twist_to_child(k, R_joint[j], lengths[j], nu[j], nu[j + 1])
        td = zeta[6 + j]
        nu[j + 1, 3 + k] += td
        joint_twist_to_child(k, R_joint[j], lengths[j], Jdot_zeta[j], Jdot_zeta[j + 1])
        # x cross e_k has component k1 = x_k2 and component k2 = -x_k1
        k1 = (k + 1) % 3
        k2 = (k + 2) % 3
        Jdot_zeta[j + 1, k1] += td * nu[j + 1, k2]
        Jdot_zeta[j + 1, k2] -= td * nu[j + 1, k1]
        Jdot_zeta[j + 1, 3 + k1] += td * nu[j + 1, 3 + k2]
        Jdot_zeta[j + 1, 3 + k2] -= td * nu[j + 1, 3 + k1]


# ----- public API ----------------------------------------------------------------------------
def checked_vector(value, size: int, name: str) -> np.ndarray:
    """``value`` as a contiguous float array of shape (size,); raise ValueError naming it otherwise."""
    arr = np.ascontiguousarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
    # one reduction is the fast path; a non-finite sum may also be an overflow, so look closer then
    if not math.isfinite(arr.sum()) and not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains non-finite values {arr}")
    return arr


def base_rotation(q) -> np.ndarray:
    """R_I_1 = R(q) (4.11) of a unit quaternion [eta, eps] (normalised here; zero raises)."""
    return rotation_of_quaternion(checked_vector(q, 4, "q"))


def link_poses(P, p_1_I, q, theta) -> tuple[np.ndarray, np.ndarray]:
    """(R_I_i (n,3,3), p_i_I (n,3) [m]) of every link frame (4.1)-(4.3), from the base position
    p_1_I [m], base quaternion q and joint angles theta [rad]."""
    A = P.arrays
    return link_poses_kernel(
        A.lengths,
        A.axes,
        checked_vector(p_1_I, 3, "p_1_I"),
        base_rotation(q),
        checked_vector(theta, P.n_joints, "theta"),
    )


def end_effector_pose(P, p_1_I, q, theta) -> tuple[np.ndarray, np.ndarray]:
    """(R_I_e (3,3), p_e_I (3,) [m]) of the end-effector frame H_e = H_n A_e (4.26)-(4.27)."""
    A = P.arrays
    return end_effector_pose_kernel(
        A.lengths,
        A.axes,
        checked_vector(p_1_I, 3, "p_1_I"),
        base_rotation(q),
        checked_vector(theta, P.n_joints, "theta"),
    )


def link_jacobians(P, theta) -> np.ndarray:
    """J_i (4.8), shape (n, 6, n+5): nu_i = J_i zeta, twists in each link's own frame."""
    A = P.arrays
    return link_jacobians_kernel(A.lengths, A.axes, checked_vector(theta, P.n_joints, "theta"))


def link_twists(P, theta, zeta) -> np.ndarray:
    """nu_i = J_i zeta (4.7) of every link, shape (n, 6) [m/s, rad/s]."""
    return _chain(P, theta, zeta)[0]


def link_jacobian_rates_times_zeta(P, theta, zeta) -> np.ndarray:
    """Jdot_i zeta (4.9) of every link, shape (n, 6) [m/s^2, rad/s^2]."""
    return _chain(P, theta, zeta)[1]


def _chain(P, theta, zeta) -> tuple[np.ndarray, np.ndarray]:
    A = P.arrays
    theta = checked_vector(theta, P.n_joints, "theta")
    zeta = checked_vector(zeta, P.n_dof, "zeta")
    R_joint = np.empty((P.n_joints, 3, 3))
    joint_rotations_kernel(A.axes, theta, R_joint)
    nu = np.empty((P.n_links, 6))
    Jdot_zeta = np.empty((P.n_links, 6))
    chain_twists_kernel(A.lengths, R_joint, A.axes, zeta, nu, Jdot_zeta)
    return nu, Jdot_zeta


def end_effector_jacobians(P, theta) -> np.ndarray:
    """J_end,i (4.31), shape (n, 6, n+5): nu_i = J_end,i [nu_e; theta_dot]."""
    A = P.arrays
    return end_effector_jacobians_kernel(A.lengths, A.axes, checked_vector(theta, P.n_joints, "theta"))


def end_effector_twist(P, theta, zeta) -> np.ndarray:
    """nu_e = Ad^-1(A_e) nu_n (4.28), in frame e [m/s, rad/s]."""
    A = P.arrays
    return end_effector_twist_kernel(
        A.lengths, A.axes, checked_vector(theta, P.n_joints, "theta"), checked_vector(zeta, P.n_dof, "zeta")
    )
