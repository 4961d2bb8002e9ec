"""Thruster control (5.16)-(5.22): surge PI, damped allocation, frames, longitudinal-only."""

import numpy as np
import pytest

from cosim.errors import BlockError
from components.thruster_allocation import SurgeControl, ThrustAllocation, damped_allocation, longitudinal_thrusters
from components.usm.dynamics import actuation_matrix, mass_matrix
from components.usm.kinematics import base_rotation, end_effector_pose, end_effector_twist
from components.usm.params import UsmParams
from components.usm.so3 import adjoint, adjoint_inverse, axis_rotation, rot_to_quat

P = UsmParams()
LONGITUDINAL = np.array([False, False, True, True, False, False, False])  # thrusters 3, 4 (Table C.2)


def bent_state(seed):
    rng = np.random.default_rng(seed)
    x = np.zeros(29)
    x[0:3] = [1.0, 4.0, -2.0]
    x[3:7] = rot_to_quat(axis_rotation(2, 0.4) @ axis_rotation(0, 0.3))
    x[7:15] = rng.uniform(-0.6, 0.6, size=8)
    x[15:21] = [0.45, 0.05, -0.03, 0.02, -0.04, 0.06]
    x[21:29] = rng.normal(size=8) * 0.1
    return x


GUIDANCE = {
    "x_ref_I": np.array([0.9, -0.35, 0.25]) / np.linalg.norm([0.9, -0.35, 0.25]),
    "omega_ref_e": np.array([0.0, 0.01, -0.02]),
    "alpha_ref_e": np.array([0.0, -0.003, 0.002]),
}


def allocate(block, x, **inputs):
    return block.compute_outputs(0.0, {"x": x, **GUIDANCE, **inputs})


def test_longitudinal_thrusters_of_table_c2():
    np.testing.assert_array_equal(longitudinal_thrusters(P), LONGITUDINAL)


