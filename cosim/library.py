"""A small library of generic blocks: sources, static maps, routing and simple dynamics.

Each block's constructor arguments are its parameters. Ports are named as in Simulink-style
diagrams: sources have an output ``y``; single-input blocks map ``u`` to ``y``; ``Sum`` and ``Mux``
take ``u1``, ``u2``, ...; ``Demux`` gives ``y1``, ``y2``, ...

``Gain`` imports ``cosim.portable`` (numba's kernels) only for a matrix gain, when it computes:
an exported FMU of any other block of this module runs in a Python without numba.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from cosim.core.block import Block, Signals, as_signal
from cosim.core.clock import rows_reached, time_reached
from cosim.core.continuous import ContinuousBlock
from cosim.errors import BlockError


def _vector(value: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(value, dtype=float)).reshape(-1)


class Constant(Block):
    """Output ``y`` = ``value`` (a scalar, size 1, or a 1-D array, its size)."""

    def __init__(self, name: str, value: Any = 0.0, *, unit: str = "1"):
        super().__init__(name)
        self.value = _vector(self.add_parameter("value", value, unit=unit, description="the constant"))
        self.add_output("y", self.value.size, unit=unit, description="the constant value", depends_on=())

    def parameters_changed(self) -> None:
        self.value = as_signal(self.parameter("value"), self.value.size, f"block '{self.name}' value")

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": self.value.copy()}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``)."""
        from cosim.library_native import constant_member

        return constant_member(self)


class Step(Block):
    """Output ``y`` jumps from ``before`` to ``after`` at ``t_step`` [s] (``after`` from t_step on)."""

    def __init__(self, name: str, t_step: float = 1.0, *, before: Any = 0.0, after: Any = 1.0):
        super().__init__(name)
        self.add_parameter("t_step", t_step, unit="s", description="switching time")
        self.add_parameter("before", before, description="value before t_step")
        self.add_parameter("after", after, description="value from t_step on")
        size = max(_vector(before).size, _vector(after).size)
        self.add_output("y", size, description="the step signal", depends_on=())
        self.parameters_changed()

    def parameters_changed(self) -> None:
        size = self.output_ports["y"].size
        self.t_step = float(self.parameter("t_step"))
        self.before = as_signal(self.parameter("before"), size, f"block '{self.name}' before")
        self.after = as_signal(self.parameter("after"), size, f"block '{self.name}' after")

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": (self.after if time_reached(t, self.t_step) else self.before).copy()}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``)."""
        from cosim.library_native import step_member

        return step_member(self)


class TimeSeries(Block):
    """Output ``y`` from a table: ``times`` [s] (increasing) and ``values`` (one row per time).

    ``interpolation`` is "linear" or "hold" (zero-order hold: the last row at or before t). Before
    the first and after the last time the end rows are held.
    """

    def __init__(self, name: str, times: Sequence[float], values: Any, *, interpolation: str = "linear"):
        super().__init__(name)
        self.add_parameter("times", np.asarray(times, dtype=float), unit="s", description="sample times")
        self.add_parameter("values", np.asarray(values, dtype=float), description="one row per time")
        self.add_parameter("interpolation", interpolation, description="'linear' or 'hold'")
        columns = 1 if np.ndim(values) <= 1 else np.shape(values)[1]
        self.add_output("y", columns, description="the tabulated signal", depends_on=())
        self.parameters_changed()

    def parameters_changed(self) -> None:
        name = self.name
        times = np.asarray(self.parameter("times"), dtype=float)
        table = np.asarray(self.parameter("values"), dtype=float)
        table = table[:, None] if table.ndim == 1 else table
        interpolation = self.parameter("interpolation")
        if times.ndim != 1 or times.size < 1 or np.any(np.diff(times) <= 0):
            raise BlockError(f"block '{name}': times must be a non-empty, strictly increasing 1-D sequence")
        if table.ndim != 2 or table.shape != (times.size, self.output_ports["y"].size):
            raise BlockError(
                f"block '{name}': values must have one row of {self.output_ports['y'].size} per "
                f"time ({times.size}), got shape {table.shape}"
            )
        if interpolation not in ("linear", "hold"):
            raise BlockError(f"block '{name}': interpolation must be 'linear' or 'hold', got {interpolation!r}")
        self.times, self.values, self.interpolation = times, table, interpolation

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        if self.interpolation == "linear":
            y = np.array([np.interp(t, self.times, col) for col in self.values.T])
        else:
            y = self.values[max(rows_reached(self.times, t) - 1, 0)].copy()
        return {"y": y}


