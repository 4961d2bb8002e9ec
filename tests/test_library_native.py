"""``cosim.library_native``: the library's Constant, Step, Gain and Sum as members of the compiled
group give the bits of their Python calls (signed zeros, steps on the grid's rounding, parameters
set between runs), and a diagram of them alone runs in the compiled run loop."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.library import Constant, Demux, Gain, Mux, Step, Sum, UnitDelay
from cosim.testing import first_difference
from example_diagrams import resumed_after_a_detour


def sources_and_maps() -> Diagram:
    """step (3 elements, at 0.3 s: on the grid's rounding of 3 x 0.1) -> gain (per element) -> sum
    (+ - +) with a constant (holding a -0.0) and a scalar gain of the step."""
    d = Diagram("library")
    d.add(Step("step", 0.3, before=[0.0, -1.5, 2.0], after=[1.0, 0.25, -0.0]))
    d.add(Gain("gain", [2.0, -3.0, 0.5]))
    d.add(Gain("half", 0.5, size=3))
    d.add(Constant("offset", [-0.0, 1e-300, 7.0]))
    d.add(Sum("sum", "+-+", size=3))
    d.connect("step.y", "gain.u")
    d.connect("step.y", "half.u")
    d.connect("gain.y", "sum.u1")
    d.connect("offset.y", "sum.u2")
    d.connect("half.y", "sum.u3")
    return d


def run(compiled: bool, t_end: float = 1.0, change=None):
    sim = Simulation(sources_and_maps(), 0.1, compiled_group=compiled)
    try:
        if compiled:
            assert set(sim.master.fast.group.members) == {"step", "gain", "half", "offset", "sum"}
            assert sim.compiled_run is not None  # every block a member: the run loop compiled too
        if change is None:
            return sim.run(t_end)
        sim.run(t_end / 2)
        change(sim.diagram)
        return sim.run(t_end)
    finally:
        sim.terminate()


def test_the_library_members_give_the_bits_of_the_python_calls():
    compiled, python = run(True), run(False)
    assert first_difference(compiled, python) is None
    sign = np.signbit(compiled["sum.y"])
    np.testing.assert_array_equal(sign, np.signbit(python["sum.y"]))  # the signs of zeros too
    assert compiled["step.y"][3, 0] == 1.0 and compiled["step.y"][2, 0] == 0.0  # switched at 0.3 s


def test_parameters_set_between_two_runs_reach_the_library_members():
    def change(diagram):
        diagram.blocks["step"].set_parameter("after", [5.0, 6.0, 7.0])
        diagram.blocks["gain"].set_parameter("gain", [1.0, 1.0, -1.0])
        diagram.blocks["offset"].set_parameter("value", [1.0, 2.0, 3.0])

    compiled, python = run(True, change=change), run(False, change=change)
    assert first_difference(compiled, python) is None
    np.testing.assert_array_equal(compiled["sum.y"][-1], [5.0 - 1.0 + 2.5, 6.0 - 2.0 + 3.0, -7.0 - 3.0 + 3.5])


def test_a_matrix_gain_has_no_member():
    assert Gain("matrix", [[1.0, 2.0], [3.0, 4.0]]).native_member() is None
    assert Gain("vector", [1.0, 2.0]).native_member() is not None


@pytest.mark.parametrize("signs", ["+", "-", "--+-"])
def test_a_sum_of_any_signs_is_one_compiled_function(signs):
    def build() -> Diagram:
        d = Diagram("sum")
        d.add(Sum("sum", signs, size=2))
        for i in range(len(signs)):
            d.add(Constant(f"c{i}", [i + 0.5, -i - 0.25]))
            d.connect(f"c{i}.y", f"sum.u{i + 1}")
        return d

    results = []
    for compiled in (True, False):
        sim = Simulation(build(), 0.1, compiled_group=compiled)
        assert (sim.compiled_run is not None) is compiled
        results.append(sim.run(0.3))
        sim.terminate()
    assert first_difference(results[0], results[1]) is None


def routed_and_delayed(with_sum: bool = True) -> Diagram:
    """step -> mux (with a constant) -> delay (sampled) -> demux (-> sum)."""
    d = Diagram("routing")
    d.add(Step("step", 0.3, before=[0.5, -0.0], after=[2.0, -3.0]))
    d.add(Constant("c", 7.25))
    d.add(Mux("mux", sizes=(2, 1)))
    d.add(UnitDelay("delay", x0=[1.0, 2.0, 3.0], period=0.2))
    d.add(Demux("demux", sizes=(1, 2)))
    d.connect("step.y", "mux.u1")
    d.connect("c.y", "mux.u2")
    d.connect("mux.y", "delay.u")
    d.connect("delay.y", "demux.u")
    if with_sum:
        d.add(Sum("sum", "+-", size=1))
        d.connect("demux.y1", "sum.u1")
        d.connect("demux.y2[1]", "sum.u2")  # an element: demux and sum stay in Python, fed by members
    return d


@pytest.mark.parametrize(
    "with_sum, members",
    [(False, {"step", "c", "mux", "delay", "demux"}), (True, {"step", "c", "mux", "delay"})],
    ids=["all-members", "demux-and-sum-in-python"],
)
def test_mux_demux_and_a_sampled_unit_delay_give_the_bits_of_their_python_calls(with_sum, members):
    results = []
    for compiled in (True, False):
        sim = Simulation(routed_and_delayed(with_sum), 0.1, compiled_group=compiled)
        if compiled:
            assert set(sim.master.fast.group.members) == members
            assert (sim.compiled_run is not None) is not with_sum
        results.append(sim.run(1.0))
        sim.terminate()
    assert first_difference(results[0], results[1]) is None
    np.testing.assert_array_equal(results[0]["delay.y"][0], [1.0, 2.0, 3.0])  # x0 until the first sample
    np.testing.assert_array_equal(results[0]["demux.y2"][-1], [-3.0, 7.25])  # the step's, delayed


def test_a_delay_alone_runs_compiled_and_checkpoints_its_state():
    def build() -> Diagram:
        d = Diagram("delays")
        d.add(Step("step", 0.25, after=[4.0, 5.0]))
        d.add(UnitDelay("z1", x0=[-1.0, -2.0]))
        d.add(UnitDelay("z2", x0=[0.5, 0.5]))
        d.connect("step.y", "z1.u")
        d.connect("z1.y", "z2.u")
        return d

    def check(sim):
        assert sim.compiled_run is not None

    expected, resumed = resumed_after_a_detour(build, 0.05, 0.4, 0.8, 1.0, check)
    assert first_difference(resumed, expected) is None
    python = Simulation(build(), 0.05, compiled_group=False)
    assert first_difference(python.run(1.0), expected) is None
    python.terminate()
