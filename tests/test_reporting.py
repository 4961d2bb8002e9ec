"""components.reporting: thesis-style figures, the 3D animation and the scenario overlays."""

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from cosim.master.result import Result
from components.reporting import write_animation, write_comparison, write_figures
from components.reporting.animation import BodyView, frame_samples
from components.reporting.scene_geometry import link_segments
from components.reporting.canvas import save_figure
from components.reporting.comparison import group_figures
from components.reporting.figures import build_figures, pointing_directions
from components.reporting.grouping import RunGroup
from components.usm.kinematics import end_effector_pose, link_poses
from components.usm.params import UsmParams
from components.usm.so3 import axis_rotation, rot_to_quat

FIGURE_STEMS = [
    "cross_track_errors",
    "positions",
    "velocities",
    "pointing_direction",
    "joint_angles",
    "joint_torques",
    "thrust",
    "effort",
]
P = UsmParams()


def synthetic_result(t_end=60.0, n=301, y0=10.0, drop=()):
    """A run-like result with every signal of the contract: the body swims along +x, turning
    towards the path while its joints wave; the end-effector is the true head of that body."""
    t = np.linspace(0.0, t_end, n)
    yaw = -0.4 * np.exp(-t / 20.0) * np.cos(0.2 * t)
    q = np.array([rot_to_quat(axis_rotation(2, a)) for a in yaw])
    theta = 0.3 * np.sin(0.3 * t[:, None] + np.arange(8))
    p = np.column_stack([0.5 * t, y0 * np.exp(-t / 30.0), -5.0 * np.exp(-t / 90.0)])
    head = [end_effector_pose(P, p[k], q[k], theta[k]) for k in range(n)]
    p_e = np.array([h[1] for h in head])
    q_e = np.array([rot_to_quat(h[0]) for h in head])
    twist = np.column_stack([0.5 + 0.01 * np.sin(t), 0.02 * np.cos(t), -0.01 * t / t_end, np.zeros((n, 3))])
    data = {
        "plant.p": p,
        "plant.q": q,
        "plant.theta": theta,
        "plant.nu": twist,
        "plant.theta_dot": np.gradient(theta, t, axis=0),
        "plant.p_e": p_e,
        "plant.q_e": q_e,
        "plant.nu_e": 1.1 * twist,
        "guidance.x_ref_I": np.column_stack([np.ones(n), -0.1 * p_e[:, 1], -0.1 * p_e[:, 2]])
        / np.sqrt(1.0 + 0.01 * (p_e[:, 1] ** 2 + p_e[:, 2] ** 2))[:, None],
        "direction.theta_ref": 1.2 * theta,
        "direction.phi": np.abs(yaw),
        "joints.tau": 5.0 * np.cos(0.3 * t[:, None] + np.arange(8)),
        "thrusters.u": 10.0 + np.outer(np.sin(t), np.arange(7)),
        "thruster_dynamics.u": 9.0 + np.outer(np.sin(t - 0.2), np.arange(7)),
        "effort.thrust_effort": 70.0 * t,
        "effort.joint_effort": 20.0 * t,
        "effort.thrust_energy": 40.0 * t,
        "effort.joint_energy": 2.0 * t,
    }
    return Result(t, {k: v for k, v in data.items() if k not in drop})


@pytest.fixture(scope="module")
def result():
    return synthetic_result()


def assert_png(path, width=None):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert width is None or im.size[0] == width
        return im.size


# ----- figures of one run --------------------------------------------------------------------


def test_write_figures_writes_one_valid_png_per_topic_named_after_it(result, tmp_path):
    paths = write_figures(result, tmp_path, {"scenario": "shape_linear", "description": "6.2 (Fig. 6.4)"})
    assert [p.name for p in paths] == [f"{stem}.png" for stem in FIGURE_STEMS]
    for path in paths:
        assert path.parent == tmp_path
        assert_png(path, width=800)  # 8 in at dpi 100


