"""Figure plumbing shared by the reporting modules: Agg figures outside pyplot, titles, saving.

Figures are ``matplotlib.figure.Figure`` objects on an Agg canvas that never enter pyplot's list of
open figures, so nothing is left open after saving (the job ``plt.close`` does for pyplot figures)
and the backend a user chose for interactive work is left alone.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim.errors import cut

DPI = 100


def agg_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """An empty figure of ``width`` x ``height`` inches at ``DPI`` on its own Agg canvas."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def new_figure(
    n_rows: int, *, width: float = 8.0, row_height: float = 2.6, sharex: bool = True, layout: str | None = "constrained"
) -> tuple[Figure, list]:
    """A figure of ``n_rows`` stacked panels (inches ``width`` x ``row_height`` each) and its axes;
    ``layout=None``: no layout engine, place the panels with ``stack_layout`` once the title is set."""
    fig = agg_figure(width, row_height * n_rows + 0.8, layout=layout)
    axes = fig.subplots(n_rows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


STACK_MARGINS = {"left": 0.95, "right": 0.2, "bottom": 0.55, "top": 0.3, "gap": 0.2}
"""Inches around stacked panels in ``stack_layout``: left of them (y tick labels and label), right,
below (x tick labels and label), above the first panel besides the figure title (its offset text
such as "1e5"), and between panels (the x tick labels of the upper one are hidden, x being shared)."""
TITLE_LINE = 0.25
"""Inches of one line of a figure title (``suptitle``, 12 pt) and its spacing."""
PANEL_TITLE = 0.3
"""Inches added above every panel when the panels have titles."""


def stack_layout(fig: Figure) -> None:
    """Place ``fig``'s stacked panels with the fixed ``STACK_MARGINS`` and room for as many lines of
    figure title as its ``suptitle`` has: the layout that constrained layout finds for these
    figures, without the extra drawing of the whole figure it costs at each save."""
    width, height = fig.get_size_inches()
    m = STACK_MARGINS
    title_lines = fig.get_suptitle().count("\n") + 1 if fig.get_suptitle() else 0
    panel_title = PANEL_TITLE if any(ax.get_title() for ax in fig.axes) else 0.0
    top = m["top"] + TITLE_LINE * title_lines + panel_title
    gap = m["gap"] + panel_title
    n_rows = len(fig.axes)
    panel = (height - top - m["bottom"] - (n_rows - 1) * gap) / n_rows
    fig.subplots_adjust(
        left=m["left"] / width,
        right=1.0 - m["right"] / width,
        bottom=m["bottom"] / height,
        top=1.0 - top / height,
        hspace=gap / panel,
    )


TITLE_LIMIT = 240
"""Characters of a scenario name or description in a figure title; longer ones are cut with '...'
(matplotlib lays a 1 MB title out for minutes)."""


def scenario_title(params: Mapping[str, Any] | None, what: str, *, width: int = 90) -> str:
    """``what`` and the scenario name that ``params`` may carry on the first line, its description
    wrapped to ``width`` characters below (``width=0``: no description, for small pictures); both
    cut to ``TITLE_LIMIT`` characters."""
    params = params or {}
    scenario, description = params.get("scenario"), params.get("description")
    title = " - ".join([what] + ([cut(str(scenario), TITLE_LIMIT)] if scenario else []))
    if description and width > 0:
        title += "\n" + textwrap.fill(cut(str(description), TITLE_LIMIT), width)
    return title


def save_figure(fig: Figure, path: Path, *, clear: bool = True) -> Path:
    """Write ``fig`` as PNG to ``path`` at ``DPI`` and (``clear``) release its drawing memory."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    if clear:
        fig.clear()
    return path


def finite_limits(values: np.ndarray, *, include: float | None = None, margin: float = 0.05) -> tuple[float, float]:
    """(low, high) around the finite ``values`` (and ``include``), widened by ``margin`` of the span."""
    finite = values[np.isfinite(values)]
    if include is not None:
        finite = np.append(finite, include)
    if finite.size == 0:
        return -1.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    pad = margin * (high - low) if high > low else 0.5
    return low - pad, high + pad
