"""Allocation-free twist and wrench transforms across one joint of the chain (numba kernels).

A joint transform is A_j = (R_j, l_j e1) (4.3): translate l_j along link j, then rotate by
R_j = Rot(axis_j, theta_j). Twists are nu = [v; omega], wrenches f = [force; moment], both in the
frame of the body they belong to. Every function writes into ``out`` (no allocation); ``out`` must
not alias the input.

The ``joint_*`` forms take a joint rotation R = Rot(axis, theta) as ``fill_axis_rotation`` fills it and
read only its cosine and sine: R v keeps v[axis] and turns the other two components in their plane
(4 products instead of 9). Each component is the dense product's sum with its terms of R's zero
entries left out (a finite number times 0.0 is +-0.0, and adding it changes no non-zero bit), so they
give the dense functions' numbers.
"""

from __future__ import annotations

from numba import njit

from cosim.portable import sincos


@njit(cache=True)
def fill_axis_rotation(axis, angle, R_out):
    """R_out = Rot(axis, angle), the same matrix as ``so3.axis_rotation`` (0 = x, 1 = y, 2 = z)."""
    s, c = sincos(angle)
    for a in range(3):
        for b in range(3):
            R_out[a, b] = 0.0
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    R_out[axis, axis] = 1.0
    R_out[i, i] = c
    R_out[i, j] = -s
    R_out[j, i] = s
    R_out[j, j] = c


@njit(cache=True)
def twist_to_child(R, length, nu, out):
    """out = Ad^-1(A) nu (4.5), (4.6): a twist of link j expressed in link j+1's frame.

    v' = R'(v - p x omega), omega' = R' omega, with p = l e1 so p x omega = l [0, -w_z, w_y].
    """
    a0 = nu[0]
    a1 = nu[1] + length * nu[5]
    a2 = nu[2] - length * nu[4]
    for r in range(3):
        out[r] = R[0, r] * a0 + R[1, r] * a1 + R[2, r] * a2
        out[3 + r] = R[0, r] * nu[3] + R[1, r] * nu[4] + R[2, r] * nu[5]


@njit(cache=True)
def twist_to_parent(R, length, nu, out):
    """out = Ad(A) nu (4.4), (4.30): a twist of link j+1 expressed in link j's frame.

    omega = R omega', v = R v' + p x (R omega'), p = l e1.
    """
    for r in range(3):
        out[3 + r] = R[r, 0] * nu[3] + R[r, 1] * nu[4] + R[r, 2] * nu[5]
        out[r] = R[r, 0] * nu[0] + R[r, 1] * nu[1] + R[r, 2] * nu[2]
    out[1] -= length * out[5]
    out[2] += length * out[4]


@njit(cache=True)
def wrench_to_parent(R, length, f, out):
    """out = Ad^-1(A)' f: a wrench on link j+1 (its frame) as a wrench on link j (its frame).

    force = R f_v, moment = R f_m + p x (R f_v), p = l e1 (the transpose of ``twist_to_child``).
    """
    for r in range(3):
        out[r] = R[r, 0] * f[0] + R[r, 1] * f[1] + R[r, 2] * f[2]
        out[3 + r] = R[r, 0] * f[3] + R[r, 1] * f[4] + R[r, 2] * f[5]
    out[4] -= length * out[2]
    out[5] += length * out[1]


@njit(cache=True, inline="always")
def joint_vector_to_child(axis, R, v, out):
    """out = R' v (3,) for R = Rot(axis, theta): a vector of link j in link j+1's frame."""
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    c = R[i, i]
    s = R[j, i]
    out[axis] = v[axis]
    out[i] = c * v[i] + s * v[j]
    out[j] = c * v[j] - s * v[i]


@njit(cache=True, inline="always")
def joint_twist_to_child(axis, R, length, nu, out):
    """``twist_to_child`` for R = Rot(axis, theta): out = Ad^-1(A) nu (4.5), (4.6)."""
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    c = R[i, i]
    s = R[j, i]
    out[0] = nu[0]
    out[1] = nu[1] + length * nu[5]
    out[2] = nu[2] - length * nu[4]
    x, y = out[i], out[j]
    out[i] = c * x + s * y
    out[j] = c * y - s * x
    x, y = nu[3 + i], nu[3 + j]
    out[3 + axis] = nu[3 + axis]
    out[3 + i] = c * x + s * y
    out[3 + j] = c * y - s * x


@njit(cache=True, inline="always")
def joint_wrench_to_parent(axis, R, length, f, out):
    """``wrench_to_parent`` for R = Rot(axis, theta): out = Ad^-1(A)' f."""
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    c = R[i, i]
    s = R[j, i]
    out[axis] = f[axis]
    out[i] = c * f[i] - s * f[j]
    out[j] = s * f[i] + c * f[j]
    out[3 + axis] = f[3 + axis]
    out[3 + i] = c * f[3 + i] - s * f[3 + j]
    out[3 + j] = s * f[3 + i] + c * f[3 + j]
    out[4] -= length * out[2]
    out[5] += length * out[1]


@njit(cache=True, inline="always")
def matvec6(M, x, out):
    """out = M x for a 6x6 matrix M."""
    for r in range(6):
        acc = 0.0
        for c in range(6):
            acc += M[r, c] * x[c]
        out[r] = acc
