"""Guidance on curved paths (components.paths): derivatives against finite
differences along a simulated trajectory, the x-axis as a special case, waypoint switching to the
sample, and bad path tables."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.errors import BlockError
from components.guidance import Guidance, cross_track_gains, path_error, path_reference_direction, reference_direction
from components.paths import Helix, PathSpecError, Waypoints, make_path
from components.usm.so3 import quat_rate, quat_to_rot
from prescribed_motion import omega_e, v_e

U_D = 0.5
K_GAIN = (0.06, 0.02)
HELIX = Helix(radius=15.0, pitch=12.0, centre=(3.0, 22.0, -6.0), axis=(0.1, -0.2, 1.0), phase_deg=-80.0)
K_S = HELIX.along_track_gain


@pytest.fixture(scope="module")
def trajectory():
    """p_e_I(t), R_I_e(t) from the prescribed twist and the helix's path parameter s(t) by the
    update law s_dot = t' p_dot + k_s e_x, integrated together; s(0) the closest point."""

    def rhs(t, z):
        q = z[3:7] / np.linalg.norm(z[3:7])
        p_dot = quat_to_rot(q) @ v_e(t)[0]
        s_dot = path_error(HELIX.point(z[7]), z[:3], p_dot, K_S).s_dot
        return np.concatenate([p_dot, quat_rate(q, omega_e(t)), [s_dot]])

    z0 = np.array([0.0, 8.0, -4.0, 0.9, 0.1, -0.2, 0.3, 0.0])
    z0[3:7] /= np.linalg.norm(z0[3:7])
    z0[7] = HELIX.closest(z0[:3]) + 2.0  # off the closest point: the along-track error is not zero
    sol = solve_ivp(rhs, (0.0, 30.0), z0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success

    def state(t):
        z = sol.sol(t)
        return z[:3], quat_to_rot(z[3:7] / np.linalg.norm(z[3:7])), float(z[7])

    return state


def helix_guidance(trajectory, t, K):
    p, R, s = trajectory(t)
    v, v_dot = v_e(t)
    bias = np.array([0.3, -0.7, 0.4])
    ref, _ = path_reference_direction(HELIX.point(s), K_S, p, R, np.r_[v, omega_e(t)], v_dot, U_D, K, bias)
    return ref


TIMES = [1.0, 7.3, 15.0, 22.2, 29.0]


def differences(x_of_t, t, h=2e-3):
    """Fourth-order central differences of the unit vector x(t): (x_dot, the part of x_ddot
    perpendicular to x(t))."""
    x = [x_of_t(t + k * h) for k in (-2, -1, 0, 1, 2)]
    x_dot = (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * h)
    x_ddot = (-x[0] + 16 * x[1] - 30 * x[2] + 16 * x[3] - x[4]) / (12 * h**2)
    return x_dot, x_ddot - (x[2] @ x_ddot) * x[2]


@pytest.mark.parametrize("k_e", [U_D / 15.0, K_GAIN])
def test_helix_guidance_derivatives_match_finite_differences(trajectory, k_e):
    """x_ref_dot_I, omega_ref_e and the perpendicular part of x_ref_ddot_I (with alpha_ref_e) against
    central differences of x_ref_I along the trajectory, the path point moving by its update law."""
    K = cross_track_gains(k_e)
    for t in TIMES:
        ref = helix_guidance(trajectory, t, K)
        x_dot_fd, x_ddot_fd = differences(lambda tau: helix_guidance(trajectory, tau, K).x_ref_I, t)
        np.testing.assert_allclose(ref.x_ref_dot_I, x_dot_fd, atol=1e-9 * np.linalg.norm(x_dot_fd))
        R_I_e = trajectory(t)[1]
        np.testing.assert_allclose(ref.omega_ref_e, R_I_e.T @ np.cross(ref.x_ref_I, x_dot_fd), atol=1e-12)
        np.testing.assert_allclose(ref.x_ref_ddot_I, x_ddot_fd, atol=1e-6 * np.linalg.norm(x_ddot_fd))
        np.testing.assert_allclose(ref.alpha_ref_e, R_I_e.T @ np.cross(ref.x_ref_I, ref.x_ref_ddot_I), atol=1e-15)


def test_the_path_frame_rates_matter(trajectory):
    """Dropping the frame's rotation (omega_p = 0, as if the helix were straight at each instant)
    misses the finite-difference derivative by far more than the tolerance: the test can fail."""
    K = cross_track_gains(U_D / 15.0)
    t = 15.0
    p, R, s = trajectory(t)
    v, v_dot = v_e(t)
    frozen = HELIX.point(s)._replace(kappa_p=np.zeros(3))
    wrong, _ = path_reference_direction(frozen, K_S, p, R, np.r_[v, omega_e(t)], v_dot, U_D, K)
    fd, _ = differences(lambda tau: helix_guidance(trajectory, tau, K).x_ref_I, t)
    assert np.linalg.norm(wrong.x_ref_dot_I - fd) > 1e-3 * np.linalg.norm(fd)


def test_the_along_track_error_decays_by_the_update_law(trajectory):
    """e_x_dot = -k_s e_x + s_dot (kappa_3 e_y - kappa_2 e_z): e_x shrinks from about 2 m (by
    exp(-10) if the second term vanished; the trajectory is far from the helix, so it does not)."""
    errors = [path_error(HELIX.point(s), p, np.zeros(3), K_S).e_p[0] for p, _, s in map(trajectory, (0.0, 10.0))]
    assert abs(errors[0]) > 1.0 and abs(errors[1]) < 0.1 * abs(errors[0])


def test_waypoint_guidance_derivatives_match_finite_differences(trajectory):
    """On a slanted segment (fixed path point, constant frame) along the same trajectory."""
    path = Waypoints([[0.0, 0.0, 0.0], [30.0, 20.0, -10.0], [60.0, 0.0, 0.0]], acceptance_radius=2.0)
    K = cross_track_gains(K_GAIN)

    def ref_at(t):
        p, R, _ = trajectory(t)
        v, v_dot = v_e(t)
        return path_reference_direction(path.segment(0), None, p, R, np.r_[v, omega_e(t)], v_dot, U_D, K)[0]

    for t in TIMES:
        ref = ref_at(t)
        x_dot_fd, x_ddot_fd = differences(lambda tau: ref_at(tau).x_ref_I, t)
        np.testing.assert_allclose(ref.x_ref_dot_I, x_dot_fd, atol=1e-9 * np.linalg.norm(x_dot_fd))
        np.testing.assert_allclose(ref.x_ref_ddot_I, x_ddot_fd, atol=1e-6 * np.linalg.norm(x_ddot_fd))


def test_an_x_axis_segment_gives_the_thesis_formula(trajectory):
    """A waypoint segment along x from the origin: frame I, e_p = p_e_I, the same reference as (5.1)-(5.8)."""
    segment = Waypoints([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]], acceptance_radius=1.0).segment(0)
    np.testing.assert_array_equal(segment.R_I_p, np.eye(3))
    K = cross_track_gains(K_GAIN)
    for t in TIMES:
        p, R, _ = trajectory(t)
        v, v_dot = v_e(t)
        nu = np.r_[v, omega_e(t)]
        general, error = path_reference_direction(segment, None, p, R, nu, v_dot, U_D, K)
        np.testing.assert_array_equal(error.e_p, p)
        for a, b in zip(general, reference_direction(p, R, nu, v_dot, U_D, K)):
            np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-16)


