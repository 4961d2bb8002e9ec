"""Dynamics (4.14)-(4.25), SPEC 2: structure of M and C, hydrostatics as a potential, thrust by virtual
work, SPEC 2.3 damping figures, and conservation of energy and momentum without dissipation."""

import numpy as np
import pytest

from cosim.core.integrators import RK4
from components.usm import dynamics as Dyn
from components.usm import kinematics as K
from components.usm.damping import link_damping_kernel
from pathlib import Path

from components.usm.params import UsmParams, load_params
from components.usm.so3 import axis_rotation, quat_to_rot
from components.usm.spatial import (
    fill_axis_rotation,
    joint_twist_to_child,
    joint_vector_to_child,
    joint_wrench_to_parent,
    twist_to_child,
    wrench_to_parent,
)

P9 = UsmParams()
CONSERVATIVE = UsmParams(damping=False, hydrostatics=False)


def random_state(P, seed, speed=1.0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return np.concatenate(
        [
            rng.normal(size=3),
            q / np.linalg.norm(q),
            rng.uniform(-1.2, 1.2, P.n_joints),
            speed * rng.normal(size=P.n_dof),
        ]
    )


def parts(P, x):
    n_j = P.n_joints
    return x[0:3], x[3:7], x[7 : 7 + n_j], x[7 + n_j :]


def potential_energy(P, x):
    """U = sum_i g (m_i h_cg,i - rho V_i h_cb,i), heights h along -gamma0 [J]."""
    p, q, theta, _ = parts(P, x)
    R_I, p_I = K.link_poses(P, p, q, theta)
    up = -np.array(P.gamma0)
    U = 0.0
    for i, (m, l) in enumerate(zip(P.link_masses, P.link_lengths)):
        r_g, r_b = np.array([l / 2, 0, -P.cg_below_cb]), np.array([l / 2, 0, 0])
        U += P.gravity * (m * up @ (p_I[i] + R_I[i] @ r_g) - P.rho * (m / P.rho) * up @ (p_I[i] + R_I[i] @ r_b))
    return U


def kinetic_energy(P, x):
    _, _, theta, zeta = parts(P, x)
    return 0.5 * zeta @ Dyn.mass_matrix(P, theta) @ zeta


def inertial_momentum(P, x):
    """sum_i of the link momenta M_i nu_i moved to the inertial frame: [sum R P; sum (R L + p x R P)]."""
    p, q, theta, zeta = parts(P, x)
    R_I, p_I = K.link_poses(P, p, q, theta)
    nu = K.link_twists(P, theta, zeta)
    total = np.zeros(6)
    for i in range(P.n_links):
        h = P.arrays.M_links[i] @ nu[i]
        force = R_I[i] @ h[:3]
        total += np.concatenate([force, R_I[i] @ h[3:] + np.cross(p_I[i], force)])
    return total


def simulate(P, x0, u, tau, duration, h):
    rk4 = RK4()
    x = x0.copy()
    f = lambda t, xi: Dyn.state_derivative(P, xi, u, tau)  # noqa: E731
    normalise = lambda xi: np.concatenate([xi[:3], xi[3:7] / np.linalg.norm(xi[3:7]), xi[7:]])  # noqa: E731
    for k in range(int(round(duration / h))):
        x = rk4.step(f, k * h, x, h, normalise)
    return x


# ----- mass matrix ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "P",
    [P9, UsmParams.chain(5), UsmParams.chain(17), UsmParams.heavy(), UsmParams(rigid_inertia_scale=2.0)],
    ids=["n9", "n5", "n17", "heavy", "s2"],
)
@pytest.mark.parametrize("seed", range(4))
def test_mass_matrix_is_symmetric_positive_definite_and_equals_the_jacobian_sum(P, seed):
    _, _, theta, _ = parts(P, random_state(P, seed))
    M = Dyn.mass_matrix(P, theta)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 1e-3
    J = K.link_jacobians(P, theta)
    by_definition = sum(J[i].T @ P.arrays.M_links[i] @ J[i] for i in range(P.n_links))  # (4.15)
    np.testing.assert_allclose(M, by_definition, rtol=1e-12, atol=1e-11)


