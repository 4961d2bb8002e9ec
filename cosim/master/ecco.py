"""Energy-conservation-based step control (ECCO): ``Simulation(..., method="ecco", power_bonds=[...])``.

After Sadjina, Kyllingstad, Skjong and Pedersen, "Energy conservation and power bonds in
co-simulations: non-iterative adaptive step size control and error estimation", Engineering with
Computers 33 (2017), and Sadjina and Pedersen, "Energy conservation and coupling error reduction in
non-iterative co-simulations", Engineering with Computers 36 (2020); the algorithm libcosim calls
``ecco_algorithm`` (and libcosimpy ``CosimAlgorithm.create_ecco_algorithm``), written here from the
published method and checked against libcosim step for step (tests/test_master_ecco.py).

Power bonds
-----------
A power bond joins two blocks that exchange power through a pair of signals: an effort (a force,
a torque, a voltage) and a flow (a velocity, a current). Each side has an *input* and an *output*,
one of them the effort and the other the flow, and the power that side sees is their product,
``P = u . y`` [W]. Side a's input is fed by side b's output and b's input by a's output (for a body
and a spring: the body takes the force and gives the velocity, the spring the other way round).
With the inputs held over a macro step, the two sides see different powers: the body multiplies the
force of t_n with its velocity at t_{n+1}, the spring the velocity of t_n with its force at t_{n+1}.
The difference is energy the coupling created or destroyed over the step; it vanishes as the step
goes to zero, and is the error estimate (Sadjina 2017, eq. 12-15).

The error estimate (libcosim's form)
------------------------------------
After a step of dt [s], for each bond i, the power residual ``r_i = |P_a,i - P_b,i|`` [W] with the
inputs as they were held over the step and the outputs at its end; then, with ``r_max`` the largest,

    eps = sqrt( mean_i ( r_i dt / (atol + rtol r_max dt) )^2 )

(energies in J: ``atol`` [J], ``rtol`` [1]).

The controller
--------------
A PI controller (Sadjina 2017, eq. 16): ``h_new = h * clamp(safety * eps^-(k_I + k_P) *
eps_prev^k_P, min_change_rate, max_change_rate)``, then within ``[min_step, max_step]``. As in
libcosim: the first step is not used (the controller adjusts after every step from the second on),
the remembered error starts at 1, a zero error keeps the step (and is remembered), and the step is
never rejected: ECCO is non-iterative, so no block needs to save its state.

The grid
--------
Times are whole nanoseconds, as libcosim counts them: tick n is ``t = (N0 + n) / 1e9`` s (N0 the
start time in ns), a step from tick n to n + m gets ``h = t(n + m) - t(n)``, and a proposed step is
truncated to a whole nanosecond (``int(h_new * 1e9)``). So a run gives libcosim's step sizes and,
on the same FMUs, its results bit for bit. The powers ``x^y`` come from ``cosim.portable`` (the same
bits on every machine); libcosim's ``std::pow`` differs from them by at most one unit in the last
place, which moves a truncated nanosecond only when the product lands that close to a whole one.
A step never crosses a breakpoint (the end of ``run``, a sample time, a recording point); the step
after one shortened by a breakpoint is not made shorter by it (libcosim has no breakpoints and
overshoots the end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Iterable, Mapping

from cosim.core.clock import whole_steps
from cosim.core.diagram import Diagram, split_element
from cosim.errors import CosimError, StopSimulation
from cosim.master.adaptive import next_breakpoint, sample_periods
from cosim.portable import exp, log

NANOSECOND = 1e-9
"""The tick of ECCO's grid [s]: libcosim's time unit."""
PER_SECOND = 1_000_000_000
"""Ticks per second (the divisor libcosim converts its time points by)."""


def ticks_of(seconds: float) -> int:
    """``seconds`` as whole nanoseconds, truncated as libcosim's ``to_duration`` does."""
    return int(seconds * 1e9)


def _power(x: float, y: float) -> float:
    """x^y for x > 0, from ``cosim.portable`` (the same bits on every machine)."""
    return exp(y * log(x))


