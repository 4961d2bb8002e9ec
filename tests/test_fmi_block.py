"""FmuBlock on FMUs we did not export: the C test FMUs of fmus.testmodels (FMI 1.0, 2.0, 3.0,
co-simulation and model exchange), each compared with fmpy.simulate_fmu on the same FMU.

Co-simulation is compared bit for bit: the master steps from t0 + k*h and fmpy from differences
of such points, so the steps are binary fractions of a second (2**-6 s ...), where both masters
pass the FMU the same h. Model exchange is compared within stated tolerances (the integrators
differ from fmpy's loop in where they stop).
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from cosim import AlgebraicLoopError, Diagram, Simulation, SimulationError
from cosim.fmi import FmuBlock, FmuCallError, FmuError, FmuUnsupportedError, FmuVariableError
from cosim.testing import drive_block
from fmus.testmodels import spec
from fmus.testmodels.models import INT_TYPES, ball_events, wrap

H = 2.0**-6
"""A communication step that both masters pass on exactly."""

ALL = [
    ("1.0", "cs", "cs"),
    ("1.0", "me", "me"),
    ("2.0", "both", "cs"),
    ("2.0", "both", "me"),
    ("3.0", "both", "cs"),
    ("3.0", "both", "me"),
]
"""(version, the FMU's kinds, the kind FmuBlock runs): every version x kind."""
CS = [case for case in ALL if case[2] == "cs"]
ME = [case for case in ALL if case[2] == "me"]
FMI_TYPE = {"cs": "CoSimulation", "me": "ModelExchange"}


def ids(cases):
    return [f"{v}-{k}" for v, _, k in cases]


def simulate(block: FmuBlock, t_end: float, step: float = H, **options) -> tuple:
    """Run a diagram of the one block; returns (result, simulation)."""
    diagram = Diagram("one")
    diagram.add(block)
    sim = Simulation(diagram, step=step, **options)
    try:
        return sim.run(t_end), sim
    finally:
        sim.terminate()


def fmpy_run(path, kind: str, t_end: float, step: float = H, **kwargs):
    return fmpy.simulate_fmu(
        str(path), fmi_type=FMI_TYPE[kind], stop_time=t_end, output_interval=step, record_events=False, **kwargs
    )


# ----- co-simulation against fmpy, bit for bit ----------------------------------------------------
@pytest.mark.parametrize("version, fmu_kind, kind", CS, ids=ids(CS))
@pytest.mark.parametrize(
    "model, outputs", [("lag", ["y"]), ("staircase", ["counter", "value"]), ("ball", ["h", "v"]), ("stepout", ["y"])]
)
def test_co_simulation_equals_fmpy_bit_for_bit(c_fmu, version, fmu_kind, kind, model, outputs):
    path = c_fmu(model, version, fmu_kind)
    ours, _ = simulate(FmuBlock("m", path, kind=kind), 2.0)
    theirs = fmpy_run(path, kind, 2.0)
    np.testing.assert_array_equal(ours.t, theirs["time"])
    for name in outputs:
        np.testing.assert_array_equal(ours[f"m.{name}"][:, 0], theirs[name], err_msg=name)
    if model == "staircase":
        assert ours["m.counter"].dtype == np.int64
        assert ours["m.counter"][:, 0].tolist() == np.floor(ours.t + 1e-9).astype(int).tolist()


@pytest.mark.parametrize("version, fmu_kind, kind", CS, ids=ids(CS))
def test_outputs_computed_only_in_do_step_are_not_silenced(c_fmu, version, fmu_kind, kind):
    """stepout stores y = x + u at the end of doStep only: the outputs at t_k are those of the
    step that ended there, never the start value again, and setting inputs does not change them."""
    block = FmuBlock("m", c_fmu("stepout", version, fmu_kind), kind=kind)
    assert block.undeclared_outputs == ["y"] and block.direct_dependencies("y") == ()
    trace = drive_block(block, lambda t: {"u": np.array([2.0])}, 4, 0.25)
    block.terminate()
    assert [y["y"][0] for y in trace] == [0.0, 2.5, 3.0, 3.5, 4.0]  # x_k + u, x_k = 2 k h


# ----- model exchange: events, within tolerances -------------------------------------------------
@pytest.mark.parametrize("version, fmu_kind, kind", ME, ids=ids(ME))
@pytest.mark.parametrize(
    "integrator, options, tolerance", [("cvode", {"rtol": 1e-10}, 2e-6), ("rk4", {"substeps": 8}, 1e-8)]
)
def test_bouncing_ball_bounces_at_the_right_times(c_fmu, version, fmu_kind, kind, integrator, options, tolerance):
    """h(t) against the analytic solution on a grid that holds the bounces; the bounce times are
    located to 1e-10 s (rk4 bisection) or by CVODE's root finding."""
    block = FmuBlock("ball", c_fmu("ball", version, fmu_kind), kind=kind, integrator=integrator, **options)
    ours, _ = simulate(block, 2.0, step=0.01)
    h, v = spec("ball").expected(ours.t)
    np.testing.assert_allclose(ours["ball.h"][:, 0], h, atol=tolerance)
    first, second = ball_events()[:2]
    falls = np.flatnonzero(np.diff(np.sign(ours["ball.v"][:, 0])) > 0)  # v jumps from down to up
    assert ours.t[falls[0]] < first[0] <= ours.t[falls[0] + 1]
    assert ours.t[falls[1]] < second[0] <= ours.t[falls[1] + 1]


@pytest.mark.parametrize("version, fmu_kind, kind", ME, ids=ids(ME))
def test_model_exchange_agrees_with_fmpy_cvode(c_fmu, version, fmu_kind, kind):
    path = c_fmu("ball", version, fmu_kind)
    ours, _ = simulate(FmuBlock("ball", path, kind=kind, rtol=1e-8), 2.0, step=1 / 64)
    theirs = fmpy_run(path, kind, 2.0, step=1 / 64, relative_tolerance=1e-8)
    np.testing.assert_allclose(ours["ball.h"][:, 0], theirs["h"], atol=1e-5)


STAIRCASE = [(*case, integrator) for case in ALL for integrator in (("cvode", "rk4") if case[2] == "me" else ("-",))]
"""Every version x kind, model exchange with both integrators (co-simulation has none of ours)."""


@pytest.mark.parametrize(
    "version, fmu_kind, kind, integrator", STAIRCASE, ids=[f"{v}-{k}-{i}" for v, _, k, i in STAIRCASE]
)
def test_staircase_counts_time_events(c_fmu, version, fmu_kind, kind, integrator):
    options = {"integrator": integrator} if kind == "me" else {}
    block = FmuBlock("s", c_fmu("staircase", version, fmu_kind), kind=kind, **options)
    ours, _ = simulate(block, 4.5, step=0.125)
    counter = np.floor(ours.t + 1e-9).astype(int)
    assert ours["s.counter"][:, 0].tolist() == counter.tolist()
    np.testing.assert_array_equal(ours["s.value"][:, 0], 0.5 * counter)


@pytest.mark.parametrize("version, fmu_kind, kind", ALL, ids=ids(ALL))
def test_a_terminate_request_ends_the_run(c_fmu, version, fmu_kind, kind):
    if version == "1.0" and kind == "cs":  # FMI 1.0 co-simulation has no terminate request: a Discard
        pytest.skip("covered by test_fmi1_discard_is_an_error")
    block = FmuBlock("term", c_fmu("terminator", version, fmu_kind), kind=kind)
    ours, sim = simulate(block, 5.0, step=0.25)
    assert ours.t[-1] == 3.5 and sim.stopped["block"] == "term" and sim.stopped["time"] == 3.5
    assert "asked to terminate at t = 3.5 s" in ours.meta["stopped"]["reason"]
    assert ours["term.count"][-1, 0] == 3
    if version != "1.0":
        theirs = fmpy_run(c_fmu("terminator", version, fmu_kind), kind, 5.0, step=0.25)
        # fmpy records the point of termination in co-simulation, not in model exchange
        assert theirs["time"][-1] == (3.5 if kind == "cs" else 3.25)
        np.testing.assert_array_equal(ours["term.count"][: len(theirs), 0], theirs["count"])


def test_fmi1_discard_is_an_error(c_fmu):
    block = FmuBlock("term", c_fmu("terminator", "1.0", "cs"))
    with pytest.raises(SimulationError, match="fmiDoStep failed: status 2") as info:
        simulate(block, 5.0, step=0.25)
    assert info.value.result.t[-1] == 3.25  # everything before the failing step is kept


# ----- every variable type -----------------------------------------------------------------------
def typed_inputs(version: str) -> dict[str, np.ndarray]:
    values = {
        "u_real": np.array([1.25]),
        "u_integer": np.array([-7]),
        "u_boolean": np.array([True]),
        "u_enum": np.array([3]),
    }
    if version == "3.0":
        values["u_float32"] = np.array([0.1])
        values.update(
            {
                f"u_{t.lower()}": np.array([v])
                for t, v in (
                    ("Int8", 127),
                    ("UInt8", 255),
                    ("Int16", -32768),
                    ("UInt16", 9),
                    ("UInt32", 2**32 - 1),
                    ("Int64", 2**62 + 1),
                    ("UInt64", 2**62),
                )
            }
        )
    return values


@pytest.mark.parametrize("version, fmu_kind, kind", ALL, ids=ids(ALL))
def test_every_variable_type_in_and_out(c_fmu, version, fmu_kind, kind):
    block = FmuBlock("t", c_fmu("types", version, fmu_kind), kind=kind)
    try:
        u = typed_inputs(version)
        y = drive_block(block, lambda t: u, 2, 0.5)[-1]
        assert block.output_ports["y_real"].type == "real" and block.output_ports["y_integer"].type == "integer"
        assert block.output_ports["y_boolean"].type == "boolean" and block.output_ports["y_enum"].type == "integer"
        assert sorted(block.unported) == sorted(
            ["u_string", "y_string"] + (["u_binary", "y_binary"] if version == "3.0" else [])
        )
        assert y["y_real"][0] == 2.0 * 1.25 + 0.5 and y["y_integer"][0] == -7 + 1
        assert y["y_boolean"].tolist() == [False] and y["y_enum"][0] == 1  # high -> off
        assert y["y_integer"].dtype == np.int64 and y["y_boolean"].dtype == bool
        if version == "3.0":
            assert y["y_float32"][0] == float(np.float32(2.0 * np.float32(0.1) + 0.5))
            for t, bits, signed in INT_TYPES:
                given = int(u[f"u_{t.lower()}"][0])
                assert y[f"y_{t.lower()}"][0] == wrap(given + 1, bits, signed), t
    finally:
        block.terminate()


@pytest.mark.parametrize("version, fmu_kind, kind", [c for c in ALL if c[0] != "1.0"], ids=ids(ALL[2:]))
def test_types_agree_with_fmpy(c_fmu, version, fmu_kind, kind):
    path = c_fmu("types", version, fmu_kind)
    starts = {"u.real": 1.25, "u.integer": -7, "u.boolean": True}
    block = FmuBlock("t", path, kind=kind)
    inputs = {name.replace(".", "_"): np.array([value]) for name, value in starts.items()}
    ours = drive_block(block, lambda t: inputs, 2, 0.5)
    block.terminate()
    theirs = fmpy_run(path, kind, 1.0, step=0.5, start_values=starts)
    for name in ("y.real", "y.integer", "y.boolean", "y.enum"):
        np.testing.assert_array_equal([y[name.replace(".", "_")][0] for y in ours], theirs[name], err_msg=name)


@pytest.mark.parametrize("version, fmu_kind, kind", ALL, ids=ids(ALL))
def test_parameters_of_every_type_and_tunable_ones_during_a_run(c_fmu, version, fmu_kind, kind):
    block = FmuBlock(
        "t",
        c_fmu("types", version, fmu_kind),
        kind=kind,
        parameters={"p_integer": 5, "p_boolean": False, "p_string": "pre-"},
    )
    try:
        assert block.parameter("p_string") == "pre-" and block.parameter("offset") == 0.5
        with pytest.raises(FmuVariableError, match=r"parameter 'p_integer' \((Integer|Int32)\): 2.5 does not fit"):
            block.set_parameter("p_integer", 2.5)
        u = {"u_real": np.array([1.0]), "u_integer": np.array([1]), "u_boolean": np.array([True])}
        y = drive_block(block, lambda t: u, 1, 0.5)[-1]
        assert y["y_integer"][0] == 6 and y["y_boolean"].tolist() == [True]  # 1 + 5, True xor False
        if version == "1.0":  # FMI 1.0 has no tunable parameters: every one is fixed once running
            with pytest.raises(FmuVariableError, match="parameter 'k' is fixed: it can change only before"):
                block.set_parameter("k", 3.0)
            return
        block.set_parameter("k", 3.0)  # tunable: reaches the FMU now (CS) or at the next step's event (ME)
        block.do_step(0.5, 0.5, u)
        assert block.compute_outputs(1.0, u)["y_real"][0] == 3.0 * 1.0 + 0.5
        with pytest.raises(FmuVariableError, match=r"parameter 'offset' is fixed.*tunable parameters: k"):
            block.set_parameter("offset", 1.0)
        assert block.parameter("offset") == 0.5
    finally:
        block.terminate()


def test_fmi3_arrays_become_ports_of_their_shape(c_fmu):
    for kind in ("cs", "me"):
        block = FmuBlock("a", c_fmu("array", "3.0"), kind=kind)
        try:
            assert block.input_ports["u"].shape == (3,) and block.output_ports["y"].shape == (2, 3)
            assert block.output_ports["n"].type == "integer" and block.parameter("K").shape == (2, 3)
            u = {"u": np.array([1.0, -2.0, 0.5])}
            y = drive_block(block, lambda t: u, 1, 0.1)[-1]
            np.testing.assert_array_equal(y["y"].reshape(2, 3), np.arange(1.0, 7.0).reshape(2, 3) * u["u"])
            assert y["n"].tolist() == [7, 8]
            K = np.full((2, 3), 2.0)
            block.set_parameter("K", K)  # tunable
            block.do_step(0.1, 0.1, u)
            np.testing.assert_array_equal(block.compute_outputs(0.2, u)["y"].reshape(2, 3), K * u["u"])
            with pytest.raises(FmuVariableError, match=r"needs shape \(2, 3\)"):
                block.set_parameter("K", [1.0, 2.0])
        finally:
            block.terminate()


# ----- dependencies and call order ---------------------------------------------------------------
def nodeps_loop(c_fmu, version: str, feedthrough: str = "declared") -> Diagram:
    """Two FMUs without dependency information, each feeding the other through y2 = x + gain u."""
    d = Diagram("loop")
    for name in ("a", "b"):
        d.add(FmuBlock(name, c_fmu("nodeps", version, "cs" if version == "1.0" else "both"), feedthrough=feedthrough))
    d.connect("a.y2", "b.u")
    d.connect("b.y2", "a.u")
    return d


def reference_jacobi(c_fmu, version: str, steps: int, h: float) -> list[tuple[float, float]]:
    """The loop as a hand-written master runs it: get both outputs, set each input, doStep both."""
    from fmpy.simulation import instantiate_fmu

    path = c_fmu("nodeps", version, "both")
    md = fmpy.read_model_description(str(path))
    folders = [fmpy.extract(str(path)) for _ in range(2)]
    fmus = [instantiate_fmu(f, md, "CoSimulation") for f in folders]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    get = (lambda f, n: f.getReal([vr[n]])[0]) if version == "2.0" else (lambda f, n: f.getFloat64([vr[n]])[0])
    put = (
        (lambda f, n, x: f.setReal([vr[n]], [x])) if version == "2.0" else (lambda f, n, x: f.setFloat64([vr[n]], [x]))
    )
    for fmu in fmus:
        if version == "2.0":
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
    trace = []
    for k in range(steps + 1):
        y2 = [get(f, "y2") for f in fmus]
        trace.append((get(fmus[0], "y"), get(fmus[1], "y")))
        if k == steps:
            break
        put(fmus[0], "u", y2[1])
        put(fmus[1], "u", y2[0])
        for fmu in fmus:
            fmu.doStep(k * h, h)
    for fmu in fmus:
        fmu.terminate()
        fmu.freeInstance()
    return trace


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_fmus_without_dependency_information_run_in_a_feedback_loop(c_fmu, version):
    sim = Simulation(nodeps_loop(c_fmu, version), step=H)
    res = sim.run(1.0)
    sim.terminate()
    assert res["a.y"][-1, 0] > 0.1  # it runs, and the loop drives the states up
    # FMI 1.0 against the FMI 2.0 hand-written loop: the same C model, so the same bits
    reference = reference_jacobi(c_fmu, "2.0" if version == "1.0" else version, len(res) - 1, H)
    np.testing.assert_array_equal(np.column_stack([res["a.y"][:, 0], res["b.y"][:, 0]]), reference)


def test_feedthrough_all_puts_them_in_an_algebraic_loop(c_fmu):
    diagram = nodeps_loop(c_fmu, "2.0", feedthrough="all")
    try:
        with pytest.raises(AlgebraicLoopError, match=r"a\.y2 -> b\.u -> b\.y2 -> a\.u"):
            Simulation(diagram, step=H)
    finally:
        for block in diagram.blocks.values():
            block.terminate()


def test_declared_dependencies_are_taken(c_fmu):
    block = FmuBlock("t", c_fmu("types", "3.0"))
    try:
        assert block.direct_dependencies("y_real") == ("u_real",) and block.undeclared_outputs == []
        assert block.direct_dependencies("y_uint8") == ("u_uint8",)
    finally:
        block.terminate()


# ----- state, kinds, unsupported features, failures -----------------------------------------------
@pytest.mark.parametrize("version, fmu_kind, kind", [c for c in ALL if c[0] != "1.0"], ids=ids(ALL[2:]))
def test_checkpoint_resumes_bit_for_bit(c_fmu, version, fmu_kind, kind):
    def simulation():
        d = Diagram("one")
        d.add(FmuBlock("ball", c_fmu("ball", version, fmu_kind), kind=kind))
        return Simulation(d, step=0.01)

    once = simulation()
    once.run(0.7)
    once.save_checkpoint()  # model exchange: CVODE restarts where a checkpoint is saved (cosim.fmi.exchange)
    whole = once.run(1.5)
    once.terminate()
    sim = simulation()
    sim.run(0.7)
    checkpoint = sim.save_checkpoint()
    sim.run(1.2)
    sim.restore_checkpoint(checkpoint)
    resumed = sim.run(1.5)
    sim.terminate()
    np.testing.assert_array_equal(resumed["ball.h"], whole["ball.h"])


def test_fmi1_has_no_fmu_state(c_fmu):
    block = FmuBlock("lag", c_fmu("lag", "1.0", "cs"))
    try:
        block.initialize(0.0)
        with pytest.raises(FmuCallError, match="fmiGetFMUstate failed: the FMU cannot get and set its state"):
            block.get_state()
    finally:
        block.terminate()


def test_kind_auto_prefers_co_simulation(c_fmu):
    for path, expected in (
        (c_fmu("lag", "2.0"), "cs"),
        (c_fmu("lag", "1.0", "me"), "me"),
        (c_fmu("lag", "3.0", "me"), "me"),
    ):
        block = FmuBlock("lag", path)
        assert block.kind == expected, path
        block.terminate()


def test_clocks_are_refused_clearly(c_fmu):
    with pytest.raises(FmuUnsupportedError, match="FMI 3.0 clocks are not supported"):
        FmuBlock("c", c_fmu("clocked", "3.0"))


@pytest.mark.parametrize("version, fmu_kind", [("1.0", "cs"), ("2.0", "both"), ("3.0", "both")])
@pytest.mark.parametrize(
    "mode, call, status", [(1, "DoStep", 2), (2, "DoStep", 3), (3, "DoStep", 4), (7, "GetReal", 3)]
)
def test_failing_fmus_name_the_call_and_keep_the_partial_result(c_fmu, version, fmu_kind, mode, call, status):
    prefix = {"1.0": "fmi", "2.0": "fmi2", "3.0": "fmi3"}[version]
    call = f"{prefix}{'GetFloat64' if version == '3.0' and call == 'GetReal' else call}"
    block = FmuBlock("bad", c_fmu("faulty", version, fmu_kind), parameters={"mode": mode})
    with pytest.raises(SimulationError, match=f"{call} failed: status {status}") as info:
        simulate(block, 1.0, step=0.125)
    cause = info.value.__cause__
    assert isinstance(cause, FmuCallError) and cause.call == call and cause.status == status
    assert "instance 'bad'" in str(cause) and "faulty" in str(cause)  # what the FMU logged
    assert info.value.result.t[-1] == pytest.approx(0.5 if mode != 7 else 0.375)
    block.terminate()  # safe after any status, fatal included (no FMI call is made then)


@pytest.mark.parametrize("integrator", ["cvode", "rk4"])
def test_a_failing_model_exchange_fmu_names_the_call(c_fmu, integrator):
    block = FmuBlock("bad", c_fmu("faulty", "2.0"), kind="me", integrator=integrator, parameters={"mode": 2})
    with pytest.raises(SimulationError, match="getDerivatives failed") as info:
        simulate(block, 1.0, step=0.125)
    assert isinstance(info.value.__cause__, FmuCallError) and info.value.result.t[-1] <= 0.5


def test_event_iteration_that_does_not_converge(c_fmu, monkeypatch):
    block = FmuBlock("s", c_fmu("staircase", "2.0"), kind="me", max_event_iterations=5)
    adapter = block._adapter
    original = adapter.update_discrete_states

    def endless():
        info = original()
        return type(info)(True, False, info.states_changed, info.next_time)

    with pytest.raises(SimulationError, match="event iteration at t = 0 s did not converge in 5 iterations"):
        monkeypatch.setattr(adapter, "update_discrete_states", endless)
        simulate(block, 2.0, step=0.125)
    block.terminate()


def test_bad_model_exchange_options_are_named(c_fmu):
    with pytest.raises(FmuError, match="instance 'b'.*integrator must be one of cvode, rk4"):
        FmuBlock("b", c_fmu("ball", "2.0"), kind="me", integrator="euler")
    with pytest.raises(FmuError, match="substeps must be a positive integer"):
        FmuBlock("b", c_fmu("ball", "2.0"), kind="me", integrator="rk4", substeps=0)
