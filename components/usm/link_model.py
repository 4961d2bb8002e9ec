"""Constant per-link matrices of the USM, computed once from ``UsmParams`` (plain numpy).

* ``centre_of_gravity``: r_g,i of SPEC 2.1, in the link frame.
* ``rigid_body_matrix``: M_R,i (4.16) of the cylinder-plus-rod link of SPEC 2.1, about the frame origin.
* ``added_mass_matrix``: M_A,i (4.17) with the SPEC 2.2 sign erratum fixed (+l^2/3 at (5,5)).
* ``hydrostatic_matrix``: G_i (4.23).
* ``thruster_wrench``: one column [beta; r_t x beta] of B_i (4.25).

``build_link_model`` packs them into the arrays the compiled kernels take (``LinkModel``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from components.usm.so3 import skew

# Columns of LinkModel.hydro (the damping constants of SPEC 2.3, one row per link; "radius" is the
# link's own radius, ``UsmParams.link_radii``).
HYDRO_FIELDS = ("rho", "radius", "C_d1", "C_d4", "C_dC", "C_dL", "linear_beta", "linear_gamma", "v_ref")


class LinkModel(NamedTuple):
    """Arrays for the kernels; i indexes links (0-based), k thrusters."""

    lengths: np.ndarray  # (n,) link lengths l_i [m]
    axes: np.ndarray  # (n-1,) int64 joint axis index, 2 = z, 1 = y
    M_links: np.ndarray  # (n, 6, 6) M_i = s M_R,i + M_A,i [kg, kg m, kg m^2]
    MA_links: np.ndarray  # (n, 6, 6) M_A,i (4.17), the part of M_i that sees the relative velocity
    G_links: np.ndarray  # (n, 6, 3) G_i (4.23) [N, N m]; zero when hydrostatics are off
    gamma0: np.ndarray  # (3,) gravity direction, inertial frame
    thruster_link: np.ndarray  # (m,) int64 0-based link index of each thruster
    thruster_wrench: np.ndarray  # (m, 6) [beta; r_t x beta] per unit thrust [1, m]
    hydro: np.ndarray  # (n, 9) damping constants of each link, columns HYDRO_FIELDS
    current_I: np.ndarray  # (3,) ocean current v_c [m/s], inertial frame (docs/plant.md, "Ocean current")
    damping_on: bool
    quadrature_nodes: int


def centre_of_gravity(length: float, cg_below_cb: float) -> np.ndarray:
    """r_g = [l/2, 0, -cg_below_cb] [m], a link's centre of gravity in its own frame (SPEC 2.1):
    below the centre of buoyancy r_b = [l/2, 0, 0] by ``cg_below_cb``."""
    return np.array([length / 2, 0.0, -cg_below_cb])


def rigid_body_matrix(mass: float, length: float, radius: float, cg_below_cb: float) -> np.ndarray:
    """M_R (4.16) about the link frame origin, SPEC 2.1: a uniform cylinder of mass m_c plus a thin
    rod of mass m_r = |d|/r m along the bottom line of the cylinder (z = -r), which puts the CG at
    r_g = [l/2, 0, d], d = -cg_below_cb. Units kg, kg m, kg m^2.

    The rod inertia is SPEC 2.1's I_r evaluated at the rod's height z_r = -r. (SPEC 2.1 prints it
    with d = r_g,z; a rod of mass |d|/r m at height d would put the CG at d |d|/r, not d, and the
    resulting M_R is indefinite, e.g. an eigenvalue of -0.005 for link 3. See docs/plant.md.)
    """
    d = -cg_below_cb
    m_rod = abs(d) / radius * mass
    m_cyl = mass - m_rod
    z_rod = -radius
    I_cyl = m_cyl * np.diag(
        [radius * radius / 2, radius * radius / 4 + length * length / 3, radius * radius / 4 + length * length / 3]
    )
    I_rod = m_rod * np.array(
        [
            [z_rod * z_rod, 0.0, -length * z_rod / 2],
            [0.0, z_rod * z_rod + length * length / 3, 0.0],
            [-length * z_rod / 2, 0.0, length * length / 3],
        ]
    )
    r_g = centre_of_gravity(length, cg_below_cb)
    M_R = np.zeros((6, 6))
    M_R[:3, :3] = mass * np.eye(3)
    M_R[:3, 3:] = -mass * skew(r_g)
    M_R[3:, :3] = mass * skew(r_g)
    M_R[3:, 3:] = I_cyl + I_rod
    return M_R


def added_mass_matrix(length: float, radius: float, rho: float, C_a: float, alpha: float) -> np.ndarray:
    """M_A (4.17) of a cylinder, with the SPEC 2.2 erratum: entry (5,5) is +l^2/3."""
    l = length
    A = np.array(
        [
            [alpha, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, l / 2],
            [0, 0, 1, 0, -l / 2, 0],
            [0, 0, 0, 0, 0, 0],
            [0, 0, -l / 2, 0, l * l / 3, 0],
            [0, l / 2, 0, 0, 0, l * l / 3],
        ],
        dtype=float,
    )
    return rho * np.pi * (radius * radius) * l * C_a * A


def hydrostatic_matrix(
    mass: float, volume: float, length: float, cg_below_cb: float, rho: float, gravity: float
) -> np.ndarray:
    """G (4.23) = [(rho V g - m g) I; rho V g S(r_b) - m g S(r_g)], r_b = [l/2,0,0], r_g = [l/2,0,-d]."""
    r_b = np.array([length / 2, 0.0, 0.0])
    r_g = centre_of_gravity(length, cg_below_cb)
    buoyancy, weight = rho * volume * gravity, mass * gravity
    G = np.empty((6, 3))
    G[:3] = (buoyancy - weight) * np.eye(3)
    G[3:] = buoyancy * skew(r_b) - weight * skew(r_g)
    return G


def thruster_wrench(direction, position) -> np.ndarray:
    """[beta; r_t x beta], the wrench of a unit thrust in its link's frame (one column of (4.25))."""
    beta = np.asarray(direction, dtype=float)
    return np.concatenate([beta, np.cross(np.asarray(position, dtype=float), beta)])


