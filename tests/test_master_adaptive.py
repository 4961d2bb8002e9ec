"""The adaptive method (cosim.master.adaptive): the error follows the tolerance, a rejected step is
rolled back exactly (a replay of the accepted steps alone gives the same bits, native blocks and
FMUs), sampled blocks keep their sample times, runs repeat and resume bit for bit, and bad settings
or blocks that cannot roll back are named."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.errors import CosimError
from cosim.fmi.block import FmuBlock
from cosim.library import Gain, Integrator, Step, Sum, UnitDelay
from cosim.master.adaptive import round_down
from cosim.master.algorithms import create_master
from cosim.testing import first_order_error, two_mass_error, two_mass_oscillator


def adaptive(diagram, t_end: float, step: float = 1e-3, **settings):
    simulation = Simulation(diagram, step, method="adaptive", **settings)
    try:
        return simulation.run(t_end)
    finally:
        simulation.terminate()


def replay(diagram, result, tick: float = 1e-9) -> None:
    """Step a fresh master through the accepted points of ``result`` only (no step is ever
    rejected) and check every output against ``result`` bit for bit."""
    ticks = np.rint(result.t / tick).astype(np.int64)
    master = create_master(diagram, tick)
    try:
        master.initialize(0.0)
        for i, (n, n_next) in enumerate(zip(ticks[:-1], ticks[1:]), start=1):
            n, n_next = int(n), int(n_next)
            master.advance(n, n * tick, n_next * tick, (n_next - n) * tick, n_next)
            for name in result.signals:
                np.testing.assert_array_equal(master.values[name], result[name][i], err_msg=f"{name} at row {i}")
    finally:
        master.terminate()
        master.release()


def test_the_error_falls_in_proportion_to_the_tolerance(first_order):
    errors, steps = [], []
    for rtol in (1e-1, 1e-2, 1e-3):
        result = adaptive(first_order(), 10.0, rtol=rtol)
        errors.append(first_order_error(result))
        steps.append(result.meta["steps"]["macro_steps"])
        assert errors[-1] < rtol
    assert 5 < errors[0] / errors[1] < 20 and 5 < errors[1] / errors[2] < 20, errors
    assert steps[0] < steps[1] < steps[2]
    oscillation = [two_mass_error(adaptive(two_mass_oscillator(), 1.0, rtol=rtol)) for rtol in (1e-1, 1e-2)]
    assert 5 < oscillation[0] / oscillation[1] < 20, oscillation


@pytest.mark.parametrize("rtol", [1e-2, 1e-3])
def test_on_a_transient_the_same_number_of_fixed_steps_gives_a_larger_error(first_order, rtol):
    """y = 1 - exp(-2 t) over 10 s: small steps where it moves, large ones where it has settled."""
    result = adaptive(first_order(), 10.0, rtol=rtol)
    steps = result.meta["steps"]["macro_steps"]
    fixed = Simulation(first_order(), 10.0 / steps).run(10.0)
    assert first_order_error(fixed) > 4 * first_order_error(result), steps


def test_on_the_steady_two_mass_oscillation_the_fixed_grid_is_about_as_good():
    """The oscillation never settles: the steps stay alike, and adaptivity buys little (docs/coupling.md)."""
    result = adaptive(two_mass_oscillator("stiff"), 10.0, rtol=1e-2)
    fixed = Simulation(two_mass_oscillator("stiff"), 10.0 / result.meta["steps"]["macro_steps"]).run(10.0)
    assert 1.0 < two_mass_error(fixed) / two_mass_error(result) < 1.5


def test_rejected_steps_are_rolled_back_exactly():
    result = adaptive(two_mass_oscillator("stiff"), 1.0, rtol=1e-2)
    assert result.meta["steps"]["rejected_steps"] > 0
    replay(two_mass_oscillator("stiff"), result)


def test_the_run_repeats_and_resumes_from_a_checkpoint_bit_for_bit():
    one = adaptive(two_mass_oscillator(), 1.0, rtol=1e-3)
    again = Simulation(two_mass_oscillator(), 1e-3, method="adaptive", rtol=1e-3)
    again.run(1.0, max_steps=1)  # as the runner warms up: a point of the run's own grid
    again.run(1.0, progress=lambda t, _: again.request_stop() if t > 0.4 else None)
    assert 0.4 < again.t < 1.0
    checkpoint = again.save_checkpoint()
    again.run(1.0, max_steps=50)
    again.restore_checkpoint(checkpoint)
    two = again.run(1.0)
    np.testing.assert_array_equal(one.t, two.t)
    for name in one.signals:
        np.testing.assert_array_equal(one[name], two[name])
    assert one.meta["steps"] == two.meta["steps"]
    assert one.meta["step_control"]["rtol"] == 1e-3


def test_an_intermediate_end_time_is_a_breakpoint():
    split = Simulation(two_mass_oscillator(), 1e-3, method="adaptive", rtol=1e-2)
    split.run(0.4)
    assert split.t == 0.4
    assert 0.4 in split.run(1.0).t


def test_a_step_that_would_stop_just_short_of_a_breakpoint_is_stretched_to_it():
    """An end 5 ns after an accepted point: the step that would reach that point ends at the end
    instead, and no 5 ns step is left (the USM's runs ended with one of 8 ns before)."""
    reference = adaptive(two_mass_oscillator(), 1.0, rtol=1e-2)
    k = len(reference.t) // 2
    t_end = float(reference.t[k]) + 5e-9
    result = adaptive(two_mass_oscillator(), t_end, rtol=1e-2)
    np.testing.assert_array_equal(result.t[:k], reference.t[:k])
    assert result.t[k] == t_end and len(result.t) == k + 1
    assert result.meta["steps"]["step_min"] == pytest.approx(np.diff(reference.t[: k + 1]).min(), abs=1e-9)


def test_a_step_rejected_just_before_a_breakpoint_is_retried_shorter():
    """A sampler at 1 ms and a tight tolerance: steps rejected a little before a sample time. Each
    retry is shorter than its rejected try (a stretch to the breakpoint is for first tries only;
    with it on retries too, this run repeated one rejected step for ever)."""
    simulation = Simulation(with_sampler(1e-3), 1e-3, method="adaptive", rtol=1e-3)
    tries = []
    advance = simulation.master.advance

    def counted(k, t, t_next, h, k_next=None):
        tries.append(k_next - k)
        assert len(tries) < 100_000, "the same step rejected again and again"
        return advance(k, t, t_next, h, k_next)

    simulation.master.advance = counted
    result = simulation.run(0.2)
    steps = result.meta["steps"]
    assert result.t[-1] == 0.2 and steps["rejected_steps"] > 0
    assert len(tries) == steps["macro_steps"] + steps["rejected_steps"]


def test_steps_are_whole_ticks_of_three_significant_digits():
    result = adaptive(two_mass_oscillator(), 1.0, rtol=1e-2)
    ticks = np.rint(result.t / 1e-9).astype(np.int64)
    np.testing.assert_array_equal(ticks * 1e-9, result.t)
    widths = np.diff(ticks)
    rounded = [round_down(int(m)) == m for m in widths[:-1]]  # the last step ends at t_end
    assert all(rounded), widths[:-1][~np.array(rounded)]
    assert round_down(12_345_678) == 12_300_000 and round_down(7) == 7


def with_sampler(period: float) -> Diagram:
    diagram = two_mass_oscillator()
    diagram.add(UnitDelay("sampler", period=period))
    diagram.connect("mass1.x", "sampler.u")
    return diagram


def test_sampled_blocks_keep_their_sample_times():
    result = adaptive(with_sampler(0.05), 1.0, rtol=1e-2)
    ticks = set(np.rint(result.t / 1e-9).astype(np.int64).tolist())
    samples = {k * 50_000_000 for k in range(21)}
    assert samples <= ticks
    held = result["sampler.y"][:, 0]
    changes = result.t[1:][np.diff(held) != 0]
    assert set(np.rint(changes / 1e-9).astype(np.int64).tolist()) <= samples
    replay(with_sampler(0.05), result)


def step_response() -> Diagram:
    """A set-point step at 0.5 s into an integrator loop: an input that jumps."""
    d = Diagram("step_response")
    d.add(Step("set_point", t_step=0.5, before=0.0, after=1.0))
    d.add(Sum("error", signs="+-"))
    d.add(Integrator("plant"))
    d.connect("set_point.y", "error.u1")
    d.connect("plant.y", "error.u2")
    d.connect("error.y", "plant.u")
    return d


def test_a_jump_is_taken_at_the_minimum_step_and_counted():
    result = adaptive(step_response(), 1.0, step=1e-2, rtol=1e-3, atol=1e-3, min_step=1e-5)
    steps = result.meta["steps"]
    assert steps["rejected_steps"] > 0 and steps["steps_at_min_step"] >= 1
    assert steps["step_min"] == pytest.approx(1e-5) and steps["step_max"] > 1e-3
    assert result.t[-1] == 1.0


def test_without_rollback_no_step_is_rejected():
    result = adaptive(two_mass_oscillator(), 1.0, rtol=1e-2, rollback=False)
    assert result.meta["steps"]["rejected_steps"] == 0
    assert two_mass_error(result) < 0.05


def fmu_loop(c_fmu, version: str) -> Diagram:
    """An FMU (``lag``) in a loop with native integrators: y -> integrator -> -1 -> u."""
    d = Diagram("fmu_loop")
    d.add(FmuBlock("lag", c_fmu("lag", version, "cs")))
    d.add(Integrator("integral", x0=1.0))
    d.add(Gain("minus", gain=-4.0))
    d.connect("lag.y", "integral.u")
    d.connect("integral.y", "minus.u")
    d.connect("minus.y", "lag.u")
    return d


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fmus_roll_back_through_their_saved_states(c_fmu, version):
    result = adaptive(fmu_loop(c_fmu, version), 2.0, step=0.1, rtol=1e-3)
    assert result.meta["steps"]["rejected_steps"] > 0
    replay(fmu_loop(c_fmu, version), result)


def test_an_fmu_that_cannot_save_its_state_is_named(c_fmu):
    with pytest.raises(CosimError, match=r"'lag' \(.*canGetAndSetFMUstate.*rollback=False"):
        adaptive(fmu_loop(c_fmu, "1.0"), 1.0, step=0.1)
    result = adaptive(fmu_loop(c_fmu, "1.0"), 1.0, step=0.1, rollback=False)
    assert result.meta["steps"]["rejected_steps"] == 0 and result.t[-1] == 1.0


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"rtol": -1.0}, "rtol of the adaptive method must be a number >= 0"),
        ({"atol": 0.0}, "atol of the adaptive method must be positive"),
        ({"min_step": 0.1, "max_step": 0.01}, "min_step = 0.1 s is above max_step = 0.01 s"),
        ({"rollback": "yes"}, "rollback must be True or False"),
        ({"tick": 3e-4}, "is not a whole multiple of the step 0.0003"),
        ({"rtool": 1e-3}, "unexpected keyword arguments 'rtool'"),
        ({"extrapolation": 1}, "method='adaptive' holds the inputs"),
    ],
)
def test_bad_settings_are_named(settings, message):
    with pytest.raises(CosimError, match=message):
        Simulation(two_mass_oscillator(), 1e-3, method="adaptive", **settings)


def test_settings_of_the_adaptive_method_are_refused_for_the_fixed_grid():
    with pytest.raises(CosimError, match="rtol apply to method='adaptive' or 'ecco' only, not to method='jacobi'"):
        Simulation(two_mass_oscillator(), 1e-3, rtol=1e-3)


def test_a_run_reports_its_steps_in_the_summary(tmp_path):
    from cosim.runs.runner import run_file

    path = tmp_path / "oscillator.py"
    path.write_text(
        "from cosim.testing import two_mass_oscillator\n"
        "SIMULATION = {'step': 1e-3, 't_end': 1.0, 'method': 'adaptive', 'rtol': 1e-2}\n"
        "def build():\n"
        "    return two_mass_oscillator()\n"
    )
    run_file(path, out=tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["macro_steps"] > 100 and summary["rejected_steps"] > 0
    assert 0 < summary["step_min"] < summary["step_max"] <= 1.0
