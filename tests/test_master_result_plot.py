"""Figures of many signals (cosim.master.result_plot): curves grouped by unit or block on stacked
axes, at most six per axes, legends outside the curves."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from cosim.master.result import Result  # noqa: E402


def ship_like_result(n_signals: int = 29) -> Result:
    """``n_signals`` scalar signals over four blocks and three units, as a DP ship's run has, plus
    one vector of 8 (wider than an axes)."""
    t = np.linspace(0.0, 1.0, 11)
    units = ("m", "rad", "N")
    data, meta_units = {}, {}
    for i in range(n_signals):
        name = f"block{i % 4}.y{i}"
        data[name] = np.sin(t + i)
        meta_units[name] = units[i % 3]
    data["thrusters.f"] = np.outer(t, np.arange(8.0))
    meta_units["thrusters.f"] = "N"
    return Result(t, data, {"units": meta_units})


def legend_labels(ax):
    return [text.get_text() for text in ax.get_legend().get_texts()]


def test_curves_are_grouped_by_unit_at_most_six_per_axes_each_with_its_legend_outside():
    res = ship_like_result()
    fig = res.plot()
    try:
        axes = fig.axes
        curves = [len(ax.lines) for ax in axes]
        assert sum(curves) == 29 + 8 and max(curves) <= 6
        # m: 10 signals -> 6 + 4; rad: 10 -> 6 + 4; N: 9 + the vector of 8 -> 6 + 3, then 6 + 2
        assert curves == [6, 4, 6, 4, 6, 3, 6, 2]
        assert [ax.get_ylabel() for ax in axes] == ["[m]"] * 2 + ["[rad]"] * 2 + ["[N]"] * 4
        for ax in axes:
            assert ax.get_legend() is not None and legend_labels(ax) == [line.get_label() for line in ax.lines]
            assert ax.get_legend().get_bbox_to_anchor().x0 >= ax.get_window_extent().x1  # right of the curves
            for line in ax.lines:  # each curve is the signal's data, in the unit of its axes
                name = line.get_label().split("[")[0]
                assert res.unit(name) == ax.get_ylabel()[1:-1]
        assert "thrusters.f[7]" in legend_labels(axes[-1])
        assert axes[-1].get_xlabel() == "t [s]" and all(ax.get_shared_x_axes().joined(axes[0], ax) for ax in axes)
    finally:
        plt.close(fig)


def test_by_block_and_a_vector_kept_whole_when_it_fits():
    t = np.linspace(0.0, 1.0, 5)
    res = Result(t, {"a.x": t, "a.v": np.ones((5, 3)), "a.w": np.ones((5, 3)), "b.z": t})
    fig = res.plot(by="block")
    try:
        assert [ax.get_ylabel() for ax in fig.axes] == ["a", "a", "b"]
        assert [legend_labels(ax) for ax in fig.axes] == [
            ["a.x", "a.v[0]", "a.v[1]", "a.v[2]"],  # a.w's three would make 7: it opens the next axes
            ["a.w[0]", "a.w[1]", "a.w[2]"],
            ["b.z"],
        ]
        np.testing.assert_array_equal(fig.axes[1].lines[2].get_ydata(), res["a.w"][:, 2])
    finally:
        plt.close(fig)
    fig = res.plot(max_curves=2)  # no units: one group, whose axes says so
    try:
        # a.x | a.v[0:2] | a.v[2] | a.w[0:2] | a.w[2], b.z: a vector wider than an axes is split
        assert [legend_labels(ax) for ax in fig.axes][-2:] == [["a.w[0]", "a.w[1]"], ["a.w[2]", "b.z"]]
        assert [len(ax.lines) for ax in fig.axes] == [1, 2, 1, 2, 2]
        assert {ax.get_ylabel() for ax in fig.axes} == {"[unit not given]"}
    finally:
        plt.close(fig)


def test_a_bad_layout_is_an_error_naming_it():
    with pytest.raises(ValueError, match="by must be 'unit' or 'block', got 'port'"):
        ship_like_result().plot(by="port")


def test_the_figure_file_of_a_run_is_readable(tmp_path):
    """signals.png as cosim run draws it (cosim.runs.outputs.default_figure); the file is looked at
    in review, here its size says the axes are stacked, not crammed."""
    from PIL import Image

    from cosim.runs.outputs import default_figure

    default_figure(ship_like_result(), tmp_path / "signals.png")
    width, height = Image.open(tmp_path / "signals.png").size
    assert height > 1.5 * width  # eight axes stacked
