"""What the 3D pictures of a run draw, without matplotlib: the links as segments (4.1)-(4.3), the
signals they come from, and the points of a path over the stretch a run covers. Shared by the
animation, the path figure and the path-following diagram's ``scene`` (``cosim view``), which a
sweep's workers import without drawing anything.
"""

from __future__ import annotations

import numpy as np

from components.paths import Helix, Waypoints
from components.usm.kinematics import link_poses
from components.usm.params import UsmParams

BODY_SIGNALS = ("plant.p", "plant.q", "plant.theta")
"""The recorded signals the body's links are drawn from: base position, base quaternion, joint angles."""
TRAIL_SIGNAL = "plant.p_e"
"""The recorded end-effector position [m], drawn as the trail of its past."""


def link_segments(P: UsmParams, p_1_I, q, theta) -> np.ndarray:
    """(n, 2, 3) start p_i_I and end p_i_I + l_i R_I_i e1 [m] of every link, from the base position
    p_1_I [m], the base quaternion q and the joint angles theta [rad] (4.1)-(4.3)."""
    R_I, p_I = link_poses(P, p_1_I, q, theta)
    ends = p_I + np.asarray(P.link_lengths)[:, None] * R_I[:, :, 0]
    return np.stack([p_I, ends], axis=1)


def path_points(path, p_e_I: np.ndarray) -> np.ndarray:
    """(n, 3) points [m] of ``path`` from its start (a helix: the closest point of the first
    finite end-effector position) to a little beyond the last one (10 % of the run's length)."""
    finite = p_e_I[np.all(np.isfinite(p_e_I), axis=1)]
    if len(finite) == 0:
        finite = np.zeros((1, 3))
    run_length = float(np.sum(np.linalg.norm(np.diff(finite, axis=0), axis=1)))
    if isinstance(path, Helix):
        s_from, s_to = path.closest(finite[0]), path.closest(finite[-1])
        return path.sample(s_from, s_to + 0.1 * run_length + 1.0)
    if isinstance(path, Waypoints):
        # how far along the prolonged last segment the run ends
        beyond = path.frames[-1][:, 0] @ (finite[-1] - path.points[-1])
        end = path.starts_s[-1] + path.lengths[-1]
        return path.sample(end + max(beyond, 0.0) + 0.1 * run_length)
    return path.sample(min(0.0, finite[:, 0].min()), finite[:, 0].max() + 0.1 * run_length)
