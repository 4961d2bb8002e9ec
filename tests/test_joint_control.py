"""Joint control (5.15): the PD, hydrostatic compensation, torque saturation (Table 6.4), rate limit."""

import numpy as np
import pytest

from cosim.errors import BlockError
from components.joint_control import RPM, JointControl, joint_torques
from components.snake_model import SnakeModel
from components.usm.dynamics import gravity_vector
from components.usm.params import UsmParams
from components.usm.so3 import axis_rotation, rot_to_quat


def random_state(seed):
    rng = np.random.default_rng(seed)
    x = np.zeros(29)
    x[0:3] = rng.normal(size=3)
    x[3:7] = rot_to_quat(
        axis_rotation(2, rng.uniform(-3, 3))
        @ axis_rotation(1, rng.uniform(-1, 1))
        @ axis_rotation(0, rng.uniform(-3, 3))
    )
    x[7:15] = rng.uniform(-1.0, 1.0, size=8)
    x[15:21] = rng.normal(size=6) * 0.3
    x[21:29] = rng.normal(size=8) * 0.5
    return x, rng.uniform(-1.0, 1.0, size=8)


def torque(block, x, theta_ref):
    return block.compute_outputs(0.0, {"x": x, "theta_ref": theta_ref})["tau"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_modes_of_table_6_4(seed):
    x, theta_ref = random_state(seed)
    theta, theta_dot = x[7:15], x[21:29]
    pd = -30.0 * (theta - theta_ref) - 50.0 * theta_dot
    g_theta = gravity_vector(UsmParams(), x[3:7], theta)[6:]
    assert np.abs(g_theta).max() > 0.5  # the compensation is not trivially zero here
    tau = {mode: torque(JointControl.for_mode(mode), x, theta_ref) for mode in (1, 2, 3, 4)}
    np.testing.assert_allclose(tau[2], pd, rtol=1e-14)
    np.testing.assert_allclose(tau[1], pd + g_theta, rtol=1e-14)
    np.testing.assert_array_equal(tau[3], np.clip(tau[1], -11.0, 11.0))
    np.testing.assert_array_equal(tau[4], np.clip(tau[2], -11.0, 11.0))
    assert np.abs(tau[2]).max() > 11.0  # saturation is active in this state


def test_hydrostatic_term_restores_a_bent_y_joint():
    """CG below CB: a y-joint bent nose-down (theta_2 > 0) feels a restoring moment -g_theta < 0."""
    x = np.zeros(29)
    x[3] = 1.0
    x[8] = 0.3
    g_theta = gravity_vector(UsmParams(), x[3:7], x[7:15])[6:]
    assert g_theta[1] > 0.0
    np.testing.assert_allclose(g_theta[0::2], 0.0, atol=1e-12)  # no moment on the z-joints
    tau = torque(JointControl.for_mode(1), x, x[7:15])  # at its reference: torque = g_theta
    np.testing.assert_allclose(tau, g_theta, rtol=1e-14)


def test_rate_limit_is_the_same_pd_within_the_limit():
    rng = np.random.default_rng(4)
    theta, theta_dot, theta_ref = rng.uniform(-0.1, 0.1, (3, 8))
    g = rng.normal(size=8)
    plain = joint_torques(theta, theta_dot, theta_ref, g, 30.0, 50.0, None, None)
    limited = joint_torques(theta, theta_dot, theta_ref, g, 30.0, 50.0, 30.0 * RPM, None)
    np.testing.assert_allclose(limited, plain, rtol=1e-13, atol=1e-13)


def test_rate_limit_bounds_the_joint_rate_of_a_large_step():
    """Unit-inertia joints (I theta_ddot = tau) under a 2 rad step with stiff gains: without the
    limit the rate overshoots 30 rpm, with it the rate stays within it and the step completes."""

    def peak_rate(limit_rate):
        block = JointControl(k_theta_P=300.0, k_theta_D=50.0, hydrostatic_compensation=False, limit_rate=limit_rate)
        x = np.zeros(29)
        x[3] = 1.0
        theta_ref = np.full(8, 2.0)
        inertia, h, peak = 0.3, 1e-4, 0.0
        for _ in range(30000):
            tau = torque(block, x, theta_ref)
            x[21:29] += h * tau / inertia
            x[7:15] += h * x[21:29]
            peak = max(peak, np.abs(x[21:29]).max())
        return peak, x[7:15]

    free_peak, _ = peak_rate(False)
    limited_peak, theta_end = peak_rate(True)
    assert free_peak > 1.5 * 30.0 * RPM
    assert limited_peak <= 30.0 * RPM * (1.0 + 1e-9)
    np.testing.assert_allclose(theta_end, 2.0, atol=1e-3)


def test_bad_parameters_are_named():
    with pytest.raises(BlockError, match="mode"):
        JointControl.for_mode(5)
    with pytest.raises(BlockError, match="k_theta_D"):
        JointControl(k_theta_D=-1.0)
    with pytest.raises(BlockError, match="limit_rate"):
        JointControl(k_theta_D=0.0, limit_rate=True)
    with pytest.raises(BlockError, match="variant"):
        JointControl(variant="giant")


def test_controller_uses_its_own_model():
    x, theta_ref = random_state(7)
    heavy = torque(JointControl(variant="heavy"), x, theta_ref)
    python = torque(JointControl(params=UsmParams.heavy()), x, theta_ref)
    standard = torque(JointControl(), x, theta_ref)
    np.testing.assert_array_equal(heavy, python)
    assert np.abs(heavy - standard).max() > 1.0


@pytest.mark.slow
def test_without_compensation_the_y_joints_stay_short_of_their_references():
    """Thesis 5.3.3 / 7: the robot at rest, y-joint references 0.2 rad, 1 kHz servo: with g_theta
    the joints settle on their references (time constant k_theta,D / k_theta,P = 1.7 s), with PD
    alone they settle short of them."""

    def settle(mode):
        plant = SnakeModel("plant")
        control = JointControl.for_mode(mode)
        plant.initialize(0.0)
        theta_ref = np.zeros(8)
        theta_ref[1::2] = 0.2
        h = 1e-3
        for k in range(15000):
            x = plant.compute_outputs(k * h, {"u": np.zeros(7), "tau": np.zeros(8)})["x"]
            tau = control.compute_outputs(k * h, {"x": x, "theta_ref": theta_ref})["tau"]
            plant.do_step(k * h, h, {"u": np.zeros(7), "tau": tau})
        return plant.compute_outputs(15.0, {"u": np.zeros(7), "tau": np.zeros(8)})["theta"]

    compensated, plain = settle(1), settle(2)
    np.testing.assert_allclose(compensated[1::2], 0.2, atol=2e-3)
    assert np.all(plain[1::2] < 0.2 - 0.02)
    assert np.all(plain[1::2] > 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_compiled_servo_equals_the_numpy_law_bit_for_bit(seed):
    """The block's one compiled call gives the bits of ``joint_torques`` with ``joint_hydrostatics``
    (the numpy reference), in every mode of Table 6.4, with and without a rate limit (0.5 rad/s here,
    so that it is active), and with both limits active in these states."""
    from components.usm.dynamics import joint_hydrostatics

    x, theta_ref = random_state(seed)
    P = UsmParams()
    for mode in (1, 2, 3, 4):
        for limit_rate in (False, True):
            block = JointControl.for_mode(mode, limit_rate=limit_rate, rate_limit=0.5)
            compensate, saturate = block.parameter("hydrostatic_compensation"), block.parameter("saturate_torque")
            g_theta = joint_hydrostatics(P, x) if compensate else np.zeros(8)
            rate_max, torque_max = 0.5 if limit_rate else None, 11.0 if saturate else None
            expected = joint_torques(x[7:15], x[21:29], theta_ref, g_theta, 30.0, 50.0, rate_max, torque_max)
            np.testing.assert_array_equal(torque(block, x, theta_ref), expected)
    unsaturated = joint_torques(x[7:15], x[21:29], theta_ref, np.zeros(8), 30.0, 50.0, None, None)
    assert np.abs(unsaturated).max() > 11.0 and np.abs(0.6 * (theta_ref - x[7:15])).max() > 0.5


def test_inputs_of_the_wrong_size_are_refused_naming_the_block():
    block = JointControl("servo")
    with pytest.raises(BlockError, match="servo.*x and theta_ref"):
        block.compute_outputs(0.0, {"x": np.zeros(28), "theta_ref": np.zeros(8)})


def test_a_pickled_servo_and_a_servo_with_a_new_model_compute_with_their_own_model():
    """The compiled call and its work arrays do not pickle (the copy makes its own), and follow a change
    of the controller's model."""
    import pickle

    x, theta_ref = random_state(5)
    block = JointControl.for_mode(1)
    copy = pickle.loads(pickle.dumps(block))
    assert copy._compiled.work is not block._compiled.work and copy._compiled == block._compiled
    np.testing.assert_array_equal(torque(copy, x, theta_ref), torque(block, x, theta_ref))
    block.set_parameter("variant", "heavy")
    np.testing.assert_array_equal(
        torque(block, x, theta_ref), torque(JointControl.for_mode(1, variant="heavy"), x, theta_ref)
    )
    assert not np.array_equal(torque(block, x, theta_ref), torque(copy, x, theta_ref))


def test_a_zero_plant_state_gives_nan_torques_not_an_exception():
    """Before the first plant outputs arrive an FMU master (libcosim) feeds zeros: q / |q| is then NaN,
    as numpy's division gives, and the master's NaN check names the block (no ZeroDivisionError)."""
    tau = torque(JointControl.for_mode(1), np.zeros(29), np.zeros(8))
    assert np.isnan(tau).all()