@dataclass(frozen=True)
class EccoConfiguration:
    """The ECCO controller's settings; the defaults are libcosimpy's ``EccoParams`` (libcosim itself
    has none: an OSP file gives all ten). The first step is the ``Simulation``'s ``step``
    (OSP ``<StepSize>``). With the default ``max_change_rate`` of 0.2 every adjusted step is at most
    a fifth of the one before, so the step only shrinks to ``min_step``: give a rate above 1
    (libcosimpy's own example: 0.2 .. 1.5) for a step that can grow.

    * ``safety_factor`` [1]: the fraction of the step the estimate allows that is taken (SafetyFactor);
    * ``min_step``, ``max_step`` [s]: the bounds of every step (MinimumStepSize, MaximumStepSize);
    * ``min_change_rate``, ``max_change_rate`` [1]: the bounds of h_new / h (MinimumChangeRate,
      MaximumChangeRate);
    * ``atol`` [J], ``rtol`` [1]: the energy tolerances of the estimate (AbsoluteTolerance,
      RelativeTolerance);
    * ``p_gain``, ``i_gain`` [1]: the exponents k_P and k_I of the PI controller (ProportionalGain,
      IntegralGain).
    """

    safety_factor: float = 0.8
    min_step: float = 1e-4
    max_step: float = 0.1
    min_change_rate: float = 0.01
    max_change_rate: float = 0.2
    atol: float = 1e-4
    rtol: float = 1e-4
    p_gain: float = 0.2
    i_gain: float = 0.15

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise CosimError(f"{field.name} of the ecco method must be a finite number, got {value!r}")
        for name in ("safety_factor", "min_change_rate", "max_change_rate"):
            if not getattr(self, name) > 0:
                raise CosimError(f"{name} of the ecco method must be positive, got {getattr(self, name)!r}")
        for name in ("atol", "rtol", "p_gain", "i_gain"):
            if getattr(self, name) < 0:
                raise CosimError(f"{name} of the ecco method must be >= 0, got {getattr(self, name)!r}")
        if ticks_of(self.min_step) < 1:
            raise CosimError(f"min_step of the ecco method must be at least 1 ns, got {self.min_step!r} s")
        if self.min_step > self.max_step:
            raise CosimError(f"min_step = {self.min_step!r} s is above max_step = {self.max_step!r} s")
        if self.min_change_rate > self.max_change_rate:
            raise CosimError(
                f"min_change_rate = {self.min_change_rate!r} is above max_change_rate = {self.max_change_rate!r}"
            )
        if self.atol == 0 and self.rtol == 0:
            raise CosimError("atol and rtol of the ecco method are both 0: the error estimate would divide by 0")

    def settings(self) -> dict[str, Any]:
        """The settings as plain values (a checkpoint's and a result's metadata)."""
        return {field.name: getattr(self, field.name) for field in fields(self)}


@dataclass(frozen=True)
class PowerBond:
    """A power bond (see the module docstring): ``name`` and its two sides, each ``(input,
    output)`` of "block.port" or "block.port[i]" names, or of lists of them (a planar force and
    velocity: ``(["body.F_x", "body.F_y"], ["body.v_x", "body.v_y"])``); the power of a side is the
    dot product of its inputs and outputs, element by element. ``a``'s inputs must be fed by ``b``'s
    outputs, and ``b``'s inputs by ``a``'s."""

    name: str
    a: tuple[Any, Any]
    b: tuple[Any, Any]

    def __post_init__(self) -> None:
        for side in ("a", "b"):
            ends = getattr(self, side)
            if isinstance(ends, str) or not isinstance(ends, (list, tuple)) or len(ends) != 2:
                raise CosimError(
                    f"power bond '{self.name}': side {side} must be (input, output), each a \"block.port\" "
                    f"name or a list of them, got {ends!r}"
                )
            names = tuple((end,) if isinstance(end, str) else tuple(end) for end in ends)
            if not all(names) or not all(isinstance(n, str) for end in names for n in end):
                raise CosimError(f"power bond '{self.name}': side {side} names no port: {ends!r}")
            object.__setattr__(self, side, names)

    @classmethod
    def of(cls, value: Any, position: int) -> "PowerBond":
        """A ``PowerBond``, or one from a mapping ``{"name", "a": [input, output], "b": [...]}``
        (the plain form a run configuration or an OSP file gives); ``CosimError`` naming the bond."""
        if isinstance(value, PowerBond):
            return value
        if not isinstance(value, Mapping) or set(value) != {"name", "a", "b"}:
            raise CosimError(
                f"power bond {position} must be a cosim.PowerBond or a mapping with the keys name, a and b "
                f"(each side [input, output]), got {value!r}"
            )
        return cls(str(value["name"]), value["a"], value["b"])

    def plain(self) -> dict[str, Any]:
        """The mapping ``of`` reads: lists of names."""
        return {"name": self.name, "a": [list(end) for end in self.a], "b": [list(end) for end in self.b]}


