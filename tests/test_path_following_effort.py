"""EffortMeter: the exact integral of sum |u_i| and sum |tau_j| for piecewise-constant inputs."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.errors import BlockError
from cosim.library import TimeSeries
from components.effort import EffortMeter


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
    meter.do_step(0.0, 0.5, {"u": np.array([1.0, -1.0]), "tau": np.array([4.0])})
    state = meter.get_state()
    assert state == {"thrust_effort": 1.0, "joint_effort": 2.0}
    other = EffortMeter(n_thrusters=2, n_joints=1, period=None)
    other.set_state(state)
    np.testing.assert_array_equal(other.compute_outputs(0.5, {})["joint_effort"], [2.0])
    meter.initialize(0.0)
    assert meter.get_state() == {"thrust_effort": 0.0, "joint_effort": 0.0}


def test_bad_sizes_and_states_are_named():
    with pytest.raises(BlockError, match="n_joints must be a positive integer, got 0"):
        EffortMeter(n_joints=0)
    with pytest.raises(
        BlockError, match=r"state has keys \['thrust_effort'\], the block declares \['joint_effort', 'thrust_effort'\]"
    ):
        EffortMeter().set_state({"thrust_effort": 1.0})
