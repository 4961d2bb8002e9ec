"""Input extrapolation (cosim.master.extrapolation, cosim.core.extrapolation): the two-mass
oscillator against its exact solution converges at order 1, 2 and 3 for extrapolation 0, 1 and 2,
in both methods; runs repeat bit for bit and continue from checkpoints; bad orders are named."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim import Diagram, Simulation
from cosim.core.continuous import ContinuousBlock
from cosim.core.extrapolation import polynomial_derivatives, taylor_inputs
from cosim.errors import CosimError, SimulationError
from cosim.library import Gain
from cosim.testing import TWO_MASS_START, TWO_MASS_VARIANTS, two_mass_error, two_mass_exact, two_mass_oscillator

STEPS = (4e-3, 2e-3, 1e-3)
T_END = 2.0


def fitted_order(steps, errors) -> float:
    """The slope of log(error) over log(step), least squares."""
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


@pytest.mark.parametrize("variant", sorted(TWO_MASS_VARIANTS))
def test_exact_solution_solves_the_two_mass_equations(variant):
    p = TWO_MASS_VARIANTS[variant]

    def f(t, z):
        x1, v1, x2, v2 = z
        F = p["kc"] * (x2 - x1) + p["dc"] * (v2 - v1)
        return [v1, -p["k1"] * x1 + F, v2, -p["k2"] * x2 - F]

    t = np.linspace(0.0, 3.0, 31)
    z0 = [TWO_MASS_START[n] for n in ("x1", "v1", "x2", "v2")]
    ode = solve_ivp(f, (0.0, 3.0), z0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(two_mass_exact(t, variant), ode.y[[0, 2]].T, atol=1e-9)


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("order, lowest, highest", [(0, 0.9, 1.2), (1, 1.8, 2.3), (2, 2.7, 3.3)])
def test_two_mass_oscillator_converges_at_order_one_more_than_the_extrapolation(method, order, lowest, highest):
    errors = [
        two_mass_error(Simulation(two_mass_oscillator("stiff"), h, method=method, extrapolation=order).run(T_END))
        for h in STEPS
    ]
    assert lowest < fitted_order(STEPS, errors) < highest, errors


def test_extrapolation_beats_the_hold_by_orders_of_magnitude_at_one_millisecond():
    errors = [
        two_mass_error(Simulation(two_mass_oscillator("stiff"), 1e-3, extrapolation=p).run(T_END)) for p in (0, 1, 2)
    ]
    assert errors[0] > 30 * errors[1] > 30 * 30 * errors[2], errors


def test_extrapolation_zero_is_the_default_bit_for_bit():
    held = Simulation(two_mass_oscillator(), 2e-3).run(1.0)
    zero = Simulation(two_mass_oscillator(), 2e-3, extrapolation=0).run(1.0)
    for name in held.signals:
        np.testing.assert_array_equal(held[name], zero[name])


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_runs_repeat_and_continue_from_a_checkpoint_bit_for_bit(method):
    one = Simulation(two_mass_oscillator(), 2e-3, method=method, extrapolation=2).run(1.0)
    again = Simulation(two_mass_oscillator(), 2e-3, method=method, extrapolation=2)
    again.run(0.5)
    checkpoint = again.save_checkpoint()
    again.run(0.8)  # the history moves on; the checkpoint takes it back
    again.restore_checkpoint(checkpoint)
    two = again.run(1.0)
    for name in one.signals:
        np.testing.assert_array_equal(one[name], two[name])
    assert one.meta["extrapolation"] == {"mass1": {"F": 2}, "mass2": {"v_c": 2, "x_c": 2}}


def test_extrapolation_per_input_leaves_the_others_held():
    h = 1e-3
    errors = {
        name: two_mass_error(Simulation(two_mass_oscillator(), h, extrapolation=asked).run(T_END))
        for name, asked in {
            "held": 0,
            "force only": {"mass1.F": 1},
            "all": 1,
        }.items()
    }
    sim = Simulation(two_mass_oscillator(), h, extrapolation={"mass1.F": 1})
    assert sim.master.extrapolated == {"mass1": {"F": 1}}
    assert errors["all"] < errors["force only"] < errors["held"], errors


@pytest.mark.parametrize(
    "asked, message",
    [
        (3, "extrapolation order of the simulation must be 0, 1 or 2, got 3 (higher orders are not zero-stable"),
        (-1, "must be 0, 1 or 2, got -1"),
        (1.5, "must be 0, 1 or 2, got 1.5"),
        (True, "must be 0, 1 or 2, got True"),
        ({"mass1.F": 4}, "extrapolation order of input 'mass1.F' must be 0, 1 or 2, got 4"),
        ({"mass1.G": 1}, "extrapolation names 'mass1.G', not connected inputs of diagram 'two_mass_stiff'"),
    ],
)
def test_a_bad_extrapolation_is_named(asked, message):
    diagram = two_mass_oscillator()
    with pytest.raises(CosimError, match=message.replace("(", r"\(").replace(".", r"\.")):
        Simulation(diagram, 1e-3, extrapolation=asked)
    Simulation(diagram, 1e-3)  # the refused run holds no claim on the diagram


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("ahead", [False, True])
def test_differences_are_exact_for_polynomials_of_their_degree(order, ahead):
    h, t_k = 0.1, 0.3
    c0, c1, c2 = 0.7, -1.3, (2.1 if order == 2 else 0.0)  # u(t) = c0 + c1 t + c2 t^2

    def u(t):
        return np.array([c0 + c1 * t + c2 * t**2])

    newest = t_k + h if ahead else t_k
    history = [u(newest - j * h) for j in range(order + 1)]
    derivatives = polynomial_derivatives(history, order, h, ahead=ahead)
    exact = [c1 + 2 * c2 * t_k, 2 * c2][:order]
    np.testing.assert_allclose(np.concatenate(derivatives), exact, rtol=1e-12)
    at = taylor_inputs({"u": u(t_k)}, {"u": derivatives}, t_k)
    np.testing.assert_allclose(at(t_k + 0.37 * h)["u"], u(t_k + 0.37 * h), rtol=1e-12)


def test_a_short_history_uses_the_points_there_are_and_zero_beyond():
    d1, d2 = polynomial_derivatives([np.array([3.0]), np.array([1.0])], 2, 0.5)
    assert d1[0] == 4.0 and d2[0] == 0.0
    assert [d[0] for d in polynomial_derivatives([np.array([3.0])], 2, 0.5)] == [0.0, 0.0]


def test_a_checkpoint_of_another_extrapolation_is_refused_and_held_runs_say_nothing_of_it():
    held = Simulation(two_mass_oscillator(), 2e-3)
    checkpoint = held.save_checkpoint()
    assert "extrapolation" not in checkpoint and "extrapolation" not in held.result().meta
    held.terminate()
    extrapolated = Simulation(two_mass_oscillator(), 2e-3, extrapolation=1)
    with pytest.raises(SimulationError, match="checkpoint is of another simulation.*extrapolation: None against"):
        extrapolated.restore_checkpoint(checkpoint)


class FastLag(ContinuousBlock):
    """x' = (u - x)/T with T a hundredth of the step: at the end of a step x is the input there."""

    def __init__(self, name: str, T: float = 1e-4):
        super().__init__(name, integrator="scipy:Radau", rtol=1e-8, atol=1e-12)
        self.add_parameter("T", T, description="time constant [s]")
        self.add_input("u", 1)
        self.add_output("y", 1, depends_on=())

    def initial_state(self):
        return np.array([1.0])

    def derivatives(self, t, x, u):
        return (u["u"] - x) / self.parameter("T")

    def outputs(self, t, x, u):
        return {"y": x.copy()}


@pytest.mark.parametrize("order, stable, unstable", [(0, 0.9, None), (1, 0.3, 0.5), (2, 0.1, 0.2)])
def test_a_loop_gain_a_step_late_is_stable_below_one_third_and_one_seventh(order, stable, unstable):
    """y_{k+1} = -a (2 y_k - y_{k-1}) with order 1 is stable for a < 1/3; order 2 for a < 1/7
    (cosim.master.extrapolation); the hold for a < 1."""

    def final(a: float) -> float:
        d = Diagram("late_loop")
        d.add(FastLag("lag"))
        d.add(Gain("gain", gain=-a))
        d.connect("lag.y", "gain.u")
        d.connect("gain.y", "lag.u")
        return abs(Simulation(d, 0.01, extrapolation=order).run(0.6)["lag.y"][-1, 0])

    assert final(stable) < 0.05  # from 1
    if unstable is not None:
        assert final(unstable) > 1e3
