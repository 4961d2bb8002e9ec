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
def add_trapezoid_node(sums, xi, weight, v, w, q, rz):
    """The cross-flow integrals ``sums`` = (i_v, i_w, i_m5, i_m6) with the terms of station xi [m]
    of trapezoid weight [m] added: ws a, ws b, -ws xi b, ws xi a, ws = weight s(xi), a = v + xi r_z,
    b = w - xi q."""
    a = v + xi * rz
    b = w - xi * q
    ws = weight * np.sqrt(a * a + b * b)
    i_v, i_w, i_m5, i_m6 = sums
    return i_v + ws * a, i_w + ws * b, i_m5 - ws * xi * b, i_m6 + ws * xi * a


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
    sums = add_trapezoid_node((0.0, 0.0, 0.0, 0.0), 0 * dxi, 0.5 * dxi, v, w, q, rz)
    for k in range(1, nodes - 1):
        sums = add_trapezoid_node(sums, k * dxi, dxi, v, w, q, rz)
    i_v, i_w, i_m5, i_m6 = add_trapezoid_node(sums, (nodes - 1) * dxi, 0.5 * dxi, v, w, q, rz)
    k_c = rho * r * hydro[C_DC]
    k_l = rho * r * l * hydro[C_DL] * hydro[V_REF]
    out[0] = 0.5 * rho * np.pi * r * r * hydro[C_D1] * abs(u) * u + k_l * hydro[BETA] * u
    out[1] = k_c * i_v + k_l * (v + 0.5 * l * rz)
    out[2] = k_c * i_w + k_l * (w - 0.5 * l * q)
    out[3] = 0.5 * rho * np.pi * l * ((r * r) * (r * r)) * hydro[C_D4] * abs(p) * p + k_l * hydro[GAMMA] * r * r * p
    out[4] = k_c * i_m5 + k_l * (-0.5 * l * w + l * l * q / 3.0)
    out[5] = k_c * i_m6 + k_l * (0.5 * l * v + l * l * rz / 3.0)
