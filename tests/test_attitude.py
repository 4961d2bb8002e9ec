"""Chapter 3: the error geometry (3.6)-(3.8), the plant (3.1) and the tracking law (3.9)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.errors import BlockError
from components.attitude.attitude_control import AttitudeControl
from components.attitude.cone_reference import ConeReference
from components.attitude.error_geometry import E1, error_rotation_twist, reduced_attitude_error
from components.attitude.rigid_body import RigidBody
from components.usm.so3 import axis_rotation, quat_to_rot, rot_to_quat

J_TEST = np.array([[1.2, 0.0, 0.0], [0.0, 2.0, 0.3], [0.0, 0.3, 1.5]])  # Assumption 1, coupled J22


def direction(phi, psi):
    """A unit vector at angle phi from e1, its yz-part at angle psi (exactly -e1 at phi = pi)."""
    if phi == np.pi:
        return np.array([-1.0, 0.0, 0.0])
    return np.array([np.cos(phi), np.sin(phi) * np.cos(psi), np.sin(phi) * np.sin(psi)])


# ----- error geometry ---------------------------------------------------------------------
@pytest.mark.parametrize("phi", [0.0, 1e-9, 0.3, np.pi / 2, 2.5, np.pi - 1e-9, np.pi])
@pytest.mark.parametrize("psi", [0.0, 1.0, -2.2])
def test_error_geometry_is_finite_and_rotates_the_reference_onto_e1(phi, psi):
    x_ref_b = direction(phi, psi)
    error = reduced_attitude_error(x_ref_b)
    assert np.isfinite(error.R_tilde).all() and np.isfinite(error.axis_scaled).all()
    assert error.phi == pytest.approx(phi, abs=1e-15)
    np.testing.assert_allclose(error.R_tilde @ error.R_tilde.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(error.R_tilde) == pytest.approx(1.0, abs=1e-14)
    if phi in (0.0, np.pi):  # Remarks 2 and 3
        np.testing.assert_array_equal(error.R_tilde, np.eye(3))
        np.testing.assert_array_equal(error.axis_scaled, np.zeros(3))
    else:
        np.testing.assert_allclose(error.R_tilde @ x_ref_b, E1, atol=1e-14)
        # the axis is x_ref_b x e1 normalised, scaled by phi
        unit_axis = np.cross(x_ref_b, E1) / np.linalg.norm(np.cross(x_ref_b, E1))
        np.testing.assert_allclose(error.axis_scaled, phi * unit_axis, rtol=1e-12, atol=1e-300)


def test_error_rotation_matches_the_angle_axis_form_3_7():
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.normal(size=3)
        x /= np.linalg.norm(x)
        error = reduced_attitude_error(x)
        k = np.cross(x, E1) / np.linalg.norm(np.cross(x, E1))
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R_37 = np.eye(3) + np.sin(error.phi) * K + (1 - np.cos(error.phi)) * K @ K
        np.testing.assert_allclose(error.R_tilde, R_37, atol=1e-13)


def test_error_angle_is_accurate_where_arccos_is_not():
    # arccos(cos(1e-9)) returns 0: the atan2 form keeps the small angle
    assert reduced_attitude_error(direction(1e-9, 0.4)).phi == pytest.approx(1e-9, rel=1e-12)
    assert reduced_attitude_error(direction(np.pi - 1e-9, 0.4)).phi == pytest.approx(np.pi - 1e-9, rel=1e-15)


def test_rate_of_the_error_rotation_against_finite_differences():
    """R_tilde_dot = R_tilde S(a + c x_ref_b) with a = omega_b - omega_ref_b, x_ref_b_dot = -a x x_ref_b,
    and c from error_rotation_twist, not 0 as (B.7) has it."""
    rng = np.random.default_rng(1)
    for phi in (1e-3, 0.4, 1.5, 2.5, 3.0):
        x = direction(phi, rng.uniform(-3, 3))
        omega_b, omega_ref_b = rng.normal(size=3), rng.normal(size=3)
        a = omega_b - omega_ref_b
        h = 1e-6
        R = lambda s: reduced_attitude_error(x - s * np.cross(a, x)).R_tilde
        R_dot = (R(h) - R(-h)) / (2 * h)
        error = reduced_attitude_error(x)
        c = error_rotation_twist(error, omega_b, omega_ref_b)
        assert abs(c) > 1e-3  # the term the proof drops is not zero
        w = a + c * x
        S = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        np.testing.assert_allclose(R_dot, error.R_tilde @ S, atol=1e-7 * max(1.0, abs(c)))


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0], [1.0, 0.0]])
def test_error_geometry_rejects_bad_directions(bad):
    with pytest.raises(ValueError, match="x_ref_b"):
        reduced_attitude_error(bad)


# ----- the blocks alone --------------------------------------------------------------------
def test_controller_rejects_inertia_violating_assumption_1():
    J = J_TEST.copy()
    J[0, 1] = J[1, 0] = 0.1
    with pytest.raises(BlockError, match="Assumption 1"):
        AttitudeControl(J=J)
    with pytest.raises(BlockError, match="parameter J"):
        AttitudeControl(J=[1.0, 2.0])
    with pytest.raises(BlockError, match="k_D"):
        AttitudeControl(k_D=0.0)
    with pytest.raises(BlockError, match="positive definite"):
        RigidBody(J=[1.0, -2.0, 1.0])
    with pytest.raises(BlockError, match="q0"):
        RigidBody(q0=[1.0, 1.0, 0.0, 0.0])


def test_rigid_body_conserves_energy_and_angular_momentum_without_torque():
    body = RigidBody(J=J_TEST.reshape(-1), omega0=[0.7, -0.4, 1.1], substeps=4)
    body.initialize(0.0)

    def invariants():
        out = body.compute_outputs(0.0, {"u": np.zeros(2)})
        omega = out["omega_b"]
        return 0.5 * omega @ J_TEST @ omega, quat_to_rot(out["q"]) @ (J_TEST @ omega), out["q"]

    E0, L0, _ = invariants()
    for k in range(1000):
        body.do_step(0.01 * k, 0.01, {"u": np.zeros(2)})
    E, L, q = invariants()
    assert E == pytest.approx(E0, rel=1e-8)
    np.testing.assert_allclose(L, L0, atol=1e-8)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)


def test_rigid_body_turns_its_x_axis_about_the_actuated_axis():
    # a positive torque about e3 turns x_I towards +y (3.3)
    body = RigidBody(J=[1.0, 1.0, 1.0])
    body.initialize(0.0)
    for k in range(10):
        body.do_step(0.1 * k, 0.1, {"u": np.array([0.0, 1.0])})
    x_I = body.compute_outputs(1.0, {"u": np.zeros(2)})["x_I"]
    assert x_I[1] > 0.4 and abs(x_I[2]) < 1e-12


# ----- the closed loop (3.1), (3.3), (3.9) --------------------------------------------------
class ClosedLoop:
    """RigidBody + AttitudeControl + reference, integrated with continuous (not sampled) control."""

    def __init__(self, reference, q0, omega0=(0.0, 0.0, 0.0), k_P=2.0, k_D=3.0, twist_compensation=True):
        self.body = RigidBody(J=J_TEST.reshape(-1), q0=q0, omega0=omega0)
        self.control = AttitudeControl(J=J_TEST.reshape(-1), k_P=k_P, k_D=k_D, twist_compensation=twist_compensation)
        self.reference = reference
        self.body.initialize(0.0)
        self.control.initialize(0.0)
        self.reference.initialize(0.0)

    def control_outputs(self, t, x):
        plant = self.body.outputs(t, x, {})
        ref = self.reference.compute_outputs(t, {})
        return self.control.compute_outputs(
            t, {"q": plant["q"], "omega_b": plant["omega_b"], "f_b": plant["f_b"], **ref}
        )

    def rhs(self, t, z):
        """[q, omega, E] with E_dot = k_D |w~|^2, so that V + E is constant by (B.15)."""
        out = self.control_outputs(t, z[:7])
        x_dot = self.body.derivatives(t, z[:7], {"u": out["u"]})
        return np.concatenate([x_dot, [self.control.parameter("k_D") * out["omega_tilde"] @ out["omega_tilde"]]])

    def simulate(self, t_end, n_out=2001):
        z0 = np.concatenate([self.body.initial_state(), [0.0]])
        t = np.linspace(0.0, t_end, n_out)
        sol = solve_ivp(self.rhs, (0.0, t_end), z0, method="DOP853", t_eval=t, rtol=1e-11, atol=1e-13)
        assert sol.success
        outs = [self.control_outputs(ti, zi[:7]) for ti, zi in zip(sol.t, sol.y.T)]
        phi = np.array([o["phi"][0] for o in outs])
        V = np.array([o["V"][0] for o in outs])
        w = np.array([o["omega_tilde"] for o in outs])
        return sol.t, sol.y.T, phi, V, w


def attitude_at_error(x_ref_I, angle, roll=0.3):
    """A body attitude whose x-axis is ``angle`` from ``x_ref_I`` (in its plane with z), rolled."""
    heading = np.arctan2(x_ref_I[1], x_ref_I[0])
    R_I_b = axis_rotation(2, heading + angle) @ axis_rotation(0, roll)
    return rot_to_quat(R_I_b)


@pytest.fixture(scope="module")
def cone_run_170deg():
    reference = ConeReference(half_angle=0.5, rate=0.3)
    x_ref0 = reference.compute_outputs(0.0, {})["x_ref_I"]
    loop = ClosedLoop(reference, attitude_at_error(x_ref0, np.deg2rad(170.0)))
    return loop, loop.simulate(60.0, n_out=12001)


def test_tracking_from_170_degrees_converges(cone_run_170deg):
    _, (t, z, phi, V, w) = cone_run_170deg
    assert phi[0] == pytest.approx(np.deg2rad(170.0), abs=1e-12)
    assert phi[-1] < 1e-3
    assert np.all(phi < np.pi)
    np.testing.assert_allclose(np.linalg.norm(z[:, :4], axis=1), 1.0, atol=1e-9)


def test_lyapunov_rate_is_minus_kD_velocity_error_squared(cone_run_170deg):
    loop, (t, z, phi, V, w) = cone_run_170deg
    k_D = loop.control.parameter("k_D")
    # integral form: V(t) + int_0^t k_D |w~|^2 = V(0)
    np.testing.assert_allclose(V + z[:, 7], V[0], atol=1e-8 * V[0])
    # pointwise: the central difference of V against -k_D |w~|^2
    V_dot = np.gradient(V, t, edge_order=2)
    np.testing.assert_allclose(V_dot[1:-1], -k_D * np.sum(w**2, axis=1)[1:-1], atol=2e-4 * np.abs(V_dot).max())
    assert V[-1] < 1e-5 * V[0]


def test_region_of_attraction_3_10_holds_and_is_invariant(cone_run_170deg):
    loop, (t, z, phi, V, w) = cone_run_170deg
    k_P = loop.control.parameter("k_P")
    J22 = J_TEST[1:, 1:]
    assert k_P * np.pi**2 > k_P * phi[0] ** 2 + w[0] @ J22 @ w[0]  # (3.10) at t = 0
    assert np.all(np.diff(V) <= 1e-10 * V[0])  # V never increases
    assert np.all(phi <= np.sqrt(2.0 * V[0] / k_P) + 1e-12)  # (B.19)


def lyapunov_rate(loop, t, x, h=1e-6):
    """dV/dt at (t, x) along the closed loop, by a central difference along the vector field."""
    x_dot = loop.rhs(t, np.concatenate([x, [0.0]]))[:7]
    V = lambda s: loop.control_outputs(t + s, x + s * x_dot)["V"][0]
    return (V(h) - V(-h)) / (2.0 * h)


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.normal(size=4)
        yield np.concatenate([q / np.linalg.norm(q), rng.normal(size=3)]), rng.uniform(0.0, 20.0)


@pytest.mark.parametrize("twist_compensation", [True, False])
def test_lyapunov_rate_pointwise_with_and_without_the_B7_correction(twist_compensation):
    """With the correction V_dot = -k_D |w~|^2 (B.15) at every state; the printed (3.9) misses
    exactly -c w~' J22 H' R~ (x_ref_b x omega_ref_b), which the proof's (B.7) drops."""
    loop = ClosedLoop(ConeReference(half_angle=0.7, rate=0.4), [1.0, 0, 0, 0], twist_compensation=twist_compensation)
    k_D = loop.control.parameter("k_D")
    residuals = []
    for x, t in random_states(20, seed=11):
        out = loop.control_outputs(t, x)
        if out["phi"][0] > 3.0:
            continue  # near pi the geometry turns fast; keep the difference quotient accurate
        expected = -k_D * out["omega_tilde"] @ out["omega_tilde"]
        if not twist_compensation:
            R_I_b = quat_to_rot(x[:4])
            ref = loop.reference.compute_outputs(t, {})
            x_ref_b = R_I_b.T @ ref["x_ref_I"]
            omega_ref_b = np.cross(x_ref_b, R_I_b.T @ ref["x_ref_dot_I"])
            error = reduced_attitude_error(x_ref_b)
            c = -((x[4:] - omega_ref_b) @ (E1 + x_ref_b)) / (1.0 + x_ref_b[0])
            missing = (error.R_tilde @ np.cross(x_ref_b, omega_ref_b))[1:]
            expected -= c * out["omega_tilde"] @ J_TEST[1:, 1:] @ missing
        residuals.append(lyapunov_rate(loop, t, x) - expected)
        assert lyapunov_rate(loop, t, x) == pytest.approx(expected, rel=1e-6, abs=1e-8)
    assert len(residuals) >= 10


