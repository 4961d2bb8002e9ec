"""Inertia-matrix parameters of the chapter 3 blocks: parsing and the checks of Assumption 1."""

from __future__ import annotations

import numpy as np


def inertia_matrix(J, *, what: str) -> np.ndarray:
    """``J`` [kg m^2] as a symmetric positive-definite 3x3 matrix.

    Accepts 3 values (a diagonal), 9 values (row-major) or a 3x3 array; ``what`` names the
    parameter in errors.
    """
    arr = np.asarray(J, dtype=float)
    if arr.size == 3:
        arr = np.diag(arr.reshape(3))
    elif arr.size == 9:
        arr = arr.reshape(3, 3)
    else:
        raise ValueError(f"{what}: expected 3 (diagonal) or 9 (row-major) values, got {arr.size}")
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * np.abs(arr).max()):
        raise ValueError(f"{what}: the inertia matrix must be finite and symmetric, got {arr.tolist()}")
    if not _leading_minors_positive(arr):
        raise ValueError(f"{what}: the inertia matrix must be positive definite, got {arr.tolist()}")
    return arr


def _leading_minors_positive(J: np.ndarray) -> bool:
    """Sylvester's criterion for a symmetric 3x3 ``J``: positive definite iff its three leading
    principal minors are positive (plain float arithmetic: no LAPACK, the same answer on every CPU)."""
    (a, b, c), (_, d, e), (_, _, f) = J.tolist()
    return a > 0.0 and a * d - b * b > 0.0 and a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d) > 0.0


def check_assumption_1(J: np.ndarray, *, what: str) -> None:
    """Raise unless ``J = [[J11, 0], [0, J22]]`` (Assumption 1: no coupling of the unactuated axis)."""
    if np.any(J[0, 1:] != 0.0) or np.any(J[1:, 0] != 0.0):
        raise ValueError(
            f"{what}: Assumption 1 needs J[0,1] = J[0,2] = 0 (block-diagonal inertia), "
            f"got J[0, 1:] = {J[0, 1:].tolist()}"
        )