ROBOTS = Path(__file__).resolve().parents[1] / "diagrams" / "robots"
MODELS = {
    "n3": UsmParams.chain(3),
    "n5-yyzz": UsmParams.chain(5, joint_axis_names="yyzz"),
    "n13": UsmParams.chain(13),
    "heavy-s2": UsmParams.heavy(rigid_inertia_scale=2.0),
    "radii": UsmParams(radius=(0.085, 0.085, 0.12, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085)),
    **{path.stem: load_params(path) for path in sorted(ROBOTS.glob("*.toml"))},
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_fast_mass_matrix_equals_the_dense_jacobian_congruence_on_every_model(name):
    """mass_matrix_into's factored congruence T' (D' Ic D) T of the composite inertias and its
    rotation-only column transport against sum_i J_i' M_i J_i of explicit Jacobians (4.8), (4.15),
    summed densely (``congruence_sum_kernel``), on random joint angles of the whole circle."""
    P = MODELS[name]
    rng = np.random.default_rng(len(name))
    for _ in range(5):
        theta = rng.uniform(-np.pi, np.pi, P.n_joints)
        M = Dyn.mass_matrix(P, theta)
        assert np.array_equal(M, M.T)  # mirrored, not merely close
        dense = Dyn.congruence_sum_kernel(K.link_jacobians(P, theta), P.arrays.M_links)
        assert np.abs(M - dense).max() <= 1e-12 * np.abs(dense).max()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_joint_transforms_give_the_dense_transforms_numbers(axis):
    """The joint_* transforms read only cos and sin of Rot(axis, theta) and leave out the dense
    products' zero terms: the same numbers (up to the sign of a zero) as the dense 3x3 forms."""
    rng = np.random.default_rng(axis)
    R = np.empty((3, 3))
    out, dense = np.empty(6), np.empty(6)
    for _ in range(50):
        fill_axis_rotation(axis, rng.uniform(-np.pi, np.pi), R)
        length, nu = rng.uniform(0.1, 1.0), rng.normal(size=6)
        joint_twist_to_child(axis, R, length, nu, out)
        twist_to_child(R, length, nu, dense)
        np.testing.assert_array_equal(out, dense)
        joint_wrench_to_parent(axis, R, length, nu, out)
        wrench_to_parent(R, length, nu, dense)
        np.testing.assert_array_equal(out, dense)
        joint_vector_to_child(axis, R, nu[:3], out[:3])
        np.testing.assert_array_equal(out[:3], dense_vector_to_child(R, nu[:3]))


def dense_vector_to_child(R, v):
    """R' v with the sums in index order, as the dense kernels form them."""
    return np.array([R[0, r] * v[0] + R[1, r] * v[1] + R[2, r] * v[2] for r in range(3)])


@pytest.mark.parametrize("seed", range(3))
def test_end_effector_mass_matrix_gives_the_same_kinetic_energy(seed):
    _, _, theta, zeta = parts(P9, random_state(P9, seed))
    zeta_e = np.concatenate([K.end_effector_twist(P9, theta, zeta), zeta[6:]])
    M_end = Dyn.mass_matrix(P9, theta, reference="end")
    np.testing.assert_allclose(M_end, M_end.T, atol=1e-12)
    assert zeta_e @ M_end @ zeta_e == pytest.approx(zeta @ Dyn.mass_matrix(P9, theta) @ zeta, rel=1e-12)
    assert not np.allclose(M_end[:6, :6], Dyn.mass_matrix(P9, theta)[:6, :6])


@pytest.mark.parametrize("seed", range(4))
def test_mdot_minus_two_c_is_skew_along_zeta(seed):
    _, _, theta, zeta = parts(P9, random_state(P9, seed))
    eps = 1e-6
    M_dot = (Dyn.mass_matrix(P9, theta + eps * zeta[6:]) - Dyn.mass_matrix(P9, theta - eps * zeta[6:])) / (2 * eps)
    C_zeta = Dyn.coriolis_vector(P9, theta, zeta)
    scale = abs(zeta @ M_dot @ zeta) + abs(zeta @ C_zeta)
    assert abs(zeta @ M_dot @ zeta - 2 * zeta @ C_zeta) < 1e-7 * scale
    assert scale > 1.0


def test_coriolis_vector_is_quadratic_in_zeta():
    _, _, theta, zeta = parts(P9, random_state(P9, 7))
    np.testing.assert_allclose(
        Dyn.coriolis_vector(P9, theta, 3 * zeta), 9 * Dyn.coriolis_vector(P9, theta, zeta), rtol=1e-10, atol=1e-10
    )


# ----- hydrostatics -----------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_gravity_vector_is_the_gradient_of_the_hydrostatic_potential(seed):
    x = random_state(P9, seed)
    p, q, theta, zeta = parts(P9, x)
    eps = 1e-6
    # move along zeta: base by its twist (first order), joints by theta_dot
    x_dot = Dyn.state_derivative(CONSERVATIVE, x, np.zeros(7), np.zeros(8))
    U = [potential_energy(P9, np.concatenate([x[: 7 + 8] + s * eps * x_dot[:15], zeta])) for s in (1, -1)]
    assert (U[0] - U[1]) / (2 * eps) == pytest.approx(zeta @ Dyn.gravity_vector(P9, q, theta), rel=1e-6, abs=1e-8)


def test_straight_level_robot_has_no_hydrostatic_load_and_a_rolled_one_is_restored():
    np.testing.assert_allclose(Dyn.gravity_vector(P9, [1, 0, 0, 0], np.zeros(8)), 0.0, atol=1e-12)
    roll = np.radians(30)
    g = Dyn.gravity_vector(P9, [np.cos(roll / 2), np.sin(roll / 2), 0, 0], np.zeros(8))
    weight_times_depth = sum(P9.link_masses) * P9.gravity * P9.cg_below_cb
    assert g[3] == pytest.approx(weight_times_depth * np.sin(roll), rel=1e-12)  # restoring roll moment (LHS)
    assert np.allclose(g[:3], 0.0, atol=1e-12)
    assert not Dyn.gravity_vector(UsmParams(hydrostatics=False), [np.cos(0.3), np.sin(0.3), 0, 0], np.zeros(8)).any()


# ----- thrusters --------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_each_column_of_b_is_the_generalized_force_of_its_thrust_by_virtual_work(seed):
    p, q, theta, _ = parts(P9, random_state(P9, seed))
    R_I, p_I = K.link_poses(P9, p, q, theta)
    B = Dyn.actuation_matrix(P9, theta)
    assert B.shape == (14, 7)
    for k, (link, beta, r_t) in enumerate(zip(P9.thruster_links, P9.thruster_directions, P9.thruster_positions)):
        i = link - 1
        force_I = R_I[i] @ np.array(beta)
        point_I = p_I[i] + R_I[i] @ np.array(r_t)
        expected = np.zeros(14)
        expected[:3] = R_I[0].T @ force_I
        expected[3:6] = R_I[0].T @ np.cross(point_I - p_I[0], force_I)
        for j in range(i):  # joints between the base and the thruster's link
            axis_I = R_I[j + 1] @ np.eye(3)[P9.joint_axes[j]]
            expected[6 + j] = axis_I @ np.cross(point_I - p_I[j + 1], force_I)
        np.testing.assert_allclose(B[:, k], expected, atol=1e-12)


def test_straight_robot_thrusters_by_hand():
    B = Dyn.actuation_matrix(P9, np.zeros(8))
    x_link5 = 0.62 + 0.104 + 0.584 + 0.104  # origin of link 5 along the body [m]
    # thruster 3: e1 at (0.278, -0.1, 0) on link 5: surge 1, yaw moment (r x e1)_z = -r_y = +0.1
    np.testing.assert_allclose(B[:6, 2], [1, 0, 0, 0, 0, 0.1], atol=1e-14)
    # thruster 5: e3 at (0.488, 0, 0) on link 5: heave 1, pitch moment -(x) about y
    np.testing.assert_allclose(B[:6, 4], [0, 0, 1, 0, -(x_link5 + 0.488), 0], atol=1e-14)
    assert B[6 + 1, 4] == pytest.approx(-(x_link5 + 0.488 - 0.62 - 0.104))  # y-joint 2 at the front of link 2
    assert B[6 + 0, 4] == 0.0  # a heave thrust has no moment about the z-joints of the straight robot


def test_end_effector_actuation_matrix_gives_the_same_power():
    _, _, theta, zeta = parts(P9, random_state(P9, 4))
    zeta_e = np.concatenate([K.end_effector_twist(P9, theta, zeta), zeta[6:]])
    u = np.arange(1.0, 8.0)
    assert zeta_e @ Dyn.actuation_matrix(P9, theta, reference="end") @ u == pytest.approx(
        zeta @ Dyn.actuation_matrix(P9, theta) @ u, rel=1e-12
    )


# ----- damping ----------------------------------------------------------------------------
def straight_twist(**components):
    zeta = np.zeros(14)
    for name, value in components.items():
        zeta["u v w p q r".split().index(name)] = value
    return zeta


def test_surge_and_sway_drag_of_the_straight_robot_are_the_spec_figures():
    surge = Dyn.damping_vector(P9, np.zeros(8), straight_twist(u=0.5))
    r, rho, L = 0.085, 1000.0, 3.3
    by_hand = 9 * 0.5 * rho * np.pi * r**2 * 0.2 * 0.25 + rho * r * L * 0.1 * 1.0 * 0.1 * 0.5
    assert surge[0] == pytest.approx(by_hand, rel=1e-12)
    assert surge[0] == pytest.approx(6.5, abs=0.05)  # SPEC 2.3 sanity figure
    np.testing.assert_allclose(surge[1:], 0.0, atol=1e-12)
    sway = Dyn.damping_vector(P9, np.zeros(8), straight_twist(v=0.5))
    assert sway[1] == pytest.approx(49.0, rel=0.01)


def test_damping_is_the_sum_of_link_drag_and_dissipates():
    _, _, theta, zeta = parts(P9, random_state(P9, 5))
    J = K.link_jacobians(P9, theta)
    d = np.empty(6)
    expected = np.zeros(14)
    for i in range(9):
        link_damping_kernel(J[i] @ zeta, P9.link_lengths[i], P9.arrays.hydro[i], 10, d)
        expected += J[i].T @ d
    D_zeta = Dyn.damping_vector(P9, theta, zeta)
    np.testing.assert_allclose(D_zeta, expected, rtol=1e-12, atol=1e-12)
    assert zeta @ D_zeta > 0
    assert not Dyn.damping_vector(UsmParams(damping=False), theta, zeta).any()


def test_cross_flow_integral_converges_with_the_number_of_nodes():
    nu = np.array([0.1, 0.3, -0.2, 0.1, 0.4, -0.5])
    out = {}
    for nodes in (10, 20, 40, 2000):
        out[nodes] = np.empty(6)
        link_damping_kernel(nu, 0.726, P9.arrays.hydro[4], nodes, out[nodes])
    errors = [np.abs(out[k] - out[2000]).max() for k in (10, 20, 40)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] < 0.02 * np.abs(out[2000]).max()


# ----- the equation of motion -------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_state_derivative_solves_the_equation_of_motion(seed):
    x = random_state(P9, seed)
    p, q, theta, zeta = parts(P9, x)
    rng = np.random.default_rng(100 + seed)
    u, tau = rng.normal(size=7) * 10, rng.normal(size=8)
    x_dot = Dyn.state_derivative(P9, x, u, tau)
    zeta_dot = x_dot[15:]
    lhs = (
        Dyn.mass_matrix(P9, theta) @ zeta_dot
        + Dyn.coriolis_vector(P9, theta, zeta)
        + Dyn.damping_vector(P9, theta, zeta)
        + Dyn.gravity_vector(P9, q, theta)
    )
    rhs = Dyn.actuation_matrix(P9, theta) @ u + np.concatenate([np.zeros(6), tau])
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-9)
    R = quat_to_rot(q)
    np.testing.assert_allclose(x_dot[:3], R @ zeta[:3], atol=1e-13)  # (4.13)
    eta, eps = q[0], q[1:]
    omega = zeta[3:6]
    np.testing.assert_allclose(x_dot[3:7], 0.5 * np.concatenate([[-eps @ omega], eta * omega + np.cross(eps, omega)]))
    np.testing.assert_allclose(x_dot[7:15], zeta[6:])


