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


def new_figure(n_rows: int, *, width: float = 8.0, row_height: float = 2.6, sharex: bool = True) -> tuple[Figure, list]:
    """A figure of ``n_rows`` stacked panels (inches ``width`` x ``row_height`` each) and its axes."""
    fig = agg_figure(width, row_height * n_rows + 0.8)
    axes = fig.subplots(n_rows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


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
    """Write ``fig`` as PNG to ``path`` at ``DPI`` and release its drawing memory."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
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
