"""The specs of the test models (the C of model NAME is ``c/models/NAME.c``).

Each spec's ``expected`` is the model's behaviour in Python, for the tests:
    types:      expected(values, version="3.0") -> outputs, ``values`` = inputs and parameters by name
    ball:       expected(t, h0=1, g=9.81, e=0.7, v_min=0.1) -> (h, v)
    staircase:  expected(t, step_height=0.5) -> (counter, value) for t not at an event instant
    terminator: expected(t) -> count (t < stop_at)
    array:      expected(K, u, n_offset=0) -> (y, n)
    lag/nodeps: expected(t, u=1, T=0.5, x0=0) -> x(t) for a constant input
    gainlag:    expected(t, u=1, T=0.5, x0=0, K=1) -> x(t) for a constant input and gain
    body/spring: no ``expected``; they are the two ends of OSP force/velocity bonds (osp_groups)
    dahlquist:  expected(t, k=1, x0=1) -> x(t) = x0*exp(-k*t)
"""

from __future__ import annotations

import math

import numpy as np

from .spec import ModelSpec, OspGroup, Var

FMI3 = ("3.0",)


# --- types ---------------------------------------------------------------------------------------

# FMI 3.0 integer types: (name, bits, signed). y = u + 1, wrapping modulo 2**bits.
INT_TYPES = (
    ("Int8", 8, True),
    ("UInt8", 8, False),
    ("Int16", 16, True),
    ("UInt16", 16, False),
    ("UInt32", 32, False),
    ("Int64", 64, True),
    ("UInt64", 64, False),
)
INT_STARTS = {"Int8": 127, "UInt8": 255, "Int16": -5, "UInt16": 65535, "UInt32": 7, "Int64": -1, "UInt64": 41}


def wrap(value: int, bits: int, signed: bool) -> int:
    """``value`` reduced modulo 2**bits into the range of the integer type."""
    value %= 1 << bits
    if signed and value >= 1 << (bits - 1):
        value -= 1 << bits
    return value


def _types_expected(values: dict, version: str = "3.0") -> dict:
    """Outputs of ``types`` for the given inputs and parameters (missing ones: start values);
    the FMI 3.0-only outputs only for version "3.0"."""
    s = {v.name: v.start for v in TYPES_SPEC.variables if v.start is not None}
    s.update(values)
    out = {
        "y.real": s["k"] * s["u.real"] + s["offset"],
        "y.integer": wrap(s["u.integer"] + s["p.integer"], 32, True),
        "y.boolean": bool(s["u.boolean"]) != bool(s["p.boolean"]),
        "y.string": s["p.string"] + s["u.string"],
        "y.enum": s["u.enum"] % 3 + 1,
    }
    if version == "3.0":
        out["y.float32"] = float(np.float32(s["k"] * s["u.float32"] + s["offset"]))
        for t, bits, signed in INT_TYPES:
            out[f"y.{t.lower()}"] = wrap(s[f"u.{t.lower()}"] + 1, bits, signed)
        out["y.binary"] = bytes(s["p.binary"]) + bytes(s["u.binary"])
    return out


