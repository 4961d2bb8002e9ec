"""The C test FMUs of fmus.testmodels, checked with fmpy alone (not with cosim), so that later
failures of our importer on them can be blamed on the importer.

fmpy 0.3.32 declares the return type of the FMI 1.0 co-simulation functions fmiDoStep,
fmiInitializeSlave, fmiGet*Status, ... as a C string, so a non-OK status from such a call makes
it read memory at address 2 or 3 and crash the interpreter; the FMI 1.0 co-simulation FMUs are
therefore driven through an fmpy instance whose return types are corrected (``_fixed_fmu1``).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException, FMU1Slave, fmi1LastSuccessfulTime
from fmpy.fmi2 import fmi2Terminated, fmi2LastSuccessfulTime
from fmpy.model_description import read_model_description
from fmpy.simulation import instantiate_fmu
from fmpy.validation import validate_fmu

from fmus.testmodels import MODELS, build_fmu, spec, variants
from fmus.testmodels.description import model_description
from fmus.testmodels.models import INT_TYPES, ball_events

FMI_TYPES = {"cs": ("CoSimulation",), "me": ("ModelExchange",), "both": ("CoSimulation", "ModelExchange")}


def cases(model: str) -> list[tuple[str, str, str]]:
    """(version, kind, fmi_type) of the FMUs compiled for a model in these tests: FMI 1.0 cs
    and me, FMI 2.0/3.0 "both" run as CS and as ME (a model of one interface: that one)."""
    out = []
    for version in spec(model).versions:
        kinds = spec(model).kinds(version)
        for kind in kinds if version == "1.0" or len(kinds) == 1 else ("both",):
            out += [(version, kind, t) for t in FMI_TYPES[kind]]
    return out


def case_ids(model):
    return [f"{v}-{t[:2]}" for v, _, t in cases(model)]


# the FMUs these tests compile (besides lag, whose single-interface variants are checked too)
COMPILED = sorted(
    {(m, v, k) for m in MODELS for v, k, _ in cases(m)} | {("lag", v, k) for v in ("2.0", "3.0") for k in ("cs", "me")}
)


@pytest.fixture(scope="module", autouse=True)
def compiled(c_fmu):
    """Compile all FMUs of this module up front, on all cores, and measure it."""
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 1)) as pool:
        paths = dict(zip(COMPILED, pool.map(lambda a: c_fmu(*a), COMPILED)))
    print(f"\ncompiled {len(paths)} C test FMUs in {time.perf_counter() - start:.1f} s")
    return paths


# --- fmpy helpers ----------------------------------------------------------------------------------


def _fixed_fmu1(fmu):
    """Correct fmpy's return types of the FMI 1.0 co-simulation functions (see the docstring)."""
    if isinstance(fmu, FMU1Slave):
        for name, f in fmu._functions.items():
            if f.restype is ctypes.c_char_p and name not in ("fmi1GetVersion", "fmi1GetTypesPlatform"):
                f.restype = ctypes.c_int
    return fmu


@contextlib.contextmanager
def opened(path, fmi_type):
    """An instantiated fmpy FMU object (not initialized) and its model description."""
    md = read_model_description(str(path))
    unzipdir = fmpy.extract(str(path))
    fmu = _fixed_fmu1(instantiate_fmu(unzipdir, md, fmi_type))
    try:
        yield fmu, md
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)


def simulate(path, version, fmi_type, **kwargs):
    """fmpy.simulate_fmu; FMI 1.0 co-simulation with the corrected fmpy instance."""
    if version == "1.0" and fmi_type == "CoSimulation":
        with opened(path, fmi_type) as (fmu, md):
            return fmpy.simulate_fmu(str(path), fmi_type=fmi_type, fmu_instance=fmu, model_description=md, **kwargs)
    return fmpy.simulate_fmu(str(path), fmi_type=fmi_type, **kwargs)


def initialize(fmu, version, fmi_type, start_time=0.0):
    if version == "1.0":
        if fmi_type == "CoSimulation":
            fmu.initialize(tStart=start_time, stopTime=None)
        else:
            fmu.setTime(start_time)
            fmu.initialize()
    elif version == "2.0":
        fmu.setupExperiment(startTime=start_time)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=start_time)
        fmu.exitInitializationMode()


