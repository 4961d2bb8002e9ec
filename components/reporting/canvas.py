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
PNG_COMPRESSION = 1
"""zlib level of the PNG files: the same pixels as the default level 6 at 40 % less CPU of encoding
(about 15 ms a figure), files about 13 % larger."""


def agg_figure(width: float, height: float) -> Figure:
    """An empty figure of ``width`` x ``height`` inches at ``DPI`` on its own Agg canvas, without a
    layout engine (its artists are placed by the caller: ``stack_layout``)."""
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def new_figure(n_rows: int, *, width: float = 8.0, row_height: float = 2.6, sharex: bool = True) -> tuple[Figure, list]:
    """A figure of ``n_rows`` stacked panels (inches ``width`` x ``row_height`` each) and its axes,
    to be placed with ``stack_layout`` once the titles, labels and legend are set."""
    fig = agg_figure(width, row_height * n_rows + 0.8)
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


def stack_layout(fig: Figure, *, left: float = 0.0, right: float = 0.0, below_each: float = 0.0) -> None:
    """Place ``fig``'s stacked panels with the fixed ``STACK_MARGINS`` and room for as many lines of
    figure title as its ``suptitle`` has: the layout that constrained layout finds for these
    figures, without the measuring of every text it costs at each save. ``left`` [in] is the room
    left of the panels when more than ``STACK_MARGINS``' is needed, ``right`` [in] is added right of
    them (a legend beside them), ``below_each`` [in] below every panel (its own x tick labels, when
    the panels do not share x)."""
    width, height = fig.get_size_inches()
    m = STACK_MARGINS
    title_lines = fig.get_suptitle().count("\n") + 1 if fig.get_suptitle() else 0
    panel_title = PANEL_TITLE if any(ax.get_title() for ax in fig.axes) else 0.0
    top = m["top"] + TITLE_LINE * title_lines + panel_title
    gap = m["gap"] + panel_title + below_each
    bottom = m["bottom"] + below_each
    n_rows = len(fig.axes)
    panel = (height - top - bottom - (n_rows - 1) * gap) / n_rows
    fig.subplots_adjust(
        left=max(m["left"], left) / width,
        right=1.0 - (m["right"] + right) / width,
        bottom=bottom / height,
        top=1.0 - top / height,
        hspace=gap / panel,
    )


def size_of(artist, fig: Figure) -> tuple[float, float]:
    """(width, height) [in] that ``artist`` (a legend, a text) takes on ``fig``, as drawn on its Agg canvas."""
    box = artist.get_window_extent(fig.canvas.get_renderer())
    return box.width / fig.dpi, box.height / fig.dpi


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


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` at ``DPI`` (one draw: no tight bounding box), compressed at
    ``PNG_COMPRESSION``. A figure dropped afterwards needs no ``clear``: the garbage collector frees
    it whole, while clearing it would first rebuild the axes it removes (about 15 ms)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESSION})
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