def _types_vars() -> list[Var]:
    v = [
        Var("k", "Real", "parameter", "tunable", 2.0, "gain: y.real = k*u.real + offset"),
        Var("offset", "Real", "parameter", "fixed", 0.5, "offset of y.real and y.float32"),
        Var("p.integer", "Integer", "parameter", "fixed", 1, "added to u.integer"),
        Var("p.boolean", "Boolean", "parameter", "fixed", True, "y.boolean = u.boolean xor p.boolean"),
        Var("p.string", "String", "parameter", "fixed", "", "prefix of y.string"),
        Var("p.binary", "Binary", "parameter", "fixed", b"", "prefix of y.binary"),
        Var("u.real", "Real", "input", start=0.0, description="Real (FMI 3: Float64) input"),
        Var("u.integer", "Integer", "input", start=0, description="Integer (FMI 3: Int32) input"),
        Var("u.boolean", "Boolean", "input", start=False, description="Boolean input"),
        Var("u.string", "String", "input", start="hello", description="String input"),
        Var("u.enum", "Enumeration", "input", start=1, declared_type="Level", description="Enumeration input"),
        Var("u.float32", "Float32", "input", start=1.5, description="Float32 input"),
    ]
    for t, _, _ in INT_TYPES:
        v.append(Var(f"u.{t.lower()}", t, "input", start=INT_STARTS[t], description=f"{t} input"))
    v.append(Var("u.binary", "Binary", "input", start=b"\x01\x02\xff", description="Binary input"))
    v += [
        Var("y.real", "Real", "output", depends=("u.real",), description="k*u.real + offset"),
        Var(
            "y.integer",
            "Integer",
            "output",
            depends=("u.integer",),
            description="u.integer + p.integer (wraps modulo 2^32)",
        ),
        Var(
            "y.boolean",
            "Boolean",
            "output",
            depends=("u.boolean",),
            description="u.boolean xor p.boolean (by default: not u.boolean)",
        ),
        Var(
            "y.string",
            "String",
            "output",
            depends=("u.string",),
            description="p.string + u.string (by default: a copy of u.string)",
        ),
        Var(
            "y.enum",
            "Enumeration",
            "output",
            depends=("u.enum",),
            declared_type="Level",
            description="the item after u.enum (off -> low -> high -> off)",
        ),
        Var(
            "y.float32",
            "Float32",
            "output",
            depends=("u.float32",),
            description="k*u.float32 + offset, rounded to Float32",
        ),
    ]
    for t, bits, _ in INT_TYPES:
        v.append(
            Var(
                f"y.{t.lower()}",
                t,
                "output",
                depends=(f"u.{t.lower()}",),
                description=f"u.{t.lower()} + 1, wrapping modulo 2^{bits}",
            )
        )
    v.append(Var("y.binary", "Binary", "output", depends=("u.binary",), description="p.binary followed by u.binary"))
    return v


TYPES_SPEC = ModelSpec(
    name="types",
    description="Every variable type in and out, with direct feedthrough and no states",
    variables=_types_vars(),
    enums={"Level": (("off", "nothing"), ("low", "a little"), ("high", "a lot"))},
    stop_time=1.0,
    step_size=0.1,
    notes="Outputs are exact functions of their own input and the parameters (see the "
    "descriptions); integer outputs wrap modulo 2^bits; strings and binaries hold at "
    "most 255 characters / 256 bytes.",
    expected=_types_expected,
)


# --- ball ----------------------------------------------------------------------------------------


def ball_events(h0=1.0, g=9.81, e=0.7, v_min=0.1):
    """Impact times and the velocity right after each impact, until the ball rests."""
    t = math.sqrt(2 * h0 / g)
    v = g * t  # speed at the first impact
    events = []
    while True:
        v = e * v
        if v < v_min:
            events.append((t, 0.0))
            return events
        events.append((t, v))
        t += 2 * v / g


def _ball_expected(t, h0=1.0, g=9.81, e=0.7, v_min=0.1):
    """Height and velocity at the times t (array), analytic."""
    t = np.asarray(t, dtype=float)
    h = h0 - g * t**2 / 2
    v = -g * t
    for t_i, v_i in ball_events(h0, g, e, v_min):
        after = t >= t_i
        dt = t - t_i
        h = np.where(after, v_i * dt - g * dt**2 / 2, h)
        v = np.where(after, v_i - g * dt, v)
        if v_i == 0.0:
            h = np.where(after, 0.0, h)
            v = np.where(after, 0.0, v)
    return h, v


BALL_SPEC = ModelSpec(
    name="ball",
    description="Bouncing ball with a state event and a rest condition",
    variables=[
        Var(
            "h",
            "Real",
            "output",
            start=1.0,
            initial="exact",
            unit="m",
            depends=(),
            description="height above the floor (state)",
        ),
        Var("der(h)", "Real", derivative="h", unit="m/s", depends=("v",), description="der(h) = v"),
        Var(
            "v",
            "Real",
            "output",
            start=0.0,
            initial="exact",
            unit="m/s",
            depends=(),
            description="velocity, upwards (state)",
        ),
        Var("der(v)", "Real", derivative="v", unit="m/s2", depends=(), description="der(v) = -g (0 at rest)"),
        Var("g", "Real", "parameter", "fixed", 9.81, "gravity", unit="m/s2"),
        Var("e", "Real", "parameter", "fixed", 0.7, "coefficient of restitution"),
        Var(
            "v_min",
            "Real",
            "parameter",
            "fixed",
            0.1,
            "the ball rests when its speed after a bounce is below v_min",
            unit="m/s",
        ),
        Var("z", "Real", event_indicator=True, unit="m", description="event indicator: h (1 at rest)"),
        Var(
            "resting",
            "Boolean",
            variability="discrete",
            initial="exact",
            start=False,
            description="the ball rests on the floor (h = v = 0)",
        ),
    ],
    stop_time=3.0,
    step_size=0.01,
    cs_step=1e-3,
    notes="der(h) = v, der(v) = -g; at h = 0 with v < 0: v := -e*v; if then v < v_min the ball "
    "rests: h = v = 0, derivatives 0. CS: RK4 on a 1 ms internal step (exact here), "
    "impacts located by bisection to 1e-10 s.",
    expected=_ball_expected,
)