def test_panels_lines_units_and_titles_of_each_figure(result):
    figures = build_figures(result, {"scenario": "shape_linear", "description": "linear shape"})
    panels = {stem: [(len(ax.lines), ax.get_ylabel()) for ax in fig.axes] for stem, fig in figures.items()}
    assert panels == {
        "cross_track_errors": [(1, "y_e [m]"), (1, "z_e [m]")],
        "positions": [(2, "x [m]"), (2, "y [m]"), (2, "z [m]")],
        "velocities": [(2, "surge [m/s]"), (2, "sway [m/s]"), (2, "heave [m/s]")],
        "pointing_direction": [(6, "component [-]"), (1, "phi [deg]")],
        "joint_angles": [(8, "angle [deg]"), (8, "angle [deg]")],
        "joint_torques": [(4, "torque [N m]"), (4, "torque [N m]")],
        "thrust": [(14, "force [N]")],  # commanded, and produced by the thruster dynamics
        "effort": [(1, "thrust effort [N s]"), (1, "joint effort [N m s]"), (2, "energy [J]")],
    }
    for fig in figures.values():
        assert "shape_linear" in fig.get_suptitle() and "linear shape" in fig.get_suptitle()
        assert fig.axes[-1].get_xlabel() == "t [s]"
        assert all(ax.get_legend() is not None for ax in fig.axes)


def test_figures_drawn_on_again_are_the_pixels_of_new_ones(tmp_path):
    """write_figures draws a figure on the one before with as many panels: every PNG is that of a
    new figure of its own, though the signals before had other ranges and more curves."""
    first = synthetic_result(y0=400.0)  # the cross-track errors then the pointing direction: 2 panels
    written = write_figures(first, tmp_path / "again", {"scenario": "shape_linear"})
    fresh = build_figures(first, {"scenario": "shape_linear"})
    assert len(written) == len(fresh) == 8
    for path in written:
        alone = save_figure(fresh[path.stem], tmp_path / "alone" / path.name)
        assert path.read_bytes() == alone.read_bytes(), path.stem


def test_the_fixed_layout_keeps_titles_labels_and_ticks_inside_the_figure_and_off_the_panels(result):
    """The panels are placed with fixed margins (no layout engine): a title wrapped over three lines,
    panel titles and the tick labels of large values still fit, none on a panel or on the title."""
    large = Result(
        result.t,
        {
            **{n: result[n] for n in result.signals},
            "effort.thrust_effort": -3.0e5 * result.t,
            "plant.p_e": 1.0e6 * result["plant.p_e"],  # titled panels with an offset text above them
        },
    )
    description = "a description long enough to be wrapped over more than one line of the title " * 2
    figures = build_figures(large, {"scenario": "shape_linear", "description": description})
    for stem, fig in figures.items():
        assert fig.get_suptitle().count("\n") == 2
        assert_laid_out(fig, stem)


def assert_laid_out(fig, stem: str) -> None:
    """``fig`` has no layout engine, and everything it draws is inside it; the title, the legends
    beside the panels and each panel's labels are off the panels and off each other."""
    assert fig.get_layout_engine() is None
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    drawn = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)  # [px] everything drawn
    assert drawn.x0 >= -0.5 and drawn.y0 >= -0.5, stem
    assert drawn.x1 <= fig.bbox.x1 + 0.5 and drawn.y1 <= fig.bbox.y1 + 0.5, stem
    title = fig._suptitle.get_window_extent(renderer)
    panels = [(ax.get_window_extent(renderer), ax.get_tightbbox(renderer)) for ax in fig.axes]
    assert not any(title.overlaps(everything) for _, everything in panels), stem
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        assert not any(box.overlaps(everything) for _, everything in panels), stem
    for (upper, _), (_, lower) in zip(panels, panels[1:]):  # the lower panel's title and labels
        assert not lower.overlaps(upper), stem
    for ax in fig.axes:  # the panel title stays where it is put (y=1.0), clear of the axis's "1e6" above the panel
        offset = ax.yaxis.offsetText
        if ax.get_title() and offset.get_visible() and offset.get_text():
            assert not offset.get_window_extent(renderer).overlaps(ax.title.get_window_extent(renderer)), stem


