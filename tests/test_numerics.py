"""Numerical failures and end points: a NaN is blamed on the block that made it, the partial result
reaches the last completed step, an end time off the recording grid is recorded exactly."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Block, Diagram, Simulation, SimulationError
from cosim.library import Constant, Gain, Integrator
from cosim.testing import assert_results_equal


class BadAfter(Block):
    """``y = u`` (feedthrough) until ``t_bad``, then NaN: a producer of a non-finite value."""

    def __init__(self, name, t_bad):
        super().__init__(name)
        self.t_bad = t_bad
        self.add_input("u")
        self.add_output("y")

    def compute_outputs(self, t, u):
        return {"y": np.array([np.nan]) if t >= self.t_bad - 1e-12 else u["u"].copy()}


class BlowingState(Block):
    """A stateful block whose state becomes Inf at ``t_bad``; its output has no feedthrough."""

    def __init__(self, name, t_bad):
        super().__init__(name)
        self.t_bad, self.x = t_bad, 1.0
        self.add_input("u", default=0.0)
        self.add_output("y", depends_on=())

    def initialize(self, t0):
        self.x = 1.0

    def compute_outputs(self, t, u):
        return {"y": np.array([self.x])}

    def do_step(self, t, h, u):
        self.x = np.inf if t + h >= self.t_bad - 1e-12 else self.x + h * float(u["u"][0])

    def get_state(self):
        return {"x": self.x}

    def set_state(self, state):
        self.x = state["x"]


class Refuses(Block):
    """``y = 0``; raises on a non-finite input ``u``, as the USM's direction block does on a NaN
    quaternion."""

    def __init__(self, name):
        super().__init__(name)
        self.add_input("u")
        self.add_output("y")

    def compute_outputs(self, t, u):
        if not np.isfinite(u["u"]).all():
            raise ValueError("u: the input contains non-finite values")
        return {"y": np.zeros(1)}


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_a_block_that_raises_on_a_nan_it_consumes_is_named_after_its_producer(method):
    """The producer's NaN reaches a consumer that raises before the master checks the outputs: the
    error names the producer's block and port, then the consumer's failure."""
    d = Diagram("blame")
    d.add(Constant("c", 1.0))
    d.add(BadAfter("z_source", t_bad=0.05))
    d.add(Refuses("a_consumer"))
    d.connect("c.y", "z_source.u")
    d.connect("z_source.y", "a_consumer.u")
    with pytest.raises(SimulationError) as info:
        Simulation(d, step=0.01, method=method).run(1.0)
    assert (info.value.block, info.value.port, info.value.time) == ("z_source", "y", pytest.approx(0.05))
    message = str(info.value)
    assert message.startswith("output z_source.y is not finite ([nan]) at t = 0.05 s (block 'z_source', port 'y'")
    assert message.endswith(
        "then block 'a_consumer' failed in compute_outputs at t = 0.05 s: ValueError: u: the input contains "
        "non-finite values"
    )
    assert info.value.result.t[-1] == pytest.approx(0.04)


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_the_block_that_makes_the_nan_is_named_not_its_consumers(method):
    """The consumers 'a_*' come first by name: the old check named a_gain.y, a consumer."""
    d = Diagram("blame")
    d.add(Constant("c", 1.0))
    d.add(BadAfter("z_source", t_bad=0.05))
    d.add(Gain("a_gain", gain=2.0))
    d.add(Integrator("a_integrator"))
    d.connect("c.y", "z_source.u")
    d.connect("z_source.y", "a_gain.u")
    d.connect("a_gain.y", "a_integrator.u")
    with pytest.raises(SimulationError) as info:
        Simulation(d, step=0.01, method=method).run(1.0)
    assert (info.value.block, info.value.port) == ("z_source", "y")
    assert info.value.time == pytest.approx(0.05)
    assert "z_source.y is not finite" in str(info.value) and "also non-finite: a_gain.y" in str(info.value)


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_a_state_that_blows_up_is_named_not_the_blocks_downstream(method):
    d = Diagram("blow")
    d.add(BlowingState("z_blow", t_bad=0.05))
    d.add(Gain("a_gain", gain=-1.0))
    d.add(Integrator("b_integrator"))
    d.connect("z_blow.y", "a_gain.u")
    d.connect("a_gain.y", "b_integrator.u")
    with pytest.raises(SimulationError) as info:
        Simulation(d, step=0.01, method=method).run(1.0)
    assert (info.value.block, info.value.port) == ("z_blow", "y")
    assert info.value.time == pytest.approx(0.05)


def test_partial_result_reaches_the_last_completed_step_off_the_recording_grid(first_order):
    d = first_order()
    d.add(BadAfter("spoil", t_bad=0.055))
    d.connect("plant.y", "spoil.u")
    with pytest.raises(SimulationError) as info:
        Simulation(d, step=0.001, record_interval=0.01).run(1.0)
    partial = info.value.result
    assert partial.t[-1] == pytest.approx(0.054) and partial.t[-2] == pytest.approx(0.05)
    assert np.isfinite(partial["plant.y"]).all()
    fine = Simulation(first_order(), step=0.001).run(0.054)
    assert partial["plant.y"][-1, 0] == fine["plant.y"][-1, 0]


def test_an_end_time_off_the_recording_grid_is_recorded_exactly_and_a_continued_run_keeps_the_grid(first_order):
    sim = Simulation(first_order(), step=0.005, record_interval=0.1)
    res = sim.run(0.125)
    np.testing.assert_allclose(res.t, [0.0, 0.1, 0.125])
    every_step = Simulation(first_order(), step=0.005).run(0.125)
    assert res["plant.y"][-1, 0] == every_step["plant.y"][-1, 0]
    continued = sim.run(0.3)
    np.testing.assert_allclose(continued.t, [0.0, 0.1, 0.2, 0.3])  # the end point of the first run is not kept
    assert_results_equal(continued, Simulation(first_order(), step=0.005, record_interval=0.1).run(0.3))


def test_request_stop_returns_at_the_next_point_and_the_run_continues_bit_for_bit(first_order):
    sim = Simulation(first_order(), step=0.001, record_interval=0.01)

    def stop_after_a_third(t, t_end):
        if t >= 0.3333:
            sim.request_stop()

    stopped = sim.run(1.0, progress=stop_after_a_third)
    assert 0.3333 < sim.t < 0.34 and stopped.t[-1] == pytest.approx(sim.t)
    assert_results_equal(sim.run(1.0), Simulation(first_order(), step=0.001, record_interval=0.01).run(1.0))


@pytest.mark.parametrize("gain", ["k_theta_D=1e4", "k_u_P=3e4"])
def test_the_path_following_plant_is_named_when_a_gain_makes_it_diverge(gain, capsys, tmp_path):
    """k_theta_D = 1e4 overflowed the plant's quaternion into a ZeroDivisionError inside its compiled
    step; k_u_P = 3e4 made the direction block refuse the plant's NaN quaternion. Both name the
    plant's output now."""
    from pathlib import Path

    from cosim.cli import main

    diagram = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
    assert main(["run", str(diagram), "--set", gain, "--t-end", "0.1", "--out", str(tmp_path), "--no-progress"]) == 1
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith("cosim: error: output plant.") and "is not finite" in err, err
    assert "(block 'plant', port '" in err and "ZeroDivisionError" not in err