def _accessor(md, name, what):
    var = next(v for v in md.modelVariables if v.name == name)
    t = var.type
    if t == "Enumeration":
        t = "Integer" if md.fmiVersion in ("1.0", "2.0") else "Int64"
    return var, var.valueReference, t, what + t


def get(fmu, md, name):
    var, vr, t, method = _accessor(md, name, "get")
    if md.fmiVersion == "3.0":
        n = int(np.prod(var.shape)) if var.shape else 1
        values = getattr(fmu, method)([vr], nValues=n) if t not in ("String", "Binary") else getattr(fmu, method)([vr])
        return list(values) if var.shape else values[0]
    value = getattr(fmu, method)([vr])[0]
    return value.decode() if isinstance(value, bytes) else value


def put(fmu, md, name, value):
    var, vr, t, method = _accessor(md, name, "set")
    values = list(value) if var.shape else [value]
    getattr(fmu, method)([vr], values)


def do_step(fmu, version, t, h):
    """doStep; returns (terminate, last_successful_time) for FMI 3, None otherwise."""
    if version == "3.0":
        _, terminate, _, last = fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return terminate, last
    fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    return None


# --- the model descriptions and the archives -------------------------------------------------------


@pytest.mark.parametrize("model,version,kind", variants(), ids=[f"{m}-{v}-{k}" for m, v, k in variants()])
def test_every_model_description_validates(tmp_path, model, version, kind):
    (tmp_path / "modelDescription.xml").write_bytes(
        model_description(spec(model), version, kind, guid="{00000000-0000-0000-0000-0}")
    )
    assert validate_fmu(str(tmp_path)) == []
    md = read_model_description(str(tmp_path / "modelDescription.xml"))
    assert (md.coSimulation is not None) == (kind in ("cs", "both"))
    assert (md.modelExchange is not None) == (kind in ("me", "both"))
    s = spec(model)
    assert md.numberOfContinuousStates == len(s.states(version))
    assert md.numberOfEventIndicators == len(s.event_indicators(version))
    for v in s.vars_for(version):
        mv = next(x for x in md.modelVariables if x.name == v.name)
        assert mv.valueReference == v.vr


@pytest.mark.parametrize("model,version,kind", COMPILED, ids=[f"{m}-{v}-{k}" for m, v, k in COMPILED])
def test_compiled_fmu_validates(compiled, model, version, kind):
    path = compiled[(model, version, kind)]
    assert path.name == f"{model}-{version}-{kind}.fmu"
    assert validate_fmu(str(path)) == []
    platform = fmpy.platform_tuple if version == "3.0" else fmpy.platform
    with zipfile.ZipFile(path) as zf:
        assert f"binaries/{platform}/{model}.so" in zf.namelist()
    md = read_model_description(str(path))
    if version != "1.0":
        interface = md.coSimulation or md.modelExchange
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_single_interface_fmus_provide_only_their_kind(compiled, version):
    cs, me = compiled[("lag", version, "cs")], compiled[("lag", version, "me")]
    assert simulate(cs, version, "CoSimulation", stop_time=0.5)["y"][-1] > 0.5
    assert simulate(me, version, "ModelExchange", stop_time=0.5)["y"][-1] > 0.5
    with pytest.raises(Exception, match="not supported"):
        simulate(cs, version, "ModelExchange", stop_time=0.5)
    with pytest.raises(Exception, match="not supported"):
        simulate(me, version, "CoSimulation", stop_time=0.5)


def test_build_fmu_api(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="one FMU per kind"):
        build_fmu("ball", "1.0", "both", tmp_path)
    with pytest.raises(ValueError, match="FMI 3.0 only"):
        build_fmu("array", "2.0", "both", tmp_path)
    with pytest.raises(ValueError, match="unknown test model"):
        build_fmu("nope", "2.0", "both", tmp_path)
    # cached: the second call returns the same file without compiling
    first = build_fmu("staircase", "2.0", "cs", tmp_path)
    mtime = first.stat().st_mtime_ns
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert build_fmu("staircase", "2.0", "cs", tmp_path) == first
    assert first.stat().st_mtime_ns == mtime
    with pytest.raises(RuntimeError, match="C compiler"):
        build_fmu("staircase", "2.0", "me", tmp_path)
    monkeypatch.setenv("CC", "cc -include no-such-header-here.h")
    with pytest.raises(RuntimeError, match=r"(?s)'lag'.*FMI 2\.0.*no-such-header-here\.h"):
        build_fmu("lag", "2.0", "both", tmp_path)


