"""The compiled fast path (cosim/master/compiled_group.py): blocks with native members stepped by one
compiled call per point give the bits of the Python path, through checkpoints, failures, NaNs,
sampled members and blocks outside the group that read and feed them; and it steps aside where it
does not apply."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit

from cosim import Block, Diagram, LoopSolver, Simulation, SimulationError
from cosim.core.native import MemberContext, MemberKind, NativeMember, struct_at
from cosim.errors import StopSimulation
from cosim.master.compiled_group import Segment
from cosim.runs.diagram_file import load_study
from cosim.testing import first_difference

ROOT = Path(__file__).resolve().parents[1]


# ----- a small native block written as a user would: s' = g u, y = s (+ fail at a given time) ------
@njit(cache=True)
def ramp_context(u, state, gain, fail_after, y):
    return MemberContext((u, state, gain, fail_after, y))


RAMP_CONTEXT = None


def ramp_step(address, t, h):
    u, state, gain, fail_after, _ = struct_at(address, RAMP_CONTEXT).data
    if t >= fail_after:
        return 7
    state[0] = state[0] + h * gain * u[0]
    return 0


def ramp_outputs(address, t, h):
    _, state, _, _, y = struct_at(address, RAMP_CONTEXT).data
    y[0] = state[0]
    return 0


RAMP_MEMBER = MemberKind(ramp_step, ramp_outputs, "RAMP_CONTEXT")


class Ramp(Block):
    """s' = gain u, y = s; its Python calls and its native member do the same arithmetic."""

    def __init__(self, name, gain=1.0, period=None, fail_after=np.inf, native=True):
        super().__init__(name, period=period)
        self.add_input("u", 1, default=1.0)
        self.add_output("y", 1, depends_on=())
        self.gain, self.fail_after, self.native = float(gain), float(fail_after), native
        self.state = np.zeros(1)
        self.declare_state("state")

    def initialize(self, t0):
        self.state = np.zeros(1)

    def compute_outputs(self, t, u):
        return {"y": self.state.copy()}

    def do_step(self, t, h, u):
        if t >= self.fail_after:
            raise RuntimeError("failed")
        self.state[0] = self.state[0] + h * self.gain * u["u"][0]

    def native_member(self):
        if not self.native:
            return None
        y = np.empty(1)
        return NativeMember(
            {"y": y}, lambda inputs: ramp_context(inputs["u"], self.state, self.gain, self.fail_after, y), RAMP_MEMBER
        )


class Python(Block):
    """y = -u / 2 + 1 with direct feedthrough, in Python; keeps every input array it was given."""

    def __init__(self, name, period=None):
        super().__init__(name, period=period)
        self.add_input("u", 1)
        self.add_output("y", 1)
        self.seen: list[np.ndarray] = []

    def compute_outputs(self, t, u):
        self.seen.append(u["u"])
        return {"y": -0.5 * u["u"] + 1.0}


def ramp_loop(period=None, fail_after=np.inf, native=True) -> Diagram:
    """a (member) -> p (Python, feedthrough) -> b (member, sampled with ``period``) -> a."""
    d = Diagram("ramps")
    d.add(Ramp("a", gain=1.0, native=native))
    d.add(Python("p"))
    d.add(Ramp("b", gain=-2.0, period=period, fail_after=fail_after, native=native))
    d.connect("a.y", "p.u")
    d.connect("p.y", "b.u")
    d.connect("b.y", "a.u")
    return d


def run(diagram: Diagram, t_end: float, **options):
    simulation = Simulation(diagram, 0.01, **options)
    try:
        return simulation, simulation.run(t_end)
    finally:
        simulation.terminate()


