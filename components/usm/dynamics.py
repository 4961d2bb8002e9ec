"""Dynamics of the USM, thesis 4.2 (4.13)-(4.25) with SPEC 2:

    M(theta) zeta_dot + C(theta, zeta) zeta + D(theta, zeta) zeta + g(q, theta) = B(theta) u + [0_6; tau]

Public functions take the parameter object ``P`` (``UsmParams``) first; the ``*_kernel`` functions are
the numba kernels underneath. Speed: the mass matrix is built by the composite-rigid-body recursion
(O(n^2), equal to sum_i J_i' M_i J_i (4.15)), the force terms C zeta, D zeta, g and B u by one
forward recursion over the link twists and one backward recursion over the link wrenches
(O(n), equal to sum_i J_i' f_i), and zeta_dot by a Cholesky solve of M (M is symmetric positive
definite). See docs/plant.md for the choice and the measured cost.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from components.usm.damping import link_damping_kernel
from components.usm.kinematics import (
    checked_vector,
    base_rotation,
    end_effector_jacobians_kernel,
    chain_twists_kernel,
    joint_rotations_kernel,
    link_jacobians_kernel,
)
from components.usm.so3 import quat_to_rot_into
from components.usm.spatial import joint_vector_to_child, joint_wrench_to_parent, matvec6

REFERENCES = ("base", "end")


# ----- kernels -------------------------------------------------------------------------------
@njit(cache=True)
def mass_matrix_work(n):
    """Work arrays of ``mass_matrix_into`` for n links: composite inertias (n, 6, 6), the turned
    inertia Y (6, 6) and the columns in transit W (6, n-1)."""
    return np.empty((n, 6, 6)), np.empty((6, 6)), np.empty((6, n - 1))


@njit(cache=True)
def mass_matrix_kernel(lengths, R_joint, axes, M_links, M_out):
    """M (4.15) into M_out (n+5, n+5), see ``mass_matrix_into``."""
    mass_matrix_into(lengths, R_joint, axes, M_links, M_out, mass_matrix_work(lengths.shape[0]))


@njit(cache=True)
def mass_matrix_into(lengths, R_joint, axes, M_links, M_out, work):
    """M (4.15) by the composite-rigid-body algorithm. Composite inertias, tail-ward:
    Ic_n = M_n, Ic_j = M_j + X_j' Ic_{j+1} X_j with X_j = Ad^-1(A_j); then for joint k
    (motion subspace xi_k in frame k+1) the column F = Ic_{k+1} xi_k is carried tail-ward by X'.
    Fills M_out (n+5, n+5), exactly symmetric; ``work`` is ``mass_matrix_work(n)``; R_joint[j] is
    Rot(axes[j], theta_j) (``joint_rotations_kernel``), of which only the cosine and sine are read.

    X = Ad^-1(A_j) = [R', -R' S(p); 0, R'] (4.5) with p = l e1 factors as X = D T, D = diag(R', R'),
    T = [I, -S(p); 0, I], so X' Ic X = T' Y T with Y = diag(R, R) Ic diag(R, R)'. R turns two of the
    three axes in their plane, so Y costs 4 products per entry of two rows/columns of each block, and
    S(p) has two entries (S[1, 2] = -l, S[2, 1] = l), so T' Y T adds l-multiples of Y's entries:
    Z11 = Y11, Z12 = Y12 - Y11 S, Z22 = (Y22 - Y21 S) + S Z12. The upper triangle of Ic_j is formed
    and mirrored (Ic is symmetric; about a third of the dense congruence's products)."""
    n = lengths.shape[0]
    Ic, Y, W = work
    for i in range(n):
        for a in range(6):
            for b in range(6):
                Ic[i, a, b] = M_links[i, a, b]
    for j in range(n - 2, -1, -1):
        R = R_joint[j]
        l = lengths[j]
        k = axes[j]
        i1 = (k + 1) % 3
        i2 = (k + 2) % 3
        c = R[i1, i1]
        s = R[i2, i1]
        C = Ic[j + 1]
        for b in range(6):  # Y = diag(R, R) Ic_{j+1}
            for o in range(0, 6, 3):
                x, y = C[o + i1, b], C[o + i2, b]
                Y[o + k, b] = C[o + k, b]
                Y[o + i1, b] = c * x - s * y
                Y[o + i2, b] = s * x + c * y
        for a in range(6):  # Y = Y diag(R, R)'
            for o in range(0, 6, 3):
                x, y = Y[a, o + i1], Y[a, o + i2]
                Y[a, o + i1] = c * x - s * y
                Y[a, o + i2] = s * x + c * y
        P = Ic[j]  # upper triangle of Ic_j += T' Y T
        for a in range(3):
            for b in range(a, 4):
                P[a, b] += Y[a, b]
            P[a, 4] += Y[a, 4] - l * Y[a, 2]
            P[a, 5] += Y[a, 5] + l * Y[a, 1]
        P[3, 3] += Y[3, 3]
        P[3, 4] += Y[3, 4] - l * Y[3, 2]
        P[3, 5] += Y[3, 5] + l * Y[3, 1]
        P[4, 4] += (Y[4, 4] - l * Y[4, 2]) - l * (Y[2, 4] - l * Y[2, 2])
        P[4, 5] += (Y[4, 5] + l * Y[4, 1]) - l * (Y[2, 5] + l * Y[2, 1])
        P[5, 5] += (Y[5, 5] + l * Y[5, 1]) + l * (Y[1, 5] + l * Y[1, 1])
        for a in range(1, 6):
            for b in range(a):
                P[a, b] = P[b, a]
    for a in range(6):
        for b in range(6):
            M_out[a, b] = Ic[0, a, b]
    # column k: F_k = Ic_{k+1} xi_k carried tail-ward by joint_wrench_to_parent; all columns a joint
    # carries are carried together (W[:, k] = F_k), so that the columns' independent chains overlap
    nj = n - 1
    for k in range(nj):
        for a in range(6):
            W[a, k] = Ic[k + 1, a, 3 + axes[k]]
        M_out[6 + k, 6 + k] = W[3 + axes[k], k]
    for link in range(nj, 0, -1):
        R = R_joint[link - 1]
        l = lengths[link - 1]
        axis = axes[link - 1]
        i1 = (axis + 1) % 3
        i2 = (axis + 2) % 3
        c = R[i1, i1]
        s = R[i2, i1]
        for k in range(link - 1, nj):  # joint_wrench_to_parent(axis, R, l, W[:, k]), the same operations
            for o in range(0, 6, 3):
                x, y = W[o + i1, k], W[o + i2, k]
                W[o + i1, k] = c * x - s * y
                W[o + i2, k] = s * x + c * y
            W[4, k] -= l * W[2, k]
            W[5, k] += l * W[1, k]
        if link > 1:
            axis = axes[link - 2]
            for k in range(link - 1, nj):
                value = W[3 + axis, k]
                M_out[6 + link - 2, 6 + k] = value
                M_out[6 + k, 6 + link - 2] = value
    for k in range(nj):
        for a in range(6):
            M_out[a, 6 + k] = W[a, k]
            M_out[6 + k, a] = W[a, k]


@njit(cache=True)
def congruence_sum_kernel(J, M_links):
    """sum_i J_i' M_i J_i (4.15) from explicit Jacobians J (n, 6, nz)."""
    n, _, nz = J.shape
    M = np.zeros((nz, nz))
    MJ = np.empty((6, nz))
    for i in range(n):
        for a in range(6):
            for c in range(nz):
                acc = 0.0
                for b in range(6):
                    acc += M_links[i, a, b] * J[i, b, c]
                MJ[a, c] = acc
        for r in range(nz):
            for c in range(nz):
                acc = 0.0
                for a in range(6):
                    acc += J[i, a, r] * MJ[a, c]
                M[r, c] += acc
    return M


@njit(cache=True)
def actuation_from_jacobians_kernel(J, thruster_link, thruster_wrench):
    """B = [J_i' B_i] (4.24)-(4.25): column k is J_{link(k)}' [beta_k; r_k x beta_k]."""
    nz = J.shape[2]
    m = thruster_link.shape[0]
    B = np.zeros((nz, m))
    for k in range(m):
        i = thruster_link[k]
        for r in range(nz):
            acc = 0.0
            for a in range(6):
                acc += J[i, a, r] * thruster_wrench[k, a]
            B[r, k] = acc
    return B


@njit(cache=True)
def current_link_wrench(
    M_i, MA_i, nu_i, c_i, vc_i, length, hydro, nodes, with_coriolis, with_damping, nu_r, h, h_A, tmp, f_i
):
    """Adds to f_i (6,) the velocity terms of one link in the current v_c,i = R_I_i' v_c [m/s] (link
    frame), see ``generalized_forces_kernel``: M_i c_i + M_A [omega x v_c,i; 0] - W(h) nu_i
    - [0; v_c,i x {M_A nu_r}_v] with h = M_i nu_i - M_A [v_c,i; 0], and D(nu_r) nu_r.
    nu_r, h, h_A, tmp are (6,) work arrays."""
    for a in range(3):
        nu_r[a] = nu_i[a] - vc_i[a]
        nu_r[3 + a] = nu_i[3 + a]
    if with_coriolis:
        matvec6(M_i, c_i, tmp)
        matvec6(M_i, nu_i, h)
        matvec6(MA_i, nu_r, h_A)
        for a in range(6):
            h[a] -= MA_i[a, 0] * vc_i[0] + MA_i[a, 1] * vc_i[1] + MA_i[a, 2] * vc_i[2]
        w0, w1, w2 = nu_i[3], nu_i[4], nu_i[5]
        # M_A nu_r_dot - M_A nu_dot = M_A [omega x v_c,i; 0]
        g0 = w1 * vc_i[2] - w2 * vc_i[1]
        g1 = w2 * vc_i[0] - w0 * vc_i[2]
        g2 = w0 * vc_i[1] - w1 * vc_i[0]
        for a in range(6):
            tmp[a] += MA_i[a, 0] * g0 + MA_i[a, 1] * g1 + MA_i[a, 2] * g2
        v0, v1, v2 = nu_i[0], nu_i[1], nu_i[2]
        c0, c1, c2 = vc_i[0], vc_i[1], vc_i[2]
        f_i[0] += tmp[0] + w1 * h[2] - w2 * h[1]
        f_i[1] += tmp[1] + w2 * h[0] - w0 * h[2]
        f_i[2] += tmp[2] + w0 * h[1] - w1 * h[0]
        f_i[3] += tmp[3] + v1 * h[2] - v2 * h[1] + w1 * h[5] - w2 * h[4] - (c1 * h_A[2] - c2 * h_A[1])
        f_i[4] += tmp[4] + v2 * h[0] - v0 * h[2] + w2 * h[3] - w0 * h[5] - (c2 * h_A[0] - c0 * h_A[2])
        f_i[5] += tmp[5] + v0 * h[1] - v1 * h[0] + w0 * h[4] - w1 * h[3] - (c0 * h_A[1] - c1 * h_A[0])
    if with_damping:
        link_damping_kernel(nu_r, length, hydro, nodes, tmp)
        for a in range(6):
            f_i[a] += tmp[a]


@njit(cache=True)
def forces_work(n):
    """Work arrays of ``generalized_forces_into`` for n links: link twists, Jdot zeta and wrenches
    (n, 6) each, six 6-vectors (6, 6) and four 3-vectors (4, 3)."""
    return np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((6, 6)), np.empty((4, 3))


@njit(cache=True)
def generalized_forces_kernel(
    model, R_joint, R_I_1, zeta, u, with_coriolis, with_damping, with_gravity, with_thrust, Q_out
):
    """Q into Q_out (n+5,), see ``generalized_forces_into``."""
    work = forces_work(model.lengths.shape[0])
    generalized_forces_into(
        model, R_joint, R_I_1, zeta, u, with_coriolis, with_damping, with_gravity, with_thrust, Q_out, work
    )


@njit(cache=True)
def generalized_forces_into(
    model, R_joint, R_I_1, zeta, u, with_coriolis, with_damping, with_gravity, with_thrust, Q_out, work
):
    """Q = sum_i J_i' f_i of the ``model`` (a ``LinkModel``) with the link wrenches (each term switched
    on by its flag)
    f_i = M_i Jdot_i zeta - W_i(M_i nu_i) nu_i      C zeta (4.18)-(4.19)
        + D_i(nu_i) nu_i                            D zeta (4.20), SPEC 2.3
        + G_i R_I_i' gamma0                         g (4.21)-(4.23)
        - B_i u_i                                   B u (4.24)-(4.25)
    where -W(h) nu = [omega x h_v; v x h_v + omega x h_w]. Backward recursion: F_n = f_n,
    Q_joint_j = xi_j' F_{j+1}, F_j = f_j + Ad^-1(A_j)' F_{j+1}, Q_base = F_1. Fills Q_out (n+5,);
    ``work`` is ``forces_work(n)``.
    ``hydro`` (n, 9) holds each link's damping constants (row i for link i, with its own radius).

    With a non-zero ocean current ``current_I`` = v_c [m/s] (constant, irrotational, inertial frame)
    the added mass and the damping see the link's velocity relative to the water,
    nu_r,i = nu_i - [v_c,i; 0] with v_c,i = R_I_i' v_c (Fossen 2011, sec. 10.3; docs/plant.md):
    f_i = M_R,i nu_i_dot + C_R(nu_i) nu_i + M_A,i nu_r,i_dot + C_A(nu_r,i) nu_r,i + D_i(nu_r,i) nu_r,i + ...,
    nu_r,i_dot = nu_i_dot + [omega_i x v_c,i; 0]. The velocity terms of f_i become
    M_i Jdot_i zeta + M_A,i [omega_i x v_c,i; 0] - W(h) nu_i - [0; v_c,i x {M_A,i nu_r,i}_v]
    with h = M_i nu_i - M_A,i [v_c,i; 0] (= M_R nu + M_A nu_r), and D_i(nu_r,i) nu_r,i. Without a
    current the arithmetic is the one above, bit for bit."""
    lengths, axes, M_links, MA_links, G_links = model.lengths, model.axes, model.M_links, model.MA_links, model.G_links
    hydro, nodes, current_I, gamma0 = model.hydro, model.quadrature_nodes, model.current_I, model.gamma0
    thruster_link, thruster_wrench = model.thruster_link, model.thruster_wrench
    n = lengths.shape[0]
    nu, c, f, six, three = work
    h, tmp, nu_r, h_A, F = six[0], six[1], six[2], six[3], six[4]
    gamma_i, gamma_next, vc_i, vc_next = three[0], three[1], three[2], three[3]  # vc_i = R_I_i' v_c
    for i in range(n):
        for a in range(6):
            f[i, a] = 0.0
    if with_coriolis or with_damping:
        chain_twists_kernel(lengths, R_joint, axes, zeta, nu, c)
    for a in range(3):
        gamma_i[a] = R_I_1[0, a] * gamma0[0] + R_I_1[1, a] * gamma0[1] + R_I_1[2, a] * gamma0[2]
    with_current = (with_coriolis or with_damping) and (
        current_I[0] != 0.0 or current_I[1] != 0.0 or current_I[2] != 0.0
    )
    if with_current:
        for a in range(3):
            vc_i[a] = R_I_1[0, a] * current_I[0] + R_I_1[1, a] * current_I[1] + R_I_1[2, a] * current_I[2]
    for i in range(n):
        if with_current:
            current_link_wrench(
                M_links[i],
                MA_links[i],
                nu[i],
                c[i],
                vc_i,
                lengths[i],
                hydro[i],
                nodes,
                with_coriolis,
                with_damping,
                nu_r,
                h,
                h_A,
                tmp,
                f[i],
            )
            if i < n - 1:
                joint_vector_to_child(axes[i], R_joint[i], vc_i, vc_next)
                for a in range(3):  # not vc_i[:] = vc_next: that copies through a fresh array
                    vc_i[a] = vc_next[a]
        else:
            if with_coriolis:
                matvec6(M_links[i], c[i], tmp)
                matvec6(M_links[i], nu[i], h)
                v0, v1, v2, w0, w1, w2 = nu[i, 0], nu[i, 1], nu[i, 2], nu[i, 3], nu[i, 4], nu[i, 5]
                f[i, 0] += tmp[0] + w1 * h[2] - w2 * h[1]
                f[i, 1] += tmp[1] + w2 * h[0] - w0 * h[2]
                f[i, 2] += tmp[2] + w0 * h[1] - w1 * h[0]
                f[i, 3] += tmp[3] + v1 * h[2] - v2 * h[1] + w1 * h[5] - w2 * h[4]
                f[i, 4] += tmp[4] + v2 * h[0] - v0 * h[2] + w2 * h[3] - w0 * h[5]
                f[i, 5] += tmp[5] + v0 * h[1] - v1 * h[0] + w0 * h[4] - w1 * h[3]
            if with_damping:
                link_damping_kernel(nu[i], lengths[i], hydro[i], nodes, tmp)
                for a in range(6):
                    f[i, a] += tmp[a]
        if with_gravity:
            for a in range(6):
                f[i, a] += G_links[i, a, 0] * gamma_i[0] + G_links[i, a, 1] * gamma_i[1] + G_links[i, a, 2] * gamma_i[2]
            if i < n - 1:
                joint_vector_to_child(axes[i], R_joint[i], gamma_i, gamma_next)
                for a in range(3):  # not gamma_i[:] = gamma_next (see mass_matrix_kernel)
                    gamma_i[a] = gamma_next[a]
    if with_thrust:
        for k in range(thruster_link.shape[0]):
            i = thruster_link[k]
            for a in range(6):
                f[i, a] -= thruster_wrench[k, a] * u[k]
    for a in range(6):
        F[a] = f[n - 1, a]
    for j in range(n - 2, -1, -1):
        Q_out[6 + j] = F[3 + axes[j]]
        joint_wrench_to_parent(axes[j], R_joint[j], lengths[j], F, tmp)
        for a in range(6):
            F[a] = f[j, a] + tmp[a]
    for a in range(6):
        Q_out[a] = F[a]


@njit(cache=True)
def cholesky_solve_kernel(A, b):
    """Solve A x = b in place for symmetric positive definite A (A is overwritten by its Cholesky
    factor, b by x). Raises if A is not positive definite.

    Column j of L by L[i, j] = (A[i, j] - sum_k L[i, k] L[j, k]) / L[j, j], four rows i at a time:
    four independent subtraction chains in flight instead of one, each in the order k = 0, 1, ...
    of the one-row loop (the same bits)."""
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if d <= 0.0:
            raise ValueError("mass matrix is not positive definite")
        d = np.sqrt(d)
        A[j, j] = d
        i = j + 1
        while i + 3 < n:
            s0, s1, s2, s3 = A[i, j], A[i + 1, j], A[i + 2, j], A[i + 3, j]
            for k in range(j):
                l_jk = A[j, k]
                s0 -= A[i, k] * l_jk
                s1 -= A[i + 1, k] * l_jk
                s2 -= A[i + 2, k] * l_jk
                s3 -= A[i + 3, k] * l_jk
            A[i, j] = s0 / d
            A[i + 1, j] = s1 / d
            A[i + 2, j] = s2 / d
            A[i + 3, j] = s3 / d
            i += 4
        for r in range(i, n):
            s = A[r, j]
            for k in range(j):
                s -= A[r, k] * A[j, k]
            A[r, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]


@njit(cache=True)
def derivative_work(n):
    """Work arrays of ``state_derivative_into`` for n links: q/|q|, R_I_1 and its work, R_joint, M, Q and
    those of the mass matrix and the forces. One set serves any number of derivatives in turn (the RK4 stages)."""
    return (
        np.empty(4),
        np.empty((3, 3)),
        np.empty((2, 3, 3)),
        np.empty((n - 1, 3, 3)),
        np.empty((n + 5, n + 5)),
        np.empty(n + 5),
        mass_matrix_work(n),
        forces_work(n),
    )


@njit(cache=True)
def state_derivative_kernel(x, u, tau, model, x_dot):
    """x_dot into x_dot, see ``state_derivative_into``."""
    state_derivative_into(x, u, tau, model, derivative_work(model.lengths.shape[0]), x_dot)


@njit(cache=True, error_model="numpy")  # q / |q| of a zero q: NaN, as the array division gave
def state_derivative_into(x, u, tau, model, work, x_dot):
    """x_dot for x = [p_1_I (3), q (4), theta (n-1), nu_1 (6), theta_dot (n-1)]:
    p_1_I' = R(q) v_1, q' = T_q(q) omega_1 (4.13), theta' = theta_dot, and zeta' from (4.14b), with the
    ocean current ``current_I`` [m/s] in added mass and damping (see ``generalized_forces_kernel``).
    R(q) uses q/|q|, so integrator stages off the unit sphere stay rotations. ``model`` is a
    ``LinkModel``, ``work`` is ``derivative_work(n)``."""
    lengths, axes = model.lengths, model.axes
    n = lengths.shape[0]
    nj = n - 1
    nz = n + 5
    q, R_I_1, work_R, R_joint, M, Q, work_M, work_Q = work
    norm = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for a in range(4):
        q[a] = x[3 + a] / norm
    theta = x[7 : 7 + nj]
    zeta = x[7 + nj :]
    quat_to_rot_into(q, work_R, R_I_1)
    joint_rotations_kernel(axes, theta, R_joint)
    mass_matrix_into(lengths, R_joint, axes, model.M_links, M, work_M)
    generalized_forces_into(model, R_joint, R_I_1, zeta, u, True, model.damping_on, True, True, Q, work_Q)
    for a in range(nz):
        Q[a] = -Q[a]
    for j in range(nj):
        Q[6 + j] += tau[j]
    cholesky_solve_kernel(M, Q)
    v = zeta[0:3]
    for a in range(3):
        x_dot[a] = R_I_1[a, 0] * v[0] + R_I_1[a, 1] * v[1] + R_I_1[a, 2] * v[2]
    w = zeta[3:6]
    eta, e1, e2, e3 = x[3], x[4], x[5], x[6]
    x_dot[3] = -0.5 * (e1 * w[0] + e2 * w[1] + e3 * w[2])
    x_dot[4] = 0.5 * (eta * w[0] + e2 * w[2] - e3 * w[1])
    x_dot[5] = 0.5 * (eta * w[1] + e3 * w[0] - e1 * w[2])
    x_dot[6] = 0.5 * (eta * w[2] + e1 * w[1] - e2 * w[0])
    for j in range(nj):
        x_dot[7 + j] = zeta[6 + j]
    for a in range(nz):
        x_dot[7 + nj + a] = Q[a]


@njit(cache=True)
def joint_hydrostatics_kernel(x, model, g_theta_out):
    """g_theta into g_theta_out (n-1,), see ``joint_hydrostatics_into``."""
    joint_hydrostatics_into(x, model, derivative_work(model.lengths.shape[0]), g_theta_out)


@njit(cache=True, error_model="numpy")  # q / |q| of a zero q: NaN, as the array division gave
def joint_hydrostatics_into(x, model, work, g_theta_out):
    """g_theta = g(q, theta)[6:] (4.21) [N m] of the ``model`` (a ``LinkModel``) straight from the plant
    state x (the joint servo's compensation term, 5.15), with q normalised as in
    ``state_derivative_into``; ``work`` is ``derivative_work(n)``."""
    n = model.lengths.shape[0]
    nj = n - 1
    q, R_I_1, work_R, R_joint, _, Q, _, work_Q = work
    norm = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for a in range(4):
        q[a] = x[3 + a] / norm
    quat_to_rot_into(q, work_R, R_I_1)
    joint_rotations_kernel(model.axes, x[7 : 7 + nj], R_joint)
    zeta, u = x[7 + nj :], x[0:0]  # not read: no velocity terms, no thrust
    generalized_forces_into(model, R_joint, R_I_1, zeta, u, False, False, True, False, Q, work_Q)
    for j in range(nj):
        g_theta_out[j] = Q[6 + j]


# ----- public API ----------------------------------------------------------------------------
def _reference(reference: str) -> str:
    if reference not in REFERENCES:
        raise ValueError(f"reference must be 'base' or 'end', got {reference!r}")
    return reference


def _joint_rotations(P, theta) -> np.ndarray:
    R_joint = np.empty((P.n_joints, 3, 3))
    joint_rotations_kernel(P.arrays.axes, checked_vector(theta, P.n_joints, "theta"), R_joint)
    return R_joint


def mass_matrix(P, theta, reference: str = "base") -> np.ndarray:
    """M(theta) (4.15)-(4.17), (n+5, n+5) [kg, kg m, kg m^2], M_i = s M_R,i + M_A,i. With
    reference="end" the matrix for the generalized velocity [nu_e; theta_dot] (J_end,i, 4.31)."""
    A = P.arrays
    if _reference(reference) == "end":
        theta = checked_vector(theta, P.n_joints, "theta")
        return congruence_sum_kernel(end_effector_jacobians_kernel(A.lengths, A.axes, theta), A.M_links)
    M = np.empty((P.n_dof, P.n_dof))
    mass_matrix_kernel(A.lengths, _joint_rotations(P, theta), A.axes, A.M_links, M)
    return M


def _forces(
    P, theta, zeta, *, q=None, u=None, coriolis=False, damping=False, gravity=False, thrust=False
) -> np.ndarray:
    A = P.arrays
    zeta = np.zeros(P.n_dof) if zeta is None else checked_vector(zeta, P.n_dof, "zeta")
    R_I_1 = np.eye(3) if q is None else base_rotation(q)
    u = np.zeros(P.n_thrusters) if u is None else checked_vector(u, P.n_thrusters, "u")
    Q = np.empty(P.n_dof)
    generalized_forces_kernel(A, _joint_rotations(P, theta), R_I_1, zeta, u, coriolis, damping, gravity, thrust, Q)
    return Q


def coriolis_vector(P, theta, zeta, q=None) -> np.ndarray:
    """C(theta, zeta) zeta (4.18)-(4.19), (n+5,) [N, N m]. With an ocean current ``P.current_I`` the
    added-mass part is taken in the relative velocity and includes M_A's share of d/dt of the current
    in the link frames (docs/plant.md, "Ocean current"); the base orientation ``q`` (default level)
    then matters."""
    return _forces(P, theta, zeta, q=q, coriolis=True)


def damping_vector(P, theta, zeta, q=None) -> np.ndarray:
    """D(theta, zeta) zeta (4.20) with the link damping of SPEC 2.3, (n+5,) [N, N m];
    zero when ``P.damping`` is False. With an ocean current ``P.current_I``, each link's damping
    D_i(nu_r,i) nu_r,i of its velocity relative to the water; base orientation ``q`` (default level)."""
    return _forces(P, theta, zeta, q=q, damping=P.damping)


def gravity_vector(P, q, theta) -> np.ndarray:
    """g(q, theta) (4.21)-(4.23), (n+5,) [N, N m]; g[6:] is the g_theta of the joint controller (5.15).
    Zero when ``P.hydrostatics`` is False."""
    return _forces(P, theta, None, q=q, gravity=True)


def joint_hydrostatics(P, x) -> np.ndarray:
    """g_theta = g(q, theta)[6:] [N m] of the plant state ``x`` = [p_1_I, q, theta, nu_1, theta_dot]:
    the hydrostatic joint moments that the joint servo (5.15) compensates. One compiled call."""
    g_theta = np.empty(P.n_joints)
    joint_hydrostatics_kernel(checked_vector(x, P.n_state, "x"), P.arrays, g_theta)
    return g_theta


def actuation_matrix(P, theta, reference: str = "base") -> np.ndarray:
    """B(theta) (4.24)-(4.25), (n+5, n_thrusters) [1, m]; with reference="end" built from J_end,i (4.31)."""
    A = P.arrays
    theta = checked_vector(theta, P.n_joints, "theta")
    if _reference(reference) == "end":
        J = end_effector_jacobians_kernel(A.lengths, A.axes, theta)
    else:
        J = link_jacobians_kernel(A.lengths, A.axes, theta)
    return actuation_from_jacobians_kernel(J, A.thruster_link, A.thruster_wrench)


def state_derivative(P, x, u, tau) -> np.ndarray:
    """x_dot (4.13)-(4.14) for x = [p_1_I (3), q (4), theta (n-1), nu_1 (6), theta_dot (n-1)],
    thruster forces u [N] and joint torques tau [N m]."""
    x_dot = np.empty(P.n_state)
    state_derivative_kernel(
        checked_vector(x, P.n_state, "x"),
        checked_vector(u, P.n_thrusters, "u"),
        checked_vector(tau, P.n_joints, "tau"),
        P.arrays,
        x_dot,
    )
    return x_dot