def test_bad_inputs_are_named():
    x = random_state(P9, 0)
    with pytest.raises(ValueError, match="tau"):
        Dyn.state_derivative(P9, x, np.zeros(7), np.zeros(9))
    with pytest.raises(ValueError, match="u"):
        Dyn.state_derivative(P9, x, np.zeros(6), np.zeros(8))
    with pytest.raises(ValueError, match="reference"):
        Dyn.mass_matrix(P9, np.zeros(8), reference="head")


def test_straight_level_robot_at_rest_stays_at_rest():
    x = np.zeros(29)
    x[3] = 1.0
    np.testing.assert_array_equal(Dyn.state_derivative(P9, x, np.zeros(7), np.zeros(8)), 0.0)


def test_kinetic_energy_and_inertial_momentum_are_conserved_without_drag_and_gravity():
    x0 = random_state(CONSERVATIVE, 11, speed=0.5)
    x1 = simulate(CONSERVATIVE, x0, np.zeros(7), np.zeros(8), duration=10.0, h=1e-3)
    T0, T1 = kinetic_energy(CONSERVATIVE, x0), kinetic_energy(CONSERVATIVE, x1)
    assert abs(T1 - T0) / T0 < 1e-6
    h0, h1 = inertial_momentum(CONSERVATIVE, x0), inertial_momentum(CONSERVATIVE, x1)
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-6 * np.abs(h0).max())
    assert np.abs(x1[15:] - x0[15:]).max() > 0.05  # the chain did move: a real test


