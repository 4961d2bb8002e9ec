"""Soft real-time pacing of a run (``--real-time [FACTOR]``, ``RunOptions.real_time``), for a run that
drives or watches hardware, a person or a visualisation.

``Pacer(factor)`` is started at a communication point (simulated time ``t_start`` [s], wall clock
now); after each later communication step at simulated time ``t`` it waits until
``(t - t_start) / factor`` seconds of wall time have passed since the start. A step that is reached
after that moment is an *overrun*: it is counted and its lag [s] (wall time past the moment) kept;
the run does not wait then, so it catches up as fast as it can compute instead of shifting every
later moment. The run starts pacing after its first step,
where compiled kernels are compiled (``cosim.runs.runner``), so that compilation is no overrun.

``statistics()`` is what summary.json records as ``real_time``: the factor, the steps paced, the
overruns, the worst lag [s] and the simulated time [s] of the step that had it, and the wall time
slept [s].
"""

from __future__ import annotations

import time
from typing import Any, Callable


class Pacer:
    """Waits after each communication step until wall-clock time has caught up with simulated time
    divided by ``factor``; counts the steps that come late (see the module docstring)."""

    def __init__(
        self,
        factor: float,
        t_start: float,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ):
        self.factor, self.t_start = factor, t_start
        self.clock, self.sleep = clock, sleep
        self.wall_start = clock()
        self.steps = self.overruns = 0
        self.worst_lag = 0.0
        self.worst_at: float | None = None
        self.slept = 0.0

    def __call__(self, t: float) -> None:
        """The communication point at simulated time ``t`` [s] is done: wait for its moment."""
        self.steps += 1
        due = self.wall_start + (t - self.t_start) / self.factor
        wait = due - self.clock()
        if wait > 0:
            self.sleep(wait)
            self.slept += wait
            return
        self.overruns += 1
        if self.worst_at is None or -wait > self.worst_lag:
            self.worst_lag, self.worst_at = -wait, t

    def statistics(self) -> dict[str, Any]:
        """The summary's ``real_time`` entry (see the module docstring)."""
        return {
            "factor": self.factor,
            "steps": self.steps,
            "overruns": self.overruns,
            "worst_lag_s": self.worst_lag,
            "worst_lag_at_s": self.worst_at,
            "slept_s": self.slept,
        }
