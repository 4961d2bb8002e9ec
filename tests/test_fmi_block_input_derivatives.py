"""FMUs and input extrapolation (cosim.fmi.block with cosim.master.extrapolation): an FMI 2.0
co-simulation FMU that declares canInterpolateInputs gets fmi2SetRealInputDerivatives before each
doStep, and integrates as our native block does; other FMUs hold their inputs."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Simulation
from cosim.fmi import FmuBlock, FmuCallError, FmuUnsupportedError
from cosim.testing import two_mass_oscillator
from example_diagrams import with_integrators


@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_an_interpolating_fmu_integrates_as_the_native_block_does(c_fmu, order, method):
    sim = Simulation(with_integrators(c_fmu("interp", "2.0", "cs")), 2e-3, method=method, extrapolation=order)
    assert sim.master.extrapolated.get("fmu") == ({"u": order} if order else None)
    result = sim.run(1.0)
    sim.terminate()
    np.testing.assert_allclose(result["fmu.y"], result["fmu_native.y"], rtol=0, atol=1e-12)


def test_the_fmu_follows_the_derivatives_it_is_given(c_fmu):
    held, extrapolated = (
        Simulation(with_integrators(c_fmu("interp", "2.0", "cs")), 2e-3, extrapolation=order).run(1.0)
        for order in (0, 2)
    )
    exact = extrapolated["mass1.x"][:, 0] - 1.0  # the integral of mass1.v
    assert np.abs(extrapolated["fmu.y"][:, 0] - exact).max() < 1e-3 * np.abs(held["fmu.y"][:, 0] - exact).max()


def test_fmus_that_do_not_interpolate_hold_their_inputs(c_fmu):
    d = two_mass_oscillator("stiff")
    d.add(FmuBlock("lag", c_fmu("lag", "2.0", "cs")))
    d.connect("mass1.v", "lag.u")
    sim = Simulation(d, 2e-3, extrapolation=2)
    assert sim.master.extrapolated == {"mass1": {"F": 2}, "mass2": {"v_c": 2, "x_c": 2}}
    sim.run(0.1)


def test_the_fmu_refuses_a_derivative_of_an_order_it_does_not_have(c_fmu):
    block = FmuBlock("fmu", c_fmu("interp", "2.0", "cs"))
    block.initialize(0.0)
    block.set_input_derivatives(0.0, {"u": (np.array([1.0]), np.array([2.0]), np.array([3.0]))})
    with pytest.raises(FmuCallError, match="fmi2SetRealInputDerivatives.*order 3 of u is not 1 or 2"):
        block.do_step(0.0, 0.01, {"u": np.array([0.0])})
    block.terminate()


def test_an_isolated_fmu_holds_its_inputs_and_refuses_derivatives(c_fmu):
    d = two_mass_oscillator("stiff")
    d.add(FmuBlock("fmu", c_fmu("interp", "2.0", "cs"), isolate=True))
    d.connect("mass1.v", "fmu.u")
    sim = Simulation(d, 2e-3, extrapolation=2)
    try:
        assert "fmu" not in sim.master.extrapolated
        sim.run(0.01)
        with pytest.raises(FmuUnsupportedError, match="input derivatives are not sent to an isolated FMU"):
            d.blocks["fmu"].set_input_derivatives(0.01, {"u": (np.array([1.0]),)})
    finally:
        sim.terminate()
