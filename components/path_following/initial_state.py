"""Initial states of the path-following scenarios."""

from __future__ import annotations

import numpy as np

from components.usm.so3 import axis_rotation, rot_to_quat


def heading_quaternion(heading_deg: float) -> np.ndarray:
    """The base quaternion of a level robot turned by ``heading_deg`` [deg] about the inertial z-axis."""
    return rot_to_quat(axis_rotation(2, np.deg2rad(heading_deg)))
