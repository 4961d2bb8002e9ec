"""Error-controlled macro steps with rollback: ``Simulation(..., method="adaptive")``.

The grid
--------
Times are ``t0 + n * tick`` with an integer n (``tick`` defaults to 1 ns, the unit libcosim counts
in) and every macro step is a whole number of ticks, so a run is reproducible bit for bit: no time
is ever an accumulated sum. A step never crosses a *breakpoint*: the end of the run, a sample time
of a sampled block (``period``, which keeps its exact sample times) or a recording point
(``record_interval``). Proposed steps are rounded down to three significant digits of the tick
(12.3 ms, not 12.345678 ms), so the output times read well.

The error estimate
------------------
The blocks are stepped as in ``method="jacobi"``: each from t_n with its inputs held at u(t_n).
After the step the master has the inputs at t_{n+1}; the difference between what each block was
given over the step (the held u(t_n)) and what its input turned out to be at the end is the local
error of the coupling, O(h) for a held input. The estimate is the largest of

    |u_i(t_{n+1}) - u_i(t_n)| / (atol + rtol * U_i)

where U_i is the largest |u_i| reached so far (the signal's own scale: an oscillating input crosses
zero, where a scale of its current value would ask for arbitrarily small steps), over the elements
i of every real input of a stepped block that is connected to an unsampled
source (a sampled source is a staircase by design: its jumps are not coupling errors). A step
with an estimate above 1 is *rejected*: every block is put back to its state at t_n (``get_state``
before the step, ``set_state``; FMI ``fmi2GetFMUstate``/``fmi3GetFMUState``) and the step repeated
with a smaller size. A step taken at ``min_step`` is accepted whatever its estimate (an input that
jumps, e.g. a set-point step, has an error no step can make small) and counted in
``steps_at_min_step``.

The controller
--------------
A PI controller (Gustafsson 1991; Hairer and Wanner, Solving ODEs II, IV.2), with k = 1 the order
of the held input's error: after an accepted step, h_new = h * 0.9 * err^(-0.7/k) *
err_prev^(0.4/k); after a rejected one, h_new = h * max(0.2, 0.9 * err^(-1/k)); the factor stays
in [0.2, 5] and h_new in [min_step, max_step]. The powers are computed with ``cosim.portable``'s
``exp`` and ``log``, not the C library's (whose last bits depend on the CPU), so the step sizes are
the same on every machine. A step shortened by a breakpoint does not shrink the next proposal, and
a step that would stop short of a breakpoint by less than a tenth of itself is stretched to it (on a
first try: a retry is always shorter than the rejected step), one that would leave less than
``min_step`` before it is halved: no sliver of a step is left before a breakpoint.

``rollback=False`` never rejects: each step is taken once and only the next one is sized by its
error (for blocks that cannot save their state; without rollback the tolerance is a target, not a
bound). With ``rollback=True`` every stepped block must give its state: one that cannot is named
when the simulation starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from cosim.core.block import has_state
from cosim.core.clock import whole_steps
from cosim.core.diagram import split_element
from cosim.errors import CosimError, StopSimulation
from cosim.portable import exp, log

SAFETY = 0.9
"""The fraction of the step the error estimate allows that the controller proposes."""
STRETCH_FRACTION = 10
"""A step that would stop short of a breakpoint by less than 1/STRETCH_FRACTION of itself ends there."""
GAIN_INTEGRAL, GAIN_PROPORTIONAL = 0.7, 0.4
"""The PI controller's exponents, times the error's order k (Gustafsson's values)."""
SHRINK_MAX, GROW_MAX = 0.2, 5.0
"""The smallest and largest factor between two successive steps."""
SIGNIFICANT_DIGITS = 3
"""A proposed step is rounded down to this many significant digits of the tick."""


def _power(x: float, y: float) -> float:
    """x^y for x > 0, from ``cosim.portable`` (the same bits on every machine)."""
    return exp(y * log(x))


def round_down(ticks: int, digits: int = SIGNIFICANT_DIGITS) -> int:
    """``ticks`` rounded down to ``digits`` significant decimal digits (at least 1)."""
    scale = 10 ** max(0, len(str(max(1, ticks))) - digits)
    return max(1, ticks // scale * scale)


@dataclass(frozen=True)
class StepControl:
    """What the adaptive method keeps each step within: the tolerances ``rtol`` and ``atol`` [the
    inputs' units] of the coupling error, the step bounds ``min_step`` and ``max_step`` [s] (None:
    the first step / 1024, and the run's length), ``rollback`` and the ``tick`` [s] of the grid."""

    rtol: float = 1e-3
    atol: float = 1e-6
    min_step: float | None = None
    max_step: float | None = None
    rollback: bool = True
    tick: float = 1e-9

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "tick"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise CosimError(f"{name} of the adaptive method must be a number >= 0, got {value!r}")
        if not self.tick > 0:
            raise CosimError(f"tick of the adaptive method must be positive, got {self.tick!r}")
        if not self.atol > 0:
            raise CosimError(
                f"atol of the adaptive method must be positive (the change of an input that counts as an "
                f"error at a scale of zero), got {self.atol!r}"
            )
        for name in ("min_step", "max_step"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0):
                raise CosimError(f"{name} of the adaptive method must be a positive number of seconds, got {value!r}")
        if self.min_step is not None and self.max_step is not None and self.min_step > self.max_step:
            raise CosimError(f"min_step = {self.min_step!r} s is above max_step = {self.max_step!r} s")
        if not isinstance(self.rollback, bool):
            raise CosimError(f"rollback must be True or False, got {self.rollback!r}")

    def settings(self) -> dict[str, Any]:
        """The settings as plain values (a checkpoint's and a result's metadata)."""
        return {
            "rtol": self.rtol,
            "atol": self.atol,
            "min_step": self.min_step,
            "max_step": self.max_step,
            "rollback": self.rollback,
            "tick": self.tick,
        }

    def ticks(self, seconds: float, what: str) -> int:
        """``seconds`` as a whole number of ticks (``CosimError`` naming ``what`` when it is not)."""
        return whole_steps(seconds, self.tick, what)


class AdaptiveSteps:
    """The adaptive method over a master compiled with ``step = tick`` (``cosim.master.algorithms``):
    ``step(n, n_limit)`` takes one accepted step from tick ``n`` to at most ``n_limit``."""

    def __init__(self, master, control: StepControl, first_step: float, t0: float):
        self.master, self.control, self.t0 = master, control, t0
        tick = control.tick
        self.ticks = max(1, round_down(control.ticks(first_step, "step (the first step of the adaptive method)")))
        """The proposed size of the next step [ticks]."""
        self.min_ticks = (
            max(1, self.ticks // 1024) if control.min_step is None else max(1, int(control.min_step / tick))
        )
        self.max_ticks = None if control.max_step is None else max(self.min_ticks, int(control.max_step / tick))
        if self.max_ticks is not None:
            self.ticks = min(self.ticks, self.max_ticks)
        self.ticks = max(self.ticks, self.min_ticks)
        self.periods = sample_periods(master, tick)
        """The sample periods of the sampled blocks [ticks]: their sample times are breakpoints."""
        self.watched = coupled_inputs(master)
        """``(label, inputs dict, port)`` of every input whose coupling error is estimated."""
        self.magnitudes: np.ndarray | None = None
        """The largest |value| of each element of the watched inputs at the accepted points so far."""
        self.error_before: float | None = None
        """The error estimate of the last accepted step (the controller's memory)."""
        self.statistics = {"macro_steps": 0, "rejected_steps": 0, "steps_at_min_step": 0}
        self.step_range: list[int] = []
        """[smallest, largest] accepted step [ticks], empty before the first."""

    def check_rollback(self) -> None:
        """With rollback, a ``CosimError`` naming every stepped block that cannot give its state."""
        if not self.control.rollback:
            return
        refused = []
        for name in self.master.stepped_blocks:
            try:
                self.master.diagram.blocks[name].get_state()
            except Exception as exc:  # noqa: BLE001 - any failure means: cannot roll back
                refused.append(f"'{name}' ({type(exc).__name__}: {exc})")
        if refused:
            raise CosimError(
                f"diagram '{self.master.diagram.name}': the adaptive method rolls rejected steps back, but "
                f"{'these blocks cannot' if len(refused) > 1 else 'this block cannot'} save their state: "
                f"{'; '.join(refused)}. Use rollback=False to take every step once (the step is then sized "
                "by the error of the step before)"
            )

    def next_breakpoint(self, n: int, n_end: int, every: int) -> int:
        """The first breakpoint after tick ``n``: the end ``n_end``, a sample time, a recording point."""
        return next_breakpoint(n, n_end, self.periods, every)

    def time(self, n: int) -> float:
        """The time of tick ``n`` [s]."""
        return self.t0 + n * self.control.tick

    def step(self, n: int, n_limit: int) -> tuple[int, StopSimulation | None]:
        """Take one accepted step from tick ``n`` (not past ``n_limit``); returns the tick reached
        and the ``StopSimulation`` a block raised in that step (None: the run goes on)."""
        master, tick, t0 = self.master, self.control.tick, self.t0
        if self.magnitudes is None:
            self.magnitudes = np.abs(self.watched_values())
        retry = False
        while True:
            m = self.size(n, n_limit, retry)
            saved = master.save_point() if self.control.rollback else None
            held = self.watched_values()
            stop = None
            try:
                master.advance(n, t0 + n * tick, t0 + (n + m) * tick, m * tick, n + m)
            except StopSimulation as request:
                stop = request
            reached = self.watched_values()
            error = self.error(held, reached)
            if error <= 1.0 or saved is None or m <= self.min_ticks:
                self._accepted(m, error, shortened=m < self.ticks)
                self.magnitudes = np.maximum(self.magnitudes, np.abs(reached))
                return n + m, stop
            master.restore_point(saved)
            self.statistics["rejected_steps"] += 1
            retry = True
            factor = max(SHRINK_MAX, SAFETY * _power(error, -1.0))
            self.ticks = max(self.min_ticks, round_down(int(m * factor)))

    def size(self, n: int, n_limit: int, retry: bool) -> int:
        """The size of the step from tick ``n`` [ticks]: the proposal, cut at ``n_limit``; on a
        first try stretched to ``n_limit`` when it would stop short of it by less than a tenth of
        itself; halved when it would leave less than ``min_step`` before it. No sliver of a step is
        left before a breakpoint, and a retry after a rejection is always shorter than the try."""
        left, proposal = n_limit - n, self.ticks
        if left <= proposal or (not retry and left <= proposal + proposal // STRETCH_FRACTION):
            return left
        if left - proposal < self.min_ticks:
            return left // 2
        return proposal

    def watched_values(self) -> np.ndarray:
        """The watched inputs' current values, one vector (float64)."""
        if not self.watched:
            return np.zeros(0)
        return np.concatenate([inputs[port] for _, inputs, port in self.watched]).astype(float, copy=False)

    def error(self, held: np.ndarray, reached: np.ndarray) -> float:
        """The scaled coupling error of a step that held the inputs at ``held`` and ended with
        them at ``reached`` (see the module docstring); inf when it is not finite."""
        if not held.size:
            return 0.0
        scale = self.control.atol + self.control.rtol * np.maximum(self.magnitudes, np.abs(reached))
        worst = float((np.abs(reached - held) / scale).max())
        return worst if math.isfinite(worst) else math.inf

    def _accepted(self, m: int, error: float, shortened: bool) -> None:
        """Count the step of ``m`` ticks and propose the next one (PI control)."""
        stats = self.statistics
        stats["macro_steps"] += 1
        if m <= self.min_ticks and error > 1.0:
            stats["steps_at_min_step"] += 1
        self.step_range = [min(self.step_range[0], m), max(self.step_range[1], m)] if self.step_range else [m, m]
        if error == 0.0:
            factor = GROW_MAX
        else:
            factor = SAFETY * _power(error, -GAIN_INTEGRAL)
            if self.error_before is not None and self.error_before > 0.0:
                factor *= _power(self.error_before, GAIN_PROPORTIONAL)
            factor = min(GROW_MAX, max(SHRINK_MAX, factor))
        self.error_before = max(error, 1e-4)  # no memory of an exact step: it would stall growth
        proposed = max(self.min_ticks, round_down(int(m * factor)))
        if self.max_ticks is not None:
            proposed = min(proposed, self.max_ticks)
        self.ticks = max(self.ticks, proposed) if shortened else proposed

    def report(self) -> dict[str, Any]:
        """``macro_steps``, ``rejected_steps``, ``steps_at_min_step`` and ``step_min``/``step_max`` [s]."""
        tick = self.control.tick
        low, high = self.step_range or [None, None]
        return {
            **self.statistics,
            "step_min": None if low is None else low * tick,
            "step_max": None if high is None else high * tick,
        }

    def get_state(self) -> dict[str, Any]:
        return {
            "ticks": self.ticks,
            "magnitudes": None if self.magnitudes is None else self.magnitudes.copy(),
            "error_before": self.error_before,
            "statistics": dict(self.statistics),
            "step_range": list(self.step_range),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.ticks = int(state["ticks"])
        magnitudes = state["magnitudes"]
        self.magnitudes = None if magnitudes is None else np.array(magnitudes, dtype=float)
        self.error_before = state["error_before"]
        self.statistics = dict(state["statistics"])
        self.step_range = list(state["step_range"])


def sample_periods(master, tick: float) -> list[int]:
    """The sample periods of the sampled blocks of ``master``'s diagram [ticks of ``tick`` s]."""
    blocks = master.diagram.blocks
    return sorted({whole_steps(b.period, tick, f"block '{n}' period") for n, b in blocks.items() if b.period})


def next_breakpoint(n: int, n_end: int, periods: list[int], every: int) -> int:
    """The first breakpoint after tick ``n``: ``n_end``, a multiple of one of ``periods`` (sample
    times) or of ``every`` (recording points; 1: every tick, no breakpoint) [ticks]."""
    limit = n_end
    for period in periods + ([every] if every > 1 else []):
        limit = min(limit, (n // period + 1) * period)
    return limit


def coupled_inputs(master) -> list[tuple[str, dict, str]]:
    """``("block.port", inputs dict, port)`` of the real inputs of stepped blocks that are fed by an
    unsampled source, in name order."""
    blocks = master.diagram.blocks
    watched = []
    for src, dst in sorted(master.diagram.connections):
        source = blocks[split_element(src)[0].split(".", 1)[0]]
        target_name, port = split_element(dst)[0].split(".", 1)
        target = blocks[target_name]
        label = f"{target_name}.{port}"
        if (
            source.period is None
            and has_state(target)
            and target.input_ports[port].type == "real"
            and all(label != w[0] for w in watched)
        ):
            watched.append((label, master.inputs[target_name], port))
    return watched