# --- ball ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("version,kind,fmi_type", cases("ball"), ids=case_ids("ball"))
def test_ball_bounces_as_the_analytic_solution(compiled, version, kind, fmi_type):
    s = spec("ball")
    g, e, h0 = s.start("g"), s.start("e"), s.start("h")
    t1 = math.sqrt(2 * h0 / g)  # first impact
    t2 = t1 + 2 * e * (g * t1) / g  # second: v1 = g*t1 upwards after *e
    events = ball_events()
    assert events[0][0] == pytest.approx(t1) and events[1][0] == pytest.approx(t2)
    r = simulate(
        compiled[("ball", version, kind)],
        version,
        fmi_type,
        stop_time=3.0,
        output_interval=0.01,
        relative_tolerance=1e-8,
    )
    t = r["time"]
    h_exact, v_exact = s.expected(t)
    if fmi_type == "CoSimulation":
        # internal RK4 is exact for this model, impacts are located to 1e-10 s
        assert np.max(np.abs(r["h"] - h_exact)) < 1e-8
        assert np.max(np.abs(r["v"] - v_exact)) < 1e-7
        first_up = t[np.argmax(r["v"] > 0)]
        assert t1 < first_up <= t1 + 0.01 + 1e-12
    else:
        # fmpy records the instant of each event twice (before and after the update)
        assert np.max(np.abs(r["h"] - h_exact)) < 1e-5
        far = np.all(np.abs(t[:, None] - np.array([ev[0] for ev in events])[None, :]) > 1e-3, axis=1)
        assert np.max(np.abs(r["v"] - v_exact)[far]) < 1e-4
        bounce_times = t[1:][(r["v"][:-1] < 0) & (r["v"][1:] > 0) & (np.diff(t) == 0)]
        assert bounce_times[:2] == pytest.approx([t1, t2], abs=1e-6)
    # at rest in the end (after about 2.6 s), with no more events
    assert r["h"][-1] == 0 and r["v"][-1] == 0
    assert events[-1][0] < 2.7


# --- staircase -------------------------------------------------------------------------------------


@pytest.mark.parametrize("interval", [0.25, 0.3])
@pytest.mark.parametrize("version,kind,fmi_type", cases("staircase"), ids=case_ids("staircase"))
def test_staircase_counts_whole_seconds(compiled, version, kind, fmi_type, interval):
    r = simulate(compiled[("staircase", version, kind)], version, fmi_type, stop_time=4.5, output_interval=interval)
    t, counter = r["time"], r["counter"]
    assert counter[-1] == 4
    assert np.all(r["value"] == counter * spec("staircase").start("step_height"))
    on_event = np.abs(t - np.round(t)) < 1e-9
    # between events: floor(t)
    assert np.all(counter[~on_event] == np.floor(t[~on_event]))
    # at an event instant the last sample of that instant has the new count (CS: the only one,
    # the event at t+h belongs to the step; ME: fmpy samples before and after the update)
    for ti in np.unique(np.round(t[on_event])):
        assert counter[np.flatnonzero(np.abs(t - ti) < 1e-9)[-1]] == ti
    if fmi_type == "ModelExchange":
        assert np.sum(np.abs(t - 1.0) < 1e-9) == 2


# --- terminator ------------------------------------------------------------------------------------