def power_bonds(values: Iterable[Any] | None) -> list[PowerBond]:
    """The ``power_bonds`` argument as ``PowerBond`` objects, with unique names."""
    if values is None or isinstance(values, (str, Mapping)):
        raise CosimError(
            f"method='ecco' needs power_bonds: a list of cosim.PowerBond (or mappings name, a, b), got {values!r}"
        )
    bonds = [PowerBond.of(value, i) for i, value in enumerate(values)]
    if not bonds:
        raise CosimError("method='ecco' needs at least one power bond: power_bonds is empty")
    names = [bond.name for bond in bonds]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise CosimError(f"power bond names must be unique: {', '.join(map(repr, twice))} given more than once")
    return bonds


# ----- the bonds on a diagram ------------------------------------------------------------------------
def _elements(diagram: Diagram, name: str, kind: str, bond: str) -> list[tuple[str, int]]:
    """The ("block.port", element) pairs of the ``kind`` ("input" or "output") ``name``."""
    port_name, index = split_element(name)
    block_name, _, port = port_name.partition(".")
    where = f"power bond '{bond}'"
    if block_name not in diagram.blocks:
        raise CosimError(f"{where}: no block '{block_name}' (in '{name}')")
    block = diagram.blocks[block_name]
    ports = block.input_ports if kind == "input" else block.output_ports
    if port not in ports:
        other = block.output_ports if kind == "input" else block.input_ports
        what = f"it is an {'output' if kind == 'input' else 'input'}" if port in other else "no such port"
        raise CosimError(
            f"{where}: '{name}' is not an {kind} of block '{block_name}' ({what}; its {kind}s: "
            f"{', '.join(sorted(ports)) or 'none'})"
        )
    if ports[port].type != "real":
        raise CosimError(f"{where}: '{name}' is of type {ports[port].type}, not real")
    size = ports[port].size
    if index is not None and not 0 <= index < size:
        raise CosimError(f"{where}: '{name}' has no element {index} (port size {size})")
    return [(port_name, index)] if index is not None else [(port_name, e) for e in range(size)]


def _sources(diagram: Diagram) -> dict[tuple[str, int], tuple[str, int]]:
    """Each connected input element ("block.port", i) -> the output element that feeds it."""
    sources = {}
    for source, destination in diagram.connections:
        (src, i), (dst, j) = split_element(source), split_element(destination)
        if i is None and j is None:
            block, _, port = dst.partition(".")
            for e in range(diagram.blocks[block].input_ports[port].size):
                sources[dst, e] = (src, e)
        else:
            sources[dst, j or 0] = (src, i or 0)
    return sources


def _label(element: tuple[str, int]) -> str:
    return f"{element[0]}[{element[1]}]"