# --- staircase -----------------------------------------------------------------------------------


def _staircase_expected(t, step_height=0.5):
    counter = np.floor(np.asarray(t, dtype=float) + 1e-9).astype(int)
    return counter, counter * step_height


STAIRCASE_SPEC = ModelSpec(
    name="staircase",
    description="Time events at t = 1, 2, 3, ... s; no states",
    variables=[
        Var("step_height", "Real", "parameter", "fixed", 0.5, "increment of value per event"),
        Var(
            "counter",
            "Integer",
            "output",
            initial="exact",
            start=0,
            depends=(),
            description="number of time events so far (incremented at t = 1, 2, 3, ... s)",
        ),
        Var("value", "Real", "output", "discrete", depends=(), description="counter * step_height"),
    ],
    stop_time=5.0,
    step_size=0.1,
    notes="nextEventTime = the next whole second after the start time; CS applies every event "
    "in (t, t+h], the one at t+h included.",
    expected=_staircase_expected,
)


# --- terminator ----------------------------------------------------------------------------------

TERMINATOR_SPEC = ModelSpec(
    name="terminator",
    description="Counts whole seconds and requests termination at stop_at",
    variables=[
        Var("stop_at", "Real", "parameter", "fixed", 3.5, "time of the termination request", unit="s"),
        Var(
            "count",
            "Integer",
            "output",
            initial="exact",
            start=0,
            depends=(),
            description="number of time events at t = 1, 2, 3, ... s",
        ),
        Var("t_out", "Real", "output", unit="s", depends=(), description="time"),
    ],
    stop_time=5.0,
    step_size=0.1,
    notes="Time events at whole seconds (count += 1) and at stop_at, where the FMU requests "
    "termination: FMI 1 CS doStep returns fmiDiscard (fmiGetRealStatus(fmiLastSuccessful"
    "Time) = stop_at); FMI 2 CS fmi2DoStep returns fmi2Discard and fmi2GetBooleanStatus("
    "fmi2Terminated) is true; FMI 3 CS fmi3DoStep sets *terminateSimulation (and "
    "lastSuccessfulTime = stop_at); ME: the event update at stop_at sets terminateSimulation.",
    expected=lambda t: np.floor(np.asarray(t, dtype=float) + 1e-9).astype(int),
)


# --- array (FMI 3 only) --------------------------------------------------------------------------


def _array_expected(K, u, n_offset=0):
    K = np.asarray(K, dtype=float).reshape(2, 3)
    return K * np.asarray(u, dtype=float)[None, :], np.array([7, 8]) + n_offset


ARRAY_SPEC = ModelSpec(
    name="array",
    description="Float64 and Int32 arrays (FMI 3.0 only)",
    versions=FMI3,
    variables=[
        Var(
            "K",
            "Real",
            "parameter",
            "tunable",
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            dims=(2, 3),
            description="gains, row-major",
        ),
        Var("n_offset", "Integer", "parameter", "fixed", 0, "added to n"),
        Var("u", "Real", "input", start=[1.0, 2.0, 3.0], dims=(3,), description="input vector"),
        Var("y", "Real", "output", dims=(2, 3), depends=("u",), description="y[i,j] = K[i,j]*u[j]"),
        Var("n", "Integer", "output", dims=(2,), depends=(), description="n = [7, 8] + n_offset"),
    ],
    stop_time=1.0,
    step_size=0.1,
    expected=_array_expected,
)


# --- lag, nodeps ---------------------------------------------------------------------------------