@pytest.mark.parametrize("version,kind,fmi_type", cases("terminator"), ids=case_ids("terminator"))
def test_terminator_stops_the_simulation_at_stop_at(compiled, version, kind, fmi_type):
    path = compiled[("terminator", version, kind)]
    stop_at = spec("terminator").start("stop_at")
    if version == "1.0" and fmi_type == "CoSimulation":
        # FMI 1.0 CS can only say fmiDiscard, which fmpy raises
        with opened(path, fmi_type) as (fmu, md):
            initialize(fmu, version, fmi_type)
            t = 0.0
            with pytest.raises(FMICallException) as info:
                for _ in range(100):
                    fmu.doStep(t, 0.1)
                    t += 0.1
            assert info.value.status == 2  # fmiDiscard
            assert t == pytest.approx(stop_at - 0.1)
            assert fmu.getRealStatus(fmi1LastSuccessfulTime).value == pytest.approx(stop_at)
            assert get(fmu, md, "count") == 3
        return
    r = simulate(path, version, fmi_type, stop_time=5.0, output_interval=0.1)
    assert r["time"][-1] == pytest.approx(stop_at, abs=1e-9)
    assert r["t_out"][-1] == pytest.approx(stop_at, abs=1e-9)
    assert r["count"][-1] == 3
    between = np.abs(r["time"] - np.round(r["time"])) > 1e-9  # ME samples events twice
    assert np.all(r["count"][between] == np.floor(r["time"][between]))


def test_terminator_reports_the_termination_time_through_the_api(compiled):
    stop_at = spec("terminator").start("stop_at")
    # FMI 2.0: fmi2Discard, then fmi2Terminated and fmi2LastSuccessfulTime
    with opened(compiled[("terminator", "2.0", "both")], "CoSimulation") as (fmu, md):
        initialize(fmu, "2.0", "CoSimulation")
        for k in range(17):  # to 3.4
            fmu.doStep(k * 0.2, 0.2)
        with pytest.raises(FMICallException) as info:
            fmu.doStep(3.4, 0.2)
        assert info.value.status == 2
        assert fmu.getBooleanStatus(fmi2Terminated)
        assert fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(stop_at)
    # FMI 3.0: terminateSimulation with lastSuccessfulTime inside the step
    with opened(compiled[("terminator", "3.0", "both")], "CoSimulation") as (fmu, md):
        initialize(fmu, "3.0", "CoSimulation")
        for k in range(17):
            assert do_step(fmu, "3.0", k * 0.2, 0.2) == (False, pytest.approx((k + 1) * 0.2))
        assert do_step(fmu, "3.0", 3.4, 0.2) == (True, pytest.approx(stop_at))
        assert get(fmu, md, "t_out") == pytest.approx(stop_at)


# --- types -----------------------------------------------------------------------------------------


def _types_signals(version):
    t = np.array([0.0, 0.5, 1.0])
    cols = {
        "u.real": (np.float64, [0.0, 1.0, 2.0]),
        "u.integer": (np.int32, [3, -7, -7]),
        "u.boolean": (np.bool_, [False, True, True]),
        "u.enum": (np.int32, [1, 3, 3]),
    }
    if version == "3.0":
        cols["u.enum"] = (np.int64, [1, 3, 3])
        cols["u.float32"] = (np.float32, [1.5, -2.25, 4.0])
        extremes = {
            "Int8": (126, 127),
            "UInt8": (254, 255),
            "Int16": (-5, 32767),
            "UInt16": (1, 65535),
            "UInt32": (7, 2**32 - 1),
            "Int64": (-1, 2**63 - 1),
            "UInt64": (41, 2**64 - 1),
        }
        for name, _, _ in INT_TYPES:
            a, b = extremes[name]
            cols[f"u.{name.lower()}"] = (np.dtype(name.lower()), [a, b, b])
    dtype = [("time", np.float64)] + [(n, d) for n, (d, _) in cols.items()]
    rows = [tuple([t[i]] + [vals[i] for _, vals in cols.values()]) for i in range(3)]
    return np.array(rows, dtype=dtype)


