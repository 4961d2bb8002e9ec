"""The rotation of a quaternion input, for the controllers' compiled kernels.

``rotation_of_quaternion`` is what ``components.usm.kinematics.base_rotation`` does for Python callers
(normalise, then R(q) (4.11)), inside compiled code, so that a controller reads its ``q_e`` input in
the same kernel that does the rest of its arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from components.usm.so3 import quat_to_rot


@njit(cache=True)
def rotation_of_quaternion(q):
    """R = R(q / |q|) (4.11) of a quaternion q = [eta, eps] (4 values); ``ValueError`` naming q when it
    is not 4 finite values or has zero norm."""
    if q.size != 4:
        raise ValueError("q: a quaternion must have 4 values")
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not math.isfinite(norm):
        raise ValueError("q: the quaternion contains non-finite values")
    if norm < 1e-12:
        raise ValueError("q: the quaternion has zero norm")
    unit = np.empty(4)
    for a in range(4):
        unit[a] = q[a] / norm
    return quat_to_rot(unit)