def drive(block, positions, T=0.01):
    """Run ``block`` over the sampled end-effector ``positions`` (moving along x at 0.5 m/s, level);
    returns the ``e_p`` and ``s`` outputs per sample."""
    block.initialize(0.0)
    out = []
    for k, p in enumerate(positions):
        u = {"p_e": p, "q_e": np.array([1.0, 0, 0, 0]), "nu_e": np.array([0.5, 0, 0, 0, 0, 0])}
        y = block.compute_outputs(k * T, u)
        out.append((y["e_p"].copy(), float(y["s"][0]), y["x_ref_I"].copy()))
        block.do_step(k * T, T, u)
    return out


@pytest.mark.parametrize("rule", ["acceptance_radius", "along_track_distance"])
def test_waypoints_switch_at_the_first_sample_that_reaches_the_segment_end(rule):
    """Moving along the first segment (3 m off it sideways), the guidance follows segment 1 from the
    first sample inside the circle of acceptance (or beyond the along-track distance), not before."""
    points = [[0.0, 10.0, -5.0], [40.0, 10.0, -5.0], [80.0, 30.0, -10.0]]
    distance = 5.0
    block = Guidance(path={"type": "waypoints", "points": points, rule: distance})
    xs = np.arange(30.0, 45.0, 0.005)  # 0.5 m/s at 10 ms
    positions = [np.array([x, 13.0, -5.0]) for x in xs]
    out = drive(block, positions)
    if rule == "acceptance_radius":
        inside = [np.linalg.norm(p - points[1]) <= distance for p in positions]
    else:
        inside = [p[0] - 0.0 >= 40.0 - distance for p in positions]
    first = inside.index(True)
    segment_1_frame = make_path({"type": "waypoints", "points": points, rule: distance}).segment(1).R_I_p
    for k, (e_p, s, _) in enumerate(out):
        if k < first:
            np.testing.assert_allclose(e_p, positions[k] - points[0], atol=1e-12)
            assert s == pytest.approx(positions[k][0])
        else:
            np.testing.assert_allclose(e_p, segment_1_frame.T @ (positions[k] - points[1]), atol=1e-12)
            assert s == pytest.approx(40.0 + e_p[0])
    assert 0 < first < len(out) - 1