def test_plotted_data_are_the_signals_in_display_units(result):
    figures = build_figures(result)
    y_line = figures["cross_track_errors"].axes[0].lines[0]
    np.testing.assert_array_equal(y_line.get_xdata(), result.t)
    np.testing.assert_array_equal(y_line.get_ydata(), result["plant.p_e"][:, 1])
    phi_line = figures["pointing_direction"].axes[1].lines[0]
    np.testing.assert_allclose(phi_line.get_ydata(), np.rad2deg(result["direction.phi"][:, 0]))
    sway_base = figures["velocities"].axes[1].lines[1]
    np.testing.assert_array_equal(sway_base.get_ydata(), result["plant.nu"][:, 1])


def test_joint_panels_split_z_and_y_joints_with_dashed_references_in_the_joints_colour(result):
    z_panel, y_panel = build_figures(result)["joint_angles"].axes
    for ax, joints in ((z_panel, [1, 3, 5, 7]), (y_panel, [2, 4, 6, 8])):
        solid = [line for line in ax.lines if line.get_linestyle() == "-"]
        dashed = [line for line in ax.lines if line.get_linestyle() == "--"]
        assert [line.get_label() for line in solid] == [f"joint {j}" for j in joints]
        assert [line.get_label() for line in dashed] == [f"joint {j} ref." for j in joints]
        assert [line.get_color() for line in solid] == [line.get_color() for line in dashed]
        for line, j in zip(dashed, joints):
            np.testing.assert_allclose(line.get_ydata(), np.rad2deg(result["direction.theta_ref"][:, j - 1]))


def test_pointing_direction_is_the_x_axis_of_the_end_effector_rotation():
    q = np.array(
        [rot_to_quat(axis_rotation(2, np.pi / 2)), rot_to_quat(axis_rotation(1, -np.pi / 6)), [2.0, 0.0, 0.0, 0.0]]
    )  # a quaternion off unit norm is normalised
    np.testing.assert_allclose(
        pointing_directions(q), [[0, 1, 0], [np.cos(np.pi / 6), 0, np.sin(np.pi / 6)], [1, 0, 0]], atol=1e-12
    )


def test_missing_signals_leave_out_their_curves_panels_and_figures(tmp_path):
    fewer = synthetic_result(
        drop=(
            "thrusters.u",
            "thruster_dynamics.u",
            "effort.thrust_effort",
            "effort.joint_effort",
            "effort.thrust_energy",
            "effort.joint_energy",
            "direction.theta_ref",
            "plant.nu",
            "plant.q_e",
            "joints.tau",
        )
    )
    figures = build_figures(fewer)
    assert list(figures) == ["cross_track_errors", "positions", "velocities", "pointing_direction", "joint_angles"]
    assert [len(ax.lines) for ax in figures["velocities"].axes] == [1, 1, 1]
    assert [len(ax.lines) for ax in figures["joint_angles"].axes] == [4, 4]
    assert [len(ax.lines) for ax in figures["pointing_direction"].axes] == [3, 1]  # reference and phi only

    only_head = Result(fewer.t, {"plant.p_e": fewer["plant.p_e"]})
    paths = write_figures(only_head, tmp_path)
    assert [p.name for p in paths] == ["cross_track_errors.png", "positions.png"]
    assert write_figures(Result(fewer.t, {}), tmp_path / "none") == []


def test_figures_and_animation_are_bit_for_bit_reproducible(result, tmp_path):
    part = Result(result.t, {name: result[name] for name in ("plant.p_e", "plant.theta", "direction.theta_ref")})
    first = write_figures(part, tmp_path / "a") + [write_animation(part, tmp_path / "a", n_frames=3)]
    second = write_figures(part, tmp_path / "b") + [write_animation(part, tmp_path / "b", n_frames=3)]
    assert len(first) == 4
    assert [p.read_bytes() for p in first] == [p.read_bytes() for p in second]


# ----- animation ------------------------------------------------------------------------------


def test_animation_is_a_gif_with_the_requested_frames_and_size(result, tmp_path):
    path = write_animation(result, tmp_path, {"scenario": "shape_linear"}, n_frames=12)
    assert path == tmp_path / "animation.gif"
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        assert gif.size == (480, 360)
        assert gif.n_frames == 12
    small = write_animation(result, tmp_path / "small", n_frames=5, size=(320, 240))
    with Image.open(small) as gif:
        assert (gif.size, gif.n_frames) == ((320, 240), 5)