class TableInput(Block):
    """Scalar outputs from one table: ``times`` [s] (non-decreasing: a time given twice is a jump,
    the later row holding from it on) and ``values``, one row per time and one column per name of
    ``outputs``. An output of ``hold`` (and every integer or boolean one, ``types``: output ->
    "real", "integer" or "boolean") holds the last row at or before t; the others are interpolated
    linearly. Before the first and after the last time the end rows are held; a time within the
    grid's rounding (``cosim.core.clock``) of a row's is that row's. ``labels``: output
    -> the name its value is recorded under (``block.LABEL``; an input file's column, say);
    ``units``: output -> unit. What ``cosim run --input`` feeds inputs from (``cosim.runs.input_file``).
    """

    def __init__(
        self,
        name: str,
        times: Sequence[float],
        values: Any,
        outputs: Sequence[str],
        *,
        hold: Sequence[str] = (),
        types: dict[str, str] | None = None,
        labels: dict[str, str] | None = None,
        units: dict[str, str] | None = None,
    ):
        super().__init__(name)
        types, labels, units = dict(types or {}), dict(labels or {}), dict(units or {})
        self.add_parameter("times", np.asarray(times, dtype=float), unit="s", description="sample times")
        self.add_parameter("values", np.asarray(values, dtype=float), description="one row per time")
        self.add_parameter("outputs", tuple(outputs), structural=True, description="one output per column")
        self.add_parameter("hold", tuple(hold), description="outputs held (zero-order) instead of interpolated")
        unknown = sorted(set(hold) - set(outputs))
        if unknown:
            raise BlockError(f"block '{name}': hold names no output: {', '.join(unknown)}")
        for output in outputs:
            label = labels.get(output)
            self.add_output(
                output,
                1,
                type=types.get(output, "real"),
                unit=units.get(output, "1"),
                description="a column of the table",
                depends_on=(),
                element_names=None if label is None else (label,),
            )
        self.parameters_changed()

    def parameters_changed(self) -> None:
        name, outputs = self.name, self.parameter("outputs")
        times = np.asarray(self.parameter("times"), dtype=float)
        table = np.asarray(self.parameter("values"), dtype=float)
        if times.ndim != 1 or times.size < 1 or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
            raise BlockError(
                f"block '{name}': times must be a non-empty, non-decreasing 1-D sequence of finite numbers"
            )
        if table.shape != (times.size, len(outputs)) or not np.all(np.isfinite(table)):
            raise BlockError(
                f"block '{name}': values must be finite, one row of {len(outputs)} per time ({times.size}), "
                f"got shape {table.shape}"
            )
        hold = set(self.parameter("hold"))
        self.held, self.linear = [], []  # (output, column, dtype)
        for j, output in enumerate(outputs):
            port = self.output_ports[output]
            if port.type != "real" and not np.array_equal(table[:, j], np.round(table[:, j])):
                raise BlockError(f"block '{name}': output '{output}' is {port.type} and needs whole numbers")
            (self.held if output in hold or port.type != "real" else self.linear).append((output, j, port.dtype))
        self.times, self.values = times, table
        self.columns = [np.ascontiguousarray(table[:, j]) for j in range(len(outputs))]  # np.interp copies views

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        times, table = self.times, self.values
        reached = rows_reached(times, t)
        if reached and t < times[reached - 1]:  # at a row's time within the grid's rounding: at it
            t = times[reached - 1]
        columns = self.columns
        out = {output: np.array([np.interp(t, times, columns[j])]) for output, j, _ in self.linear}
        if self.held:
            row = table[max(reached - 1, 0)]
            for output, j, dtype in self.held:
                out[output] = np.array([row[j]]).astype(dtype)
        return out


