"""Model exchange (cosim.fmi.exchange, cosim.fmi.cvode): inputs by variability, CVODE's options,
accuracy against exact solutions and against fmpy's simulate_fmu, restarts, checkpoints.

Exact solutions: Dahlquist x' = -k x, x = exp(-k t); the bouncing ball's impacts (analytic);
VanDerPol from scipy's DOP853 at rtol = atol = 1e-13 (Radau at 1e-12 agrees to 3e-12).
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim import Diagram, Simulation
from cosim.fmi import FmuBlock, FmuCallError, FmuError
from cosim.testing import drive_block
from fmus.testmodels import spec

VERSIONS = ["2.0", "3.0"]
STEP = 0.01


def run(block: FmuBlock, t_end: float, step: float = STEP):
    """Our result of one block alone, and its solver statistics."""
    diagram = Diagram("one")
    diagram.add(block)
    sim = Simulation(diagram, step=step)
    try:
        return sim.run(t_end), block.solver_statistics()
    finally:
        sim.terminate()


def fmpy_run(path, t_end: float, step: float = STEP, **options) -> tuple[np.ndarray, int]:
    """fmpy's model-exchange result and how often it called getDerivatives."""
    calls = [0]

    def count(message: str) -> None:
        calls[0] += "GetDerivatives(" in message or "GetContinuousStateDerivatives(" in message

    result = fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        stop_time=t_end,
        output_interval=step,
        record_events=False,
        fmi_call_logger=count,
        **options,
    )
    return result, calls[0]


def vanderpol_exact(t: np.ndarray, mu: float = 1.0) -> np.ndarray:
    def f(_, x):
        return [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]]

    return solve_ivp(f, (t[0], t[-1]), [2.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t).y[0]


# ----- inputs by variability ----------------------------------------------------------------------
FEEDTHROUGH_OUTPUTS = ["Float64_continuous_output", "Float64_discrete_output", "Int32_output", "Boolean_output"]


def feedthrough_inputs(t: float) -> dict[str, np.ndarray]:
    """Piecewise constant inputs (a ZOH master and fmpy's input events then agree at the steps)."""
    k = int(np.floor(t * 4 + 1e-9))  # a new value every 0.25 s
    return {
        "Float64_continuous_input": np.array([0.5 * k]),
        "Float64_discrete_input": np.array([-1.5 * k]),
        "Int32_input": np.array([3 * k], dtype=np.int64),
        "Boolean_input": np.array([k % 2 == 1]),
    }


@pytest.mark.parametrize("version", VERSIONS)
def test_the_fmu_refuses_discrete_inputs_outside_event_mode_as_the_reference_fmus(c_fmu, version):
    """fmpy's own calls: a discrete input set in continuous-time mode is an error naming it."""
    path = c_fmu("feedthrough", version, "me")
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = fmpy.extract(str(path))
    cls = fmpy.fmi2.FMU2Model if version == "2.0" else fmpy.fmi3.FMU3Model
    logged = []
    fmu = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier)
    if version == "2.0":
        fmu.instantiate(callbacks=None, loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
    else:
        fmu.instantiate(loggingOn=True, logMessage=lambda *args: logged.append(args[-1]))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    setter = fmu.setReal if version == "2.0" else fmu.setFloat64
    setter([vr["Float64_continuous_input"]], [1.0])  # continuous: fine
    with pytest.raises(fmpy.fmi1.FMICallException, match=r"fmi[23]Set(Real|Float64) failed with status 3 \(error\)"):
        setter([vr["Float64_discrete_input"]], [1.0])
    if version == "3.0":  # FMI 2.0: fmpy's own logger callback, not captured here
        assert (
            logged[-1]
            .decode()
            .endswith(
                "variable Float64_discrete_input (value reference 5) cannot be set outside initialization "
                "and event mode (a discrete input)"
            )
        )
    fmu.enterEventMode()
    setter([vr["Float64_discrete_input"]], [1.0])  # in event mode: fine
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS)
def test_feedthrough_with_discrete_inputs_runs_and_equals_fmpy(c_fmu, version):
    path = c_fmu("feedthrough", version, "me")
    block = FmuBlock("f", path)
    assert block.kind == "me"
    trace = drive_block(block, feedthrough_inputs, 200, STEP)
    block.terminate()
    times = np.arange(201) * STEP
    inputs = ("Float64_continuous_input", "Float64_discrete_input", "Int32_input", "Boolean_input")
    dtype = [("time", np.float64), *((n, t) for n, t in zip(inputs, (np.float64, np.float64, np.int32, np.bool_)))]
    # fmpy's input signal: a step at every 0.25 s, two rows at the same time (before, after)
    signal = [
        (t, *(u[n][0].item() for n in inputs))
        for t in np.arange(0, 2.0001, 0.25)
        for u in ((feedthrough_inputs(t - 1e-9), feedthrough_inputs(t)) if t > 0 else (feedthrough_inputs(t),))
    ]
    theirs, _ = fmpy_run(path, 2.0, input=np.array(signal, dtype=dtype))
    np.testing.assert_array_equal(theirs["time"], times)
    for name in FEEDTHROUGH_OUTPUTS:
        ours = np.array([y[name][0] for y in trace])
        np.testing.assert_array_equal(ours, theirs[name], err_msg=name)
        expected = np.array([feedthrough_inputs(t)[name.replace("output", "input")][0] for t in times])
        np.testing.assert_array_equal(ours, expected, err_msg=name)


