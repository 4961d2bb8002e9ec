"""The fixed-point solver for algebraic loops (cycles of direct feedthrough).

Without a solver an algebraic loop is an error (``cosim.AlgebraicLoopError`` names its ports). With
``Simulation(..., loop_solver=LoopSolver(...))`` each loop is solved at every communication point by
a relaxed fixed-point iteration over the outputs ``y`` of its blocks: every sweep evaluates the loop's
blocks in name order, each seeing the newest values (Gauss-Seidel), and replaces each output by
``y_old + relaxation * (y_new - y_old)``. The sweep starts from the values of the previous
communication point (at t0: zeros). It has converged when, for every loop
output, ``max|y_new - y_old| <= tol * (1 + max|y_new|)``; after ``max_iter`` sweeps without
convergence the run stops with ``cosim.SimulationError`` naming the loop and the time.

The iteration converges when the loop gain is a contraction (|gain| < 1, or a ``relaxation`` < 1
that makes it one); it is deterministic, so results stay bit-identical from run to run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.errors import CosimError


@dataclass(frozen=True)
class LoopSolver:
    """Fixed-point iteration settings: ``tol`` (relative to 1 + |y|), ``max_iter`` sweeps,
    ``relaxation`` in (0, 1] (1: plain substitution)."""

    tol: float = 1e-10
    max_iter: int = 100
    relaxation: float = 1.0

    def __post_init__(self):
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise CosimError(f"LoopSolver tol must be a positive number, got {self.tol!r}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise CosimError(f"LoopSolver max_iter must be a positive integer, got {self.max_iter!r}")
        if not 0 < self.relaxation <= 1:
            raise CosimError(f"LoopSolver relaxation must be in (0, 1], got {self.relaxation!r}")

    def converged(self, y_old: np.ndarray, y_new: np.ndarray) -> bool:
        """True when ``y_new`` differs from ``y_old`` by at most ``tol * (1 + max|y_new|)``."""
        return bool(np.max(np.abs(y_new - y_old)) <= self.tol * (1.0 + np.max(np.abs(y_new))))

    def relax(self, y_old: np.ndarray, y_new: np.ndarray) -> np.ndarray:
        """The relaxed update ``y_old + relaxation * (y_new - y_old)``."""
        return y_new if self.relaxation == 1.0 else y_old + self.relaxation * (y_new - y_old)
