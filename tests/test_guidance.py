"""Guidance (5.1)-(5.8): derivatives of x_ref against finite differences along a simulated trajectory."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.errors import BlockError
from components.guidance import Guidance, cross_track_gains, reference_direction
from components.usm.so3 import quat_rate, quat_to_rot, rot_to_quat
from prescribed_motion import omega_e, v_e

U_D = 0.5


@pytest.fixture(scope="module")
def trajectory():
    """p_e_I(t), q_e(t) integrated from the prescribed twist, as a dense solution."""

    def rhs(t, z):
        q = z[3:] / np.linalg.norm(z[3:])
        return np.concatenate([quat_to_rot(q) @ v_e(t)[0], quat_rate(q, omega_e(t))])

    z0 = np.array([0.0, 8.0, -4.0, 0.9, 0.1, -0.2, 0.3])
    z0[3:] /= np.linalg.norm(z0[3:])
    sol = solve_ivp(rhs, (0.0, 30.0), z0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success

    def state(t):
        z = sol.sol(t)
        return z[:3], quat_to_rot(z[3:] / np.linalg.norm(z[3:]))

    return state


def guidance_at(trajectory, t, K_diag):
    p, R = trajectory(t)
    v, v_dot = v_e(t)
    return reference_direction(p, R, np.concatenate([v, omega_e(t)]), v_dot, U_D, K_diag)


GAINS = [U_D / 15.0, (0.06, 0.02)]
TIMES = [1.0, 7.3, 15.0, 22.2, 29.0]


@pytest.mark.parametrize("k_e", GAINS)
def test_first_derivative_and_reference_angular_velocity_match_finite_differences(trajectory, k_e):
    K = cross_track_gains(k_e)
    h = 1e-3
    for t in TIMES:
        ref = guidance_at(trajectory, t, K)
        x_dot_fd = (guidance_at(trajectory, t + h, K).x_ref_I - guidance_at(trajectory, t - h, K).x_ref_I) / (2 * h)
        np.testing.assert_allclose(ref.x_ref_dot_I, x_dot_fd, atol=1e-7 * np.linalg.norm(x_dot_fd) + 1e-12)
        R_I_e = trajectory(t)[1]
        np.testing.assert_allclose(ref.omega_ref_e, R_I_e.T @ np.cross(ref.x_ref_I, x_dot_fd), atol=1e-9)
        assert np.linalg.norm(ref.x_ref_I) == pytest.approx(1.0, abs=1e-15)


def perpendicular_second_difference(trajectory, t, K, h=1e-3):
    x = [guidance_at(trajectory, t + s, K).x_ref_I for s in (-h, 0.0, h)]
    x_ddot = (x[0] - 2 * x[1] + x[2]) / h**2
    return x_ddot - (x[1] @ x_ddot) * x[1]


@pytest.mark.parametrize("k_e", GAINS)
def test_second_derivative_with_the_errata_fixed_matches_finite_differences(trajectory, k_e):
    K = cross_track_gains(k_e)
    for t in TIMES:
        ref = guidance_at(trajectory, t, K)
        x_ddot_fd = perpendicular_second_difference(trajectory, t, K)
        np.testing.assert_allclose(ref.x_ref_ddot_I, x_ddot_fd, atol=1e-5 * np.linalg.norm(x_ddot_fd))
        R_I_e = trajectory(t)[1]
        np.testing.assert_allclose(ref.alpha_ref_e, R_I_e.T @ np.cross(ref.x_ref_I, ref.x_ref_ddot_I), atol=1e-15)


def printed_second_derivative(p, R, nu, v_dot, k_e):
    """(5.7) and (5.8) exactly as the thesis prints them (scalar k_e)."""
    P = np.diag([0.0, 1.0, 1.0])
    mu = U_D * np.array([1.0, 0, 0]) - k_e * (P @ p)
    n = np.linalg.norm(mu)
    v, w = nu[:3], nu[3:]
    d_inv = -k_e / n**3 * (P @ p) @ (R @ v)
    return 2 * d_inv * (-k_e * P @ R @ v) - k_e * P @ (-(R @ np.cross(w, v)) + R @ v_dot)


def test_the_printed_5_7_and_5_8_disagree_with_finite_differences(trajectory):
    """The errata are real: the text's (5.7)-(5.8) miss the finite-difference value by far more
    than the corrected formula does."""
    k_e = U_D / 15.0
    K = cross_track_gains(k_e)
    for t in TIMES:
        p, R = trajectory(t)
        v, v_dot = v_e(t)
        nu = np.concatenate([v, omega_e(t)])
        x_ref = guidance_at(trajectory, t, K).x_ref_I
        printed = printed_second_derivative(p, R, nu, v_dot, k_e)
        printed_perp = printed - (x_ref @ printed) * x_ref
        fd = perpendicular_second_difference(trajectory, t, K)
        assert np.linalg.norm(printed_perp - fd) > 100 * 1e-5 * np.linalg.norm(fd)


def test_reference_points_towards_the_path():
    K = cross_track_gains(U_D / 15.0)
    still = np.zeros(6)
    on_path = reference_direction(np.array([3.0, 0.0, 0.0]), np.eye(3), still, np.zeros(3), U_D, K)
    np.testing.assert_array_equal(on_path.x_ref_I, [1.0, 0.0, 0.0])
    left_above = reference_direction(np.array([0.0, 10.0, 5.0]), np.eye(3), still, np.zeros(3), U_D, K)
    assert left_above.x_ref_I[1] < 0.0 and left_above.x_ref_I[2] < 0.0 and left_above.x_ref_I[0] > 0.0
    # (5.1): the along-path component of mu is u_d whatever the cross-track error
    mu_over_x = U_D / left_above.x_ref_I[0]
    np.testing.assert_allclose(mu_over_x * left_above.x_ref_I, [U_D, -10.0 * U_D / 15, -5.0 * U_D / 15])


def test_block_numerical_velocity_derivative_converges(trajectory):
    """Sampled at period T, the block's backward difference of v_e makes x_ref_ddot_I an O(T)
    approximation of the exact value."""
    K = cross_track_gains(U_D / 15.0)
    errors = []
    for T in (0.01, 0.005):
        block = Guidance(period=T)
        block.initialize(0.0)
        worst = 0.0
        for k in range(int(round(3.0 / T)) + 1):
            t = k * T
            p, R = trajectory(t)
            u = {"p_e": p, "q_e": rot_to_quat(R), "nu_e": np.concatenate([v_e(t)[0], omega_e(t)])}
            out = block.compute_outputs(t, u)
            if k == 0:
                np.testing.assert_array_equal(out["v_e_dot"], np.zeros(3))
            elif t > 1.0:
                exact = guidance_at(trajectory, t, K)
                worst = max(worst, np.linalg.norm(out["x_ref_ddot_I"] - exact.x_ref_ddot_I))
                np.testing.assert_allclose(out["x_ref_dot_I"], exact.x_ref_dot_I, atol=1e-12)
            block.do_step(t, T, u)
        errors.append(worst)
    assert errors[1] < 0.6 * errors[0] and errors[1] < 1e-5


def test_state_round_trip_and_bad_parameters():
    block = Guidance()
    block.initialize(0.0)
    u = {"p_e": np.array([0, 1.0, 0]), "q_e": np.array([1.0, 0, 0, 0]), "nu_e": np.array([0.5, 0, 0, 0, 0, 0])}
    block.do_step(0.0, 0.01, u)
    snap = block.get_state()
    u2 = {**u, "nu_e": np.array([0.6, 0, 0, 0, 0, 0])}
    first = block.compute_outputs(0.01, u2)
    block.do_step(0.01, 0.01, u2)
    block.set_state(snap)
    np.testing.assert_array_equal(block.compute_outputs(0.01, u2)["v_e_dot"], first["v_e_dot"])
    np.testing.assert_allclose(first["v_e_dot"], [10.0, 0, 0])
    with pytest.raises(BlockError, match="u_d"):
        Guidance(u_d=0.0)
    with pytest.raises(BlockError, match="k_e"):
        Guidance(k_e=(0.1, 0.2, 0.3))
    with pytest.raises(BlockError, match="has_prev"):
        block.set_state({"v_e_prev": np.zeros(3)})


def test_the_compiled_block_gives_the_formulas_of_5_1_to_5_8_after_a_gain_change():
    """The block on the x-axis against an independent numpy (5.1)-(5.8) with the errata fixed, its
    v_e_dot the backward difference over the two samples; u_d and k_e changed after construction."""
    rng = np.random.default_rng(5)
    block = Guidance()
    block.set_parameter("u_d", 0.7)
    block.set_parameter("k_e", (0.04, 0.09))
    K = np.diag([0.0, 0.04, 0.09])
    for _ in range(20):
        block.initialize(0.0)
        q = rng.normal(size=4)
        R = quat_to_rot(q / np.linalg.norm(q))
        p, bias = rng.normal(scale=5.0, size=(2, 3))
        nu_prev, nu = rng.normal(size=(2, 6))
        first = {"p_e": p, "q_e": q, "nu_e": nu_prev, "e_bias_p": bias}
        block.compute_outputs(0.0, first)
        block.do_step(0.0, 0.01, first)
        out = block.compute_outputs(0.01, {**first, "nu_e": nu})
        v, omega = nu[:3], nu[3:]
        v_dot = (v - nu_prev[:3]) / 0.01
        mu = np.array([0.7, 0.0, 0.0]) - K @ (p + bias)
        mu_dot, mu_ddot = -K @ R @ v, -K @ R @ (np.cross(omega, v) + v_dot)
        n = np.linalg.norm(mu)
        x = mu / n
        x_dot = mu_dot / n
        x_ddot = 2.0 * (-(mu @ mu_dot) / n**3) * mu_dot + mu_ddot / n
        P = np.eye(3) - np.outer(x, x)
        expected = {
            "x_ref_I": x,
            "x_ref_dot_I": P @ x_dot,
            "x_ref_ddot_I": P @ x_ddot,
            "omega_ref_e": R.T @ np.cross(x, x_dot),
            "alpha_ref_e": R.T @ np.cross(x, x_ddot),
            "v_e_dot": v_dot,
            "e_p": p,
            "s": p[:1],
        }
        for name, value in expected.items():
            np.testing.assert_allclose(out[name], value, rtol=1e-12, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("port, value, name", [("q_e", np.zeros(4), "q: "), ("p_e", np.zeros(2), "p_e")])
def test_bad_inputs_are_errors_naming_them(port, value, name):
    u = {"p_e": np.zeros(3), "q_e": np.array([1.0, 0, 0, 0]), "nu_e": np.zeros(6), port: value}
    with pytest.raises(ValueError, match=name):
        Guidance().compute_outputs(0.0, u)