class Gain(Block):
    """``y = gain * u``: a scalar or per-element gain (``size`` elements), or a matrix ``y = K u``."""

    def __init__(self, name: str, gain: Any = 1.0, *, size: int | None = None):
        super().__init__(name)
        K = np.asarray(self.add_parameter("gain", np.asarray(gain, dtype=float)), dtype=float)
        if K.ndim == 2:
            n_in, n_out = K.shape[1], K.shape[0]
        elif K.ndim <= 1:
            n_in = n_out = size or K.size
        else:
            raise BlockError(f"block '{name}': gain must be a scalar, vector or matrix, got shape {K.shape}")
        self.add_input("u", n_in, description="input")
        self.add_output("y", n_out, description="gain times input", depends_on=("u",))
        self.parameters_changed()

    def parameters_changed(self) -> None:
        K = np.asarray(self.parameter("gain"), dtype=float)
        n_in, n_out = self.input_ports["u"].size, self.output_ports["y"].size
        if K.ndim == 2 and K.shape == (n_out, n_in):
            self._matrix, self._K = True, K
        elif K.ndim <= 1 and n_in == n_out and K.size in (1, n_in):
            self._matrix, self._K = False, K
        else:
            raise BlockError(
                f"block '{self.name}': gain of shape {K.shape} does not fit input size {n_in} and output size {n_out}"
            )

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        if self._matrix:  # not BLAS: same bits on every CPU. Deferred: only a matrix gain needs numba,
            from cosim.portable import matvec  # so an exported FMU of the other blocks runs without it

            return {"y": matvec(self._K, u["u"])}
        return {"y": self._K * u["u"]}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``), for a scalar or per-element
        gain; None for a matrix (its call stays in Python)."""
        if self._matrix:
            return None
        from cosim.library_native import gain_member

        return gain_member(self)


class Sum(Block):
    """``y = s1 u1 + s2 u2 + ...`` with the signs ``signs`` (a string of '+' and '-')."""

    def __init__(self, name: str, signs: str = "++", *, size: int = 1):
        super().__init__(name)
        if not signs or set(signs) - {"+", "-"}:
            raise BlockError(f"block '{name}': signs must be a non-empty string of '+' and '-', got {signs!r}")
        self.add_parameter("signs", signs, structural=True)
        self._terms = [(f"u{i + 1}", 1.0 if s == "+" else -1.0) for i, s in enumerate(signs)]
        for port, sign in self._terms:
            self.add_input(port, size, description=f"term with sign {'+' if sign > 0 else '-'}")
        self.add_output("y", size, description="signed sum", depends_on=[p for p, _ in self._terms])

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        y = np.zeros(self.output_ports["y"].size)
        for port, sign in self._terms:
            y = y + u[port] if sign > 0 else y - u[port]
        return {"y": y}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``)."""
        from cosim.library_native import sum_member

        return sum_member(self, self._terms)


class Saturation(Block):
    """``y = clip(u, lower, upper)`` element by element."""

    def __init__(self, name: str, lower: Any = -1.0, upper: Any = 1.0, *, size: int = 1):
        super().__init__(name)
        self.add_parameter("lower", lower, description="lower limit")
        self.add_parameter("upper", upper, description="upper limit")
        self.add_input("u", size, description="input")
        self.add_output("y", size, description="input clipped to [lower, upper]", depends_on=("u",))
        self.parameters_changed()

    def parameters_changed(self) -> None:
        size = self.input_ports["u"].size
        self.lower = as_signal(self.parameter("lower"), size, f"block '{self.name}' lower")
        self.upper = as_signal(self.parameter("upper"), size, f"block '{self.name}' upper")
        if np.any(self.lower > self.upper):
            raise BlockError(f"block '{self.name}': lower limit above upper limit")

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": np.clip(u["u"], self.lower, self.upper)}