def drawn_links(view):
    """(n, 2, 3) start and end [m] of the links as drawn last, in absolute x: links 1, 3, ... are
    the NaN-separated pieces of the first line, links 2, 4, ... of the second."""
    pieces = [np.array(line.get_data_3d()).T.reshape(-1, 3, 3)[:, :2] for line in view.link_lines]
    links = np.empty((len(pieces[0]) + len(pieces[1]), 2, 3))
    links[0::2], links[1::2] = pieces
    return links + [view.x_centre, 0.0, 0.0]


def test_first_frame_draws_the_link_poses_of_the_first_sample(result):
    view = BodyView(result, P, samples=np.array([0, 150]))
    view.draw(0)
    R_I, p_I = link_poses(P, result["plant.p"][0], result["plant.q"][0], result["plant.theta"][0])
    links = drawn_links(view)
    assert len(links) == P.n_links == 9
    for i, (start, end) in enumerate(links):
        np.testing.assert_allclose(start, p_I[i], atol=1e-12)
        np.testing.assert_allclose(end, p_I[i] + P.link_lengths[i] * R_I[i][:, 0], atol=1e-12)
    head_end = links[-1, 1]
    np.testing.assert_allclose(head_end, result["plant.p_e"][0], atol=1e-12)  # the head ends at frame e
    assert "t = 0.0 s" in view.heading
    assert f"x_body = {np.mean(links[:, :, 0]):.1f} m" in view.heading
    shadow = np.array(view.body_shadow.get_data_3d()).T + [view.x_centre, 0.0, 0.0]
    np.testing.assert_allclose(shadow[:, :2], np.vstack([p_I, head_end])[:, :2], atol=1e-12)
    np.testing.assert_array_equal(shadow[:, 2], view.ax.get_zlim()[0])  # on the floor of the view


def test_view_follows_the_body_and_keeps_the_path_and_the_whole_run_in_range(result):
    view = BodyView(result, P, samples=np.array([0, 300]))
    window = view.ax.get_xlim()
    view.draw(300)
    assert view.ax.get_xlim() == window  # x is drawn relative to the body: the axes never change
    body_x = link_segments(P, result["plant.p"][300], result["plant.q"][300], result["plant.theta"][300])[:, :, 0]
    assert view.x_centre == pytest.approx(body_x.mean())
    assert window[0] < body_x.min() - view.x_centre and body_x.max() - view.x_centre < window[1]
    y_low, y_high = view.ax.get_ylim()
    assert y_low < 0.0 and y_high > result["plant.p_e"][:, 1].max()
    trail = np.array(view.trail_line.get_data_3d()).T
    np.testing.assert_array_equal(trail, result["plant.p_e"][:301] - [view.x_centre, 0.0, 0.0])


def test_a_frame_drawn_on_the_background_is_the_full_drawing_of_the_figure(result):
    """Blitting: restoring the background and drawing the moving artists on it gives the same
    pixels as drawing the whole figure with those artists in it."""
    view = BodyView(result, P, {"scenario": "shape_linear"}, samples=np.array([0, 200]))
    view.draw(200)
    blitted = view.frame()
    moving = [a for a in (*view.ax.get_children(), *view.fig.texts) if a.get_animated()]
    assert len(moving) == 5  # trail, two shadows, two link lines (the time is written by frame())
    for artist in moving:
        artist.set_animated(False)
    view.fig.canvas.draw()
    full = view.frame()
    assert blitted.shape == (360, 480, 3)
    assert (blitted != 255).any(axis=2).sum() > 1000  # something is drawn
    np.testing.assert_array_equal(blitted, full)


