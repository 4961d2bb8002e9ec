"""Closed-loop checks of the ocean current on diagrams/path_following.py: integral LOS removes the cross-track
error a constant cross current causes, and the depth gain option brings scenario 6.2 linear within
5 cm of the path in depth at 200 s without making the horizontal worse (docs/results.md, "Ocean
current and depth").
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from cosim.master.result import Result
from cosim.runs.runner import run_file

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
pytestmark = pytest.mark.slow


@functools.lru_cache(maxsize=None)
def run(scenario: str, t_end: float) -> Result:
    result, _ = run_file(DIAGRAM, scenario=scenario, overrides={}, t_end=t_end)
    return result


def after(result: Result, signal: str, start: float) -> np.ndarray:
    return result[signal][result.t >= start]


def monotone(values: np.ndarray) -> bool:
    """No reversal of direction (sampled at the record interval): no oscillation."""
    steps = np.diff(values)
    return bool(np.all(steps <= 0.0) or np.all(steps >= 0.0))


CURRENT_HORIZON = 400.0
"""[s] the compensated run: about four time constants (90 s measured) of the integral loop."""
PERIOD = 44.0
"""[s] the period of the slow horizontal oscillation the cross current excites (docs/results.md)."""


def period_mean(result: Result, start: float) -> float:
    """The mean cross-track error y [m] over one oscillation period from ``start``."""
    keep = (result.t >= start) & (result.t <= start + PERIOD)
    return float(np.mean(result["plant.p_e"][keep, 1]))


def test_integral_los_drives_the_cross_track_errors_to_zero_under_a_constant_current():
    """The current pushes the robot off; with ILOS the mean error decays geometrically towards zero
    (ratio per 100 s well below 1, twice in a row) instead of settling at the proportional law's
    offset of about Delta V / sqrt(U^2 - V^2) = 4.7 m; the depth stays on the path."""
    result = run("variant-current-cross-0.15-ilos", CURRENT_HORIZON)
    e = result["plant.p_e"]
    assert np.abs(e[:, 1]).max() > 2.0  # the current did push the robot off the path
    means = [period_mean(result, t) for t in (CURRENT_HORIZON - 244.0, CURRENT_HORIZON - 144.0, CURRENT_HORIZON - 44.0)]
    assert 0.0 < means[2] < 0.45 * means[1] and means[1] < 0.45 * means[0]
    assert means[2] < 0.25
    assert np.abs(e[:, 2]).max() < 0.01
    # the integral holds the pointing offset the current needs: into the current (+y), asin(V / u_d) = 17 deg
    crab = np.degrees(np.arcsin(-result["guidance.x_ref_I"][-1, 1]))
    assert 10.0 < crab < 25.0


def test_the_depth_gain_option_ends_6_2_linear_within_5_cm_in_depth_without_a_worse_horizontal():
    result = run("variant-6.2-linear-depth-gain", 200.0)
    p_e_I = result["plant.p_e"]
    assert abs(p_e_I[-1, 2]) < 0.05
    assert abs(p_e_I[-1, 1]) <= 0.03
    last = after(result, "plant.p_e", 100.0)
    assert monotone(last[:, 1]) and monotone(last[:, 2])  # no new oscillation in y or z