@pytest.mark.parametrize("combination", [1, 2, 3, 4])
@pytest.mark.parametrize("thrusters", ["all", "longitudinal"])
def test_u_satisfies_the_normal_equations_of_5_17(combination, thrusters):
    block = ThrustAllocation.for_combination(combination, thrusters=thrusters)
    x = bent_state(combination)
    out = allocate(block, x)
    reference = block.parameter("forces_wrt")
    B_nu = actuation_matrix(P, x[7:15], reference)[:6]
    if thrusters == "longitudinal":
        B_nu = B_nu * LONGITUDINAL
        np.testing.assert_array_equal(out["u"][~LONGITUDINAL], 0.0)  # transverse thrusters at zero
        assert np.abs(out["u"][LONGITUDINAL]).min() > 0.0
    lam = block.parameter("lam")
    lhs = (B_nu.T @ B_nu + lam**2 * np.eye(7)) @ out["u"]
    np.testing.assert_allclose(lhs, B_nu.T @ out["tau_c"], atol=1e-10 * np.abs(B_nu.T @ out["tau_c"]).max())
    # and u is the minimiser: any perturbation raises the cost of (5.17)
    cost = lambda u: lam**2 * u @ u + np.sum((B_nu @ u - out["tau_c"]) ** 2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        du = rng.normal(size=7) * 1e-3 * (LONGITUDINAL if thrusters == "longitudinal" else 1.0)
        assert cost(out["u"] + du) >= cost(out["u"])


def test_vanishing_damping_with_full_rank_reproduces_tau_c():
    x = bent_state(5)
    for reference in ("end", "base"):
        B_nu = actuation_matrix(P, x[7:15], reference)[:6]
        assert np.linalg.matrix_rank(B_nu) == 6
        tau_c = np.array([3.0, -2.0, 1.5, 0.4, -1.2, 0.8])
        for lam, tol in ((1e-4, 1e-5), (1e-6, 1e-9)):
            u = damped_allocation(B_nu, tau_c, lam)
            np.testing.assert_allclose(B_nu @ u, tau_c, atol=tol * np.abs(tau_c).max())
        # the limit is the minimum-norm exact solution
        np.testing.assert_allclose(damped_allocation(B_nu, tau_c, 1e-7), np.linalg.pinv(B_nu) @ tau_c, rtol=1e-8)


def test_frame_changes_between_the_combinations():
    """Same velocity, forces w.r.t. the base instead of the end-effector: a_c is the same vector,
    rotated by R_1_e = R_I_1' R_I_e (combinations 1 -> 3 and 2 -> 4)."""
    x = bent_state(8)
    R_1_e = base_rotation(x[3:7]).T @ end_effector_pose(P, x[0:3], x[3:7], x[7:15])[0]
    rotate = np.kron(np.eye(2), R_1_e)
    a = {k: allocate(ThrustAllocation.for_combination(k), x)["a_c"] for k in (1, 2, 3, 4)}
    np.testing.assert_allclose(a[3], rotate @ a[1], atol=1e-15)
    np.testing.assert_allclose(a[4], rotate @ a[2], atol=1e-15)
    # the angular part is the end-effector's in every combination; the linear part follows the velocity
    np.testing.assert_allclose(a[1][3:], a[2][3:], atol=1e-15)
    v_1, v_e = x[15:18], end_effector_twist(P, x[7:15], x[15:29])[:3]
    np.testing.assert_allclose(a[4][:3], -np.array([0.2, 0.1, 0.1]) * (v_1 - [0.5, 0, 0]), atol=1e-15)
    np.testing.assert_allclose(a[1][:3], -np.array([0.2, 0.1, 0.1]) * (v_e - [0.5, 0, 0]), atol=1e-15)
    assert a[1][3] == 0.0  # diag(0, 1, 1) of (5.21): no roll acceleration is asked


def test_no_error_asks_for_no_thrust():
    x = np.zeros(29)
    x[3] = 1.0
    x[15] = 0.5  # straight, level, on course at u_d
    for k in (1, 2, 3, 4):
        out = ThrustAllocation.for_combination(k).compute_outputs(
            0.0, {"x": x, "x_ref_I": np.array([1.0, 0, 0]), "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)}
        )
        np.testing.assert_allclose(out["u"], 0.0, atol=1e-15)


def test_turning_right_pushes_the_left_longitudinal_thruster_harder():
    """Straight robot, reference to the right (-y): with longitudinal thrusters only, the left one
    (thruster 4, at y = +0.1) pushes more than the right one (thruster 3)."""
    x = np.zeros(29)
    x[3] = 1.0
    x[15] = 0.5
    out = ThrustAllocation.for_combination(1, thrusters="longitudinal").compute_outputs(
        0.0,
        {
            "x": x,
            "x_ref_I": np.array([0.95, -np.sqrt(1 - 0.95**2), 0]),
            "omega_ref_e": np.zeros(3),
            "alpha_ref_e": np.zeros(3),
        },
    )
    assert out["a_c"][5] < 0.0 and out["u"][3] > out["u"][2]


@pytest.mark.parametrize("velocity_of", ["end", "base"])
def test_surge_pi_on_the_longitudinal_thrusters(velocity_of):
    block = SurgeControl(velocity_of=velocity_of)
    block.initialize(0.0)
    x = bent_state(2)
    surge = x[15] if velocity_of == "base" else end_effector_twist(P, x[7:15], x[15:29])[0]
    out = block.compute_outputs(0.0, {"x": x})
    assert out["surge"][0] == pytest.approx(surge, rel=1e-14)
    np.testing.assert_allclose(out["u"][LONGITUDINAL], -100.0 * (surge - 0.5), rtol=1e-14)
    np.testing.assert_array_equal(out["u"][~LONGITUDINAL], 0.0)
    for k in range(10):
        block.do_step(0.01 * k, 0.01, {"x": x})
    snap = block.get_state()
    assert snap["integral"] == pytest.approx(0.1 * (surge - 0.5), rel=1e-12)
    np.testing.assert_allclose(
        block.compute_outputs(0.1, {"x": x})["u"][LONGITUDINAL],
        -100.0 * (surge - 0.5) - 5.0 * snap["integral"],
        rtol=1e-13,
    )
    block.do_step(0.1, 0.01, {"x": x})
    block.set_state(snap)
    assert block.get_state() == snap


def test_allocation_integral_enters_the_surge_acceleration_only():
    block = ThrustAllocation.for_combination(4)
    block.initialize(0.0)
    x = bent_state(3)
    before = allocate(block, x)["a_c"]
    block.set_state({"integral": 2.0})
    after = allocate(block, x)["a_c"]
    np.testing.assert_allclose(after - before, [-0.02, 0, 0, 0, 0, 0], atol=1e-15)


def test_bad_parameters_are_named():
    with pytest.raises(BlockError, match="combination"):
        ThrustAllocation.for_combination(0)
    with pytest.raises(BlockError, match="forces_wrt"):
        ThrustAllocation(forces_wrt="tail")
    with pytest.raises(BlockError, match="thrusters"):
        ThrustAllocation(thrusters="some")
    with pytest.raises(BlockError, match="velocity_of"):
        SurgeControl(velocity_of="middle")
    with pytest.raises(BlockError, match="K_lin_P"):
        ThrustAllocation(K_lin_P=(0.2, 0.1))
    with pytest.raises(BlockError, match="longitudinal"):
        SurgeControl(params=UsmParams(thruster_directions=((0, 0, 1),) * 7))
    with pytest.raises(BlockError, match="integral"):
        SurgeControl().set_state({})


# ----- frames, signs and physics of the allocation (review of thesis 5.4.2) -------------------------
AT_REST_STRAIGHT = np.concatenate([np.zeros(3), [1.0, 0, 0, 0], np.zeros(22)])


def pose_of_end_effector_in_base(theta):
    """(R_1_e, p_e_1) [m] of the end-effector frame seen from the base frame."""
    return end_effector_pose(P, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), theta)


def test_end_effector_matrices_are_the_base_ones_moved_by_the_twist_transform():
    """M_11 and B_nu w.r.t. e (4.31) are those w.r.t. the base for the generalized velocity nu_e
    in frame e: with the joints still, nu_1 = Ad(H_1_e) nu_e (4.4), so M_11^e = Ad' M_11^1 Ad and
    B_nu^e = Ad' B_nu^1 (the thrust wrench moved from the base origin to e, in frame e)."""
    theta = bent_state(11)[7:15]
    Ad = adjoint(*pose_of_end_effector_in_base(theta))
    M_base, M_end = mass_matrix(P, theta, "base")[:6, :6], mass_matrix(P, theta, "end")[:6, :6]
    np.testing.assert_allclose(M_end, Ad.T @ M_base @ Ad, atol=1e-12 * np.abs(M_end).max())
    B_base, B_end = actuation_matrix(P, theta, "base")[:6], actuation_matrix(P, theta, "end")[:6]
    np.testing.assert_allclose(B_end, Ad.T @ B_base, atol=1e-14)


def thrust_wrench_on_straight_robot_at_end_effector(u):
    """The total thrust wrench [N, N m] about e, frame e (= every link frame), from Table C.2 alone:
    straight robot, link i starts at x = sum of the lengths before it, e at the total length."""
    starts = np.concatenate([[0.0], np.cumsum(P.link_lengths)])
    force, moment = np.zeros(3), np.zeros(3)
    for u_k, link, direction, position in zip(u, P.thruster_links, P.thruster_directions, P.thruster_positions):
        f = u_k * np.asarray(direction)
        lever = np.asarray(position) + [starts[link - 1] - starts[-1], 0.0, 0.0]
        force += f
        moment += np.cross(lever, f)
    return np.concatenate([force, moment])


def locked_joint_acceleration_of_end_effector(u):
    """nu_e_dot [m/s^2, rad/s^2] of the straight robot at rest with its joints held (as the 1 kHz
    servo nearly does), from the base-frame dynamics only: nu_1_dot = M_11^-1 B_nu u (4.14b with
    zeta = 0, level so g = 0), then nu_e_dot = Ad^-1(H_1_e) nu_1_dot."""
    theta = np.zeros(8)
    nu_1_dot = np.linalg.solve(mass_matrix(P, theta, "base")[:6, :6], actuation_matrix(P, theta, "base")[:6] @ u)
    return adjoint_inverse(*pose_of_end_effector_in_base(theta)) @ nu_1_dot


@pytest.mark.parametrize(
    "axis, swing, name", [(2, (4, -1.0), "heave up, nose up"), (5, (1, 1.0), "yaw left, nose left")]
)
def test_a_wrench_asked_about_the_end_effector_is_made_there(axis, swing, name):
    """Straight robot at rest, all thrusters, forces w.r.t. e: asking +10 along z_e (heave up) or
    about z_e (yaw left) gives thrusts whose wrench about e, summed from Table C.2, is that wrench;
    the held-joint robot then moves e that way: a force at the nose lifts it and pitches the nose up
    (about -y_e, the body turning about its centre of mass); a moment turns it left and swings the
    nose left (+y_e)."""
    tau_c = np.zeros(6)
    tau_c[axis] = 10.0
    u = damped_allocation(actuation_matrix(P, np.zeros(8), "end")[:6], tau_c, 0.02)
    np.testing.assert_allclose(thrust_wrench_on_straight_robot_at_end_effector(u), tau_c, atol=0.01)
    nu_e_dot = locked_joint_acceleration_of_end_effector(u)
    swing_axis, swing_sign = swing
    assert nu_e_dot[axis] > 0.0 and swing_sign * nu_e_dot[swing_axis] > 0.0, name
    untouched = np.delete(nu_e_dot, [axis, swing_axis])
    assert np.abs(untouched).max() < 0.05 * nu_e_dot[axis], name


def test_longitudinal_thrusters_make_a_yaw_moment_by_differential_thrust():
    """Longitudinal only: +5 N m about z_e needs thruster 3 (at y = -0.1 m) forward and 4 (y = +0.1)
    backward by the same force: 0.1 (u_3 - u_4) = 5, so 25 N each (less the damping of lambda)."""
    B_lon = actuation_matrix(P, np.zeros(8), "end")[:6] * LONGITUDINAL
    u = damped_allocation(B_lon, np.array([0.0, 0, 0, 0, 0, 5.0]), 0.02)
    assert u[2] == pytest.approx(-u[3], abs=1e-12)
    shrink = 0.02 / (0.02 + 0.02**2)  # sigma^2 / (sigma^2 + lambda^2), sigma^2 = 0.1^2 + 0.1^2 [m^2]
    assert u[2] == pytest.approx(25.0 * shrink, rel=1e-9)
    np.testing.assert_allclose(
        thrust_wrench_on_straight_robot_at_end_effector(u), [0, 0, 0, 0, 0, 5.0 * shrink], atol=1e-12
    )


@pytest.mark.parametrize("velocity_of", ["end", "base"])
def test_velocity_feedback_opposes_the_velocity_error(velocity_of):
    """(5.20) on a straight robot (base and e frames coincide): slower than u_d asks forward, a
    sway to the left asks right, a heave up asks down, by K_lin,P times the error."""
    x = AT_REST_STRAIGHT.copy()
    x[15:18] = [0.3, 0.2, 0.1]  # with theta_dot = 0 and no rotation, v_e = v_1
    block = ThrustAllocation(velocity_of=velocity_of)
    a_c = block.compute_outputs(
        0.0, {"x": x, "x_ref_I": np.array([1.0, 0, 0]), "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)}
    )["a_c"]
    np.testing.assert_allclose(a_c, [0.2 * 0.2, -0.1 * 0.2, -0.1 * 0.1, 0, 0, 0], atol=1e-15)


def test_angular_feedback_turns_towards_the_reference_and_damps_the_end_effector_rate():
    """(5.21) in frame e: a reference up and to the right asks nose up (about -y_e) and nose right
    (about -z_e); a yaw rate to the left on course asks k_ang,D times it to the right."""
    block = ThrustAllocation()
    up_right = np.array([0.9, -0.3, 0.2]) / np.linalg.norm([0.9, -0.3, 0.2])
    a_c = allocate(block, AT_REST_STRAIGHT, x_ref_I=up_right, omega_ref_e=np.zeros(3), alpha_ref_e=np.zeros(3))["a_c"]
    assert a_c[4] < 0.0 and a_c[5] < 0.0 and a_c[4] > a_c[5]
    turning_left = AT_REST_STRAIGHT.copy()
    turning_left[20] = 0.05  # base yaw rate, straight robot: omega_e = omega_1
    a_c = allocate(
        block, turning_left, x_ref_I=np.array([1.0, 0, 0]), omega_ref_e=np.zeros(3), alpha_ref_e=np.zeros(3)
    )["a_c"]
    np.testing.assert_allclose(a_c[3:], [0.0, 0.0, -1.0 * 0.05], atol=1e-15)


@pytest.mark.parametrize("combination", [1, 2, 3, 4])
def test_turning_the_whole_scene_changes_nothing(combination):
    """a_c, tau_c and u are in body frames: rotating the robot and the reference direction together
    about any inertial axis (and moving it) leaves them unchanged; an inertial vector used in a body
    frame without rotation would break this."""
    x = bent_state(4)
    R_turn = axis_rotation(0, 0.7) @ axis_rotation(2, -1.1)
    turned = x.copy()
    turned[0:3] = R_turn @ x[0:3] + [3.0, -1.0, 2.0]
    turned[3:7] = rot_to_quat(R_turn @ base_rotation(x[3:7]))
    block = ThrustAllocation.for_combination(combination)
    before = allocate(block, x)
    after = allocate(block, turned, x_ref_I=R_turn @ GUIDANCE["x_ref_I"])
    for key in ("a_c", "tau_c", "u"):
        np.testing.assert_allclose(after[key], before[key], atol=1e-12 * max(1.0, np.abs(before[key]).max()))


def test_transporting_a_c_with_the_lever_arm_would_make_the_reference_choice_immaterial():
    """Why a_c is rotated, not transported with Ad, between the base and e (module docstring): with
    the full twist transform a_c^e = Ad^-1(H_1_e) a_c^1, tau_c^e = Ad' tau_c^1 and B^e = Ad' B^1, so
    with all thrusters (rank 6) the allocation w.r.t. e equals that w.r.t. the base up to the
    damping (combination 2 = 4, 3 = 1): Table 6.5's second column would mean nothing. The rotation
    keeps the thesis's meaning: a_c is the acceleration asked of the reference body itself."""
    theta = bent_state(6)[7:15]
    R_1_e, p_e_1 = pose_of_end_effector_in_base(theta)
    a_c_base = np.array([0.05, -0.02, 0.03, 0.0, -0.04, 0.06])
    u = {}
    for reference, a_c in (("base", a_c_base), ("end", adjoint_inverse(R_1_e, p_e_1) @ a_c_base)):
        tau_c = mass_matrix(P, theta, reference)[:6, :6] @ a_c
        u[reference] = damped_allocation(actuation_matrix(P, theta, reference)[:6], tau_c, 0.02)
    np.testing.assert_allclose(u["end"], u["base"], rtol=1e-2)
    # the rotation alone does not: the lever arm p_e_1 x alpha is missing from the linear part
    rotated = np.concatenate([R_1_e.T @ a_c_base[:3], R_1_e.T @ a_c_base[3:]])
    tau_rotated = mass_matrix(P, theta, "end")[:6, :6] @ rotated
    u_rotated = damped_allocation(actuation_matrix(P, theta, "end")[:6], tau_rotated, 0.02)
    assert np.abs(u_rotated - u["base"]).max() > 0.5 * np.abs(u["base"]).max()


def c_shaped_robot_right_of_its_reference():
    """The shape of 6.5-comb-1-longitudinal after about 20 s: z-joints near the uniform shape's
    45 degree limit (head turned right, 172 degrees of bend), at rest; reference 25 degrees to the
    right of the end-effector, level."""
    x = AT_REST_STRAIGHT.copy()
    x[[7, 9, 11, 13]] = -0.75
    R_I_e = end_effector_pose(P, x[0:3], x[3:7], x[7:15])[0]
    return x, R_I_e @ np.array([np.cos(0.44), -np.sin(0.44), 0.0])


def test_c_shape_the_wound_up_surge_integral_reverses_the_differential_thrust():
    """Why combination 1 over the longitudinal thrusters turns away (docs/controllers.md): in the
    C-shape the thrusters of link 5 point across frame e, the surge force along x_e that (5.20) asks
    cannot be made, and the least-squares fit of the 6-vector tau_c makes the moment that would
    keep the body from rotating under that missing force: a couple that turns it away. Without
    the integral the left thruster (4) pushes harder (turn right, towards the reference); once
    int (u - u_d) = -2 m (4 s at 0.5 m/s short) the right one (3) does."""
    x, x_ref_I = c_shaped_robot_right_of_its_reference()
    block = ThrustAllocation.for_combination(1, thrusters="longitudinal")
    inputs = {"x": x, "x_ref_I": x_ref_I, "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)}
    B_lon_e = actuation_matrix(P, x[7:15], "end")[:6] * LONGITUDINAL
    assert np.abs(B_lon_e[0, LONGITUDINAL]).max() < 0.1  # the thrusters push across x_e
    block.set_state({"integral": 0.0})
    fresh = block.compute_outputs(0.0, inputs)
    assert fresh["a_c"][5] < 0.0 and fresh["u"][3] > fresh["u"][2]
    block.set_state({"integral": -2.0})
    wound_up = block.compute_outputs(0.0, inputs)
    np.testing.assert_allclose(wound_up["a_c"][3:], fresh["a_c"][3:], atol=1e-15)  # same turn asked
    assert wound_up["u"][2] > wound_up["u"][3]


def test_frame_change_none_stacks_a_c_as_computed_and_is_validated():
    """The thesis's literal reading: with forces w.r.t. the end-effector and the base's velocity
    controlled, a_c,lin stays in the base frame (not rotated into e); equal to the rotated one when
    the two frames are parallel, different once the body bends in pitch."""
    from components.thruster_allocation import ThrustAllocation
    from cosim.errors import BlockError

    x = np.zeros(29)
    x[3] = 1.0
    x[7:15] = [0.0, -0.3, 0.0, -0.3, 0.0, -0.3, 0.0, -0.3]  # bent in pitch: frames 1 and e differ
    x[15:21] = [0.3, 0.0, 0.05, 0.0, 0.0, 0.0]
    inputs = {"x": x, "x_ref_I": np.array([1.0, 0.0, 0.2]), "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)}
    rotated = ThrustAllocation.for_combination(2)
    literal = ThrustAllocation.for_combination(2, frame_change="none")
    for block in (rotated, literal):
        block.initialize(0.0)
    a_rot, a_lit = rotated.compute_outputs(0.0, inputs)["a_c"], literal.compute_outputs(0.0, inputs)["a_c"]
    np.testing.assert_allclose(a_lit[:3], -np.array([0.2, 0.1, 0.1]) * (x[15:18] - [0.5, 0.0, 0.0]), atol=1e-15)
    np.testing.assert_allclose(a_lit[3:], a_rot[3:], atol=1e-15)
    assert np.linalg.norm(a_lit[:3] - a_rot[:3]) > 1e-3
    x[7:15] = 0.0  # straight: the frames coincide and the two readings agree
    np.testing.assert_allclose(
        literal.compute_outputs(0.0, inputs)["a_c"], rotated.compute_outputs(0.0, inputs)["a_c"], atol=1e-15
    )
    with pytest.raises(BlockError, match="frame_change"):
        ThrustAllocation(frame_change="transport")


# ----- about the centre of mass, and the longitudinal + vertical set (thesis 8.1) --------------------
VERTICAL_SET = np.array([True, False, True, True, True, False, True])  # thrusters 1, 3, 4, 5, 7 (Table C.2)


@pytest.mark.parametrize("point", ["cm", "cm-straight"])
@pytest.mark.parametrize("combination", [1, 2])
def test_about_the_centre_of_mass_a_c_is_the_bases_and_u_solves_5_17_with_the_matrices_there(point, combination):
    """for_combination(k, forces_wrt=point) keeps k's velocity; a_c is the same vector as with the
    forces w.r.t. the base (frame c has the base's orientation); tau_c and u use M_11, B_nu about
    the point (components/usm/centre_of_mass.py)."""
    from components.usm.centre_of_mass import locked_matrices_about

    x = bent_state(20 + combination)
    block = ThrustAllocation.for_combination(combination, forces_wrt=point)
    assert block.parameter("velocity_of") == ThrustAllocation.for_combination(combination).parameter("velocity_of")
    out = allocate(block, x)
    base = allocate(ThrustAllocation(velocity_of=block.parameter("velocity_of"), forces_wrt="base"), x)
    np.testing.assert_array_equal(out["a_c"], base["a_c"])
    M_c, B_c = locked_matrices_about(P, x[7:15], point)
    np.testing.assert_allclose(out["tau_c"], M_c @ out["a_c"], atol=1e-13)
    lhs = (B_c.T @ B_c + 0.02**2 * np.eye(7)) @ out["u"]
    np.testing.assert_allclose(lhs, B_c.T @ out["tau_c"], atol=1e-10 * np.abs(B_c.T @ out["tau_c"]).max())
    assert np.abs(out["u"] - base["u"]).max() > 0.1 * np.abs(base["u"]).max()  # the point matters


def test_the_longitudinal_and_vertical_set_leaves_the_horizontal_transverse_thrusters_off():
    """Table C.2: thrusters 2 and 6 push along their link's y axis; the set keeps 3, 4 (x) and
    1, 5, 7 (z), and u solves (5.17) with B T of that set."""
    block = ThrustAllocation.for_combination(3, thrusters="longitudinal+vertical")
    np.testing.assert_array_equal(block.mask, VERTICAL_SET)
    x = bent_state(30)
    out = allocate(block, x)
    np.testing.assert_array_equal(out["u"][~VERTICAL_SET], 0.0)
    assert np.abs(out["u"][VERTICAL_SET]).min() > 0.0
    B_T = actuation_matrix(P, x[7:15], "base")[:6] * VERTICAL_SET
    lhs = (B_T.T @ B_T + 0.02**2 * np.eye(7)) @ out["u"]
    np.testing.assert_allclose(lhs, B_T.T @ out["tau_c"], atol=1e-10 * np.abs(B_T.T @ out["tau_c"]).max())


def test_a_depth_error_is_corrected_by_the_vertical_thrusters():
    """Straight, level, at u_d, the reference 10 degrees up: with the longitudinal + vertical set
    the vertical thrusters make the pitch-up moment that the longitudinal ones alone cannot."""
    x = AT_REST_STRAIGHT.copy()
    x[15] = 0.5
    reference_up = np.array([np.cos(0.17), 0.0, np.sin(0.17)])
    up = {"x": x, "x_ref_I": reference_up, "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)}
    out = ThrustAllocation.for_combination(1, thrusters="longitudinal+vertical").compute_outputs(0.0, up)
    assert out["a_c"][4] < 0.0  # nose up is about -y
    wrench = thrust_wrench_on_straight_robot_at_end_effector(out["u"])
    assert wrench[4] < 0.0 and np.abs(out["u"][[0, 4, 6]]).max() > 0.1
    longitudinal_only = ThrustAllocation.for_combination(1, thrusters="longitudinal").compute_outputs(0.0, up)
    assert np.abs(thrust_wrench_on_straight_robot_at_end_effector(longitudinal_only["u"])[4]) < 0.01 * abs(wrench[4])


def test_bad_reference_and_thruster_set_name_the_choices():
    with pytest.raises(BlockError, match="forces_wrt must be one of end, base, cm, cm-straight"):
        ThrustAllocation.for_combination(1, forces_wrt="middle")
    with pytest.raises(BlockError, match="longitudinal\\+vertical"):
        ThrustAllocation(thrusters="vertical")


def test_surge_pi_gains_changed_after_construction_are_used():
    block = SurgeControl()
    block.initialize(0.0)
    block.set_parameter("k_u_P", 40.0)
    block.set_parameter("u_d", 0.3)
    x = bent_state(2)
    surge = end_effector_twist(P, x[7:15], x[15:29])[0]
    np.testing.assert_allclose(block.compute_outputs(0.0, {"x": x})["u"][LONGITUDINAL], -40.0 * (surge - 0.3))
    block.set_parameter("velocity_of", "base")
    assert block.compute_outputs(0.0, {"x": x})["surge"][0] == x[15]


def test_a_plant_state_of_another_size_is_an_error_naming_x():
    with pytest.raises(ValueError, match="x: the plant state"):
        SurgeControl().compute_outputs(0.0, {"x": np.zeros(27)})


# ----- the compiled call against the numpy formulas ------------------------------------------------------
def numpy_allocation(block, x, inputs):
    """(u, tau_c, a_c) of (5.18)-(5.21) in numpy, independently of ``allocation_kernel``: the model's public
    functions (M and B w.r.t. e from the congruence sum over J_end,i, 4.31), a_c's rotations as the module
    docstring states them, and np.linalg.solve of (5.18)."""
    from components.direction_control import base_angles
    from components.usm.centre_of_mass import locked_matrices_about

    p = block.parameter
    p_1, q, theta, zeta = x[0:3], x[3:7], x[7:15], x[15:29]
    R_I_1 = base_rotation(q)
    R_I_e = end_effector_pose(P, p_1, q, theta)[0]
    R_1_e = R_I_1.T @ R_I_e
    nu_e = end_effector_twist(P, theta, zeta)
    v = zeta[:3] if p("velocity_of") == "base" else nu_e[:3]
    a_lin = -p("K_lin_P") * (v - np.array([p("u_d"), 0.0, 0.0]))
    a_lin[0] -= p("k_u_I") * block.integral
    pitch_yaw, _ = base_angles(
        R_I_e, nu_e[3:], inputs["x_ref_I"], inputs["omega_ref_e"], inputs["alpha_ref_e"], p("k_ang_P"), p("k_ang_D")
    )
    a_ang_e = np.concatenate([[0.0], pitch_yaw])
    reference = p("forces_wrt")
    if p("frame_change") == "none":
        a_c = np.concatenate([a_lin, a_ang_e])
    elif reference == "end":
        a_c = np.concatenate([a_lin if p("velocity_of") == "end" else R_1_e.T @ a_lin, a_ang_e])
    else:
        a_c = np.concatenate([a_lin if p("velocity_of") == "base" else R_1_e @ a_lin, R_1_e @ a_ang_e])
    if reference in ("end", "base"):
        M_11, B_nu = mass_matrix(P, theta, reference)[:6, :6], actuation_matrix(P, theta, reference)[:6]
    else:
        M_11, B_nu = locked_matrices_about(P, theta, reference)
    tau_c = M_11 @ a_c
    B_T = B_nu * block.mask
    condition = np.linalg.cond(B_T @ B_T.T + p("lam") ** 2 * np.eye(6))
    return damped_allocation(B_T, tau_c, p("lam")), tau_c, a_c, condition


EPS = np.finfo(float).eps


def random_allocation_state(rng):
    """A random plant state (any unit quaternion, joints within +-0.8 rad, velocities of a run), guidance
    outputs (a unit x_ref_I) and surge integral [m]."""
    x = np.zeros(29)
    x[0:3] = rng.normal(size=3) * 5.0
    x[3:7] = rng.normal(size=4)
    x[3:7] /= np.linalg.norm(x[3:7])
    x[7:15] = rng.uniform(-0.8, 0.8, size=8)
    x[15:21] = rng.normal(size=6) * [0.3, 0.1, 0.1, 0.05, 0.1, 0.1] + [0.4, 0, 0, 0, 0, 0]
    x[21:29] = rng.normal(size=8) * 0.2
    x_ref = rng.normal(size=3)
    inputs = {
        "x_ref_I": x_ref / np.linalg.norm(x_ref),
        "omega_ref_e": rng.normal(size=3) * 0.05,
        "alpha_ref_e": rng.normal(size=3) * 0.01,
    }
    return x, inputs, rng.normal() * 2.0


@pytest.mark.parametrize("forces_wrt", [None, "cm", "cm-straight"])
@pytest.mark.parametrize("frame_change", ["rotate", "none"])
@pytest.mark.parametrize("thrusters", ["all", "longitudinal", "longitudinal+vertical"])
@pytest.mark.parametrize("combination", [1, 2, 3, 4])
def test_the_compiled_allocation_is_the_numpy_formula(combination, thrusters, frame_change, forces_wrt):
    """allocation_kernel (one compiled call, Cholesky, M and B moved by Ad) against ``numpy_allocation`` on
    random states: tau_c and a_c agree to 1e-13 of their largest entry, u to 10 eps cond(G) of it, G = B T
    (B T)' + lambda^2 I the matrix of (5.18) (the order of the operations and the solver differ, not the
    formulas; cond(G) is 1e4-1e5 with the longitudinal set's two thrusters, where 1e-12 would be too tight,
    and the differences seen are under 3 eps cond(G))."""
    block = ThrustAllocation.for_combination(
        combination, thrusters=thrusters, frame_change=frame_change, forces_wrt=forces_wrt
    )
    rng = np.random.default_rng(combination * 100 + len(thrusters) + len(frame_change))
    for _ in range(10):
        x, inputs, integral = random_allocation_state(rng)
        block.set_state({"integral": integral})
        out = block.compute_outputs(0.0, {"x": x, **inputs})
        *expected, condition = numpy_allocation(block, x, inputs)
        for name, value, tolerance in zip(("u", "tau_c", "a_c"), expected, (10 * EPS * condition, 1e-13, 1e-13)):
            np.testing.assert_allclose(out[name], value, rtol=0, atol=tolerance * np.abs(value).max(), err_msg=name)
        np.testing.assert_array_equal(out["u"][~block.mask], 0.0)


def test_the_allocation_names_a_non_finite_state_and_inputs_of_the_wrong_size():
    """The compiled call does not index past its arrays: the block checks the sizes, the kernel the values."""
    block = ThrustAllocation.for_combination(2)
    x = bent_state(3)
    x[20] = np.nan
    with pytest.raises(ValueError, match="x: the plant state contains non-finite values"):
        allocate(block, x)
    with pytest.raises(BlockError, match="thrust_allocation.*alpha_ref_e must have 29, 3, 3 and 3 values"):
        allocate(block, bent_state(3), omega_ref_e=np.zeros(2))
    with pytest.raises(BlockError, match="got shapes \\(27,\\)"):
        allocate(block, np.zeros(27))