class BondValues:
    """One bond compiled against a master: where its inputs and outputs are read."""

    def __init__(self, master, bond: PowerBond, sources: Mapping[tuple[str, int], tuple[str, int]]):
        diagram = master.diagram
        self.name = bond.name
        ends = {}
        for side in ("a", "b"):
            inputs, outputs = getattr(bond, side)
            ends[side] = (
                [e for name in inputs for e in _elements(diagram, name, "input", bond.name)],
                [e for name in outputs for e in _elements(diagram, name, "output", bond.name)],
            )
            if len(ends[side][0]) != len(ends[side][1]):
                raise CosimError(
                    f"power bond '{bond.name}': side {side}'s inputs {', '.join(inputs)} have {len(ends[side][0])} "
                    f"element(s) and its outputs {', '.join(outputs)} {len(ends[side][1])}: the power is their "
                    "product, element by element"
                )
        for side, other in (("a", "b"), ("b", "a")):
            inputs, outputs = ends[side][0], ends[other][1]
            if len(inputs) != len(outputs):
                raise CosimError(
                    f"power bond '{bond.name}': side {side}'s inputs {', '.join(getattr(bond, side)[0])} have "
                    f"{len(inputs)} element(s) and side {other}'s outputs {', '.join(getattr(bond, other)[1])} "
                    f"{len(outputs)}"
                )
            for element, feeder in zip(inputs, outputs):
                found = sources.get(element)
                if found != feeder:
                    fed = f"fed by {_label(found)}" if found is not None else "not connected"
                    raise CosimError(
                        f"power bond '{bond.name}': side {side}'s input {_label(element)} is {fed}, not by "
                        f"side {other}'s output {_label(feeder)}"
                    )
        self.reads = {
            side: (
                [(master.inputs[p.partition(".")[0]], p.partition(".")[2], e) for p, e in ends[side][0]],
                [(master.values, p, e) for p, e in ends[side][1]],
            )
            for side in ("a", "b")
        }

    def held(self) -> dict[str, list[float]]:
        """The inputs of both sides now (before the step: what the blocks hold over it)."""
        return {side: [float(d[port][e]) for d, port, e in inputs] for side, (inputs, _) in self.reads.items()}

    def powers(self, held: Mapping[str, list[float]]) -> tuple[float, float]:
        """(P_a, P_b) [W]: each side's held input times its output now, summed over the elements
        from the first up."""
        powers = []
        for side in ("a", "b"):
            total = 0.0
            for u, (d, port, e) in zip(held[side], self.reads[side][1]):
                total += u * float(d[port][e])
            powers.append(total)
        return powers[0], powers[1]