def same_bits(a, b) -> None:
    assert a.signals == b.signals
    np.testing.assert_array_equal(a.t, b.t)
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("period", [None, 0.03])
def test_a_group_of_native_blocks_gives_the_bits_of_the_python_path(period):
    fast, fast_result = run(ramp_loop(period), 1.0)
    slow, slow_result = run(ramp_loop(period, native=False), 1.0)
    assert set(fast.master.fast.group.members) == {"a", "b"} and slow.master.fast is None
    same_bits(fast_result, slow_result)
    assert fast_result["a.y"][-1, 0] != 0.0 and fast_result["b.y"][-1, 0] != 0.0  # both moved
    for name, value in slow.master.values.items():  # published at the end of the run
        np.testing.assert_array_equal(fast.master.values[name], value)


def test_a_block_outside_the_group_gets_fresh_inputs_it_may_keep():
    diagram = ramp_loop()
    result = run(diagram, 0.5)[1]
    seen = diagram.blocks["p"].seen
    assert len({id(a) for a in seen}) == len(seen)  # a new array at every call, never rewritten
    np.testing.assert_array_equal(np.concatenate(seen), result["a.y"][:, 0])  # a.y as it was at each point
    assert np.ptp(result["a.y"]) > 0.0


def test_the_record_interval_and_an_end_off_its_grid_give_the_python_paths_bits():
    fast = run(ramp_loop(0.03), 0.47, record_interval=0.1)[1]
    slow = run(ramp_loop(0.03, native=False), 0.47, record_interval=0.1)[1]
    assert fast.t[-1] == pytest.approx(0.47)
    same_bits(fast, slow)


def test_a_member_that_fails_stops_the_run_naming_it_with_the_result_up_to_the_last_point():
    for native in (True, False):
        simulation = Simulation(ramp_loop(fail_after=0.255, native=native), 0.01, record_interval=0.1)
        with pytest.raises(SimulationError, match="block 'b' failed in do_step at t = 0.26") as failure:
            simulation.run(1.0)
        simulation.terminate()
        result = failure.value.result
        assert result.t[-1] == pytest.approx(0.26)  # off the recording grid: appended
        if native:
            fast_result = result
    same_bits(fast_result, result)


def test_a_nan_made_by_a_member_is_named_with_its_block_and_port():
    diagram = ramp_loop()
    diagram.blocks["a"].gain = np.inf  # a.y = inf * 1 at the first step, then NaN downstream
    simulation = Simulation(diagram, 0.01)
    with pytest.raises(SimulationError, match=r"output a\.y is not finite .* at t = 0\.01 s \(block 'a', port 'y'"):
        simulation.run(1.0)
    simulation.terminate()


@pytest.mark.parametrize("interval", [None, 0.1])
def test_a_checkpoint_of_the_fast_path_continues_with_the_bits_of_an_uninterrupted_run(interval):
    whole = run(ramp_loop(0.03), 0.97, record_interval=interval)[1]
    first = Simulation(ramp_loop(0.03), 0.01, record_interval=interval)
    first.run(0.41)
    checkpoint = first.save_checkpoint()
    first.terminate()
    second = Simulation(ramp_loop(0.03), 0.01, record_interval=interval)
    second.restore_checkpoint(checkpoint)
    same_bits(second.run(0.97), whole)  # an end off the recording grid reads the group's last point
    second.terminate()
    python = Simulation(ramp_loop(0.03, native=False), 0.01, record_interval=interval)
    python.run(0.41)
    state, fast_state = python.save_checkpoint()["master"], checkpoint["master"]
    python.terminate()
    for name in ("a", "b"):  # the same state as the Python path's, and the same outputs
        np.testing.assert_array_equal(fast_state["blocks"][name]["state"], state["blocks"][name]["state"])
    for name, value in state["outputs"].items():
        np.testing.assert_array_equal(fast_state["outputs"][name], value, err_msg=name)


@pytest.mark.parametrize(
    "options",
    [
        {"method": "gauss-seidel"},
        {"iterate": True},
        {"method": "adaptive", "rtol": 1e-3},
        {"compiled_group": False},
    ],
    ids=["gauss-seidel", "iterate", "adaptive", "switched-off"],
)
def test_the_fast_path_steps_aside_where_it_does_not_apply(options):
    simulation = Simulation(ramp_loop(), 0.01, **options)
    assert simulation.master.fast is None
    simulation.terminate()


