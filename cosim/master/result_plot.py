"""Figures of a ``Result`` that stay readable with many signals (``Result.plot``, ``cosim run``'s
signals.png and ``--plot``'s plot.png).

The chosen signals' curves (one per column of a vector signal) are grouped by unit (``by="unit"``:
one y axis in one unit, labelled with it) or by block (``by="block"``: the block's name), in the
order of the first signal of each group; a group of more than ``max_curves`` curves (6) is split
over several axes, never a vector signal's columns when it fits whole. The axes are stacked in one
column over a shared time axis [s], each with its legend outside, to the right of its curves.
"""

from __future__ import annotations

from typing import Iterable

MAX_CURVES = 6
"""Curves on one axes at most: more cannot be told apart by colour and the legend."""


def curve_groups(result, names: Iterable[str], by: str, max_curves: int) -> list[tuple[str, list[tuple[str, int]]]]:
    """(axes label, [(signal, column), ...]) of each axes: curves grouped ``by`` unit or block,
    at most ``max_curves`` on one axes."""
    if by not in ("unit", "block"):
        raise ValueError(f"by must be 'unit' or 'block', got {by!r}")
    if max_curves < 1:
        raise ValueError(f"max_curves must be at least 1, got {max_curves!r}")
    groups: dict[str, list[list[tuple[str, int]]]] = {}
    for name in names:
        key = result.unit(name) if by == "unit" else name.split(".", 1)[0]
        groups.setdefault(key, []).append([(name, i) for i in range(result[name].shape[1])])
    axes: list[tuple[str, list[tuple[str, int]]]] = []
    for key, signals in groups.items():
        label = (f"[{key}]" if key else "[unit not given]") if by == "unit" else key
        chunk: list[tuple[str, int]] = []
        for curves in signals:
            if chunk and len(chunk) + len(curves) > max_curves:
                axes.append((label, chunk))
                chunk = []
            while len(curves) > max_curves:  # a vector wider than one axes: split it
                axes.append((label, curves[:max_curves]))
                curves = curves[max_curves:]
            chunk = chunk + curves
        if chunk:
            axes.append((label, chunk))
    return axes


def plot_result(result, names: list[str], *, by: str = "unit", max_curves: int = MAX_CURVES, title: str | None = None):
    """The figure of the signals ``names`` of ``result`` laid out as the module docstring says."""
    import matplotlib.pyplot as plt

    layout = curve_groups(result, names, by, max_curves)
    fig, axes = plt.subplots(
        len(layout), 1, sharex=True, squeeze=False, figsize=(10, 1.2 + 2.0 * len(layout)), layout="constrained"
    )
    labels = result.element_names
    for ax, (label, curves) in zip(axes[:, 0], layout):
        for name, i in curves:
            ax.plot(result.t, result[name][:, i], label=labels[name][i] if name in labels else name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig
