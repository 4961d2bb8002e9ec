"""EffortMeter: the exact integrals of sum |u_i|, sum |tau_j| and of the actuators' power
(sum c |u_i|^1.5, sum |tau_j theta_dot_j| / eta) for piecewise-constant inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.errors import BlockError
from cosim.library import TimeSeries
from components.effort import EffortMeter, momentum_theory_coefficient


def effort_diagram(period_u: float) -> Diagram:
    """Thrust held from a table sampled every ``period_u`` s; torques a constant -2 N m on 2 joints."""
    d = Diagram("effort")
    d.add(TimeSeries("thrust", [0.0, 0.3, 0.7], [[1.0, -2.0], [-3.0, 0.5], [0.25, 0.25]], interpolation="hold"))
    d.add(TimeSeries("torque", [0.0], [[-2.0, 2.0]], interpolation="hold"))
    d.add(EffortMeter("effort", n_thrusters=2, n_joints=2, period=None))
    d.connect("thrust.y", "effort.u")
    d.connect("torque.y", "effort.tau")
    return d


def test_integrals_of_held_inputs_are_exact_and_independent_of_the_record_interval():
    expected_thrust = 3.0 * 0.3 + 3.5 * 0.4 + 0.5 * 0.3  # |1|+|-2| over [0, .3), |-3|+|.5| to .7, then .5
    results = [
        Simulation(effort_diagram(0.1), 0.001, record=["effort.*"], record_interval=interval).run(1.0)
        for interval in (0.001, 0.1, 0.5)
    ]
    for result in results:
        assert result["effort.thrust_effort"][-1, 0] == pytest.approx(expected_thrust, rel=1e-12)
        assert result["effort.joint_effort"][-1, 0] == pytest.approx(4.0, rel=1e-12)
    fine = results[0]
    assert fine.at("effort.thrust_effort", 0.3)[0] == pytest.approx(0.9, rel=1e-12)
    assert np.all(np.diff(fine["effort.thrust_effort"][:, 0]) > 0.0)


def test_state_round_trip_and_restart_from_zero():
    meter = EffortMeter(n_thrusters=2, n_joints=1, period=None)
    meter.initialize(0.0)
    meter.set_parameter("c_thrust", 2.0)
    meter.do_step(0.0, 0.5, {"u": np.array([1.0, -1.0]), "tau": np.array([4.0]), "theta_dot": np.array([-0.7])})
    state = meter.get_state()
    expected = {"thrust_effort": 1.0, "joint_effort": 2.0, "thrust_energy": 2.0, "joint_energy": 2.0}
    assert state == expected  # 0.5 s * 2.8 W / 0.7
    other = EffortMeter(n_thrusters=2, n_joints=1, period=None)
    other.set_state(state)
    np.testing.assert_array_equal(other.compute_outputs(0.5, {})["joint_effort"], [2.0])
    np.testing.assert_array_equal(other.compute_outputs(0.5, {})["thrust_energy"], [2.0])
    meter.initialize(0.0)
    assert meter.get_state() == dict.fromkeys(expected, 0.0)


def test_bad_sizes_and_states_are_named():
    with pytest.raises(BlockError, match="n_joints must be a positive integer, got 0"):
        EffortMeter(n_joints=0)
    with pytest.raises(
        BlockError,
        match=r"state has keys \['thrust_effort'\], the block declares "
        r"\['joint_effort', 'joint_energy', 'thrust_effort', 'thrust_energy'\]",
    ):
        EffortMeter().set_state({"thrust_effort": 1.0})
    with pytest.raises(BlockError, match="eta_joint must be in"):
        EffortMeter(eta_joint=0.0)
    with pytest.raises(BlockError, match="c_thrust must be a finite number >= 0"):
        EffortMeter().set_parameter("c_thrust", -1.0)


def energy_diagram(theta_dot: TimeSeries, c_thrust: float, eta_joint: float) -> Diagram:
    """``effort_diagram``'s thrust and torques, joint rates from ``theta_dot``."""
    d = effort_diagram(0.1)
    d.blocks["effort"].set_parameter("c_thrust", c_thrust)
    d.blocks["effort"].set_parameter("eta_joint", eta_joint)
    d.add(theta_dot)
    d.connect("theta_dot.y", "effort.theta_dot")
    return d


