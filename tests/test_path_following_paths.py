"""The path-following diagram on curved paths: scenario tables, the x-axis
unchanged, waypoint switching in closed loop to the sample, and closed-loop following of the
waypoint and helix scenarios (slow)."""

from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.master.result import Result
from cosim.runs.schema import SchemaError
from components.path_following import metrics
from components.paths import make_path
from components.reporting.animation import BodyView
from components.reporting.path_figure import write_path_figure
from components.reporting.scene_geometry import path_points

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
RECORD = ["plant.p_e", "plant.p", "plant.q", "plant.theta", "guidance.e_p", "guidance.s"]


@pytest.fixture(scope="module")
def module():
    from cosim.runs.diagram_file import load_diagram_file

    return load_diagram_file(DIAGRAM)


def run(module, scenario, t_end, record_interval=0.05, **overrides):
    params = {**module.STUDY.scenario(scenario).params, **overrides}
    simulation = Simulation(module.build(**params), 0.001, record=RECORD, record_interval=record_interval)
    try:
        return simulation.run(t_end), params
    finally:
        simulation.terminate()


def test_on_the_x_axis_the_path_frame_error_is_the_position(module):
    """The default path: guidance.e_p is plant.p_e bit for bit at every recorded sample, so the
    metrics read from it keep their values."""
    result, _ = run(module, "6.2-linear", 1.0, record_interval=0.01)
    np.testing.assert_array_equal(result["guidance.e_p"], result["plant.p_e"])
    np.testing.assert_array_equal(result["guidance.s"][:, 0], result["plant.p_e"][:, 0])
    n = len(result.t)
    signals = {"plant.p_e": result["plant.p_e"], "effort.thrust_effort": np.zeros((n, 1))}
    for name in ("effort.joint_effort", "effort.thrust_energy", "effort.joint_energy"):
        signals[name] = np.ones((n, 1))
    base = metrics(Result(result.t, signals))
    path_signals = {"guidance.e_p": result["guidance.e_p"], "guidance.s": result["guidance.s"]}
    new = metrics(Result(result.t, {**signals, **path_signals}))
    assert all(base[key] == new[key] for key in base) and "cross_track_max_last_50s" in new


def test_scenario_path_tables_are_checked_naming_the_key(module):
    scenarios = module.STUDY.scenarios
    good = {"description": "x", "path": {"type": "helix", "radius": 5.0, "pitch": 1.0, "centre": [0, 0, 0]}}
    assert scenarios.validate(good, "good.toml")[0]["path"]["radius"] == 5.0
    bad = {"description": "x", "path": {"type": "helix", "radius": 0.0, "pitch": 1.0, "centre": [0, 0]}}
    with pytest.raises(SchemaError) as info:
        scenarios.validate(bad, "bad.toml")
    text = str(info.value)
    assert "bad.toml" in text and "path.radius" in text and "path.centre" in text
    with pytest.raises(SchemaError, match="path must be a table"):
        scenarios.validate({"description": "x", "path": 3}, "bad.toml")
    with pytest.raises(SchemaError, match="path.type"):
        module.build(path={"type": "circle"})


def test_the_path_figure_is_drawn_for_a_path_and_not_for_the_x_axis(module, tmp_path):
    result, params = run(module, "variant-path-helix", 0.2)
    assert write_path_figure(result, tmp_path, params).is_file()
    assert write_path_figure(result, tmp_path / "line", {"path": None}) is None
    points = path_points(make_path(params["path"]), result["plant.p_e"])
    view = BodyView(result, path_points=points)
    (path_line,) = [line for line in view.ax.lines if line.get_label() == "path"]
    for k in (0, len(result.t) - 1):  # a fixed view (x relative to its fixed centre) that holds the path drawn
        view.draw(k)
        (x_low, x_high), (y_low, y_high) = view.ax.get_xlim(), view.ax.get_ylim()
        x_path = points[:, 0] - view.x_centre
        assert x_low <= x_path.min() and x_path.max() <= x_high
        assert y_low <= points[:, 1].min() and points[:, 1].max() <= y_high
        np.testing.assert_array_equal(np.array(path_line.get_data_3d()).T, points - [view.x_centre, 0.0, 0.0])