def test_printed_law_is_exact_for_a_constant_reference():
    loop = ClosedLoop(FixedReference(direction(2.0, 0.5)), [1.0, 0, 0, 0], twist_compensation=False)
    for x, t in random_states(10, seed=5):
        out = loop.control_outputs(t, x)
        assert lyapunov_rate(loop, t, x) == pytest.approx(
            -loop.control.parameter("k_D") * out["omega_tilde"] @ out["omega_tilde"], rel=1e-6, abs=1e-9
        )


def test_printed_law_stalls_on_a_moving_reference_where_the_corrected_one_converges():
    reference = ConeReference(half_angle=0.5, rate=0.3)
    q0 = attitude_at_error(reference.compute_outputs(0.0, {})["x_ref_I"], np.deg2rad(170.0))
    printed = ClosedLoop(reference, q0, twist_compensation=False).simulate(60.0, n_out=601)
    corrected = ClosedLoop(reference, q0, twist_compensation=True).simulate(60.0, n_out=601)
    assert printed[2][-1] > 10.0 * corrected[2][-1]


class FixedReference(ConeReference):
    def __init__(self, x_ref_I):
        super().__init__(half_angle=0.0, rate=0.0)
        self.x_ref_I = np.asarray(x_ref_I, dtype=float)

    def compute_outputs(self, t, u):
        return {"x_ref_I": self.x_ref_I.copy(), "x_ref_dot_I": np.zeros(3), "x_ref_ddot_I": np.zeros(3)}


def test_exactly_opposite_stays_put():
    loop = ClosedLoop(FixedReference([-1.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    x = loop.body.initial_state()
    for k in range(200):  # fixed-step RK4 with the control evaluated at every stage
        f = lambda t, xi: loop.rhs(t, np.concatenate([xi, [0.0]]))[:7]
        h, t = 0.05, 0.05 * k
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_array_equal(x, [1.0, 0, 0, 0, 0, 0, 0])
    assert loop.control_outputs(10.0, x)["phi"][0] == np.pi


def test_a_tiny_perturbation_leaves_the_opposite_equilibrium():
    x_ref_I = -direction(1e-6, 0.8)
    loop = ClosedLoop(FixedReference(x_ref_I), [1.0, 0.0, 0.0, 0.0])
    t, z, phi, V, w = loop.simulate(40.0)
    assert phi[0] == pytest.approx(np.pi - 1e-6, abs=1e-12)
    assert phi[-1] < 1e-3
    assert np.all(np.diff(V) <= 1e-10 * V[0])
