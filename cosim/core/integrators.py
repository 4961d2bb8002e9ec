"""Integrators that step a continuous block over one communication interval.

A continuous block's model is ``x_dot = f(t, x, u)`` with ``u`` held constant over the interval
(zero-order hold, as in FMI co-simulation). The integrator is a parameter of the block, never hidden:

* ``"rk4"`` -- classical fixed-step Runge-Kutta of order 4 with ``substeps`` equal substeps per
  interval. Deterministic, cheap, and the default: the error over a fixed horizon falls as h^4.
* ``"scipy:METHOD"`` -- ``scipy.integrate.solve_ivp`` with METHOD in RK45, RK23, DOP853, Radau,
  BDF, LSODA and the tolerances ``rtol``/``atol``, restarted at every communication point
  (the input is discontinuous there).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from cosim.errors import BlockError

Derivatives = Callable[[float, np.ndarray], np.ndarray]
Projection = Callable[[np.ndarray], np.ndarray]

SCIPY_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


class RK4:
    """Classical Runge-Kutta, order 4, ``substeps`` fixed substeps per interval."""

    def __init__(self, substeps: int = 1):
        if int(substeps) != substeps or substeps < 1:
            raise BlockError(f"rk4 substeps must be a positive integer, got {substeps!r}")
        self.substeps = int(substeps)

    def step(self, f: Derivatives, t: float, x: np.ndarray, h: float, project: Projection) -> np.ndarray:
        n = self.substeps
        dt = h / n
        for i in range(n):
            ti = t + i * dt
            k1 = f(ti, x)
            k2 = f(ti + 0.5 * dt, x + (0.5 * dt) * k1)
            k3 = f(ti + 0.5 * dt, x + (0.5 * dt) * k2)
            k4 = f(ti + dt, x + dt * k3)
            x = project(x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4))
        return x


class ScipyIntegrator:
    """Adaptive ``solve_ivp`` over each interval, restarted at every communication point."""

    def __init__(self, method: str, rtol: float, atol: float):
        if method not in SCIPY_METHODS:
            raise BlockError(f"unknown scipy method {method!r}; choose one of {', '.join(SCIPY_METHODS)}")
        self.method, self.rtol, self.atol = method, float(rtol), float(atol)
        from scipy.integrate import solve_ivp  # here: importing scipy.integrate costs 0.5 s per process

        self._solve_ivp = solve_ivp

    def step(self, f: Derivatives, t: float, x: np.ndarray, h: float, project: Projection) -> np.ndarray:
        sol = self._solve_ivp(f, (t, t + h), x, method=self.method, rtol=self.rtol, atol=self.atol)
        if not sol.success:
            raise BlockError(f"solve_ivp({self.method}) failed on [{t}, {t + h}]: {sol.message}")
        return project(sol.y[:, -1].copy())


def make_integrator(name: str, *, substeps: int = 1, rtol: float = 1e-8, atol: float = 1e-10):
    """The integrator called ``name`` ("rk4" or "scipy:METHOD")."""
    if name == "rk4":
        return RK4(substeps)
    if name.startswith("scipy:"):
        return ScipyIntegrator(name.split(":", 1)[1], rtol, atol)
    raise BlockError(
        f"unknown integrator {name!r}; use 'rk4' or 'scipy:METHOD' with METHOD one of {', '.join(SCIPY_METHODS)}"
    )