def test_each_frame_writes_its_time_line_below_the_title_and_nowhere_else(result):
    view = BodyView(result, P, {"scenario": "shape_linear"}, samples=np.array([0, 200]))
    pictures = {}
    for k in (0, 200):
        view.draw(k)
        pictures[k] = view.frame()
        assert view.heading == f"t = {result.t[k]:.1f} s, x_body = {view.x_centre:.1f} m"
    view.heading = ""
    bare = view.frame()  # sample 200 without its time line
    written = np.argwhere((pictures[200] != bare).any(axis=2))
    baseline = (1.0 - 0.9) * 360  # [px] from the top, the line's baseline
    assert len(written) > 100  # some 30 characters
    assert baseline - 12 <= written[:, 0].min() and written[:, 0].max() <= baseline + 4  # one line of text
    assert abs(written[:, 1].mean() - 240) < 30  # centred
    assert (bare[written[:, 0], written[:, 1]] == 255).all()  # on the white above the axes, covering nothing
    band = slice(int(baseline) - 12, int(baseline) + 4)
    assert (pictures[0][band] != pictures[200][band]).any()  # another time, another line


def test_the_3d_axes_are_drawn_once_per_animation_not_once_per_frame(result, tmp_path, monkeypatch):
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    calls = []
    draw = Axes3D.draw
    monkeypatch.setattr(Axes3D, "draw", lambda self, renderer: calls.append(1) or draw(self, renderer))
    path = write_animation(result, tmp_path, n_frames=10)
    assert len(calls) == 1
    with Image.open(path) as gif:
        colours = set()
        for k in range(gif.n_frames):
            gif.seek(k)
            colours.update(map(tuple, np.asarray(gif.convert("RGB")).reshape(-1, 3)))
        assert gif.n_frames == 10
        assert 20 < len(colours) <= 256  # one palette for every frame (a palette each would have more)


def test_frame_samples_are_spread_evenly_and_never_more_than_the_samples():
    np.testing.assert_array_equal(frame_samples(11, 3), [0, 5, 10])
    np.testing.assert_array_equal(frame_samples(4, 120), [0, 1, 2, 3])
    with pytest.raises(ValueError, match="n_frames"):
        frame_samples(10, 0)


def test_animation_without_the_body_draws_the_trail_and_without_either_writes_nothing(result, tmp_path):
    trail_only = Result(result.t, {"plant.p_e": result["plant.p_e"]})
    path = write_animation(trail_only, tmp_path, n_frames=4)
    with Image.open(path) as gif:
        assert gif.n_frames == 4
    assert write_animation(Result(result.t, {"plant.p": result["plant.p"]}), tmp_path / "none") is None
    assert not (tmp_path / "none").exists()


def test_a_run_that_blew_up_is_drawn_up_to_where_its_numbers_end(result, tmp_path):
    data = {name: result[name].copy() for name in result.signals}
    for values in data.values():
        values[250:] = np.nan
    broken = Result(result.t, data)
    assert [p.stem for p in write_figures(broken, tmp_path)] == FIGURE_STEMS
    x_e_I = build_figures(broken)["pointing_direction"].axes[0].lines[0].get_ydata()
    assert np.isfinite(x_e_I[:250]).all() and np.isnan(x_e_I[250:]).all()
    view = BodyView(broken, P, samples=np.array([200, 300]))
    view.draw(200)
    assert len(drawn_links(view)) == P.n_links  # the body, while finite
    x_centre = view.x_centre
    view.draw(300)
    assert all(len(line.get_data_3d()[0]) == 0 for line in view.link_lines)
    assert view.x_centre == x_centre  # stays where the body was last seen
    with Image.open(write_animation(broken, tmp_path, n_frames=4)) as gif:
        assert gif.n_frames == 4


def test_bad_animation_arguments_are_named(result, tmp_path):
    with pytest.raises(ValueError, match="size"):
        write_animation(result, tmp_path, size=(0, 360))
    with pytest.raises(ValueError, match="fps"):
        write_animation(result, tmp_path, fps=0)


def test_joint_count_that_does_not_fit_the_usm_parameters_is_named(result):
    with pytest.raises(ValueError, match="plant.theta has 8 joint angles .* 4 joints"):
        BodyView(result, UsmParams.chain(5))


# ----- comparison -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def runs():
    return {
        "6.2-uniform": synthetic_result(y0=10.0),
        "6.2-linear": synthetic_result(y0=8.0),
        "6.2-no-phi": synthetic_result(y0=6.0, drop=("direction.phi",)),
        "6.4-mode-1": synthetic_result(y0=5.0),
        "6.4-mode-2": synthetic_result(y0=4.0),
        "7.6.1-alone": synthetic_result(y0=3.0),
    }