def test_waypoints_skip_segments_whose_ends_are_reached_and_keep_the_last_one():
    points = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [11.0, 0.0, 0.0], [20.0, 5.0, 0.0]]
    path = Waypoints(points, acceptance_radius=2.0)
    assert path.active_segment(0, np.array([10.5, 0.0, 0.0])) == 2  # both w1 and w2 within 2 m
    assert path.active_segment(2, np.array([100.0, 0.0, 0.0])) == 2  # the last segment is never left
    assert path.active_segment(0, np.array([7.0, 0.0, 0.0])) == 0


def test_the_helix_block_starts_at_the_closest_point_and_moves_its_parameter():
    spec = {"type": "helix", "radius": 20.0, "pitch": 5.0, "centre": [0.0, 30.0, -5.0], "along_track_gain": 2.0}
    block = Guidance(path=spec)
    helix = make_path(spec)
    positions = [np.array([0.5 * 0.01 * k, 10.0, -5.0]) for k in range(200)]
    out = drive(block, positions)
    assert out[0][1] == pytest.approx(helix.closest(positions[0]), abs=1e-12)
    assert abs(out[0][0][0]) < 1e-9  # at the closest point the along-track error vanishes
    # the path parameter keeps the end-effector near its closest point as it moves along
    assert abs(out[-1][1] - helix.closest(positions[-1])) < 0.05
    snapshot = block.get_state()
    assert set(snapshot) == {"v_e_prev", "t_prev", "has_prev", "segment", "s", "has_path"}


def test_bad_path_tables_are_refused_naming_the_key():
    with pytest.raises(BlockError, match=r"path\.points"):
        Guidance(path={"type": "waypoints", "points": [[0, 0, 0]], "acceptance_radius": 1.0})
    with pytest.raises(BlockError, match="exactly one of acceptance_radius"):
        Guidance(path={"type": "waypoints", "points": [[0, 0, 0], [1, 0, 0]]})
    with pytest.raises(PathSpecError, match=r"path\.radius = -1\.0 must be positive") as info:
        make_path({"type": "helix", "radius": -1.0, "pitch": 1.0, "centre": [0, 0, "x"], "colour": 1})
    assert any("path.centre" in p for p in info.value.problems) and any("'colour'" in p for p in info.value.problems)
    with pytest.raises(PathSpecError, match="path.type"):
        make_path({"type": "spiral"})
    with pytest.raises(BlockError, match="cannot change"):
        Guidance().set_parameter("path", {"type": "line"})