def test_energy_of_held_signals_is_the_hand_integral():
    c, eta = 0.3, 0.8
    rates = TimeSeries("theta_dot", [0.0, 0.5], [[1.0, -3.0], [-0.5, 0.0]], interpolation="hold")
    result = Simulation(energy_diagram(rates, c, eta), 0.001, record=["effort.*"], record_interval=0.1).run(1.0)
    # |u|^1.5 summed over the thrusters, times how long each row is held (effort_diagram's table)
    by_hand_thrust = c * ((1.0 + 2.0**1.5) * 0.3 + (3.0**1.5 + 0.5**1.5) * 0.4 + 2.0 * 0.25**1.5 * 0.3)
    # tau = (-2, 2) N m: |-2 * 1| + |2 * -3| = 8 W for 0.5 s, then |-2 * -0.5| + 0 = 1 W for 0.5 s
    by_hand_joints = (8.0 * 0.5 + 1.0 * 0.5) / eta
    assert result["effort.thrust_energy"][-1, 0] == pytest.approx(by_hand_thrust, rel=1e-12)
    assert result["effort.joint_energy"][-1, 0] == pytest.approx(by_hand_joints, rel=1e-12)
    assert result.at("effort.joint_energy", 0.5)[0] == pytest.approx(4.0 / eta, rel=1e-12)
    assert result["effort.thrust_effort"][-1, 0] == pytest.approx(3.0 * 0.3 + 3.5 * 0.4 + 0.5 * 0.3, rel=1e-12)


@pytest.mark.parametrize("step", [0.01, 0.001])
def test_energy_of_a_ramp_rate_is_first_order_in_the_step(step):
    """theta_dot = (t, -t): the integral of |tau theta_dot| = 2 t + 2 t over 1 s is 2 J / eta; the
    rectangle rule on the samples at k h gives (1 - h) of it, exactly."""
    eta = 0.5
    rates = TimeSeries("theta_dot", [0.0, 1.0], [[0.0, 0.0], [1.0, -1.0]], interpolation="linear")
    result = Simulation(energy_diagram(rates, 0.0, eta), step, record=["effort.*"]).run(1.0)
    energy = result["effort.joint_energy"][-1, 0]
    assert energy == pytest.approx(2.0 / eta * (1.0 - step), rel=1e-9)
    assert energy == pytest.approx(2.0 / eta, rel=1.01 * step)
    assert result["effort.thrust_energy"][-1, 0] == 0.0


def test_momentum_theory_power_is_thrust_times_induced_velocity():
    diameter, rho, thrust = 0.08, 1025.0, 12.0
    area = math.pi * diameter**2 / 4.0
    induced_velocity = math.sqrt(thrust / (2.0 * rho * area))  # actuator disk at rest: T = 2 rho A v^2
    assert momentum_theory_coefficient(diameter, rho) * thrust**1.5 == pytest.approx(thrust * induced_velocity)
    assert momentum_theory_coefficient() == pytest.approx(1.0 / math.sqrt(2000.0 * math.pi * 0.0016))
    with pytest.raises(ValueError, match="propeller diameter and rho must be finite and > 0"):
        momentum_theory_coefficient(0.0)


@pytest.mark.parametrize("size", [0, 1, 7, 8, 9, 16, 17, 128, 129, 200, 1000, 4099])
def test_compiled_sums_have_numpys_summation_order(size):
    """abs_sum gives the bits of np.abs(a).sum() (pairwise summation: 8 running sums from 8 values,
    halves above 128), contiguous or strided, so that the compiled meter keeps the numpy form's bits."""
    from components.effort import abs_sum

    rng = np.random.default_rng(size)
    for _ in range(20):
        a = rng.normal(size=2 * size) * 10.0 ** rng.uniform(-6, 6, 2 * size)
        for values in (a[:size], a[::2]):
            assert abs_sum(values) == np.abs(values).sum()
