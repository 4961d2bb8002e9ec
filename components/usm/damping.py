"""Hydrodynamic damping D_i(nu) nu of one cylindrical link, SPEC 2.3 (the thesis defers to [41]).

For the link twist nu = [u, v, w, p, q, r_z] (link frame), length l and radius r, the force and
moment on the left-hand side of (4.14b) (so they oppose the motion):

* quadratic: d1 = 1/2 rho pi r^2 C_d1 |u| u, d4 = 1/2 rho pi l r^4 C_d4 |p| p, and cross-flow drag
  with the local speed s(xi) = sqrt((v + xi r_z)^2 + (w - xi q)^2) at station xi in [0, l]:
  d2 = rho r C_dC int s (v + xi r_z), d3 = rho r C_dC int s (w - xi q),
  d5 = rho r C_dC int s xi (-w + xi q), d6 = rho r C_dC int s xi (v + xi r_z),
  integrated in the physical coordinate xi by the trapezoid rule;
* linear, k_L = rho r l C_dL v_ref: d1 += k_L beta u, d2 += k_L (v + l r_z/2), d3 += k_L (w - l q/2),
  d4 += k_L gamma r^2 p, d5 += k_L (-l w/2 + l^2 q/3), d6 += k_L (l v/2 + l^2 r_z/3).

Units: N for d1..d3, N m for d4..d6.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from components.usm.link_model import HYDRO_FIELDS

RHO, RADIUS, C_D1, C_D4, C_DC, C_DL, BETA, GAMMA, V_REF = range(len(HYDRO_FIELDS))


@njit(cache=True, inline="always")
def trapezoid_node(xi, weight, v, w, q, rz):
    """One node's terms of the cross-flow integrals at station xi [m] with trapezoid weight [m]:
    (ws a, ws b, ws xi b, ws xi a), ws = weight s(xi), a = v + xi r_z, b = w - xi q."""
    a = v + xi * rz
    b = w - xi * q
    ws = weight * np.sqrt(a * a + b * b)
    return ws * a, ws * b, ws * xi * b, ws * xi * a


@njit(cache=True)
def link_damping_kernel(nu, length, hydro, nodes, out):
    """out = D(nu) nu (SPEC 2.3) for one link of ``length`` [m]; ``hydro`` is that link's row of
    ``LinkModel.hydro`` (its constants and its own radius, ordered as HYDRO_FIELDS)."""
    rho = hydro[RHO]
    r = hydro[RADIUS]
    l = length
    u, v, w, p, q, rz = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    # cross-flow integrals, trapezoid rule over xi_k = k dxi in [0, l], summed k = 0, 1, ..., nodes - 1;
    # the two end nodes (weight dxi / 2) outside the loop, so that the loop has no branch
    dxi = l / (nodes - 1)
    i_v = 0.0
    i_w = 0.0
    i_m5 = 0.0
    i_m6 = 0.0
    t_v, t_w, t_5, t_6 = trapezoid_node(0 * dxi, 0.5 * dxi, v, w, q, rz)
    i_v += t_v
    i_w += t_w
    i_m5 -= t_5
    i_m6 += t_6
    k = 1
    while k + 1 < nodes - 1:  # two nodes at a time (their square roots can go together), added in order
        t_v, t_w, t_5, t_6 = trapezoid_node(k * dxi, dxi, v, w, q, rz)
        u_v, u_w, u_5, u_6 = trapezoid_node((k + 1) * dxi, dxi, v, w, q, rz)
        i_v = (i_v + t_v) + u_v
        i_w = (i_w + t_w) + u_w
        i_m5 = (i_m5 - t_5) - u_5
        i_m6 = (i_m6 + t_6) + u_6
        k += 2
    if k < nodes - 1:
        t_v, t_w, t_5, t_6 = trapezoid_node(k * dxi, dxi, v, w, q, rz)
        i_v += t_v
        i_w += t_w
        i_m5 -= t_5
        i_m6 += t_6
    t_v, t_w, t_5, t_6 = trapezoid_node((nodes - 1) * dxi, 0.5 * dxi, v, w, q, rz)
    i_v += t_v
    i_w += t_w
    i_m5 -= t_5
    i_m6 += t_6
    k_c = rho * r * hydro[C_DC]
    k_l = rho * r * l * hydro[C_DL] * hydro[V_REF]
    out[0] = 0.5 * rho * np.pi * r * r * hydro[C_D1] * abs(u) * u + k_l * hydro[BETA] * u
    out[1] = k_c * i_v + k_l * (v + 0.5 * l * rz)
    out[2] = k_c * i_w + k_l * (w - 0.5 * l * q)
    out[3] = 0.5 * rho * np.pi * l * r**4 * hydro[C_D4] * abs(p) * p + k_l * hydro[GAMMA] * r * r * p
    out[4] = k_c * i_m5 + k_l * (-0.5 * l * w + l * l * q / 3.0)
    out[5] = k_c * i_m6 + k_l * (0.5 * l * v + l * l * rz / 3.0)
