"""The master: analytic closed loops and its order, Jacobi against Gauss-Seidel, multi-rate hold,
determinism, subsystems against their flattened diagrams, loops, NaN detection, recording."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Block, CosimError, Diagram, DiagramError, LoopSolver, Simulation, SimulationError, Subsystem
from cosim.library import Constant, Gain, Integrator, Step, Sum, UnitDelay
from cosim.testing import assert_results_equal
from example_diagrams import Sampler, implicit_sum, rich_diagram


class Clock(Block):
    """Output ``y = t`` [s]."""

    def __init__(self, name: str):
        super().__init__(name)
        self.add_output("y", 1, unit="s", depends_on=())

    def compute_outputs(self, t, u):
        return {"y": np.array([t])}


class Spoiler(Block):
    """Output ``y = u`` until ``t_bad`` [s], then ``bad`` (NaN or Inf)."""

    def __init__(self, name: str, t_bad: float, bad: float = np.nan):
        super().__init__(name)
        self.t_bad, self.bad = t_bad, bad
        self.add_input("u", 1)
        self.add_output("y", 1)

    def compute_outputs(self, t, u):
        return {"y": np.array([self.bad]) if t >= self.t_bad - 1e-12 else u["u"].copy()}


def oscillator() -> Diagram:
    """x'' = -x: pos' = vel, vel' = -pos, pos(0) = 1."""
    d = Diagram("oscillator")
    d.add(Integrator("pos", x0=1.0))
    d.add(Integrator("vel", x0=0.0))
    d.add(Gain("neg", gain=-1.0))
    d.connect("vel.y", "pos.u")
    d.connect("pos.y", "neg.u")
    d.connect("neg.y", "vel.u")
    return d


# ----- the example and the master's order ---------------------------------------------
def test_readme_example_gives_one_minus_exp(first_order):
    res = Simulation(first_order(), step=0.001).run(t_end=5.0)
    y = res["plant.y"]
    assert y.shape == (5001, 1)
    assert res.t[0] == 0.0 and res.t[-1] == 5.0
    # first order: Euler-like error bound h * max|y''| * T / 2 ~ 1e-3 here
    np.testing.assert_allclose(y[:, 0], 1.0 - np.exp(-2.0 * res.t), atol=1e-3)


def test_communication_points_are_t0_plus_k_step_never_accumulated(first_order):
    res = Simulation(first_order(), step=0.1, t0=0.3).run(t_end=100.3)
    k = np.arange(1001)
    np.testing.assert_array_equal(res.t, 0.3 + k * 0.1)


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_master_is_first_order_by_step_halving(first_order, method):
    steps = [0.02, 0.01, 0.005, 0.0025]
    errors = []
    for h in steps:
        res = Simulation(first_order(), step=h, method=method).run(t_end=3.0)
        errors.append(np.max(np.abs(res["plant.y"][:, 0] - (1.0 - np.exp(-2.0 * res.t)))))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert np.all((ratios > 1.9) & (ratios < 2.1)), ratios
    assert abs(order - 1.0) < 0.05, order


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_oscillator_converges_to_cosine_at_first_order(method):
    errors = []
    for h in (0.01, 0.005):
        res = Simulation(oscillator(), step=h, method=method).run(t_end=2.0)
        errors.append(np.max(np.abs(res["pos.y"][:, 0] - np.cos(res.t))))
    assert 1.8 < errors[0] / errors[1] < 2.2, errors


# ----- which inputs each block sees -------------------------------------------------------------
def double_integrator() -> Diagram:
    """a' = 1, b' = a: a blocks' order is a before b (names), so Gauss-Seidel passes a(t_k+1) to b."""
    d = Diagram("chain")
    d.add(Constant("one", 1.0))
    d.add(Integrator("a"))
    d.add(Integrator("b"))
    d.connect("one.y", "a.u")
    d.connect("a.y", "b.u")
    return d


def test_jacobi_steps_every_block_with_the_inputs_at_t_k():
    h, n = 0.1, 20
    res = Simulation(double_integrator(), step=h).run(n * h)
    k = np.arange(n + 1)
    np.testing.assert_allclose(res["b.y"][:, 0], h * h * k * (k - 1) / 2, rtol=1e-12, atol=1e-15)


