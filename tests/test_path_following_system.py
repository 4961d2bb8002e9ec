"""System tests of diagrams/path_following.py: the qualitative findings docs/results.md claims, the
rate convergence check behind the default sampling, determinism, and sweep = serial.

Horizons are shorter than the thesis's 200 s where the finding shows early (said in each test);
the 200 s runs are the default scenario (shared by the rate check and the joints-only finding, and
with tests/test_thruster_energy_system.py through conftest.py's ``path_following_run``) and the
doubled-inertia pair of the allocation finding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.runs.diagram_file import load_diagram_file
from cosim.master.result import Result
from cosim.runs.runner import run_file
from cosim.runs.executors import SerialExecutor
from cosim.runs.sweep import sweep_file

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run(path_following_run):
    """run(scenario, t_end, step=None, **overrides) -> Result: the session's shared run (conftest.py)."""
    return lambda *args, **overrides: path_following_run(*args, **overrides)[0]


def window(result: Result, signal: str, start: float, end: float = np.inf) -> np.ndarray:
    keep = (result.t >= start) & (result.t <= end)
    return result[signal][keep]


# ----- sampling -------------------------------------------------------------------------------------
def test_halving_every_step_changes_the_cross_track_errors_at_200_s_by_less_than_0_1_mm(run):
    """Plant and joint servo 1 ms -> 0.5 ms, direction 2 -> 1 ms, guidance and thrusters 10 -> 5 ms:
    measured 8 um (y) and 31 um (z), docs/results.md; the bound is the 0.1 mm the README states."""
    coarse = run("6.2-linear", 200.0)
    fine = run("6.2-linear", 200.0, 0.0005, direction_period=0.001, control_period=0.005)
    difference = np.abs(coarse["plant.p_e"][-1, 1:] - fine["plant.p_e"][-1, 1:])
    assert np.all(difference < 1e-4), difference
    assert np.all(difference > 0.0)  # the two runs are different computations


def test_direction_control_at_2_ms_is_smooth_where_10_ms_flips_its_sign_every_sample():
    """Why direction control runs at 2 ms: sampled at 10 ms, its k_D term on omega_e, through the
    1 kHz joint servo, has a loop gain above 1 for the uniform shape (sum g(k)^2 = 4) and the
    joint references alternate between the two saturation limits. 3 s show it."""
    module = load_diagram_file(DIAGRAM)
    jumps = {}
    for period in (0.002, 0.01):
        diagram = module.build(**module.load_scenario("6.2-uniform"), direction_period=period)
        result = Simulation(diagram, 0.001, record=["direction.theta_ref"], record_interval=period).run(3.0)
        jumps[period] = np.abs(np.diff(result["direction.theta_ref"][-50:, 1])).max()
    assert jumps[0.002] < 0.01
    assert jumps[0.01] > 1.0


# ----- findings (docs/results.md) -------------------------------------------------------------------
def test_joints_only_the_horizontal_error_stays_near_the_path_while_depth_converges_slowly(run):
    """6.2 linear, 200 s: y from 10 m to within 0.5 m after 100 s; z from -5 m creeping up, still
    short of the path at 200 s (SPEC 7: about a metre short)."""
    result = run("6.2-linear", 200.0)
    y, z = result["plant.p_e"][:, 1], result["plant.p_e"][:, 2]
    assert np.abs(window(result, "plant.p_e", 100.0)[:, 1]).max() < 0.5
    assert -5.0 < z[-1] < -0.3
    z_by_50_s = z[np.searchsorted(result.t, [50.0, 100.0, 150.0, 200.0])]
    assert np.all(np.diff(z_by_50_s) > 0.0)  # still rising in every 50 s
    assert y[0] > 9.0


