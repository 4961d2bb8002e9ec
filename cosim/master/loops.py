"""The solvers for algebraic loops (cycles of direct feedthrough): fixed point and Newton.

Without a solver an algebraic loop is an error (``cosim.AlgebraicLoopError`` names its ports). With
``Simulation(..., loop_solver=LoopSolver(...))`` each loop is solved at every communication point
over the outputs ``y`` of its blocks. A *sweep* evaluates the loop's blocks in name order, each
seeing the newest values (Gauss-Seidel): ``y -> G(y)``; the loop's solution is the fixed point
``G(y) = y``. The iteration starts from the values of the previous communication point (at t0:
zeros). It has converged when, for every loop output, ``max|G(y) - y| <= tol * (1 + max|G(y)|)``;
after ``max_iter`` iterations without convergence the run stops with ``cosim.SimulationError``
naming the loop and the time (and, for the fixed point, whether the iteration diverged).

* ``method="fixed-point"`` (default): ``y := y + relaxation * (G(y) - y)``. It converges when the
  loop gain is a contraction (|gain| < 1, or a ``relaxation`` < 1 that makes it one).
* ``method="newton"``: Newton's method on ``r(y) = G(y) - y`` over the loop's real outputs, the
  Jacobian by forward differences (one sweep per real loop output, the step
  ``sqrt(eps) * max(1, |y_j|)``), the linear system solved by LU (``scipy.linalg.solve``), the
  update scaled by ``relaxation``. It converges whatever the loop gain (except gain 1, where the
  loop has no solution: a singular Jacobian, named); integer and boolean loop outputs follow the
  sweeps. A linear loop converges in one iteration (plus the sweep that confirms it).

Both are deterministic, so results stay bit-identical from run to run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from cosim.errors import CosimError

METHODS = ("fixed-point", "newton")


@dataclass(frozen=True)
class LoopSolver:
    """Loop solver settings: ``tol`` (relative to 1 + |y|), ``max_iter`` iterations,
    ``relaxation`` in (0, 1] (1: plain substitution, full Newton steps), ``method`` one of
    ``METHODS``."""

    tol: float = 1e-10
    max_iter: int = 100
    relaxation: float = 1.0
    method: str = "fixed-point"

    def __post_init__(self):
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise CosimError(f"LoopSolver tol must be a positive number, got {self.tol!r}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise CosimError(f"LoopSolver max_iter must be a positive integer, got {self.max_iter!r}")
        if not 0 < self.relaxation <= 1:
            raise CosimError(f"LoopSolver relaxation must be in (0, 1], got {self.relaxation!r}")
        if self.method not in METHODS:
            raise CosimError(f"LoopSolver method must be one of {', '.join(METHODS)}, got {self.method!r}")

    def converged(self, y_old: np.ndarray, y_new: np.ndarray) -> bool:
        """True when ``y_new`` differs from ``y_old`` by at most ``tol * (1 + max|y_new|)``."""
        return bool(np.max(np.abs(y_new - y_old)) <= self.tol * (1.0 + np.max(np.abs(y_new))))

    def relax(self, y_old: np.ndarray, y_new: np.ndarray) -> np.ndarray:
        """The relaxed update ``y_old + relaxation * (y_new - y_old)``."""
        return y_new if self.relaxation == 1.0 else y_old + self.relaxation * (y_new - y_old)


class SingularLoopError(CosimError):
    """Newton's Jacobian of a loop is singular (e.g. a loop gain of exactly 1)."""


def newton(solver: LoopSolver, sweep: Callable[[np.ndarray], np.ndarray], y: np.ndarray) -> bool:
    """Newton's method for ``sweep(y) = y`` from ``y`` (see the module docstring); True when it
    converged, the last sweep then at the solution. Raises ``SingularLoopError``."""
    from scipy.linalg import LinAlgError, solve

    step = np.sqrt(np.finfo(float).eps)
    for _ in range(solver.max_iter):
        g = sweep(y)
        if solver.converged(y, g):
            return True
        jacobian = np.empty((y.size, y.size))
        for j in range(y.size):
            h = step * max(1.0, abs(y[j]))
            shifted = y.copy()
            shifted[j] += h
            jacobian[:, j] = (sweep(shifted) - g) / h
        jacobian -= np.eye(y.size)
        try:
            dy = solve(jacobian, y - g)
        except (LinAlgError, ValueError) as exc:
            raise SingularLoopError(f"the Jacobian of G(y) - y is singular ({exc})") from None
        y = y + solver.relaxation * dy
    return False