def test_energy_is_conserved_with_hydrostatics_and_dissipated_by_drag():
    P = UsmParams(damping=False)
    x0 = random_state(P, 12, speed=0.3)
    E0 = kinetic_energy(P, x0) + potential_energy(P, x0)
    x1 = simulate(P, x0, np.zeros(7), np.zeros(8), duration=5.0, h=1e-3)
    E1 = kinetic_energy(P, x1) + potential_energy(P, x1)
    assert abs(E1 - E0) < 1e-6 * kinetic_energy(P, x0)
    x2 = simulate(P9, x0, np.zeros(7), np.zeros(8), duration=5.0, h=1e-3)
    assert kinetic_energy(P9, x2) + potential_energy(P9, x2) < E0 - 0.01 * kinetic_energy(P, x0)


def test_joint_rotation_convention_matches_so3():
    # A_j rotates about z for odd joints and y for even ones (SPEC 1)
    theta = np.zeros(8)
    theta[0], theta[1] = 0.3, -0.2
    R_I, _ = K.link_poses(P9, np.zeros(3), [1, 0, 0, 0], theta)
    np.testing.assert_allclose(R_I[1], axis_rotation(2, 0.3), atol=1e-15)
    np.testing.assert_allclose(R_I[2], axis_rotation(2, 0.3) @ axis_rotation(1, -0.2), atol=1e-15)


def test_joint_hydrostatics_from_the_state_equals_the_last_rows_of_g():
    from components.usm.dynamics import gravity_vector, joint_hydrostatics

    rng = np.random.default_rng(3)
    P = UsmParams()
    for _ in range(5):
        q = rng.normal(size=4)
        theta = rng.uniform(-1.0, 1.0, P.n_joints)
        x = np.concatenate([rng.normal(size=3), q, theta, rng.normal(size=6 + P.n_joints)])
        np.testing.assert_allclose(joint_hydrostatics(P, x), gravity_vector(P, q, theta)[6:], rtol=1e-13, atol=1e-12)