class Mux(Block):
    """Concatenate ``u1``, ``u2``, ... (of ``sizes``) into ``y``."""

    def __init__(self, name: str, sizes: Sequence[int] = (1, 1)):
        super().__init__(name)
        self.add_parameter("sizes", np.asarray(sizes, dtype=int), structural=True)
        self._ports = [f"u{i + 1}" for i in range(len(sizes))]
        for port, size in zip(self._ports, sizes):
            self.add_input(port, size)
        self.add_output("y", int(sum(sizes)), description="the inputs, concatenated", depends_on=self._ports)

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": np.concatenate([u[p] for p in self._ports])}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``)."""
        from cosim.library_native import mux_member

        return mux_member(self, self._ports)


class Demux(Block):
    """Split ``u`` into ``y1``, ``y2``, ... of ``sizes``."""

    def __init__(self, name: str, sizes: Sequence[int] = (1, 1)):
        super().__init__(name)
        self.add_parameter("sizes", np.asarray(sizes, dtype=int), structural=True)
        self.add_input("u", int(sum(sizes)))
        self._parts = []
        start = 0
        for i, size in enumerate(sizes):
            self.add_output(f"y{i + 1}", size, depends_on=("u",))
            self._parts.append((f"y{i + 1}", slice(start, start + size)))
            start += size

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {port: u["u"][part].copy() for port, part in self._parts}

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``)."""
        from cosim.library_native import demux_member

        return demux_member(self, self._parts)


class Integrator(ContinuousBlock):
    """``y = x``, ``x_dot = u``, ``x(t0) = x0``. No direct feedthrough."""

    def __init__(self, name: str, x0: Any = 0.0, **integrator_options: Any):
        super().__init__(name, **integrator_options)
        self.x0 = _vector(self.add_parameter("x0", x0, description="initial value"))
        self.add_input("u", self.x0.size, description="rate of change")
        self.add_output("y", self.x0.size, description="the integral", depends_on=())

    def initial_state(self) -> np.ndarray:
        return as_signal(self.parameter("x0"), self.x0.size, f"block '{self.name}' x0")

    def derivatives(self, t: float, x: np.ndarray, u: Signals) -> np.ndarray:
        return u["u"]

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        return {"y": x.copy()}


class Mass(ContinuousBlock):
    """A mass on a spring and damper to the ground, pulled by the force ``F`` [N]:
    ``m x'' = F - k x - d x'`` with ``x(t0) = x0`` [m], ``x'(t0) = v0`` [m/s]. Outputs ``x`` [m] and
    ``v`` [m/s], no direct feedthrough (the displacement end of a force/displacement coupling)."""

    def __init__(
        self,
        name: str,
        m: float = 1.0,
        k: float = 0.0,
        d: float = 0.0,
        x0: float = 0.0,
        v0: float = 0.0,
        **options: Any,
    ):
        super().__init__(name, **options)
        self.add_parameter("m", m, description="mass [kg]")
        self.add_parameter("k", k, description="stiffness to the ground [N/m]")
        self.add_parameter("d", d, description="damping to the ground [N s/m]")
        self.add_parameter("x0", x0, description="initial position [m]")
        self.add_parameter("v0", v0, description="initial velocity [m/s]")
        self.add_output("x", 1, unit="m", description="position", depends_on=())
        self.add_output("v", 1, unit="m/s", description="velocity", depends_on=())
        self._declare_coupling()

    def _declare_coupling(self) -> None:
        self.add_input("F", 1, unit="N", description="force on the mass")

    def force(self, x: np.ndarray, u: Signals) -> float:
        """The force [N] on the mass besides its own spring and damper."""
        return u["F"][0]

    def initial_state(self) -> np.ndarray:
        return np.array([self.parameter("x0"), self.parameter("v0")], dtype=float)

    def derivatives(self, t: float, x: np.ndarray, u: Signals) -> np.ndarray:
        p = self.parameter
        return np.array([x[1], (self.force(x, u) - p("k") * x[0] - p("d") * x[1]) / p("m")])

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        return {"x": x[:1].copy(), "v": x[1:].copy()}


class CoupledMass(Mass):
    """A ``Mass`` joined to another body by a spring ``kc`` [N/m] and damper ``dc`` [N s/m]: inputs
    the other body's position ``x_c`` [m] and velocity ``v_c`` [m/s]; output ``F_c`` [N], the force
    of the coupling on the other body, ``kc (x - x_c) + dc (v - v_c)`` (direct feedthrough: the
    force end of a force/displacement coupling). The mass itself feels ``-F_c``."""

    def __init__(self, name: str, kc: float = 0.0, dc: float = 0.0, **mass: Any):
        super().__init__(name, **mass)
        self.add_parameter("kc", kc, description="coupling stiffness [N/m]")
        self.add_parameter("dc", dc, description="coupling damping [N s/m]")

    def _declare_coupling(self) -> None:
        self.add_input("x_c", 1, unit="m", description="position of the other body")
        self.add_input("v_c", 1, unit="m/s", description="velocity of the other body")
        self.add_output("F_c", 1, unit="N", description="force of the coupling on the other body")

    def _coupling_force(self, x: np.ndarray, u: Signals) -> np.ndarray:
        p = self.parameter
        return p("kc") * (x[:1] - u["x_c"]) + p("dc") * (x[1:] - u["v_c"])

    def force(self, x: np.ndarray, u: Signals) -> float:
        return -self._coupling_force(x, u)[0]

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        return {**super().outputs(t, x, u), "F_c": self._coupling_force(x, u)}


class UnitDelay(Block):
    """``y[k] = u[k-1]``, ``y[0] = x0``: holds its input for one sample ``period`` (None: one step)."""

    def __init__(self, name: str, x0: Any = 0.0, *, period: float | None = None):
        super().__init__(name, period=period)
        self.x0 = _vector(self.add_parameter("x0", x0, description="initial output"))
        self.add_input("u", self.x0.size, description="input")
        self.add_output("y", self.x0.size, description="input of the previous sample", depends_on=())
        self.x = self.x0.copy()
        self.declare_state("x")

    def initialize(self, t0: float) -> None:
        self.x = as_signal(self.parameter("x0"), self.x0.size, f"block '{self.name}' x0")

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": self.x.copy()}

    def do_step(self, t: float, h: float, u: Signals) -> None:
        self.x = u["u"].copy()

    def native_member(self) -> Any:
        """Its member of the compiled group (``cosim.library_native``): the state ``x`` written in place."""
        from cosim.library_native import delay_member

        return delay_member(self)


class Affine(Block):
    """``y = factor * u + offset`` on a scalar: an SSP LinearTransformation or a unit conversion
    on a connection (e.g. factor 1e-3, offset 0 from mm to m; 1, 273.15 from degC to K)."""

    def __init__(self, name: str, factor: float = 1.0, offset: float = 0.0):
        super().__init__(name)
        self.add_parameter("factor", float(factor), description="y = factor * u + offset")
        self.add_parameter("offset", float(offset), description="y = factor * u + offset")
        self.add_input("u", description="input")
        self.add_output("y", description="factor * input + offset", depends_on=("u",))

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": self.parameter("factor") * u["u"] + self.parameter("offset")}


class Identity(Block):
    """``y = u`` for a port of any size and type: a named point where signals pass unchanged
    (e.g. a nested system's connector)."""

    def __init__(self, name: str, size: int = 1, *, type: str = "real"):
        super().__init__(name)
        self.add_parameter("size", int(size), structural=True)
        self.add_input("u", size, type=type, description="input")
        self.add_output("y", size, type=type, description="the input, unchanged", depends_on=("u",))

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return {"y": u["u"].copy()}
