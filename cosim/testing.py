"""Helpers for users who test their own blocks and diagrams: compare results, pin golden traces,
drive one block alone.

``assert_results_equal(a, b)`` fails with the first signal, sample index and time at which two
results differ. ``check_golden(result, path)`` compares a result with a stored trace, or writes
the trace when asked to (``update=True`` or the environment variable ``COSIM_UPDATE_GOLDEN=1``).
``drive_block(block, inputs, n_steps, step)`` steps one block as a master would, with no diagram;
``assert_traces_equal(a, b)`` compares two such traces bit for bit.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

from cosim.result import Result


def first_difference(
    a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0, signals: Iterable[str] | None = None
) -> str | None:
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
    missing = [n for n in names if n not in a or n not in b] + (
        [n for n in b.signals if n not in a] if signals is None else []
    )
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
            return (
                f"signal '{label}' differs first at index {i} (t = {a.t[i]:.9g} s): "
                f"{x[i, j]!r} against {y[i, j]!r} (|diff| = {abs(x[i, j] - y[i, j]):.3g}, "
                f"rtol = {rtol:g}, atol = {atol:g}); {len(np.unique(bad[:, 0]))} of {x.shape[0]} samples differ"
            )
    return None


def _close(x: np.ndarray, y: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    if x.dtype.kind in "biu" and y.dtype.kind in "biu":
        return x == y  # integers and booleans agree exactly or not at all
    x, y = x.astype(float, copy=False), y.astype(float, copy=False)
    both_nan = np.isnan(x) & np.isnan(y)
    with np.errstate(invalid="ignore"):
        return both_nan | (np.abs(x - y) <= atol + rtol * np.abs(y))


def assert_results_equal(
    a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0, signals: Iterable[str] | None = None
) -> None:
    """Raise AssertionError naming the first signal, index and time where ``a`` and ``b`` differ."""
    message = first_difference(a, b, rtol=rtol, atol=atol, signals=signals)
    if message:
        raise AssertionError(message)


def check_golden(
    result: Result,
    path: str | Path,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-12,
    signals: Iterable[str] | None = None,
    update: bool | None = None,
) -> None:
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
        raise AssertionError(
            f"golden trace '{path}' does not exist; run once with COSIM_UPDATE_GOLDEN=1 "
            "(or check_golden(..., update=True)) to write it"
        )
    golden = Result.load(path)
    message = first_difference(result, golden, rtol=rtol, atol=atol, signals=golden.signals)
    if message:
        raise AssertionError(f"drifted from golden trace '{path}': {message}")


def drive_block(
    block,
    inputs: Callable[[float], Mapping[str, np.ndarray]],
    n_steps: int,
    step: float,
    *,
    t0: float = 0.0,
    initialize: bool = True,
) -> list[dict[str, np.ndarray]]:
    """The outputs of ``block`` at ``t0 + k step``, k = 0..n_steps, stepping it in between with
    ``inputs(t)`` held over each step, as a master does (``initialize(t0)`` first unless told not to)."""
    if initialize:
        block.initialize(t0)
    trace = []
    for k in range(n_steps + 1):
        t = t0 + k * step
        u = inputs(t)
        trace.append(block.compute_outputs(t, u))
        if k < n_steps:
            block.do_step(t, step, u)
    return trace


def assert_traces_equal(a: list[Mapping[str, np.ndarray]], b: list[Mapping[str, np.ndarray]]) -> None:
    """Raise AssertionError naming the first step and port where two ``drive_block`` traces differ."""
    if len(a) != len(b):
        raise AssertionError(f"traces have {len(a)} and {len(b)} steps")
    for k, (ya, yb) in enumerate(zip(a, b)):
        if ya.keys() != yb.keys():
            raise AssertionError(f"step {k}: ports {sorted(ya)} against {sorted(yb)}")
        for port in ya:
            if not np.array_equal(ya[port], yb[port]):
                raise AssertionError(f"{port} differs at step {k}: {ya[port]} against {yb[port]}")