@pytest.mark.parametrize("version,kind,fmi_type", cases("types"), ids=case_ids("types"))
def test_types_outputs_are_the_formulas_of_the_inputs(compiled, version, kind, fmi_type):
    s = spec("types")
    signals = _types_signals(version)
    inputs = [n for n in signals.dtype.names if n != "time"]
    outputs = [v.name for v in s.vars_for(version) if v.causality == "output" and v.type not in ("String", "Binary")]
    params = {"k": 3.0, "offset": -1.0, "p.integer": 5, "p.boolean": False}
    r = simulate(
        compiled[("types", version, kind)],
        version,
        fmi_type,
        stop_time=1.0,
        output_interval=0.1,
        input=signals,
        start_values=params,
        output=inputs + outputs,
    )
    assert len(np.unique(r["u.integer"])) == 2  # the input really changed
    for row in r:
        values = {n: row[n].item() for n in inputs} | params
        expected = s.expected(values | {"u.string": "", "p.string": "", "p.binary": b"", "u.binary": b""}, version)
        for name in outputs:
            assert row[name] == expected[name], (name, row["time"])
    if version == "3.0":
        assert r["y.int8"][-1] == -128 and r["y.uint64"][-1] == 0  # wrapping
        assert r["y.int64"][-1] == -(2**63)


@pytest.mark.parametrize("version,kind,fmi_type", cases("types"), ids=case_ids("types"))
def test_types_strings_binaries_and_parameters_through_the_api(compiled, version, kind, fmi_type):
    with opened(compiled[("types", version, kind)], fmi_type) as (fmu, md):
        assert get(fmu, md, "k") == 2.0
        put(fmu, md, "p.string", "pre-")
        put(fmu, md, "offset", 0.25)
        if version == "3.0":
            put(fmu, md, "p.binary", b"\x00\xaa")
        initialize(fmu, version, fmi_type)
        assert get(fmu, md, "y.string") == "pre-hello"
        put(fmu, md, "u.string", "wörld")
        put(fmu, md, "u.enum", 3)
        put(fmu, md, "u.boolean", True)
        assert get(fmu, md, "y.string") == "pre-wörld"
        assert get(fmu, md, "y.enum") == 1
        assert bool(get(fmu, md, "y.boolean")) is False  # True xor True
        put(fmu, md, "u.real", 2.0)
        assert get(fmu, md, "y.real") == 2.0 * 2.0 + 0.25
        if version == "3.0":
            assert get(fmu, md, "y.binary") == b"\x00\xaa\x01\x02\xff"
            put(fmu, md, "u.binary", b"")
            assert get(fmu, md, "y.binary") == b"\x00\xaa"
            assert get(fmu, md, "time") == 0.0
        if version != "1.0":
            put(fmu, md, "k", -1.0)  # tunable
            assert get(fmu, md, "y.real") == -2.0 + 0.25
        # a fixed parameter (in FMI 1.0: any parameter) cannot be set after initialization
        with pytest.raises(FMICallException):
            put(fmu, md, "offset", 1.0)
        with pytest.raises(FMICallException):
            put(fmu, md, "y.real", 1.0)
        with pytest.raises(FMICallException):  # too long for the FMU's 255-byte strings
            put(fmu, md, "u.string", "x" * 300)


# --- array -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_array_y_is_k_times_u(compiled, fmi_type):
    s = spec("array")
    path = compiled[("array", "3.0", "both")]
    r = simulate(path, "3.0", fmi_type, stop_time=0.2, output_interval=0.1)
    y, n = s.expected(s.start("K"), s.start("u"))
    assert r["y"].shape == (len(r), 2, 3)
    assert np.array_equal(r["y"][-1], y) and np.array_equal(r["n"][-1], n)
    with opened(path, fmi_type) as (fmu, md):
        put(fmu, md, "n_offset", 10)
        initialize(fmu, "3.0", fmi_type)
        K = [0.5, -1.0, 2.0, 3.0, 0.0, -4.0]
        put(fmu, md, "K", K)
        put(fmu, md, "u", [2.0, -1.0, 0.25])
        y, n = s.expected(K, [2.0, -1.0, 0.25], n_offset=10)
        assert np.array_equal(np.reshape(get(fmu, md, "y"), (2, 3)), y)
        assert get(fmu, md, "n") == list(n)
        with pytest.raises(FMICallException):  # nValues must match the array size
            fmu.getFloat64([md.modelVariables[4].valueReference], nValues=5)