# ----- closed loop (slow) ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def waypoint_run(module):
    """variant-path-waypoints for 100 s recorded at the guidance period (10 ms): the first switch
    (the second, at 143 s, is in docs/results.md; the unit tests switch on every segment)."""
    return run(module, "variant-path-waypoints", 100.0, record_interval=0.01)


@pytest.mark.slow
def test_closed_loop_waypoint_switches_happen_at_the_first_sample_inside_the_circle(waypoint_run):
    result, params = waypoint_run
    path = make_path(params["path"])
    t, p_e, e_p = result.t, result["plant.p_e"], result["guidance.e_p"]
    frames = np.array([path.segment(k).R_I_p for k in range(path.n_segments)])
    # which segment's frame and start each recorded e_p belongs to
    segment = np.array(
        [np.argmin([np.abs(e - f.T @ (p - w)).max() for f, w in zip(frames, path.points)]) for p, e in zip(p_e, e_p)]
    )
    switches = np.flatnonzero(np.diff(segment)) + 1
    assert list(segment[switches]) == [1], "the first waypoint switched once"
    for k, index in zip(switches, (1,)):
        distance = np.linalg.norm(p_e[k] - path.points[index])
        before = np.linalg.norm(p_e[k - 1] - path.points[index])
        assert distance <= 3.0 < before, (t[k], distance, before)
    assert 60.0 < t[switches[0]] < 80.0


@pytest.mark.slow
def test_closed_loop_follows_the_waypoints(waypoint_run):
    """On the first segment (level, along x) within 1 cm; 15 s after the turn onto the descending
    segment 2 the horizontal (normal) error is below 1 m and the distance below 1.5 m (measured
    0.78 m and 1.15 m; the depth lag then grows: docs/results.md)."""
    result, _ = waypoint_run
    t, e_p = result.t, result["guidance.e_p"]
    first = (t > 10.0) & (t < 60.0)
    assert np.abs(e_p[first, 1:]).max() < 0.01
    later = t > 85.0
    assert np.abs(e_p[later, 1]).max() < 1.0
    assert np.hypot(e_p[later, 1], e_p[later, 2]).max() < 1.5


@pytest.fixture(scope="module")
def helix_run(module):
    return run(module, "variant-path-helix", 80.0)


@pytest.mark.slow
def test_closed_loop_follows_the_helix(helix_run):
    """Horizontal (normal) error below 0.15 m after 50 s; the depth lag (binormal) below 2 m; the
    path parameter stays near the closest point (e_x below 2 cm; measured 9 mm), and e_p is the distance to the
    helix computed independently (closest point by Newton's method)."""
    result, params = helix_run
    helix = make_path(params["path"])
    t, p_e, e_p = result.t, result["plant.p_e"], result["guidance.e_p"]
    later = t > 50.0
    assert np.abs(e_p[later, 1]).max() < 0.15
    assert np.abs(e_p[later, 2]).max() < 2.0
    assert np.abs(e_p[t > 20.0, 0]).max() < 0.02
    for k in range(0, len(t), 100):
        distance = np.linalg.norm(p_e[k] - helix.point(helix.closest(p_e[k])).p_I)
        assert np.hypot(e_p[k, 1], e_p[k, 2]) == pytest.approx(distance, abs=0.01)


def test_sweep_comparison_overlays_the_path_frame_errors_when_every_run_has_them():
    from components.reporting.comparison import group_figures
    from components.reporting.grouping import RunGroup

    t = np.linspace(0.0, 10.0, 11)
    p_e = np.column_stack([t, np.sin(t), np.cos(t)])
    e_p = np.column_stack([t, 0.1 * t, -0.2 * t])
    runs = {
        "a": Result(t, {"plant.p_e": p_e, "guidance.e_p": e_p}),
        "b": Result(t, {"plant.p_e": p_e, "guidance.e_p": e_p}),
    }
    group = RunGroup("g", "runs", ("a", "b"), ("a", "b"))
    axes = group_figures(group, runs)["cross_track"].axes
    np.testing.assert_array_equal(axes[0].lines[0].get_ydata(), e_p[:, 1])
    np.testing.assert_array_equal(axes[1].lines[0].get_ydata(), e_p[:, 2])
    older = {**runs, "c": Result(t, {"plant.p_e": p_e})}  # one run without e_p: all inertial
    axes = group_figures(group, older)["cross_track"].axes
    np.testing.assert_array_equal(axes[0].lines[0].get_ydata(), p_e[:, 1])
