"""Helpers for users who test their own diagrams: compare results, pin golden traces.

``assert_results_equal(a, b)`` fails with the first signal, sample index and time at which two
results differ. ``check_golden(result, path)`` compares a result with a stored trace, or writes
the trace when asked to (``update=True`` or the environment variable ``COSIM_UPDATE_GOLDEN=1``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from cosim.result import Result


def first_difference(a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0,
                     signals: Iterable[str] | None = None) -> str | None:
    """A sentence naming the first place where ``a`` and ``b`` differ, or None when they agree.

    Values agree when ``|a - b| <= atol + rtol |b|`` (NaN equals NaN); exact equality by default.
    """
    if a.t.shape != b.t.shape:
        return f"time axes differ in length: {a.t.size} samples against {b.t.size}"
    bad_t = np.flatnonzero(~_close(a.t, b.t, rtol, atol))
    if bad_t.size:
        i = bad_t[0]
        return f"time axes differ at index {i}: t = {a.t[i]!r} against {b.t[i]!r}"
    names = list(signals) if signals is not None else a.signals
    missing = [n for n in names if n not in b] + ([n for n in b.signals if n not in a] if signals is None else [])
    if missing:
        return f"signals present in only one result: {', '.join(missing)}"
    for name in names:
        x, y = a[name], b[name]
        if x.shape != y.shape:
            return f"signal '{name}' has shape {x.shape} against {y.shape}"
        bad = np.argwhere(~_close(x, y, rtol, atol))
        if bad.size:
            i, j = bad[0]
            label = name if x.shape[1] == 1 else f"{name}[{j}]"
            return (f"signal '{label}' differs first at index {i} (t = {a.t[i]:.9g} s): "
                    f"{x[i, j]!r} against {y[i, j]!r} (|diff| = {abs(x[i, j] - y[i, j]):.3g}, "
                    f"rtol = {rtol:g}, atol = {atol:g}); {len(np.unique(bad[:, 0]))} of {x.shape[0]} samples differ")
    return None


def _close(x: np.ndarray, y: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    both_nan = np.isnan(x) & np.isnan(y)
    with np.errstate(invalid="ignore"):
        return both_nan | (np.abs(x - y) <= atol + rtol * np.abs(y))


def assert_results_equal(a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0,
                         signals: Iterable[str] | None = None) -> None:
    """Raise AssertionError naming the first signal, index and time where ``a`` and ``b`` differ."""
    message = first_difference(a, b, rtol=rtol, atol=atol, signals=signals)
    if message:
        raise AssertionError(message)


def check_golden(result: Result, path: str | Path, *, rtol: float = 1e-9, atol: float = 1e-12,
                 signals: Iterable[str] | None = None, update: bool | None = None) -> None:
    """Compare ``result`` with the golden trace at ``path`` (NPZ), or (re)write it when updating.

    Updating happens when ``update`` is True, or when it is None and ``COSIM_UPDATE_GOLDEN=1``.
    A missing golden file fails with a message saying how to create it.
    """
    path = Path(path)
    if update is None:
        update = os.environ.get("COSIM_UPDATE_GOLDEN") == "1"
    chosen = list(signals) if signals is not None else result.signals
    if update:
        Result(result.t, {n: result[n] for n in chosen}, result.meta).save(path)
        return
    if not path.exists():
        raise AssertionError(f"golden trace '{path}' does not exist; run once with COSIM_UPDATE_GOLDEN=1 "
                             "(or check_golden(..., update=True)) to write it")
    golden = Result.load(path)
    message = first_difference(result, golden, rtol=rtol, atol=atol, signals=golden.signals)
    if message:
        raise AssertionError(f"drifted from golden trace '{path}': {message}")