def test_a_block_in_an_algebraic_loop_stays_in_python():
    d = Diagram("loop")
    d.add(Python("p"))
    d.add(Python("q"))
    d.add(Ramp("a"))
    d.connect("p.y", "q.u")
    d.connect("q.y", "p.u")
    simulation = Simulation(d, 0.01, loop_solver=LoopSolver())
    assert list(simulation.master.fast.group.members) == ["a"]
    simulation.terminate()


# ----- the path-following system -------------------------------------------------------------------
@pytest.fixture(scope="module")
def study():
    return load_study(ROOT / "diagrams" / "path_following.py")


@pytest.mark.parametrize("scenario", [None, "6.5-comb-3", "variant-8.1-thruster-lag-comb-1"])
def test_the_path_following_system_gives_the_same_bits_on_both_paths(study, scenario):
    results = []
    for compiled in (True, False):
        diagram = study.build_diagram(study.scenarios.parameters(scenario))
        simulation = Simulation(diagram, 0.001, compiled_group=compiled, record_interval=0.005)
        results.append(simulation.run(0.1))
        if compiled:
            members = set(simulation.master.fast.group.members)
        simulation.terminate()
    same_bits(*results)
    assert {"plant", "joints", "effort"} <= members


def test_inputs_that_follow_a_polynomial_keep_the_python_path(study):
    simulation = Simulation(study.build_diagram(study.scenarios.parameters(None)), 0.001, extrapolation=1)
    assert simulation.master.extrapolated and simulation.master.fast is None
    simulation.terminate()


def test_the_default_scenario_takes_one_compiled_call_at_every_point(study):
    simulation = Simulation(study.build_diagram(study.scenarios.parameters(None)), 0.001)
    fast = simulation.master.fast
    assert set(fast.group.members) == {"plant", "guidance", "direction", "joints", "thrusters", "effort"}
    assert all([type(call) for call in fast.due(k)[0]] == [Segment] for k in range(fast.pattern)), (
        "a point with Python between the compiled calls"
    )
    simulation.terminate()


class StoppingKind:
    """``RAMP_MEMBER``'s functions with a failure hook (as an FMU member's kind has one) that reads
    a failed step as the block's request to end the run."""

    addresses = staticmethod(RAMP_MEMBER.addresses)

    @staticmethod
    def failure(context, call, status):
        return StopSimulation(f"ramp stops in {call} (status {status})")


class StoppingRamp(Ramp):
    """A ``Ramp`` that asks to end the run from ``fail_after`` on, in Python and through its member's hook."""

    def do_step(self, t, h, u):
        if t >= self.fail_after:
            raise StopSimulation("ramp stops in do_step (status 7)")
        super().do_step(t, h, u)

    def native_member(self):
        member = super().native_member()
        return None if member is None else NativeMember(member.outputs, member._context, StoppingKind)


def test_a_members_stop_request_through_its_failure_hook_stops_as_on_the_python_path():
    """The group keeps the request, runs the rest of the point's program (every other member steps,
    every output at the point), and the master stops after the step, as the Python path does."""
    results = []
    for compiled in (True, False):
        d = ramp_loop()
        d.blocks["b"] = StoppingRamp("b", gain=-2.0, fail_after=0.35)
        sim = Simulation(d, 0.1, compiled_group=compiled)
        assert (sim.master.fast is not None) is compiled
        try:
            results.append(sim.run(1.0))
        finally:
            sim.terminate()
    assert results[0].meta["stopped"] == results[1].meta["stopped"]
    assert "ramp stops in do_step" in str(results[0].meta["stopped"])
    assert results[0].t[-1] == pytest.approx(0.5) and first_difference(results[0], results[1]) is None