def test_tunable_parameters_reach_a_model_exchange_fmu_in_event_mode(c_fmu):
    block = FmuBlock("f", c_fmu("feedthrough", "3.0", "me"))
    block.initialize(0.0)
    block.compute_outputs(0.0, {})
    block.do_step(0.0, STEP, {})
    block.set_parameter("Float64_tunable_parameter", 2.5)
    with pytest.raises(FmuError, match="Float64_fixed_parameter' is fixed"):
        block.set_parameter("Float64_fixed_parameter", 1.0)
    block.do_step(STEP, STEP, {})
    assert block.compute_outputs(2 * STEP, {})["Float64_discrete_output"][0] == 2.5
    block.terminate()


# ----- accuracy against exact solutions and against fmpy --------------------------------------------
@pytest.mark.parametrize("version", VERSIONS)
def test_vanderpol_at_the_defaults_is_more_accurate_than_fmpys_defaults(c_fmu, version):
    """20 s, its default experiment: ours (rtol 1e-6) 7.5e-5 from the exact solution, fmpy's
    default run (rtol 1e-5) 7.3e-4."""
    path = c_fmu("vanderpol", version)
    ours, stats = run(FmuBlock("v", path, kind="me"), 20.0)
    exact = vanderpol_exact(ours.t)
    theirs, _ = fmpy_run(path, 20.0)
    ours_error = np.max(np.abs(ours["v.x0"][:, 0] - exact))
    fmpy_error = np.max(np.abs(theirs["x0"] - exact))
    assert ours_error < 1e-4 and fmpy_error > 5e-4
    assert ours_error < fmpy_error / 5
    assert stats["restarts"] == 0


@pytest.mark.parametrize("rtol", [1e-5, 1e-6, 1e-8])
def test_at_equal_tolerances_as_accurate_as_fmpy_at_no_more_cost(c_fmu, rtol):
    """The same CVODE (BDF, atol = rtol * nominal) with its history kept over the communication
    points, as fmpy keeps it: the same accuracy (within 2 %) and no more getDerivatives calls."""
    path = c_fmu("vanderpol", "2.0")
    ours, stats = run(FmuBlock("v", path, kind="me", rtol=rtol), 20.0)
    exact = vanderpol_exact(ours.t)
    theirs, fmpy_calls = fmpy_run(path, 20.0, relative_tolerance=rtol)
    ours_error = np.max(np.abs(ours["v.x0"][:, 0] - exact))
    fmpy_error = np.max(np.abs(theirs["x0"] - exact))
    assert ours_error <= 1.02 * fmpy_error
    assert stats["rhs_evaluations"] <= fmpy_calls