def test_gauss_seidel_passes_outputs_at_t_k_plus_1_downstream():
    h, n = 0.1, 20
    res = Simulation(double_integrator(), step=h, method="gauss-seidel").run(n * h)
    k = np.arange(n + 1)
    np.testing.assert_allclose(res["b.y"][:, 0], h * h * k * (k + 1) / 2, rtol=1e-12, atol=1e-15)


def test_jacobi_oscillator_gains_energy_exactly_as_forward_euler_and_gauss_seidel_keeps_it():
    h, n = 0.01, 2000
    jac = Simulation(oscillator(), step=h).run(n * h)
    gs = Simulation(oscillator(), step=h, method="gauss-seidel").run(n * h)
    energy_j = jac["pos.y"][:, 0] ** 2 + jac["vel.y"][:, 0] ** 2
    energy_g = gs["pos.y"][:, 0] ** 2 + gs["vel.y"][:, 0] ** 2
    np.testing.assert_allclose(energy_j, (1 + h * h) ** np.arange(n + 1), rtol=1e-10)
    assert np.max(np.abs(energy_g - 1.0)) < 1.1 * h  # symplectic Euler: bounded, O(h)
    assert energy_j[-1] - 1.0 > 0.2


# ----- multi-rate ------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_sampled_block_runs_at_its_rate_sees_sample_time_inputs_and_holds(method):
    h = 0.01
    d = Diagram("rates")
    d.add(Clock("clock"))
    sampler = d.add(Sampler("s", period=5 * h))
    d.add(Integrator("acc"))
    d.connect("clock.y", "s.u")
    d.connect("s.y", "acc.u")
    res = Simulation(d, step=h, method=method).run(0.3)
    k = np.arange(31)
    # do_step at k = 0, 5, 10, ... with h = period and the input at the sample time itself
    assert [round(t / h) for t, _, _ in sampler.steps] == list(range(0, 30, 5))
    assert all(step == 5 * h for _, step, _ in sampler.steps)
    assert all(u == t for t, _, u in sampler.steps)
    assert [round(t / h) for t in sampler.outputs_at] == list(range(0, 31, 5))
    # the output is held between samples: after the step at 5m, y = t_5m (from k = 5m + 5 on)
    held = np.where(k < 5, 0.0, ((k // 5) - 1) * 5 * h)
    np.testing.assert_allclose(res["s.y"][:, 0], held, rtol=0, atol=1e-15)
    # the continuous integrator downstream integrates the held (piecewise constant) value
    np.testing.assert_allclose(res["acc.y"][:, 0], np.concatenate([[0.0], np.cumsum(held[:-1] * h)]), atol=1e-14)


def test_unit_delay_at_its_own_period():
    h = 0.01
    d = Diagram("delay")
    d.add(Clock("clock"))
    d.add(UnitDelay("z", x0=-1.0, period=3 * h))
    d.connect("clock.y", "z.u")
    res = Simulation(d, step=h).run(0.12)
    k = np.arange(13)
    expected = np.where(k < 3, -1.0, ((k // 3) - 1) * 3 * h)
    np.testing.assert_allclose(res["z.y"][:, 0], expected, atol=1e-15)


def test_period_that_is_not_a_multiple_of_the_step_names_the_block():
    d = Diagram("rates")
    d.add(Clock("clock"))
    d.add(Sampler("slow", period=0.025))
    d.connect("clock.y", "slow.u")
    with pytest.raises(DiagramError, match="block 'slow' period = 0.025 s is not a whole multiple of the step 0.01"):
        Simulation(d, step=0.01)


# ----- determinism ------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_two_runs_and_shuffled_insertion_give_the_same_bits(method):
    reference = Simulation(rich_diagram(), step=0.01, method=method).run(1.0)
    again = Simulation(rich_diagram(), step=0.01, method=method).run(1.0)
    assert_results_equal(reference, again)
    for seed in range(3):
        shuffled = Simulation(rich_diagram(seed), step=0.01, method=method).run(1.0)
        assert shuffled.signals == reference.signals
        assert_results_equal(reference, shuffled)
    assert np.ptp(reference["plant.y"]) > 0.5  # the run did something


def test_methods_differ_on_the_rich_diagram():
    jac = Simulation(rich_diagram(), step=0.01).run(1.0)
    gs = Simulation(rich_diagram(), step=0.01, method="gauss-seidel").run(1.0)
    with pytest.raises(AssertionError, match="differs first"):
        assert_results_equal(jac, gs)


# ----- subsystems ------------------------------------------------------------------------------
def test_subsystem_equals_its_flattened_diagram_bit_for_bit():
    inner = Diagram("ctrl")
    inner.add(Sum("err", signs="+-"))
    inner.add(Gain("k", gain=2.0))
    inner.add(Integrator("plant", x0=0.0))
    inner.add(UnitDelay("z", period=0.03))
    inner.connect("plant.y", "err.u2")
    inner.connect("err.y", "k.u")
    inner.connect("k.y", "plant.u")
    inner.connect("plant.y", "z.u")
    outer = Diagram("outer")
    outer.add(Step("ref", t_step=0.2, after=1.5))
    outer.add(Subsystem("sub", inner, inputs={"r": "err.u1"}, outputs={"y": "plant.y", "z": "z.y"}, step=0.01))
    outer.add(Gain("out", gain=-4.0))
    outer.connect("ref.y", "sub.r")
    outer.connect("sub.y", "out.u")

    flat = Diagram("flat")
    for b in (
        Step("ref", t_step=0.2, after=1.5),
        Sum("err", signs="+-"),
        Gain("k", gain=2.0),
        Integrator("plant", x0=0.0),
        UnitDelay("z", period=0.03),
        Gain("out", gain=-4.0),
    ):
        flat.add(b)
    for c in [
        ("ref.y", "err.u1"),
        ("plant.y", "err.u2"),
        ("err.y", "k.u"),
        ("k.y", "plant.u"),
        ("plant.y", "z.u"),
        ("plant.y", "out.u"),
    ]:
        flat.connect(*c)

    nested = Simulation(outer, step=0.01).run(1.0)
    flattened = Simulation(flat, step=0.01).run(1.0)
    np.testing.assert_array_equal(nested["sub.y"], flattened["plant.y"])
    np.testing.assert_array_equal(nested["sub.z"], flattened["z.y"])
    np.testing.assert_array_equal(nested["out.y"], flattened["out.y"])
    assert flattened["plant.y"][-1, 0] > 1.0


def test_subsystem_with_a_finer_inner_step_is_more_accurate(first_order):
    def wrapped(inner_step):
        inner = first_order()
        inner.blocks.pop("ref")
        inner.connections.remove(("ref.y", "err.u1"))
        d = Diagram("outer")
        d.add(Constant("ref", 1.0))
        d.add(Subsystem("sub", inner, inputs={"r": "err.u1"}, outputs={"y": "plant.y"}, step=inner_step))
        d.connect("ref.y", "sub.r")
        return Simulation(d, step=0.02).run(1.0)

    coarse, fine = wrapped(0.02), wrapped(0.002)
    exact = 1.0 - np.exp(-2.0 * coarse.t)
    err_coarse = np.max(np.abs(coarse["sub.y"][:, 0] - exact))
    err_fine = np.max(np.abs(fine["sub.y"][:, 0] - exact))
    assert 8 < err_coarse / err_fine < 12


def test_subsystem_state_is_a_copy_and_restores_its_outputs(first_order):
    sub = Subsystem("sub", first_order(), outputs={"y": "plant.y"})
    d = Diagram("outer")
    d.add(sub)
    sim = Simulation(d, step=0.01)
    y_half = sim.run(0.5)["sub.y"][-1].copy()
    state = sub.get_state()
    y_end = sim.run(1.0)["sub.y"][-1].copy()
    assert y_end[0] > y_half[0] + 0.1
    sub.set_state(state)
    np.testing.assert_array_equal(sub.compute_outputs(0.5, {})["y"], y_half)


# ----- algebraic loops -----------------------------------------------------------------------
def test_loop_solver_finds_the_fixed_point():
    res = Simulation(implicit_sum(0.5), step=0.1, loop_solver=LoopSolver(tol=1e-13)).run(0.3)
    np.testing.assert_allclose(res["s.y"][:, 0], 2.0, rtol=1e-12)
    np.testing.assert_allclose(res["g.y"][:, 0], 1.0, rtol=1e-12)


def test_loop_solver_names_the_loop_when_it_does_not_converge():
    with pytest.raises(SimulationError) as info:
        Simulation(implicit_sum(2.0), step=0.1, loop_solver=LoopSolver(max_iter=50))
    assert "algebraic loop g.y -> s.u2 -> s.y -> g.u -> g.y did not converge in 50 iterations" in str(info.value)
    assert info.value.time == 0.0


def test_relaxation_makes_the_expanding_loop_converge():
    res = Simulation(implicit_sum(2.0), step=0.1, loop_solver=LoopSolver(tol=1e-13, relaxation=0.3)).run(0.2)
    np.testing.assert_allclose(res["s.y"][:, 0], 1.0, rtol=1e-11)


class Leaky(Block):
    """``y = x + u`` with the state ``x(t) = exp(-t)``, stepped exactly."""

    def __init__(self, name):
        super().__init__(name)
        self.add_input("u", 1)
        self.add_output("y", 1)
        self.x = 1.0

    def compute_outputs(self, t, u):
        return {"y": self.x + u["u"]}

    def do_step(self, t, h, u):
        self.x *= np.exp(-h)


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_loop_through_a_stateful_block_is_solved_at_every_point_and_the_block_is_stepped(method):
    # y = x + (2 - 0.5 y)  =>  y = (x + 2) / 1.5 with x = exp(-t)
    d = Diagram("leaky_loop")
    d.add(Constant("r", 2.0))
    d.add(Sum("s", signs="+-"))
    d.add(Leaky("leaky"))
    d.add(Gain("g", 0.5))
    for c in [("r.y", "s.u1"), ("s.y", "leaky.u"), ("leaky.y", "g.u"), ("g.y", "s.u2")]:
        d.connect(*c)
    res = Simulation(d, step=0.05, method=method, loop_solver=LoopSolver(tol=1e-14)).run(1.0)
    np.testing.assert_allclose(res["leaky.y"][:, 0], (np.exp(-res.t) + 2.0) / 1.5, rtol=1e-12)


def test_loop_solver_rejects_bad_settings():
    for kwargs, word in (({"tol": 0}, "tol"), ({"max_iter": 0}, "max_iter"), ({"relaxation": 1.5}, "relaxation")):
        with pytest.raises(CosimError, match=word):
            LoopSolver(**kwargs)


# ----- failures ----------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nonfinite_output_stops_the_run_naming_block_port_time_and_keeps_the_partial_result(first_order, bad):
    d = first_order()
    d.add(Spoiler("spoil", t_bad=0.05, bad=bad))
    d.connect("plant.y", "spoil.u")
    with pytest.raises(SimulationError) as info:
        Simulation(d, step=0.001).run(1.0)
    err = info.value
    assert (err.block, err.port) == ("spoil", "y")
    assert err.time == pytest.approx(0.05, abs=1e-12)
    assert "spoil.y is not finite" in str(err)
    assert len(err.result) == 50 and err.result.t[-1] == pytest.approx(0.049)
    np.testing.assert_array_equal(err.result["spoil.y"], err.result["plant.y"])


def test_nonfinite_output_at_t0_raises_from_the_constructor_with_an_empty_result():
    d = Diagram("bad")
    d.add(Constant("c", 1.0))
    d.add(Spoiler("spoil", t_bad=0.0))
    d.connect("c.y", "spoil.u")
    with pytest.raises(SimulationError, match="spoil.y is not finite") as info:
        Simulation(d, step=0.1)
    assert len(info.value.result) == 0


class WrongShape(Block):
    def __init__(self, name):
        super().__init__(name)
        self.add_output("y", 2)

    def compute_outputs(self, t, u):
        return {"y": np.zeros(3)}


class Failing(Integrator):
    def do_step(self, t, h, u):
        if t > 0.25:
            raise ValueError("boom")
        super().do_step(t, h, u)


def test_output_of_the_wrong_shape_is_named():
    d = Diagram("shape")
    d.add(WrongShape("w"))
    with pytest.raises(
        SimulationError,
        match=r"block 'w' output 'y' must be a float64 array of shape \(2,\), "
        r"got float64 array of shape \(3,\)",
    ):
        Simulation(d, step=0.1)


def test_exception_in_a_block_names_block_call_and_time_and_keeps_the_result():
    d = Diagram("fail")
    d.add(Constant("c", 1.0))
    d.add(Failing("f"))
    d.connect("c.y", "f.u")
    with pytest.raises(SimulationError, match=r"block 'f' failed in do_step at t = 0.3 s: ValueError: boom") as info:
        Simulation(d, step=0.1).run(1.0)
    assert info.value.block == "f"
    assert len(info.value.result) == 4


def test_bad_simulation_arguments_are_named(first_order):
    with pytest.raises(CosimError, match="unknown method 'rk4'"):
        Simulation(first_order(), step=0.1, method="rk4")
    with pytest.raises(CosimError, match="step must be a positive number"):
        Simulation(first_order(), step=0.0)
    with pytest.raises(CosimError, match="step must be a finite number of seconds, got 'fast'"):
        Simulation(first_order(), step="fast")
    with pytest.raises(CosimError, match="record_interval = 0.015 s is not a whole multiple"):
        Simulation(first_order(), step=0.01, record_interval=0.015)
    with pytest.raises(DiagramError, match="record pattern 'plnt.*' matches no output"):
        Simulation(first_order(), step=0.01, record=["plnt.*"])
    with pytest.raises(CosimError, match="t_end = 0.105 s"):
        Simulation(first_order(), step=0.01).run(0.105)


# ----- recording, progress, continuing ----------------------------------------------------------
def test_recording_of_chosen_signals_at_a_chosen_interval(first_order):
    res = Simulation(first_order(), step=0.001, record=["plant.*", "k.y"], record_interval=0.01).run(5.0)
    assert res.signals == ["k.y", "plant.y"]
    assert len(res) == 501
    np.testing.assert_allclose(np.diff(res.t), 0.01, rtol=1e-9)
    full = Simulation(first_order(), step=0.001).run(5.0)
    np.testing.assert_array_equal(res["plant.y"], full["plant.y"][::10])


def test_progress_is_reported_at_most_every_tenth_of_a_percent_and_reaches_the_end(first_order):
    calls = []
    Simulation(first_order(), step=0.001).run(5.0, progress=lambda t, t_end: calls.append((t, t_end)))
    assert 900 <= len(calls) <= 1001
    assert calls[-1] == (5.0, 5.0)
    assert all(b[0] > a[0] for a, b in zip(calls, calls[1:]))


def test_run_can_continue_and_equals_one_run():
    sim = Simulation(rich_diagram(), step=0.01)
    sim.run(0.37)
    continued = sim.run(1.0)
    assert_results_equal(continued, Simulation(rich_diagram(), step=0.01).run(1.0))
    with pytest.raises(SimulationError, match="before the current time"):
        sim.run(0.5)


def test_failure_inside_a_subsystem_names_the_subsystem_and_the_inner_block():
    inner = Diagram("inner")
    inner.add(Constant("c", 1.0))
    inner.add(Failing("f"))
    inner.connect("c.y", "f.u")
    d = Diagram("outer")
    d.add(Subsystem("sub", inner, outputs={"y": "f.y"}))
    with pytest.raises(SimulationError, match=r"in block 'sub': block 'f' failed in do_step at t = 0.3 s") as info:
        Simulation(d, step=0.1).run(1.0)
    assert info.value.block == "sub.f"


def test_progress_reaches_the_end_of_a_continued_run(first_order):
    sim = Simulation(first_order(), step=0.01)
    sim.run(0.33)
    calls = []
    sim.run(1.0, progress=lambda t, t_end: calls.append(t))
    assert calls[-1] == 1.0 and len(calls) == 67


def test_an_end_time_off_the_grid_is_refused_on_long_runs_too():
    from cosim.core.clock import whole_steps

    assert whole_steps(200.0, 0.001, "t_end") == 200000
    for duration in (2.0004, 30.0004, 200.0004):
        with pytest.raises(CosimError, match="not a whole multiple"):
            whole_steps(duration, 0.001, "t_end")