def _lag_expected(t, u=1.0, T=0.5, x0=0.0):
    return u + (x0 - u) * np.exp(-np.asarray(t, dtype=float) / T)


LAG_SPEC = ModelSpec(
    name="lag",
    description="First-order lag x' = (u - x)/T, y = x (no direct feedthrough)",
    variables=[
        Var("T", "Real", "parameter", "fixed", 0.5, "time constant", unit="s"),
        Var("u", "Real", "input", start=1.0, description="input"),
        Var("x", "Real", initial="exact", start=0.0, description="state"),
        Var("der(x)", "Real", derivative="x", unit="1/s", depends=("x", "u"), description="(u - x)/T"),
        Var("y", "Real", "output", depends=(), description="y = x"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="CS doStep is exact for an input held over the step: x := u + (x - u)*exp(-h/T).",
    expected=_lag_expected,
)

NODEPS_SPEC = ModelSpec(
    name="nodeps",
    description="The lag with a feedthrough output and no dependency information at all",
    variables=[
        Var("T", "Real", "parameter", "fixed", 0.5, "time constant", unit="s"),
        Var("gain", "Real", "parameter", "fixed", 0.5, "feedthrough gain of y2"),
        Var("u", "Real", "input", start=1.0, description="input"),
        Var("x", "Real", initial="exact", start=0.0, description="state"),
        Var("der(x)", "Real", derivative="x", unit="1/s", description="(u - x)/T"),
        Var("y", "Real", "output", description="y = x (no feedthrough, but not declared)"),
        Var("y2", "Real", "output", description="y2 = x + gain*u (direct feedthrough)"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="Like lag; dependencies are declared nowhere (FMI 2/3 Unknown/Output elements without "
    "a dependencies attribute, FMI 1 without DirectDependency). CS step exact as lag.",
    expected=_lag_expected,
)


def _gainlag_expected(t, u=1.0, T=0.5, x0=0.0, K=1.0):
    return _lag_expected(t, K * u, T, x0)


GAINLAG_SPEC = ModelSpec(
    name="gainlag",
    description="First-order lag with a tunable gain x' = (K*u - x)/T, y = x (no direct feedthrough)",
    variables=[
        Var("K", "Real", "parameter", "tunable", 1.0, "gain, may change during a run"),
        Var("T", "Real", "parameter", "fixed", 0.5, "time constant", unit="s"),
        Var("u", "Real", "input", start=1.0, description="input"),
        Var("x", "Real", initial="exact", start=0.0, description="state"),
        Var("der(x)", "Real", derivative="x", unit="1/s", depends=("x", "u"), description="(K*u - x)/T"),
        Var("y", "Real", "output", depends=(), description="y = x"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="CS doStep is exact for an input and a gain held over the step: x := K*u + (x - K*u)*exp(-h/T).",
    expected=_gainlag_expected,
)


# --- stepout -------------------------------------------------------------------------------------

STEPOUT_SPEC = ModelSpec(
    name="stepout",
    description="Outputs computed only inside doStep (as 20-sim exports do)",
    variables=[
        Var("u", "Real", "input", start=1.0, description="input"),
        Var("x", "Real", initial="exact", start=0.0, description="state, der(x) = u"),
        Var("der(x)", "Real", derivative="x", depends=("u",), description="u"),
        Var(
            "y",
            "Real",
            "output",
            initial="exact",
            start=0.0,
            description="CS: x + u, stored at the end of each doStep (u as held over the step); ME: x + u",
        ),
    ],
    stop_time=1.0,
    step_size=0.1,
    notes="CS: x := x + u*h; at the end of doStep y := x + u; fmiXGetReal returns the stored y, "
    "also after inputs were set; before the first doStep y is its start value 0. "
    "ME: y = x + u continuously. Dependencies are not declared.",
)


# --- faulty --------------------------------------------------------------------------------------

FAULTY_MODES = {
    0: "nothing",
    1: "doStep returns Discard",
    2: "doStep returns Error",
    3: "doStep returns Fatal",
    4: "segfault in doStep",
    5: "exit(3) in doStep",
    6: "hang in doStep",
    7: "fmiXGetReal returns Error",
}

FAULTY_SPEC = ModelSpec(
    name="faulty",
    description="Misbehaves on purpose from time fail_at on",
    variables=[
        Var(
            "mode",
            "Integer",
            "parameter",
            "fixed",
            0,
            "0 nothing, 1 Discard, 2 Error, 3 Fatal, 4 segfault, 5 exit(3), 6 hang "
            "(in doStep; ME: in getDerivatives), 7 Error from fmiXGetReal/fmi3GetFloat64",
        ),
        Var("fail_at", "Real", "parameter", "fixed", 0.5, "time from which the FMU fails", unit="s"),
        Var("u", "Real", "input", start=0.0, description="input"),
        Var("x", "Real", initial="exact", start=0.0, description="state, der(x) = u"),
        Var("der(x)", "Real", derivative="x", depends=("u",), description="u"),
        Var("y", "Real", "output", unit="s", depends=(), description="time"),
    ],
    stop_time=1.0,
    step_size=0.1,
    notes="doStep(t, h) fails when t >= fail_at (so t = fail_at is the last time reached); "
    "ME getDerivatives and, for mode 7, getReal fail when the time set is >= fail_at. "
    "Modes 1-3 and 7 log 'faulty: failing on purpose at t=...' (status of the return).",
)


# --- names ---------------------------------------------------------------------------------------

NAMES_SPEC = ModelSpec(
    name="names",
    description="Vector names as other exporters write them: from 0, from 1, with a gap, with a dot",
    variables=[
        Var("k[0]", "Real", "parameter", "fixed", 2.0, "gain of u[0] (a 0-based parameter vector)"),
        Var("k[1]", "Real", "parameter", "fixed", 3.0, "gain of u[1]"),
        Var("u[0]", "Real", "input", start=1.0, description="input, 0-based"),
        Var("u[1]", "Real", "input", start=-1.0, description="input, 0-based"),
        Var("x", "Real", initial="exact", start=0.0, description="state, der(x) = u[0]"),
        Var("der(x)", "Real", derivative="x", depends=("u[0]",), description="u[0]"),
        Var("y[1]", "Real", "output", depends=("u[0]",), description="k[0]*u[0] (1-based)"),
        Var("y[2]", "Real", "output", depends=("u[1]",), description="k[1]*u[1]"),
        Var("z[1]", "Real", "output", depends=("u[0]", "u[1]"), description="u[0] + u[1] (z[2] missing)"),
        Var("z[3]", "Real", "output", unit="s", depends=(), description="time"),
        Var("body.v", "Real", "output", depends=(), description="x, the integral of u[0]"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="y[i] = k[i-1]*u[i-1], z[1] = u[0] + u[1], z[3] = time, body.v = x with der(x) = u[0] "
    "(CS step exact for a held input: x += u[0]*h).",
)


# --- chatty --------------------------------------------------------------------------------------

CHATTY_SPEC = ModelSpec(
    name="chatty",
    description="Logs in several categories and statuses: for importers' log capture",
    variables=[
        Var("limit", "Real", "parameter", "fixed", 1.0, "|u| above which doStep warns"),
        Var("u", "Real", "input", start=0.0, description="input"),
        Var("y", "Real", "output", depends=("u",), description="y = u"),
    ],
    stop_time=1.0,
    step_size=0.1,
    log_categories=(
        ("logEvents", "one message at the end of every doStep (status OK)"),
        ("logStep", "one message at the start of every doStep (status OK)"),
        ("logStatusWarning", "|u| above limit: doStep returns Warning"),
    ),
    notes="CS doStep logs 'chatty: doStep from t=T' (OK, logStep), 'chatty: step done at t=T' "
    "(OK, logEvents) -- both only with debug logging on for their category -- and, when |u| > "
    "limit, 'chatty: |u| = U is above the limit L' (Warning, logStatusWarning; doStep returns "
    "Warning). y = u.",
)


# --- printf --------------------------------------------------------------------------------------

PRINTF_SPEC = ModelSpec(
    name="printf",
    description="Logs a printf format with arguments, as most FMI 1.0/2.0 exporters do",
    variables=[
        Var("u", "Real", "input", start=0.0, description="input"),
        Var("y", "Real", "output", depends=("u",), description="y = u"),
        Var("steps", "Integer", "output", initial="exact", start=0, depends=(), description="doStep calls so far"),
    ],
    stop_time=1.0,
    step_size=0.25,
    log_categories=(("logStatusWarning", "one message at the end of every doStep (status Warning)"),),
    notes="CS doStep ends by logging the format \"printf: '%s' finished step %d (100%% of it)\" with the "
    'arguments "printf" and the new steps (Warning, logStatusWarning): FMI 1.0/2.0 pass format and '
    "arguments to the importer's variadic logger, FMI 3.0 formats them. y = u.",
)


# --- clocked (FMI 3 only) ------------------------------------------------------------------------

CLOCKED_SPEC = ModelSpec(
    name="clocked",
    description="A model with a Clock (FMI 3.0 only), for importers to refuse",
    versions=FMI3,
    variables=[
        Var("tick", "Clock", "input", "discrete", interval_variability="triggered", description="input clock"),
        Var("u", "Real", "input", "discrete", start=0.0, clocks=("tick",), description="input clocked by tick"),
        Var("y", "Real", "output", "discrete", clocks=("tick",), depends=("u",), description="2*u, clocked by tick"),
    ],
    stop_time=1.0,
    step_size=0.1,
    cs_event_mode=True,
    notes="Description-level test: y = 2*u on every evaluation; the clock is stored only.",
)


# --- body, spring (OSP variable groups) ----------------------------------------------------------


def _port(kind: str, name: str, *groups: tuple[str, str, tuple[str, ...]]) -> OspGroup:
    """An OSP port ``kind`` named ``name`` of nested groups: (type, name, variables) each."""
    return OspGroup(kind, name, tuple(OspGroup(t, n, v) for t, n, v in groups))


def _mechanical_ports() -> tuple[OspGroup, OspGroup]:
    """The linear and the angular mechanical port of body and spring: the same variable names,
    outputs on one side and inputs on the other."""
    return (
        _port(
            "LinearMechanicalPort",
            "linear",
            ("Force", "force", ("F.x", "F.y")),
            ("LinearVelocity", "velocity", ("v.x", "v.y")),
        ),
        _port(
            "AngularMechanicalPort",
            "angular",
            ("Torque", "torque", ("tau",)),
            ("AngularVelocity", "angular_velocity", ("omega",)),
        ),
    )


def _planar(name: str, causality: str, unit: str, description: str, **options) -> list[Var]:
    """The x and y components ``name.x``, ``name.y`` of a planar vector variable."""
    return [
        Var(f"{name}.{c}", "Real", causality, unit=unit, description=f"{description}, {c}", **options) for c in "xy"
    ]


def _planar_derivatives(state: str, of: str, unit: str, description: str) -> list[Var]:
    """``der(state.x)`` and ``der(state.y)``, each depending on the same component of ``of``."""
    return [
        Var(
            f"der({state}.{c})",
            "Real",
            derivative=f"{state}.{c}",
            unit=unit,
            depends=(f"{of}.{c}",),
            description=description.replace("*", c),
        )
        for c in "xy"
    ]


BODY_SPEC = ModelSpec(
    name="body",
    description="Planar rigid body: force and torque in, velocity and angular velocity out",
    variables=[
        Var("m", "Real", "parameter", "fixed", 2.0, "mass", unit="kg"),
        Var("J", "Real", "parameter", "fixed", 0.5, "moment of inertia", unit="kg.m2"),
        *_planar("F", "input", "N", "force (bond)", start=0.0),
        *_planar("F_ext", "input", "N", "external force", start=0.0),
        Var("tau", "Real", "input", start=0.0, unit="N.m", description="torque (bond)"),
        *_planar("p", "output", "m", "position (state)", start=0.0, initial="exact", depends=()),
        *_planar("v", "output", "m/s", "velocity (state)", start=0.0, initial="exact", depends=()),
        Var("theta", "Real", "output", start=0.0, initial="exact", unit="rad", depends=(), description="angle (state)"),
        Var(
            "omega",
            "Real",
            "output",
            start=0.0,
            initial="exact",
            unit="rad/s",
            depends=(),
            description="angular velocity (state)",
        ),
        *_planar_derivatives("p", "v", "m/s", "v.*"),
        *[
            Var(
                f"der(v.{c})",
                "Real",
                derivative=f"v.{c}",
                unit="m/s2",
                depends=(f"F.{c}", f"F_ext.{c}"),
                description=f"(F.{c} + F_ext.{c})/m",
            )
            for c in "xy"
        ],
        Var("der(theta)", "Real", derivative="theta", unit="rad/s", depends=("omega",), description="omega"),
        Var("der(omega)", "Real", derivative="omega", unit="rad/s2", depends=("tau",), description="tau/J"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="der(p) = v, der(v) = (F + F_ext)/m, der(theta) = omega, der(omega) = tau/J; outputs are "
    "states (no direct feedthrough). CS: RK4 on a 1 ms internal step with the inputs held.",
    osp_groups=(
        *_mechanical_ports(),
        OspGroup("Force", "external_force", ("F_ext.x", "F_ext.y")),
        OspGroup("Generic", "position", ("p.x", "p.y")),
    ),
)

SPRING_SPEC = ModelSpec(
    name="spring",
    description="Planar spring and torsion spring to a fixed point: velocity in, force out",
    variables=[
        Var("k", "Real", "parameter", "fixed", 8.0, "stiffness", unit="N/m"),
        Var("kt", "Real", "parameter", "fixed", 2.0, "torsional stiffness", unit="N.m/rad"),
        *_planar("v", "input", "m/s", "velocity of the free end (bond)", start=0.0),
        Var("omega", "Real", "input", start=0.0, unit="rad/s", description="angular velocity of the free end (bond)"),
        *_planar("d", "local", "m", "elongation (state)", start=0.0, initial="exact"),
        Var("phi", "Real", initial="exact", start=0.0, unit="rad", description="twist (state)"),
        *_planar_derivatives("d", "v", "m/s", "v.*"),
        Var("der(phi)", "Real", derivative="phi", unit="rad/s", depends=("omega",), description="omega"),
        *[
            Var(f"F.{c}", "Real", "output", unit="N", depends=(), description=f"force on the free end: -k d.{c}")
            for c in "xy"
        ],
        Var("tau", "Real", "output", unit="N.m", depends=(), description="torque on the free end: -kt phi"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="der(d) = v, der(phi) = omega; F = -k d, tau = -kt phi from the states only (no direct "
    "feedthrough). CS: RK4 on a 1 ms internal step with the inputs held.",
    osp_groups=(*_mechanical_ports(), OspGroup("Force", "pull", ("F.x", "F.y"))),
)


# --- feedthrough (model exchange only, FMI 2 and 3) ------------------------------------------------

FEEDTHROUGH_SPEC = ModelSpec(
    name="feedthrough",
    description="Inputs copied to outputs, continuous and discrete, model exchange only (as the reference Feedthrough)",
    versions=("2.0", "3.0"),
    interfaces=("me",),
    variables=[
        Var("Float64_fixed_parameter", "Real", "parameter", "fixed", 0.0, "added to Float64_continuous_output"),
        Var("Float64_tunable_parameter", "Real", "parameter", "tunable", 0.0, "added to Float64_discrete_output"),
        Var("Float64_continuous_input", "Real", "input", "continuous", 0.0, "continuous Float64 input"),
        Var(
            "Float64_continuous_output",
            "Real",
            "output",
            depends=("Float64_continuous_input",),
            description="Float64_continuous_input + Float64_fixed_parameter",
        ),
        Var("Float64_discrete_input", "Real", "input", "discrete", 0.0, "discrete Float64 input (event mode only)"),
        Var(
            "Float64_discrete_output",
            "Real",
            "output",
            "discrete",
            depends=("Float64_discrete_input",),
            description="Float64_discrete_input + Float64_tunable_parameter",
        ),
        Var("Int32_input", "Integer", "input", "discrete", 0, "Int32 (FMI 2: Integer) input (event mode only)"),
        Var("Int32_output", "Integer", "output", "discrete", depends=("Int32_input",), description="Int32_input"),
        Var("Boolean_input", "Boolean", "input", "discrete", False, "Boolean input (event mode only)"),
        Var("Boolean_output", "Boolean", "output", "discrete", depends=("Boolean_input",), description="Boolean_input"),
    ],
    stop_time=2.0,
    step_size=0.01,
    notes="Setting a discrete input (Float64_discrete_input, Int32_input, Boolean_input) after "
    "initialization outside event mode returns fmi2Error/fmi3Error and logs which variable, as "
    "the reference FMUs do. No states.",
)


# --- dahlquist, vanderpol: ODEs with known solutions ---------------------------------------------

DAHLQUIST_SPEC = ModelSpec(
    name="dahlquist",
    description="Dahlquist's test equation x' = -k*x (as the reference Dahlquist)",
    variables=[
        Var("x", "Real", "output", initial="exact", start=1.0, depends=(), description="state, exact exp(-k*t)"),
        Var("der(x)", "Real", derivative="x", unit="1/s", depends=("x",), description="-k*x"),
        Var("k", "Real", "parameter", "fixed", 1.0, "decay rate", unit="1/s"),
    ],
    stop_time=10.0,
    step_size=0.1,
    notes="CS step exact: x := x*exp(-k*h).",
    expected=lambda t, k=1.0, x0=1.0: x0 * np.exp(-k * np.asarray(t, dtype=float)),
)

INTERP_SPEC = ModelSpec(
    name="interp",
    description="Integrator y = x, x' = u that follows the input derivatives it is given",
    versions=("2.0",),
    interfaces=("cs",),
    interpolates_inputs=True,
    variables=[
        Var("u", "Real", "input", start=0.0, unit="m/s", description="rate of change"),
        Var("x", "Real", initial="exact", start=0.0, unit="m", description="state"),
        Var("der(x)", "Real", derivative="x", unit="m/s", depends=("u",), description="u"),
        Var("y", "Real", "output", unit="m", depends=(), description="y = x"),
    ],
    stop_time=1.0,
    step_size=0.01,
    notes="canInterpolateInputs: over a doStep of h, u(t + s) = u + s du + s^2/2 d2u with the derivatives "
    "of fmi2SetRealInputDerivatives (kept until set again; 0 before), and the step is exact for it: "
    "x += u h + du h^2/2 + d2u h^3/6.",
)

SCALED_SPEC = ModelSpec(
    name="scaled",
    description="Dahlquist's equation in other units: x(0) = 1e6 with nominal 1e6",
    variables=[
        Var(
            "x",
            "Real",
            "output",
            initial="exact",
            start=1e6,
            nominal=1e6,
            depends=(),
            description="state, exact 1e6*exp(-k*t)",
        ),
        Var("der(x)", "Real", derivative="x", unit="1/s", depends=("x",), description="-k*x"),
        Var("k", "Real", "parameter", "fixed", 1.0, "decay rate", unit="1/s"),
    ],
    stop_time=10.0,
    step_size=0.1,
    notes="getNominalsOfContinuousStates returns 1e6: an importer that scales its absolute "
    "tolerance by it integrates exactly as dahlquist, scaled. CS step exact.",
    expected=lambda t, k=1.0, x0=1e6: x0 * np.exp(-k * np.asarray(t, dtype=float)),
)

VANDERPOL_SPEC = ModelSpec(
    name="vanderpol",
    description="Van der Pol oscillator (as the reference VanDerPol)",
    variables=[
        Var("x0", "Real", "output", initial="exact", start=2.0, depends=(), description="position (state)"),
        Var("der(x0)", "Real", derivative="x0", depends=("x1",), description="x1"),
        Var("x1", "Real", "output", initial="exact", start=0.0, depends=(), description="velocity (state)"),
        Var(
            "der(x1)",
            "Real",
            derivative="x1",
            depends=("x0", "x1"),
            description="mu*(1 - x0^2)*x1 - x0",
        ),
        Var("mu", "Real", "parameter", "fixed", 1.0, "damping"),
    ],
    stop_time=20.0,
    step_size=0.01,
    notes="der(x0) = x1, der(x1) = mu*(1 - x0^2)*x1 - x0; CS: RK4 on the 1 ms internal step.",
)


SPECS: dict[str, ModelSpec] = {
    s.name: s
    for s in (
        TYPES_SPEC,
        BALL_SPEC,
        STAIRCASE_SPEC,
        TERMINATOR_SPEC,
        ARRAY_SPEC,
        LAG_SPEC,
        NODEPS_SPEC,
        GAINLAG_SPEC,
        STEPOUT_SPEC,
        FAULTY_SPEC,
        NAMES_SPEC,
        CHATTY_SPEC,
        PRINTF_SPEC,
        CLOCKED_SPEC,
        BODY_SPEC,
        SPRING_SPEC,
        FEEDTHROUGH_SPEC,
        DAHLQUIST_SPEC,
        INTERP_SPEC,
        SCALED_SPEC,
        VANDERPOL_SPEC,
    )
}