@pytest.mark.parametrize(
    "model, t_end, variable", [("vanderpol", 20.0, "x0"), ("ball", 2.0, "h"), ("dahlquist", 10.0, "x")]
)
def test_with_fmpys_settings_we_reproduce_fmpys_default_run(c_fmu, model, t_end, variable):
    """fmpy's defaults are rtol 1e-5, atol rtol * nominal and a maximum step of a fiftieth of the
    run; with those ours equals fmpy's simulate_fmu to round-off (1e-14), with fewer calls."""
    path = c_fmu(model, "2.0")
    ours, stats = run(FmuBlock("m", path, kind="me", rtol=1e-5, max_step=t_end / 50), t_end)
    theirs, fmpy_calls = fmpy_run(path, t_end)
    np.testing.assert_allclose(ours[f"m.{variable}"][:, 0], theirs[variable], rtol=0, atol=1e-13)
    assert stats["rhs_evaluations"] <= fmpy_calls


@pytest.mark.parametrize("version", ["1.0", *VERSIONS])
@pytest.mark.parametrize("method", ["bdf", "adams"])
def test_dahlquist_against_its_exact_solution(c_fmu, version, method):
    path = c_fmu("dahlquist", version, "me" if version == "1.0" else "both")
    for rtol, bound in ((1e-6, 5e-6), (1e-10, 2e-9)):
        ours, stats = run(FmuBlock("d", path, kind="me", rtol=rtol, method=method), 10.0, step=0.1)
        error = np.max(np.abs(ours["d.x"][:, 0] - spec("dahlquist").expected(ours.t)))
        assert error < bound, (rtol, error)
        assert stats["restarts"] == 0
        assert rtol < 1e-6 or stats["steps"] < 100  # fewer steps than the 100 communication points


def test_dahlquist_at_the_defaults_beats_fmpys_defaults(c_fmu):
    path = c_fmu("dahlquist", "2.0")
    ours, _ = run(FmuBlock("d", path, kind="me"), 10.0, step=0.1)
    theirs, _ = fmpy_run(path, 10.0, step=0.1)
    exact = spec("dahlquist").expected(ours.t)
    assert np.max(np.abs(ours["d.x"][:, 0] - exact)) <= np.max(np.abs(theirs["x"] - exact))


@pytest.mark.parametrize("version", VERSIONS)
def test_bouncing_ball_impacts_and_heights_against_the_analytic_solution(c_fmu, version):
    """At the defaults, better than fmpy's defaults; at rtol 1e-10 the heights to 1e-8 m."""
    path = c_fmu("ball", version)
    ours, stats = run(FmuBlock("b", path, kind="me"), 2.0)
    theirs, _ = fmpy_run(path, 2.0)
    h, _ = spec("ball").expected(ours.t)
    assert np.max(np.abs(ours["b.h"][:, 0] - h)) <= np.max(np.abs(theirs["h"] - h))
    # two per impact before t = 2 s (4 of them): the crossing down, and h coming back up through
    # 0 just after the bounce (fmpy restarts there too); none elsewhere
    assert stats["restarts"] == 8
    tight, _ = run(FmuBlock("b", path, kind="me", rtol=1e-10), 2.0)
    np.testing.assert_allclose(tight["b.h"][:, 0], h, atol=1e-8)


# ----- restarts and options -------------------------------------------------------------------------
def test_cvode_keeps_its_history_where_nothing_happens(c_fmu):
    """The lag's input changes at 0.5 s and 1.0 s only: two restarts, and far fewer CVODE steps
    than communication points (before, every one of the 200 points was a restart)."""
    block = FmuBlock("lag", c_fmu("lag", "2.0"), kind="me")
    drive_block(
        block, lambda t: {"u": np.array([1.0 if t < 0.5 - 1e-9 else (2.0 if t < 1.0 - 1e-9 else 0.5)])}, 200, STEP
    )
    stats = block.solver_statistics()
    block.terminate()
    assert stats["restarts"] == 2
    assert stats["steps"] < 120


def test_an_isolated_model_exchange_fmu_takes_the_options_and_reports_its_statistics(c_fmu):
    path = c_fmu("dahlquist", "3.0")
    ours, stats = run(FmuBlock("d", path, kind="me", isolate=True, method="adams", rtol=1e-8), 10.0, step=0.1)
    alone, alone_stats = run(FmuBlock("d", path, kind="me", method="adams", rtol=1e-8), 10.0, step=0.1)
    np.testing.assert_array_equal(ours["d.x"], alone["d.x"])
    assert stats == alone_stats and stats["steps"] > 0


