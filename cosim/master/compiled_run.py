"""The run loop in compiled code: a fixed-step run whose every block is a member of the compiled group.

When the compiled group (``cosim.master.compiled_group``) holds the whole run -- every point's
advance is one ``Segment``, no block is stepped or checked outside the group, every recorded
output is a member's float64 output -- then ``Simulation.run`` hands stretches of points to
``cosim.master.group_call.run_points``: one compiled call advances over up to ``CHUNK`` points,
running each point's program at the same times (t0 + k step) and writing the recorded outputs
straight into the recorder's buffers. So a run pays the interpreter once per stretch, not per point.

Between two calls Python reports progress (stretches end where ``progress`` is due) and looks at
``request_stop``. A point whose program fails (a NaN or Inf, a member's error status or stop
request) ends its stretch before it is recorded; the master then finishes that point in Python
(``FastPath.finish_failed``), as its own loop would have. Results are bit for bit those of the
loop point by point (tests/test_master_compiled_run.py).

Runs with real-time pacing (``pace``), coupling iteration, adaptive steps, or blocks outside the
group take the loop point by point.
"""

from __future__ import annotations

import numpy as np

from cosim.master.compiled_group import FastPath, Segment
from cosim.master.group_call import POINTS_TYPES, run_points
from cosim.master.result import Recorder

CHUNK = 1024
"""Points per compiled call at most: ``request_stop`` from another thread (or a signal handler,
which runs between two calls) waits no longer than that."""

MAX_PATTERN = 4096
"""The most phases (``FastPath.pattern``, the schedule's period in points) the run's programs are
made for; beyond it (rates with a huge least common multiple) the loop goes point by point."""


class CompiledRun:
    """The programs of every phase of a run's schedule, end to end, and the recorded columns
    (``compiled_run`` makes it)."""

    def __init__(self, fast: FastPath, recorder: Recorder, programs: list[np.ndarray], columns: list):
        self.fast, self.recorder = fast, recorder
        self.programs = np.ascontiguousarray(np.concatenate(programs), dtype=np.int64)
        self.starts = np.cumsum([0, *(len(p) for p in programs)], dtype=np.int64)
        """Phase p's program is rows starts[p] to starts[p + 1] - 1 of ``programs``."""
        outputs = fast.group.outputs
        self.spans = np.array(
            [(outputs[name].ctypes.data, outputs[name].size, cols.start) for name, cols in columns], np.int64
        ).reshape(-1, 3)
        """Per recorded output: (the address of its member's buffer, its size, its first column)."""
        self.entry = run_points.compile(POINTS_TYPES)
        """``run_points``' machine code for these argument types (no type dispatch per call)."""

    def run(self, k: int, k_stop: int, t0: float, step: float, every: int) -> tuple[int, int]:
        """Advance from point ``k`` towards ``k_stop`` (grid t0 + k step [s]), recording the points
        that ``every`` divides; returns (points completed, the failed row of the next point's
        program or -1), with the group's count of advances and its step brought up to date."""
        group = self.fast.group
        times, samples = self.recorder.reserve((k_stop - k) // every + 1)
        done, row, recorded = self.entry(
            self.programs,
            self.starts,
            group.table,
            group.periods,
            t0,
            step,
            k,
            k_stop,
            every,
            self.spans,
            times,
            samples,
            group.status,
        )
        self.recorder.commit(recorded)
        group.point += done
        if done:
            group.t, group.h = t0 + (k + done - 1) * step, step
        return done, row


def compiled_run(fast: FastPath | None, recorder: Recorder) -> CompiledRun | None:
    """The compiled run loop of the run of ``fast``'s master recording into ``recorder``, or None
    when the run cannot have one (module docstring)."""
    if fast is None or fast.master.steps_due.entries or fast.checks_outside or fast.pattern > MAX_PATTERN:
        return None
    phases = [fast.due(p)[0] for p in range(fast.pattern)]
    if any(len(calls) != 1 or not isinstance(calls[0], Segment) for calls in phases):
        return None
    columns = recorder.float_columns()
    if columns is None or any(name not in fast.group.outputs for name, _ in columns):
        return None
    return CompiledRun(fast, recorder, [calls[0].program for calls in phases], columns)