def build_link_model(P) -> LinkModel:
    """The kernel arrays of the parameter object ``P`` (a ``UsmParams``)."""
    volume_per_mass = 1.0 / P.rho if P.volume_per_mass is None else P.volume_per_mass
    radii = P.link_radii
    MA_links = np.array([added_mass_matrix(l, r, P.rho, P.C_a, P.alpha) for l, r in zip(P.link_lengths, radii)])
    M_links = np.array(
        [
            P.rigid_inertia_scale * rigid_body_matrix(m, l, r, P.cg_below_cb) + M_A
            for m, l, r, M_A in zip(P.link_masses, P.link_lengths, radii, MA_links)
        ]
    )
    G_links = np.array(
        [
            hydrostatic_matrix(m, volume_per_mass * m, l, P.cg_below_cb, P.rho, P.gravity)
            for m, l in zip(P.link_masses, P.link_lengths)
        ]
    )
    if not P.hydrostatics:
        G_links[:] = 0.0
    wrenches = [thruster_wrench(d, r) for d, r in zip(P.thruster_directions, P.thruster_positions)]
    arrays = LinkModel(
        lengths=np.array(P.link_lengths, dtype=float),
        axes=np.array(P.joint_axes, dtype=np.int64),
        M_links=M_links,
        MA_links=MA_links,
        G_links=G_links,
        gamma0=np.array(P.gamma0, dtype=float),
        thruster_link=np.array([k - 1 for k in P.thruster_links], dtype=np.int64),
        thruster_wrench=np.array(wrenches, dtype=float).reshape(P.n_thrusters, 6),
        hydro=np.array([[r if name == "radius" else getattr(P, name) for name in HYDRO_FIELDS] for r in radii]),
        current_I=np.array(P.current_I, dtype=float),
        damping_on=bool(P.damping),
        quadrature_nodes=int(P.quadrature_nodes),
    )
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    return arrays
