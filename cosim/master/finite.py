"""Whether the real outputs computed at a communication point hold a NaN or an Inf.

The master asks at every step, over the outputs of the blocks evaluated at that point (a dozen or
more small arrays), so the check is built for the call, not the arithmetic: a few elements per
array, but a Python-to-C transition per array costs more than the elements. One compiled call
takes up to ``CHUNK`` arrays as a tuple of 4, 8 or 16 (padded with empty arrays: three signatures
for every diagram, compiled once) and stops at the first non-finite element; arrays that do not
fit (not float64, not contiguous) are checked with numpy instead. The check before copied the
arrays side by side into one buffer and took its dot product with itself: 30-50 % more per array.
"""

from __future__ import annotations

import operator

import numpy as np
from numba import njit

TUPLE_SIZES = (4, 8, 16)
"""The tuple sizes the compiled call takes: the fewest padded arrays with a few signatures (each
array costs about as much as the call)."""
CHUNK = TUPLE_SIZES[-1]
"""Arrays per compiled call at most; more outputs take more calls."""

_EMPTY = np.empty(0)


@njit([f"boolean(UniTuple(float64[::1], {size}))" for size in TUPLE_SIZES], cache=True)
def _chunk_is_finite(arrays):
    """True unless an element of one of the arrays is NaN or +-Inf."""
    for a in arrays:
        for i in range(a.size):
            if not np.isfinite(a[i]):
                return False
    return True


class FiniteCheck:
    """Whether the real outputs ``names`` hold no NaN or Inf in ``values`` (name -> latest float64
    array) at the time of the call: the arrays are read at each call (the master replaces them at
    every step, never writes into them)."""

    __slots__ = ("names", "_values", "_chunks", "_compiled")

    def __init__(self, names: list[str], values: dict[str, np.ndarray]):
        self.names, self._values = names, values
        self._chunks = [_chunk_reader(names[i : i + CHUNK]) for i in range(0, len(names), CHUNK)]
        """Per group of at most ``CHUNK`` names: a function of the values giving the (padded) tuple
        of arrays that one compiled call checks."""
        self._compiled = True
        """False once an array did not fit the compiled signature: numpy from then on."""

    def __call__(self) -> bool:
        values = self._values
        if self._compiled:
            try:
                for read in self._chunks:
                    if not _chunk_is_finite(read(values)):
                        return False
                return True
            except TypeError:  # an array of another dtype or layout: no matching signature
                self._compiled = False
        return all(np.isfinite(values[n]).all() for n in self.names)


def _chunk_reader(names: list[str]):
    """``values -> (values[n] for n in names) + padding``: a tuple of one of the ``TUPLE_SIZES``."""
    padding = (_EMPTY,) * (next(size for size in TUPLE_SIZES if size >= len(names)) - len(names))
    if len(names) == 1:
        name = names[0]
        return lambda values: (values[name], *padding)
    take = operator.itemgetter(*names)
    return lambda values: take(values) + padding
