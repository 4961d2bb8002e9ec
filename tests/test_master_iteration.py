"""Iterative coupling (cosim.master.iteration): the stiff two-mass oscillator stays bounded at steps
where the hold blows up; Jacobi with lines to the iterate converges at order 2, Gauss-Seidel with
held iterates at order 1; FMUs iterate as native blocks do; the iterations are counted; runs repeat
and resume bit for bit; bad settings are named."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Simulation
from cosim.errors import CosimError, SimulationError
from cosim.testing import two_mass_error, two_mass_oscillator
from example_diagrams import with_integrators

T_END = 2.0


def fitted_order(steps, errors) -> float:
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def error_at(h: float, method: str = "jacobi", t_end: float = T_END, **settings) -> float:
    simulation = Simulation(two_mass_oscillator("stiff"), h, method=method, **settings)
    try:
        return two_mass_error(simulation.run(t_end))
    except SimulationError:  # the run blew up into non-finite values
        return np.inf


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_iteration_keeps_a_stiff_coupling_bounded_where_the_hold_blows_up(method):
    assert error_at(0.04, method, t_end=10.0) > 10
    assert error_at(0.04, method, t_end=10.0, iterate=True) < 0.5


@pytest.mark.parametrize("method, lowest, highest", [("jacobi", 1.8, 2.3), ("gauss-seidel", 0.8, 1.3)])
def test_iterated_steps_converge_at_order_two_in_jacobi_and_one_in_gauss_seidel(method, lowest, highest):
    steps = (8e-3, 4e-3, 2e-3)
    errors = [error_at(h, method, iterate=True) for h in steps]
    assert lowest < fitted_order(steps, errors) < highest, errors


def test_iterations_are_counted_and_too_few_are_reported():
    result = Simulation(two_mass_oscillator("stiff"), 0.01, iterate=True).run(1.0)
    steps = result.meta["steps"]
    assert steps["macro_steps"] == 100 and steps["unconverged_steps"] == 0
    assert 2 * 100 < steps["iterations"] <= 20 * 100 and 2 < steps["max_iterations_per_step"] <= 20
    assert result.meta["iteration"] == {"coupling_tol": 1e-8, "max_iterations": 20}
    few = Simulation(two_mass_oscillator("stiff"), 0.01, iterate=True, max_iterations=2).run(1.0)
    assert few.meta["steps"]["unconverged_steps"] == 100 and few.meta["steps"]["iterations"] == 300


def test_the_run_repeats_and_resumes_from_a_checkpoint_bit_for_bit():
    one = Simulation(two_mass_oscillator(), 0.01, iterate=True).run(1.0)
    again = Simulation(two_mass_oscillator(), 0.01, iterate=True)
    again.run(0.4)
    checkpoint = again.save_checkpoint()
    again.run(0.7)
    again.restore_checkpoint(checkpoint)
    two = again.run(1.0)
    for name in one.signals:
        np.testing.assert_array_equal(one[name], two[name])
    assert one.meta["steps"] == two.meta["steps"]


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_an_fmu_iterates_as_the_native_block_does(c_fmu, method):
    simulation = Simulation(with_integrators(c_fmu("interp", "2.0", "cs")), 0.01, method=method, iterate=True)
    result = simulation.run(1.0)
    simulation.terminate()
    np.testing.assert_allclose(result["fmu.y"], result["fmu_native.y"], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"iterate": True, "coupling_tol": 0.0}, "coupling_tol must be a positive number"),
        ({"iterate": True, "max_iterations": 0}, "max_iterations must be a positive integer"),
        ({"iterate": "yes"}, "iterate must be True or False"),
        ({"iterate": True, "extrapolation": 1}, "iterate=True sets the inputs over each step itself"),
        ({"iterate": True, "method": "adaptive"}, "iterate=True repeats steps of a fixed size"),
    ],
)
def test_bad_settings_are_named(settings, message):
    with pytest.raises(CosimError, match=message):
        Simulation(two_mass_oscillator(), 0.01, **settings)
