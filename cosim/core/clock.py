"""Time on the communication grid, decided in one place.

Communication points are ``t0 + k * step`` with an integer k, never accumulated sums. Two times are
treated as equal when they differ by less than ``TIME_TOLERANCE`` relative to their magnitude (at
least 1 s): this absorbs the rounding of ``k * step`` and nothing more.
"""

from __future__ import annotations

import numpy as np

from cosim.errors import CosimError

TIME_TOLERANCE = 1e-9


def _slack(*times: float) -> float:
    return TIME_TOLERANCE * max(1.0, *(abs(t) for t in times))


def time_reached(t: float, t_event: float) -> bool:
    """True when ``t`` is at or after ``t_event`` [s] on the grid."""
    return t >= t_event - _slack(t, t_event)


def rows_reached(times: np.ndarray, t: float) -> int:
    """How many of ``times`` [s] (a non-decreasing array) ``t`` [s] is at or after on the grid
    (``time_reached`` of each): the row a zero-order hold of the table is at is this minus 1.
    Two binary searches bound the count; only the times between them (within the grid's rounding
    of t) are compared one by one."""
    if not times.size:
        return 0
    surely = int(np.searchsorted(times, t + _slack(t), side="right"))  # a row's own slack is no less
    maybe = int(np.searchsorted(times, t + _slack(t, times[0], times[-1]), side="right"))
    near = times[surely:maybe]
    return surely + int(
        np.count_nonzero(t >= near - TIME_TOLERANCE * np.maximum(1.0, np.maximum(abs(t), np.abs(near))))
    )


def whole_steps(duration: float, step: float, what: str) -> int:
    """``duration / step`` as an integer; ``what`` names the duration in the error when it is not whole."""
    if not step > 0:
        raise CosimError(f"step must be positive, got {step!r}")
    ratio = round(duration / step)
    if ratio < 0 or abs(ratio * step - duration) > _slack(duration, step):
        raise CosimError(f"{what} = {duration!r} s is not a whole multiple of the step {step!r} s")
    return int(ratio)