# --- lag and nodeps --------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["lag", "nodeps", "gainlag"])
@pytest.mark.parametrize("version,kind,fmi_type", cases("lag"), ids=case_ids("lag"))
def test_lag_follows_the_exponential(compiled, model, version, kind, fmi_type):
    s = spec(model)
    r = simulate(
        compiled[(model, version, kind)],
        version,
        fmi_type,
        stop_time=2.0,
        output_interval=0.05,
        start_values={"u": 2.0, "T": 0.25},
    )
    exact = s.expected(r["time"], u=2.0, T=0.25)
    tol = 1e-12 if fmi_type == "CoSimulation" else 1e-4
    assert np.max(np.abs(r["y"] - exact)) < tol
    if model == "nodeps":
        assert np.allclose(r["y2"], r["y"] + s.start("gain") * 2.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_dependencies_are_declared_for_lag_and_absent_for_nodeps(version, tmp_path):
    kind = "me" if version == "1.0" else "both"
    lag = model_description(spec("lag"), version, kind, "{g}").decode()
    nodeps = model_description(spec("nodeps"), version, kind, "{g}").decode()
    assert "dependencies" not in nodeps and "DirectDependency" not in nodeps
    if version == "1.0":
        assert "<DirectDependency />" in lag
    else:
        (tmp_path / "modelDescription.xml").write_text(lag)
        md = read_model_description(str(tmp_path / "modelDescription.xml"))
        assert [u.dependencies for u in md.outputs] == [[]]


# --- stepout ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_stepout_outputs_change_only_in_do_step(compiled, version):
    kind = "cs" if version == "1.0" else "both"
    with opened(compiled[("stepout", version, kind)], "CoSimulation") as (fmu, md):
        initialize(fmu, version, "CoSimulation")
        assert get(fmu, md, "y") == 0.0  # the start value before the first step
        put(fmu, md, "u", 2.0)
        assert get(fmu, md, "y") == 0.0
        do_step(fmu, version, 0.0, 0.1)
        assert get(fmu, md, "y") == pytest.approx(0.2 + 2.0)
        put(fmu, md, "u", 5.0)
        assert get(fmu, md, "y") == pytest.approx(2.2)  # still the stored value
        do_step(fmu, version, 0.1, 0.1)
        assert get(fmu, md, "y") == pytest.approx(0.7 + 5.0)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_stepout_model_exchange_is_continuous(compiled, version):
    kind = "me" if version == "1.0" else "both"
    r = simulate(
        compiled[("stepout", version, kind)],
        version,
        "ModelExchange",
        stop_time=1.0,
        output_interval=0.1,
        output=["x", "y"],
    )
    assert np.allclose(r["x"], r["time"], atol=1e-6)
    assert np.allclose(r["y"], r["x"] + 1.0, atol=1e-12)


# --- faulty ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [1, 2, 3, 7])
@pytest.mark.parametrize("version,kind,fmi_type", cases("faulty"), ids=case_ids("faulty"))
def test_faulty_fails_in_fmpy(compiled, capsys, version, kind, fmi_type, mode):
    path = compiled[("faulty", version, kind)]
    status = {1: 2, 2: 3, 3: 4, 7: 3}[mode]
    if mode == 1 and version == "2.0" and fmi_type == "CoSimulation":
        # fmpy retries a discarded FMI 2.0 step for ever unless fmi2Terminated: use the API
        with opened(path, fmi_type) as (fmu, md):
            put(fmu, md, "mode", 1)
            initialize(fmu, version, fmi_type)
            for k in range(5):
                fmu.doStep(k * 0.1, 0.1)
            with pytest.raises(FMICallException) as info:
                fmu.doStep(0.5, 0.1)
            assert info.value.status == 2
            assert not fmu.getBooleanStatus(fmi2Terminated)
    else:
        with pytest.raises(FMICallException) as info:
            # Euler: with CVode, fmpy swallows the exception in the right-hand side callback
            # and CVode fails with a RuntimeError after many retries
            simulate(
                path, version, fmi_type, stop_time=1.0, output_interval=0.1, start_values={"mode": mode}, solver="Euler"
            )
        assert info.value.status == status
        if mode == 7:
            assert "fmi" in info.value.function and "Get" in info.value.function
        else:
            assert ("DoStep" if fmi_type == "CoSimulation" else "Derivatives") in info.value.function
    out = capsys.readouterr().out
    assert "faulty: failing on purpose at t=0.5" in out


@pytest.mark.parametrize("version,kind,fmi_type", cases("faulty"), ids=case_ids("faulty"))
def test_faulty_mode_0_runs_through(compiled, version, kind, fmi_type):
    r = simulate(
        compiled[("faulty", version, kind)], version, fmi_type, stop_time=1.0, output_interval=0.1, solver="Euler"
    )
    assert r["time"][-1] == pytest.approx(1.0)
    assert np.allclose(r["y"], r["time"])


_CRASH_SCRIPT = textwrap.dedent("""
    import sys, fmpy
    path, fmi_type, mode = sys.argv[1], sys.argv[2], int(sys.argv[3])
    print("simulating", flush=True)
    fmpy.simulate_fmu(path, fmi_type=fmi_type, stop_time=1.0, output_interval=0.1,
                      start_values={"mode": mode}, solver="Euler")
    print("survived", flush=True)
""")


@pytest.mark.parametrize(
    "mode,fmi_type",
    [(4, "CoSimulation"), (4, "ModelExchange"), (5, "CoSimulation"), (5, "ModelExchange"), (6, "CoSimulation")],
)
def test_faulty_crash_modes_in_a_subprocess(compiled, mode, fmi_type):
    path = compiled[("faulty", "2.0", "both")]
    cmd = [sys.executable, "-c", _CRASH_SCRIPT, str(path), fmi_type, str(mode)]
    if mode == 6:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            assert proc.stdout.readline().strip() == "simulating"
            with pytest.raises(subprocess.TimeoutExpired):
                proc.wait(timeout=1.5)  # hangs in doStep at t = fail_at
        finally:
            proc.kill()
            proc.wait()
        return
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert "simulating" in proc.stdout and "survived" not in proc.stdout
    assert proc.returncode == (-11 if mode == 4 else 3), proc.stderr


# --- clocked ---------------------------------------------------------------------------------------


def test_clocked_declares_a_clock_and_loads(compiled):
    path = compiled[("clocked", "3.0", "both")]
    md = read_model_description(str(path))
    clock = next(v for v in md.modelVariables if v.type == "Clock")
    u = next(v for v in md.modelVariables if v.name == "u")
    assert clock.name == "tick" and u.clocks == [clock]
    assert md.coSimulation.hasEventMode
    with opened(path, "CoSimulation") as (fmu, md):
        initialize(fmu, "3.0", "CoSimulation")
        fmu.setClock([clock.valueReference], [True])
        put(fmu, md, "u", 1.5)
        assert get(fmu, md, "y") == 3.0


# --- FMU state ------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmu_state_get_set_and_serialize(compiled, version, fmi_type):
    with opened(compiled[("ball", version, "both")], fmi_type) as (fmu, md):
        initialize(fmu, version, fmi_type)
        if fmi_type == "ModelExchange":
            if version == "2.0":
                fmu.newDiscreteStates()
            else:
                fmu.updateDiscreteStates()
            fmu.enterContinuousTimeMode()
            fmu.setTime(0.3)
            x = (ctypes.c_double * 2)(0.5, -2.0)
            fmu.setContinuousStates(x, 2)
            state = fmu.getFMUState() if version == "3.0" else fmu.getFMUstate()
            fmu.setContinuousStates((ctypes.c_double * 2)(0.1, 0.1), 2)
            fmu.setFMUState(state) if version == "3.0" else fmu.setFMUstate(state)
            assert get(fmu, md, "h") == 0.5 and get(fmu, md, "v") == -2.0
            return
        for k in range(30):
            do_step(fmu, version, k * 0.01, 0.01)
        if version == "3.0":
            blob = fmu.serializeFMUState(fmu.getFMUState())
        else:
            blob = fmu.serializeFMUstate(fmu.getFMUstate())
        for k in range(30, 60):
            do_step(fmu, version, k * 0.01, 0.01)
        h_06 = get(fmu, md, "h")
        if version == "3.0":
            fmu.setFMUState(fmu.deserializeFMUState(blob))
        else:
            fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
        assert get(fmu, md, "h") == pytest.approx(spec("ball").expected([0.3])[0][0])
        for k in range(30, 60):
            do_step(fmu, version, k * 0.01, 0.01)
        assert get(fmu, md, "h") == h_06
