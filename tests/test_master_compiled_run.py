"""The run loop in compiled code (cosim/master/compiled_run.py): a run whose every block is a member
of the compiled group advances in stretches of points, one compiled call each, with the bits, the
progress reports, the stops, the failures and the checkpoints of the loop point by point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import Diagram, Simulation, SimulationError
from cosim.master.compiled_run import CHUNK
from cosim.runs.diagram_file import load_study
from cosim.testing import first_difference
from test_master_compiled_group import ROOT, Ramp, StoppingRamp, ramp_loop


def ramps(period=None, gain=-2.0, fail_after=np.inf, native=True, stopping=False) -> Diagram:
    """a (input held at 1) -> b (sampled with ``period``, ``gain``) -> c, all native members: the
    whole run is the group."""
    d = Diagram("ramps")
    d.add(Ramp("a", native=native))
    kind = StoppingRamp if stopping else Ramp
    d.add(kind("b", gain=gain, period=period, fail_after=fail_after, native=native))
    d.add(Ramp("c", gain=0.5, native=native))
    d.connect("a.y", "b.u")
    d.connect("b.y", "c.u")
    return d


def simulate(diagram: Diagram, loop: str, t_end: float, step: float = 0.01, **options):
    """``Simulation.run`` of ``diagram`` with the run ``loop``: "compiled", "point by point" (the
    compiled group called point by point) or "python" (the blocks' Python calls); the simulation,
    its result or the error, and how many compiled stretches it ran."""
    run_options = {key: options.pop(key) for key in ("progress", "pace") if key in options}
    sim = Simulation(diagram, step, compiled_group=loop != "python", **options)
    assert (sim.compiled_run is not None) == (loop != "python")
    stretches = []
    if loop == "point by point":
        sim.compiled_run = None
    elif loop == "compiled":
        run = sim.compiled_run.run
        sim.compiled_run.run = lambda *a: stretches.append(a) or run(*a)
    try:
        return sim, sim.run(t_end, **run_options), len(stretches)
    except SimulationError as failure:
        return sim, failure, len(stretches)
    finally:
        sim.terminate()


LOOPS = ("compiled", "point by point", "python")


def same_bits(results) -> None:
    for result in results[1:]:
        assert first_difference(results[0], result) is None


@pytest.mark.parametrize("period", [None, 0.03])
@pytest.mark.parametrize("interval", [None, 0.1])
@pytest.mark.parametrize("t_end", [0.47, 31.23])
def test_a_run_of_members_runs_in_stretches_with_the_bits_of_the_loop_point_by_point(period, interval, t_end):
    runs = {
        loop: simulate(ramps(period, native=loop != "python"), loop, t_end, record_interval=interval) for loop in LOOPS
    }
    same_bits([result for _, result, _ in runs.values()])
    result = runs["compiled"][1]
    assert result.t[-1] == pytest.approx(t_end) and result["c.y"][-1, 0] != 0.0
    assert len(result.t) == (math.floor(t_end / (interval or 0.01) + 1e-9) + 1 + (interval is not None))
    assert runs["compiled"][2] == math.ceil(round(t_end / 0.01) / CHUNK)  # whole stretches: few calls
    for name, value in runs["python"][0].master.values.items():  # published at the end of the run
        np.testing.assert_array_equal(runs["compiled"][0].master.values[name], value)


def test_progress_is_reported_at_the_same_points_and_a_stop_it_requests_ends_the_run_there():
    reports, stretches = {}, {}
    for loop in LOOPS:
        seen = []

        def progress(t, t_end, seen=seen):
            seen.append((t, t_end))

        reports[loop] = seen
        stretches[loop] = simulate(ramps(0.03, native=loop != "python"), loop, 20.0, progress=progress)[2]
    assert reports["compiled"] == reports["point by point"] == reports["python"]
    assert len(reports["compiled"]) == 1000 and stretches["compiled"] == 1000  # every 2 points of 2000

    results, seen = [], []
    for loop in LOOPS:  # a stop requested by progress; the recorded outputs it reads in values
        sim = Simulation(ramps(0.03, native=loop != "python"), 0.01, compiled_group=loop != "python")
        if loop == "point by point":
            sim.compiled_run = None
        values = []

        def progress(t, t_end, sim=sim, values=values):
            values.append(sim.master.values["c.y"].copy())
            if t >= 7.0:
                sim.request_stop()

        results.append(sim.run(20.0, progress=progress))
        seen.append(np.array(values))
        assert sim.t == pytest.approx(7.0)
        sim.terminate()
    same_bits(results)
    assert len(seen[0]) == 350 and seen[0][-1, 0] != 0.0
    np.testing.assert_array_equal(seen[0], seen[1])
    np.testing.assert_array_equal(seen[0], seen[2])


def test_a_member_failing_inside_a_stretch_fails_as_in_the_loop_point_by_point():
    failures = [simulate(ramps(fail_after=12.345, native=loop != "python"), loop, 30.0)[1] for loop in LOOPS]
    for failure in failures:
        assert isinstance(failure, SimulationError)
        assert "block 'b' failed in do_step at t = 12.35" in str(failure)
    assert str(failures[0]) == str(failures[1])
    same_bits([failure.result for failure in failures])
    assert failures[0].result.t[-1] == pytest.approx(12.35)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the Python path's
def test_a_value_that_overflows_inside_a_stretch_is_named_as_in_the_loop_point_by_point():
    """b = 1e306 * (the integral of a = t) overflows near t = 19 s."""
    failures = [simulate(ramps(gain=1e306, native=loop != "python"), loop, 30.0)[1] for loop in LOOPS]
    for failure in failures:
        assert isinstance(failure, SimulationError) and "is not finite" in str(failure)
        assert str(failure) == str(failures[0])
    same_bits([failure.result for failure in failures])
    assert 1.0 < failures[0].result.t[-1] < 30.0  # inside the run, many points after its start


def test_a_members_stop_request_inside_a_stretch_ends_the_run_as_in_the_loop_point_by_point():
    results = [
        simulate(ramps(fail_after=15.005, native=loop != "python", stopping=True), loop, 30.0)[1] for loop in LOOPS
    ]
    same_bits(results)
    assert results[0].meta["stopped"] == results[2].meta["stopped"]
    assert results[0].t[-1] == pytest.approx(15.02)


def test_a_checkpoint_between_stretches_continues_with_the_bits_of_an_uninterrupted_run():
    whole = simulate(ramps(0.03), "compiled", 25.0, record_interval=0.1)[1]
    first = Simulation(ramps(0.03), 0.01, record_interval=0.1)
    first.run(12.37)
    checkpoint = first.save_checkpoint()
    first.terminate()
    second = Simulation(ramps(0.03), 0.01, record_interval=0.1)
    second.restore_checkpoint(checkpoint)
    assert first_difference(second.run(25.0), whole) is None
    second.terminate()


def test_the_loop_goes_point_by_point_with_pacing_or_blocks_outside_the_group():
    paced = []
    sim, result, stretches = simulate(ramps(), "compiled", 0.5, pace=paced.append)
    assert stretches == 0 and len(paced) == 50
    assert first_difference(result, simulate(ramps(), "point by point", 0.5)[1]) is None
    outside = Simulation(ramp_loop(), 0.01)  # a Python block between the members
    assert outside.master.fast is not None and outside.compiled_run is None
    outside.terminate()
    for options in (
        {"iterate": True},
        {"method": "adaptive", "rtol": 1e-3},
        {"record": ["a.y"], "compiled_group": False},
    ):
        sim = Simulation(ramps(), 0.01, **options)
        assert sim.compiled_run is None, options
        sim.terminate()


@pytest.mark.parametrize("record", [["b.y"], ["c.*", "a.y"], []], ids=["one", "some", "none"])
def test_a_recorded_subset_is_recorded_as_in_the_loop_point_by_point(record):
    runs = [simulate(ramps(0.03, native=loop != "python"), loop, 12.34, record=record) for loop in LOOPS]
    same_bits([result for _, result, _ in runs])
    assert len(runs[0][1].t) == 1235 and runs[0][2] == 2


def test_the_default_path_following_scenario_runs_in_stretches_with_the_bits_of_the_loop_point_by_point():
    study = load_study(ROOT / "diagrams" / "path_following.py")
    results = []
    for loop in ("compiled", "point by point"):
        diagram = study.build_diagram(study.scenarios.parameters(study.scenarios.default))
        _, result, stretches = simulate(diagram, loop, 1.5, step=1e-3)
        assert stretches == (2 if loop == "compiled" else 0)
        results.append(result)
    same_bits(results)


class TunedRamp(Ramp):
    """A ``Ramp`` whose gain is a parameter (as the USM blocks' gains are); no compiled member for
    a gain of 0 (as guidance has none on some paths)."""

    def __init__(self, name, gain=1.0, native=True):
        super().__init__(name, gain=gain, native=native)
        self.add_parameter("gain", gain)

    def parameters_changed(self):
        self.gain = float(self.parameter("gain"))

    def native_member(self):
        return None if self.gain == 0.0 else super().native_member()


def tuned(native: bool) -> Diagram:
    d = Diagram("tuned")
    d.add(Ramp("a", native=native))
    d.add(TunedRamp("b", gain=-2.0, native=native))
    d.connect("a.y", "b.u")
    return d


@pytest.mark.parametrize("loop", ["compiled", "point by point"])
def test_a_parameter_set_between_two_runs_reaches_the_compiled_member(loop):
    results = []
    for native in (True, False):
        sim = Simulation(tuned(native), 0.01)
        if loop == "point by point":
            sim.compiled_run = None
        sim.run(0.5)
        sim.diagram.blocks["b"].set_parameter("gain", 3.0)
        results.append(sim.run(1.0))
        sim.terminate()
    assert first_difference(results[0], results[1]) is None
    assert results[0]["b.y"][-1, 0] > 0.0  # the new gain (3) took over from -2


def test_a_parameter_with_no_compiled_form_set_between_two_runs_is_an_error_naming_the_block():
    sim = Simulation(tuned(True), 0.01)
    sim.run(0.5)
    sim.diagram.blocks["b"].set_parameter("gain", 0.0)
    with pytest.raises(SimulationError, match="block 'b': its parameters changed .* compiled_group=False"):
        sim.run(1.0)
    sim.terminate()


def test_a_parameter_event_on_the_path_following_controllers_gives_the_python_paths_bits():
    study = load_study(ROOT / "diagrams" / "path_following.py")
    results = []
    for compiled in (True, False):
        diagram = study.build_diagram(study.scenarios.parameters(study.scenarios.default))
        sim = Simulation(diagram, 1e-3, compiled_group=compiled)
        sim.run(0.5)
        for block, name, value in [("guidance", "u_d", 0.8), ("direction", "k_P", 4.0), ("joints", "k_theta_P", 60.0)]:
            diagram.blocks[block].set_parameter(name, value)
        results.append(sim.run(1.0))
        sim.terminate()
    same_bits(results)