SUMMARIES = {
    "6.2-uniform": {
        "params": {"shape": "uniform"},
        "thrust_effort": 3000.0,
        "joint_effort": 500.0,
        "energy_per_metre": 12.5,
    },
    "6.2-linear": {"params": {"shape": "linear"}, "thrust_effort": 2500.0, "joint_effort": 600.0, "y_final": 0.25},
    "6.2-no-phi": {"params": {"shape": "x"}, "thrust_effort": 2000.0, "error": "blow-up"},
    "6.4-mode-1": {"params": {"joint_mode": 1}, "thrust_effort": 1000.0},
    "6.4-mode-2": {"params": {"joint_mode": 2}, "thrust_effort": 1100.0},
    "7.6.1-alone": {"params": {}},
}
FAMILY = RunGroup("6.2", "Which shape?", ("6.2-uniform", "6.2-linear", "6.2-no-phi"), ("u", "l", "n"))


def test_write_comparison_writes_each_groups_figures_and_an_index(runs, tmp_path):
    paths = write_comparison(runs, tmp_path, SUMMARIES, references={"6.4": ["6.2-uniform"]})
    folder = tmp_path / "comparison"
    stems = [f"{g}_{what}.png" for g in ("6.2", "6.4") for what in ("cross_track", "pointing_error", "y_closeup")]
    assert [p.name for p in paths] == stems[:3] + ["6.2_effort.png"] + stems[3:] + ["6.4_effort.png", "README.md"]
    assert all(p.parent == folder for p in paths)
    for path in paths[:-1]:
        assert_png(path, width=1000)
    index = (folder / "README.md").read_text()
    assert "## 6.2: runs differing in shape" in index and "## 6.4: runs differing in shape, joint_mode" in index
    assert index.index("| 6.2-uniform (reference) |") > index.index("## 6.4")  # the baseline
    assert "| 6.4-mode-2 (joint_mode = 2) | " in index
    assert "| 6.2-linear (shape = linear) | 0.25 |" in index  # its metrics in the group's table
    assert all(f"![{name}]({name})" in index for name in (p.name for p in paths[:-1]))
    assert index.rstrip().endswith("7.6.1-alone")  # the run alone in its family: in no figure
    again = write_comparison(runs, tmp_path / "again", SUMMARIES, references={"6.4": ["6.2-uniform"]})
    assert [p.read_bytes() for p in paths] == [p.read_bytes() for p in again]  # deterministic PNGs


def test_the_package_names_its_writers_and_nothing_else():
    import components.reporting as reporting

    assert reporting.write_figures is write_figures and reporting.write_comparison is write_comparison
    with pytest.raises(AttributeError, match="has no attribute 'write_nothing'"):
        _ = reporting.write_nothing


@pytest.mark.parametrize("jobs", [2, 3])
def test_the_comparison_drawn_in_processes_writes_the_same_files(runs, tmp_path, jobs):
    """Its groups shared out among forked processes (one of them idle with 3 for 2 groups): the same
    files in the same order, byte for byte, as drawn in this process."""
    alone = write_comparison(runs, tmp_path / "alone", SUMMARIES, references={"6.4": ["6.2-uniform"]})
    shared = write_comparison(runs, tmp_path / "shared", SUMMARIES, references={"6.4": ["6.2-uniform"]}, jobs=jobs)
    assert [p.name for p in shared] == [p.name for p in alone]
    assert [p.read_bytes() for p in shared] == [p.read_bytes() for p in alone]


def test_a_failure_in_a_comparison_process_is_raised_here(runs, tmp_path, monkeypatch):
    import components.reporting.comparison as comparison

    def broken(*args):
        raise RuntimeError("no font")

    monkeypatch.setattr(comparison, "_effort_bars", broken)  # inherited by the forked processes
    with pytest.raises(RuntimeError, match="no font"):
        write_comparison(runs, tmp_path, SUMMARIES, jobs=2)


