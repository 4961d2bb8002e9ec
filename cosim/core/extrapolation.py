"""Polynomial inputs over a communication step: the derivatives the master estimates, and the
Taylor polynomial a block evaluates with them.

With extrapolation of order p an input follows, over the step [t_k, t_k + h], the polynomial of
degree p through its values at the last p + 1 communication points t_k, t_k - h, ..., t_k - p h,
written about t_k as

    u(t_k + s) = u_k + s u'_k + s^2/2 u''_k        (s in [0, h] [s])

with the backward-difference derivatives of ``DIFFERENCES``; an input whose newest value is
already at t_k + h (Gauss-Seidel, or the first step, see ``cosim.master.extrapolation``) follows the
polynomial through that value and those before it (interpolation). FMI 2.0 hands the same numbers
to an FMU with ``fmi2SetRealInputDerivatives``. Order 0 is the zero-order hold.
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

from cosim.core.block import Signals

ORDERS = (0, 1, 2)
"""The extrapolation orders a run may ask for."""

DIFFERENCES: dict[tuple[int, bool], tuple[tuple[float, ...], ...]] = {
    (1, False): ((1.0, -1.0),),
    (2, False): ((1.5, -2.0, 0.5), (1.0, -2.0, 1.0)),
    (1, True): ((1.0, -1.0),),
    (2, True): ((0.5, 0.0, -0.5), (1.0, -2.0, 1.0)),
}
"""(order p, ahead) -> per derivative m = 1..p, the weights w of the p + 1 newest values, newest
first: d^m u/dt^m = sum_j w_j u_j / h^m (exact for polynomials of degree p), at the newest point
(backward differences), or, ``ahead``, at the second newest (the newest is one step ahead of it)."""


def polynomial_derivatives(
    history: Sequence[np.ndarray], order: int, h: float, ahead: bool = False
) -> tuple[np.ndarray, ...]:
    """The ``order`` derivatives [unit/s, unit/s^2] of the polynomial through the values of
    ``history`` (newest first, equally spaced ``h`` [s] apart), at the newest point or, ``ahead``,
    at the one before it. With fewer than ``order + 1`` points, the polynomial through those there
    are; the derivatives beyond its degree are zero."""
    history = list(history)
    usable = min(order, len(history) - 1)
    zero = np.zeros_like(history[0])
    if usable == 0:
        return (zero,) * order
    derivatives = []
    for m, weights in enumerate(DIFFERENCES[usable, ahead], start=1):
        total = weights[0] * history[0]
        for w, u in zip(weights[1:], history[1:]):
            total = total + w * u
        derivatives.append(total / h**m)
    return tuple(derivatives) + (zero,) * (order - usable)


def taylor_inputs(
    u: Signals, derivatives: Mapping[str, tuple[np.ndarray, ...]], t: float
) -> Callable[[float], Signals]:
    """``ti -> u(ti)``: the inputs ``u`` (at ``t`` [s]) with each port of ``derivatives`` moved along
    its Taylor polynomial about ``t``; the other ports held."""

    def at(ti: float) -> Signals:
        s = ti - t
        moved = dict(u)
        for port, ders in derivatives.items():
            value, factor = u[port], 1.0
            for m, d in enumerate(ders, start=1):
                factor = factor * s / m
                value = value + factor * d
            moved[port] = value
        return moved

    return at