# ----- the controller ----------------------------------------------------------------------------------
class EccoSteps:
    """The ecco method over a master compiled with ``step = 1 ns`` (``cosim.master.algorithms``):
    ``step(n, n_limit)`` takes one step from tick ``n`` to at most ``n_limit``."""

    def __init__(self, master, config: EccoConfiguration, bonds: list[PowerBond], first_step: float, t0: float):
        self.master, self.control = master, config
        self.bonds_given = bonds
        self.n0 = whole_steps(t0, NANOSECOND, "t0 (the ecco method counts whole nanoseconds)")
        self.ticks = ticks_of(first_step)
        """The size of the next step [ns]."""
        self.min_ticks, self.max_ticks = ticks_of(config.min_step), ticks_of(config.max_step)
        if not self.min_ticks <= self.ticks <= self.max_ticks:
            raise CosimError(
                f"step = {first_step!r} s (the first step of the ecco method) must lie within "
                f"[min_step, max_step] = [{config.min_step!r}, {config.max_step!r}] s"
            )
        sources = _sources(master.diagram)
        self.bonds = [BondValues(master, bond, sources) for bond in bonds]
        self.periods = sample_periods(master, NANOSECOND)
        """The sample periods of the sampled blocks [ns]: their sample times are breakpoints."""
        self.error_before = 1.0
        """The error estimate remembered by the controller (libcosim starts it at 1)."""
        self.statistics: dict[str, Any] = {"macro_steps": 0, "error_max": 0.0}
        self.step_range: list[int] = []
        """[smallest, largest] step taken [ns], empty before the first."""
        self.energies = {bond.name: [0.0, 0.0] for bond in bonds}
        """Bond name -> [energy side a, energy side b] [J] over the run (sum of P dt)."""

    def time(self, n: int) -> float:
        """The time of tick ``n`` [s], as libcosim converts a time point: (N0 + n) / 1e9."""
        return (self.n0 + n) / PER_SECOND

    def next_breakpoint(self, n: int, n_end: int, every: int) -> int:
        """The first breakpoint after tick ``n``: the end ``n_end``, a sample time, a recording point."""
        return next_breakpoint(n, n_end, self.periods, every)

    def step(self, n: int, n_limit: int) -> tuple[int, StopSimulation | None]:
        """Take the step from tick ``n`` (not past ``n_limit``); returns the tick reached and the
        ``StopSimulation`` a block raised in that step (None: the run goes on)."""
        m = min(self.ticks, n_limit - n)
        held = [bond.held() for bond in self.bonds]
        t, t_next = self.time(n), self.time(n + m)
        dt = t_next - t
        stop = None
        try:
            self.master.advance(n, t, t_next, dt, n + m)
        except StopSimulation as request:
            stop = request
        residuals = []
        for bond, inputs in zip(self.bonds, held):
            p_a, p_b = bond.powers(inputs)
            energy = self.energies[bond.name]
            energy[0] += p_a * dt
            energy[1] += p_b * dt
            residuals.append(abs(p_a - p_b))
        self.statistics["macro_steps"] += 1
        self.step_range = [min(self.step_range[0], m), max(self.step_range[1], m)] if self.step_range else [m, m]
        if self.statistics["macro_steps"] >= 2:
            self.adjust(dt, residuals, shortened=m < self.ticks)
        return n + m, stop

    def error(self, dt: float, residuals: list[float]) -> float:
        """The error estimate of a step of ``dt`` [s] with the power residuals ``residuals`` [W]."""
        config = self.control
        level = max(residuals) * dt
        mean_square = 0.0
        for residual in residuals:
            mean_square += (residual * dt / (config.atol + config.rtol * level)) ** 2
        return math.sqrt(mean_square / len(residuals))

    def adjust(self, dt: float, residuals: list[float], shortened: bool = False) -> None:
        """Size the next step from the last one's ``dt`` [s] and power ``residuals`` [W]."""
        config = self.control
        error = self.error(dt, residuals)
        self.statistics["error_max"] = max(self.statistics["error_max"], error)
        if self.error_before == 0.0 or error == 0.0:
            self.error_before = error
            return
        gain = config.safety_factor * _power(error, -config.i_gain - config.p_gain)
        gain *= _power(self.error_before, config.p_gain)
        gain = min(max(gain, config.min_change_rate), config.max_change_rate)
        self.error_before = error
        proposed = min(max(ticks_of(gain * dt), self.min_ticks), self.max_ticks)
        self.ticks = max(self.ticks, proposed) if shortened else proposed

    def report(self) -> dict[str, Any]:
        """``macro_steps``, ``step_min``/``step_max`` [s], ``error_max`` (the largest estimate) and
        per bond the energy each side took in [J] and their difference."""
        low, high = self.step_range or [None, None]
        return {
            "macro_steps": self.statistics["macro_steps"],
            "step_min": None if low is None else low * NANOSECOND,
            "step_max": None if high is None else high * NANOSECOND,
            "error_max": self.statistics["error_max"],
            "power_bonds": {
                name: {"energy_a": a, "energy_b": b, "energy_residual": a - b} for name, (a, b) in self.energies.items()
            },
        }

    def settings(self) -> dict[str, Any]:
        """The configuration and the bonds as plain values."""
        return {**self.control.settings(), "power_bonds": [bond.plain() for bond in self.bonds_given]}

    def get_state(self) -> dict[str, Any]:
        return {
            "ticks": self.ticks,
            "error_before": self.error_before,
            "statistics": dict(self.statistics),
            "step_range": list(self.step_range),
            "energies": {name: list(e) for name, e in self.energies.items()},
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.ticks = int(state["ticks"])
        self.error_before = float(state["error_before"])
        self.statistics = dict(state["statistics"])
        self.step_range = list(state["step_range"])
        self.energies = {name: list(e) for name, e in state["energies"].items()}