def test_a_group_figure_has_one_line_per_run_and_one_legend_beside_the_data(runs):
    figures = group_figures(FAMILY, runs, SUMMARIES)
    y_ax, z_ax = figures["cross_track"].axes
    for ax in (y_ax, z_ax):
        assert [line.get_label() for line in ax.lines] == ["u", "l", "n"]
        assert len({line.get_color() for line in ax.lines}) == 3
        assert ax.get_legend() is None
    np.testing.assert_array_equal(z_ax.lines[1].get_ydata(), runs["6.2-linear"]["plant.p_e"][:, 2])
    (phi_ax,) = figures["pointing_error"].axes
    assert [line.get_label() for line in phi_ax.lines] == ["u", "l"]  # no phi recorded by 6.2-no-phi
    assert phi_ax.lines[1].get_color() == y_ax.lines[1].get_color()
    fig = figures["cross_track"]
    (legend,) = fig.legends
    assert [text.get_text() for text in legend.get_texts()] == ["u", "l", "n"]
    fig.canvas.draw()
    box = legend.get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    assert fig.get_suptitle().startswith("Which shape?\n")


def test_group_figures_with_long_names_and_large_values_keep_everything_inside_and_apart(runs):
    """The comparison's fixed layout (no layout engine): the legend beside the panels and the
    slanted names below the bars make room for themselves, however long the names are."""
    names = [f"variant-8.1-cm-straight-comb-{k}-longitudinal-{'x' * 4 * k}" for k in range(1, 9)]
    long_runs = {name: runs["6.2-uniform"] for name in names}
    summaries = {name: {"thrust_effort": 10.0**k, "joint_effort": 3.0e5 * k} for k, name in enumerate(names, 1)}
    group = RunGroup("8.1", "Which centre of mass? " * 8, tuple(names), tuple(f"{n} (a label)" for n in names))
    figures = group_figures(group, long_runs, summaries)
    assert sorted(figures) == ["cross_track", "effort", "pointing_error", "y_closeup"]
    for what, fig in figures.items():
        assert_laid_out(fig, what)


def test_reference_runs_are_black_and_dashed_and_the_others_keep_their_colours(runs):
    group = RunGroup("6.5", "q", ("6.2-uniform", "6.2-linear", "6.4-mode-1"), ("ref", "a", "b"), ("6.2-uniform",))
    figures = group_figures(group, runs, SUMMARIES)
    y_ax, _ = figures["cross_track"].axes
    assert [(line.get_color(), line.get_linestyle()) for line in y_ax.lines] == [("k", "--"), ("C0", "-"), ("C1", "--")]
    thrust_ax, joint_ax, _ = figures["effort"].axes
    assert [bar.get_facecolor()[:3] for bar in thrust_ax.patches] == [(0, 0, 0), to_rgb("C0"), to_rgb("C1")]
    assert thrust_ax.get_yscale() == "linear"


def test_effort_bars_that_span_orders_of_magnitude_are_on_a_log_scale(runs):
    diverged = {**SUMMARIES, "6.2-linear": {**SUMMARIES["6.2-linear"], "thrust_effort": 1e5}}
    thrust_ax, joint_ax, _ = group_figures(FAMILY, runs, diverged)["effort"].axes
    assert (thrust_ax.get_yscale(), joint_ax.get_yscale()) == ("log", "linear")


def test_effort_bars_are_the_summary_values_of_the_groups_runs(runs):
    thrust_ax, joint_ax, energy_ax = group_figures(FAMILY, runs, SUMMARIES)["effort"].axes
    assert [bar.get_height() for bar in thrust_ax.patches] == [3000.0, 2500.0, 2000.0]
    assert [bar.get_height() for bar in energy_ax.patches] == [12.5]
    assert [bar.get_height() for bar in joint_ax.patches] == [500.0, 600.0]
    assert [label.get_text() for label in joint_ax.get_xticklabels()] == ["u", "l"]


def test_closeup_shows_the_last_seconds_with_the_y_range_of_that_window(runs):
    (ax,) = group_figures(FAMILY, runs, SUMMARIES, closeup_s=20.0)["y_closeup"].axes
    assert ax.get_xlim() == (40.0, 60.0)
    window = np.concatenate([runs[r]["plant.p_e"][runs[r].t >= 40.0, 1] for r in FAMILY.runs])
    low, high = ax.get_ylim()
    assert low < window.min() and window.max() < high
    assert high - low < 1.2 * np.ptp(window)  # fitted to the window, not to the 10 m start
    with pytest.raises(ValueError, match="closeup_s"):
        group_figures(FAMILY, runs, SUMMARIES, closeup_s=0.0)