def test_max_step_and_adams_are_taken(c_fmu):
    path = c_fmu("vanderpol", "3.0")
    _, free = run(FmuBlock("v", path, kind="me", rtol=1e-8), 20.0)
    _, capped = run(FmuBlock("v", path, kind="me", rtol=1e-8, max_step=0.001), 20.0)
    assert free["steps"] < 2000 <= capped["steps"]  # 20 s at most 1 ms a step
    adams, stats = run(FmuBlock("v", path, kind="me", rtol=1e-8, atol=1e-10, method="adams"), 20.0)
    assert np.max(np.abs(adams["v.x0"][:, 0] - vanderpol_exact(adams.t))) < 1e-6
    assert stats["steps"] != free["steps"]


def test_bad_solver_options_are_named(c_fmu):
    path = c_fmu("dahlquist", "2.0")
    with pytest.raises(FmuError, match="method must be one of bdf, adams, got 'rk45'"):
        FmuBlock("d", path, kind="me", method="rk45")
    with pytest.raises(FmuError, match=r"atol=-1\.0"):
        FmuBlock("d", path, kind="me", atol=-1.0)
    with pytest.raises(FmuError, match=r"max_step=0"):
        FmuBlock("d", path, kind="me", max_step=0)


def test_a_failing_derivative_call_is_named_through_cvode(c_fmu):
    block = FmuBlock("bad", c_fmu("faulty", "3.0"), kind="me", parameters={"mode": 2})
    with pytest.raises(FmuCallError, match="fmi3GetContinuousStateDerivatives|getDerivatives"):
        drive_block(block, lambda t: {}, 100, STEP)
    block.terminate()


@pytest.mark.parametrize("method", ["bdf", "adams"])
def test_checkpoint_of_a_model_exchange_fmu_resumes_bit_for_bit(c_fmu, method):
    """A saved checkpoint is a restart point: the run that saved it and a run restored from it
    give the same bits; a run without it differs from them only within the tolerances."""

    def simulation():
        d = Diagram("one")
        d.add(FmuBlock("v", c_fmu("vanderpol", "2.0"), kind="me", method=method))
        return Simulation(d, step=STEP)

    saving = simulation()
    saving.run(7.0)
    checkpoint = saving.save_checkpoint()
    whole = saving.run(12.0)
    saving.terminate()
    resumed_sim = simulation()
    resumed_sim.restore_checkpoint(checkpoint)
    resumed = resumed_sim.run(12.0)
    resumed_sim.terminate()
    np.testing.assert_array_equal(resumed["v.x0"], whole["v.x0"])
    plain = simulation()
    without = plain.run(12.0)
    plain.terminate()
    np.testing.assert_allclose(without["v.x0"], whole["v.x0"], atol=1e-4)


@pytest.mark.parametrize("version", ["1.0", *VERSIONS])
def test_absolute_tolerances_scale_with_the_nominal_values(c_fmu, version):
    """scaled is dahlquist with x(0) = 1e6 and nominal 1e6: with atol = rtol * nominal it is
    integrated as dahlquist scaled by 1e6 (the same steps, the same relative error); with the
    absolute tolerance of a unit nominal (atol = 1e-12 here) it takes other steps."""
    kind = "me" if version == "1.0" else "both"
    unit, unit_stats = run(FmuBlock("d", c_fmu("dahlquist", version, kind), kind="me"), 10.0, step=0.1)
    big, big_stats = run(FmuBlock("d", c_fmu("scaled", version, kind), kind="me"), 10.0, step=0.1)
    assert big_stats["steps"] == unit_stats["steps"]
    np.testing.assert_allclose(big["d.x"][:, 0] / 1e6, unit["d.x"][:, 0], rtol=1e-9, atol=1e-13)
    _, unscaled = run(FmuBlock("d", c_fmu("scaled", version, kind), kind="me", atol=1e-12), 10.0, step=0.1)
    assert unscaled["steps"] != unit_stats["steps"]
