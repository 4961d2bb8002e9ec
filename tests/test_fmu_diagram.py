"""FMUs in diagrams: the plant of a closed loop swapped for its exported FMU gives the same result,
bit for bit, and Simulation checkpoints work through fmi2Get/SetFMUstate.

    ref --> (+) --> [ k ] --> [ plant: Integrator or its FMU ] --+--> y
             ^ -                                                 |
             +---------------------------------------------------+

    thrust --> plant.u    [ plant: SnakeModel or its FMU ] --theta_dot--> [ damper: -5 ] --> plant.tau
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.runs.diagram_file import build_diagram, load_diagram_file
from cosim.fmi import FmuBlock, FmuVariableError, swap_block
from cosim.fmi.export import export_fmu
from cosim.library import Constant, Gain
from cosim.testing import assert_results_equal
from components.snake_model import SnakeModel

FIRST_ORDER = Path(__file__).resolve().parents[1] / "diagrams" / "first_order.py"
SNAKE_START = {"p0": [0.0, 10.0, -5.0], "nu0": [0.45, 0.0, 0.0, 0.0, 0.0, 0.0]}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("diagram_fmus")
    return {
        "integrator": export_fmu("cosim.library:Integrator", out / "Integrator.fmu"),
        "snake": export_fmu("components.snake_model:SnakeModel", out / "SnakeModel.fmu"),
    }


def first_order(**params) -> Diagram:
    return build_diagram(load_diagram_file(str(FIRST_ORDER)), params)


def snake_loop() -> Diagram:
    d = Diagram("snake_damped")
    d.add(SnakeModel("plant", **SNAKE_START))
    d.add(Constant("thrust", value=[0.0, 0.0, 5.0, 5.0, 0.0, 0.0, 0.0]))
    d.add(Gain("damper", gain=-5.0, size=8))
    d.connect("thrust.y", "plant.u")
    d.connect("plant.theta_dot", "damper.u")
    d.connect("damper.y", "plant.tau")
    return d


def simulate(diagram: Diagram, t_end: float, step: float = 1e-3):
    sim = Simulation(diagram, step)
    try:
        return sim.run(t_end)
    finally:
        sim.terminate()


def test_first_order_loop_with_the_fmu_plant_equals_the_native_run(fmus):
    native = simulate(first_order(k=3.0, x0=0.25), 2.0)
    swapped = first_order(k=3.0, x0=0.25)
    swap_block(swapped, "plant", fmus["integrator"], copy_parameters=("x0",))
    assert isinstance(swapped.blocks["plant"], FmuBlock)
    assert list(swapped.blocks) == list(first_order().blocks)
    result = simulate(swapped, 2.0)
    assert_results_equal(result, native)
    # the co-simulation's O(h) splitting error (h = 1 ms) against the exact y = 1 - (1 - x0) exp(-k t)
    assert result["plant.y"][-1, 0] == pytest.approx(1.0 - 0.75 * np.exp(-6.0), abs=1e-4)


def test_swapping_for_an_fmu_without_the_ports_names_the_missing_variables(fmus):
    d = snake_loop()
    with pytest.raises(FmuVariableError, match=r"no input variable\(s\) tau\[1\], tau\[2\], tau\[3\], ..."):
        swap_block(d, "plant", fmus["integrator"])
    assert isinstance(d.blocks["plant"], SnakeModel)


def test_closed_loop_snake_with_the_fmu_plant_equals_the_native_run(fmus):
    native = simulate(snake_loop(), 0.5)
    swapped = snake_loop()
    swap_block(swapped, "plant", fmus["snake"], copy_parameters=("p0", "nu0"))
    result = simulate(swapped, 0.5)
    assert_results_equal(result, native)
    assert abs(result["plant.theta_dot"]).max() > 0.0


def test_checkpoint_through_the_fmu_reproduces_the_continuation(fmus):
    d = snake_loop()
    swap_block(d, "plant", fmus["snake"], copy_parameters=("p0", "nu0"))
    sim = Simulation(d, 1e-3)
    try:
        sim.run(0.1)
        checkpoint = sim.save_checkpoint()
        first = sim.run(0.2)
        sim.restore_checkpoint(checkpoint)
        assert_results_equal(sim.run(0.2), first)
    finally:
        sim.terminate()