def test_comparison_without_the_signals_keeps_what_it_can(tmp_path):
    bare = {name: Result(np.linspace(0, 1, 5), {"direction.phi": np.zeros(5)}) for name in ("6.2-a", "6.2-b")}
    paths = write_comparison(bare, tmp_path, {"6.2-a": {"t_end": 1.0}})
    assert [p.name for p in paths] == ["6.2_pointing_error.png", "README.md"]
    assert write_comparison({"6.2-a": bare["6.2-a"]}, tmp_path / "alone", {}) == []  # nothing to compare
    assert write_comparison({}, tmp_path / "empty", {}) == []


# ----- a real closed-loop run -----------------------------------------------------------------


def test_short_closed_loop_run_draws_the_recorded_body(tmp_path):
    """2 s of scenario 6.2's loop (guidance, direction control, 1 kHz joint servo, surge PI): the
    figures come out of the real signals and the drawn head ends at the recorded end-effector."""
    from cosim import Simulation
    from cosim.runs.diagram_file import build_diagram, load_diagram_file

    module = load_diagram_file(Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py")
    run = Simulation(
        build_diagram(module, {"shape": "linear"}),
        0.001,
        record=[
            "plant.p",
            "plant.q",
            "plant.theta",
            "plant.nu",
            "plant.p_e",
            "plant.q_e",
            "plant.nu_e",
            "guidance.x_ref_I",
            "direction.theta_ref",
            "direction.phi",
            "joints.tau",
            "thrusters.u",
        ],
        record_interval=0.1,
    ).run(2.0)

    paths = write_figures(run, tmp_path, {"scenario": "shape_linear"})
    assert [p.stem for p in paths] == FIGURE_STEMS[:-1]  # no effort block in this loop
    view = BodyView(run, P, samples=np.array([len(run) - 1]))
    view.draw(len(run) - 1)
    np.testing.assert_allclose(drawn_links(view)[-1, 1], run["plant.p_e"][-1], atol=1e-9)
    with Image.open(write_animation(run, tmp_path, n_frames=6)) as gif:
        assert gif.n_frames == 6


@pytest.mark.slow
def test_a_sweep_of_the_path_following_study_writes_the_grouped_comparison(tmp_path):
    """Two 6.4 scenarios and a 7.6.1 one for 2 s through cosim.runs.sweep: the study's compare groups
    them by the parameters their summaries hold (joint_mode differs), and 7.6.1 is left alone."""
    from cosim.runs.executors import SerialExecutor
    from cosim.runs.sweep import sweep_file

    diagram = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
    names = ["6.4-mode-1", "6.4-mode-2", "7.6.1-joint-coupling"]
    sweep_file(diagram, names, out=tmp_path, executor=SerialExecutor(), t_end=2.0)
    folder = tmp_path / "comparison"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [f"6.4_{what}.png" for what in ("cross_track", "pointing_error", "y_closeup", "effort")] + ["README.md"]
    )
    index = (folder / "README.md").read_text()
    assert "## 6.4 joint control modes (Table 6.4)" in index
    assert "| 6.4-mode-1 (joint_mode = 1) |" in index and "| 6.4-mode-2 (joint_mode = 2) |" in index
    assert index.rstrip().endswith("7.6.1-joint-coupling")
    for name in names:  # a sweep's runs draw no figures (the study's sweep_report=False), metrics yes
        assert not list((tmp_path / name).glob("*.png")) and not (tmp_path / name / "animation.gif").exists()
        assert "y_final" in json.loads((tmp_path / name / "summary.json").read_text())
    sweep_file(diagram, names[:1], out=tmp_path / "full", executor=SerialExecutor(), t_end=2.0, full_report=True)
    with Image.open(tmp_path / "full" / names[0] / "animation.gif") as gif:
        n_samples = len(Result.load(tmp_path / "full" / names[0] / "result.npz"))  # 41: fewer than 120 frames
        assert gif.n_frames == n_samples and gif.size == (480, 360)  # --full-report: as cosim run draws it