def test_allocation_over_the_longitudinal_thrusters_shrinks_the_horizontal_oscillation(run):
    """With the doubled rigid-body inertia that brings the thesis's oscillation back (SPEC 7), the
    peak-to-peak of y over the last 50 s of 200 s: joints only vs allocation combination 3 over the
    two longitudinal thrusters (same uniform shape). Combination 1 over them diverges in our model:
    see docs/results.md."""
    joints_only = window(run("6.2-uniform", 200.0, rigid_inertia_scale=2.0), "plant.p_e", 150.0)[:, 1]
    allocation = window(run("6.5-comb-3-longitudinal", 200.0, rigid_inertia_scale=2.0), "plant.p_e", 150.0)[:, 1]
    assert np.ptp(allocation) < 0.5 * np.ptp(joints_only)


def test_from_the_opposite_heading_the_robot_pitches_down_and_turns_back_to_the_path(run):
    """6.3b: on the path heading -x. The surge PI's thrust tips the nose down (7.6.2), which breaks the
    unstable equilibrium phi = pi; within 100 s the end-effector heads along +x again."""
    result = run("6.3b-opposite", 100.0)
    phi = result["direction.phi"][:, 0]
    assert phi[0] > 3.1
    assert window(result, "direction.phi", 90.0).max() < 0.5
    assert window(result, "plant.p_e", 0.0, 20.0)[:, 2].min() < -0.2  # pitching down first
    assert result["plant.p_e"][-1, 0] > result.at("plant.p_e", 50.0)[0]  # moving along +x at the end


def test_without_hydrostatic_compensation_the_y_joints_stay_short_of_their_references(run):
    """6.4 modes 2 (no compensation) and 1 (with): over the first 60 s, where the y-joint
    references are at least 0.02 rad, the angle reached per unit reference is below 1 without
    compensation and above 1 (overshoot) with it (thesis 6.4, SPEC 7)."""
    ratios = {}
    for mode in (1, 2):
        result = run(f"6.4-mode-{mode}", 60.0)
        theta_y, ref_y = result["plant.theta"][:, 1::2], result["direction.theta_ref"][:, 1::2]
        active = np.abs(ref_y) > 0.02
        ratios[mode] = np.median(theta_y[active] / ref_y[active])
    assert ratios[2] < 1.0 < ratios[1], ratios


# ----- determinism and sweeps --------------------------------------------------------------------------
def test_a_full_run_is_bit_for_bit_repeatable(tmp_path):
    """Two runs of the default scenario through run_file (results, metrics) give the same bits."""
    runs = [run_file(DIAGRAM, t_end=10.0, out=tmp_path / name) for name in ("a", "b")]
    (first, summary_a), (second, summary_b) = runs
    for signal in first.signals:
        np.testing.assert_array_equal(first[signal], second[signal], err_msg=signal)
    for key in ("y_final", "z_final", "thrust_effort", "joint_effort", "y_peak_to_peak_last_50s"):
        assert summary_a[key] == summary_b[key]
    reloaded = Result.load(tmp_path / "a" / "result.npz")
    np.testing.assert_array_equal(reloaded["plant.p_e"], first["plant.p_e"])


def test_sweep_in_two_processes_equals_serial_runs(tmp_path):
    names = ["6.4-mode-3", "6.5-comb-2"]
    parallel = sweep_file(DIAGRAM, names, out=tmp_path / "parallel", jobs=2, t_end=3.0)
    serial = sweep_file(DIAGRAM, names, out=tmp_path / "serial", executor=SerialExecutor(), t_end=3.0)
    for name in names:
        a, b = (Result.load(tmp_path / kind / name / "result.npz") for kind in ("parallel", "serial"))
        for signal in a.signals:
            np.testing.assert_array_equal(a[signal], b[signal], err_msg=f"{name} {signal}")
        assert parallel[name]["thrust_effort"] == serial[name]["thrust_effort"]
    table = (tmp_path / "parallel" / "metrics.md").read_text()
    assert all(name in table for name in names) and "y_peak_to_peak_last_50s" in table
