"""The summary figures of a path-following run (thesis chapter 6), for summary.json and metrics.md."""

from __future__ import annotations

import numpy as np

LAST_WINDOW = 50.0
"""[s] the window at the end of a run over which the oscillation metrics are taken."""


def metrics(result) -> dict[str, float]:
    """The end-effector cross-track errors y, z [m] at the end, the peak-to-peak of y and the mean
    of z over the last ``LAST_WINDOW`` s, and the efforts [N s], [N m s]; from ``plant.p_e``,
    ``effort.thrust_effort`` and ``effort.joint_effort``."""
    t, p_e_I = result.t, result["plant.p_e"]
    last = t >= t[-1] - LAST_WINDOW
    return {
        "y_final": float(p_e_I[-1, 1]),
        "z_final": float(p_e_I[-1, 2]),
        "y_peak_to_peak_last_50s": float(np.ptp(p_e_I[last, 1])),
        "z_mean_last_50s": float(np.mean(p_e_I[last, 2])),
        "thrust_effort": float(result["effort.thrust_effort"][-1, 0]),
        "joint_effort": float(result["effort.joint_effort"][-1, 0]),
    }
