"""Imported once by a sweep's fork server (``Study.worker_preload`` of diagrams/path_following.py),
before it forks the worker of each run: what every run would otherwise do at its start, done once.

* every numba kernel the blocks and the report call, loaded from its cache
  (``components.warmup.warm_up``; about 0.2 s a run);
* the run's figures drawn once from a made-up run (``warm_up_result``) and kept
  (``components.reporting.figures.keep_figures``): each run draws its own on those figures, their
  axes and ticks already made, with the fonts, glyph and text caches and the PNG writer loaded.

A worker forked from the server inherits both. A warm-up that fails is reported on stderr and
changes nothing else: each run then does the same work itself (an exception here would end the
fork server and with it every run of the sweep).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from cosim.master.result import Result


def warm_up_result(t_end: float = 200.0, n: int = 401) -> Result:
    """A made-up run over ``t_end`` [s] with every signal that ``figures.figure_specs`` draws, as
    wide as it draws them (sines; ``plant.q_e`` the identity quaternion, from which the pointing
    direction is derived)."""
    from components.reporting.figures import POINTING_SIGNAL, figure_specs

    widths: dict[str, int] = {}
    for spec in figure_specs({}):
        for panel in spec.panels:
            for curve in panel.curves:
                widths[curve.signal] = max(widths.get(curve.signal, 0), curve.column + 1)
    del widths[POINTING_SIGNAL]
    t = np.linspace(0.0, t_end, n)
    data = {name: np.sin(np.outer(t / t_end, np.arange(1, width + 1))) for name, width in widths.items()}
    data["plant.q_e"] = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return Result(t, data)


def warm_worker() -> None:
    """Load the kernels and draw the kept figures once (see the module docstring)."""
    from components.reporting import figures
    from components.reporting.canvas import save_figure
    from components.warmup import warm_up

    warm_up()
    kept = figures.keep_figures()
    try:
        result = warm_up_result()
        signals = figures.signals_with_derived(result)
        for spec in figures.figure_specs(signals):  # laid out on the kept figures, each size drawn once below
            figures.render(spec, result.t, signals, {"scenario": "warm-up", "description": "a warm-up"}, kept)
        with tempfile.TemporaryDirectory() as folder:
            for n_panels, (fig, _) in kept.items():
                save_figure(fig, Path(folder) / f"{n_panels}.png")
    except BaseException:
        figures.keep_figures(False)  # no half-drawn figure for the runs to draw on
        raise


try:
    warm_worker()
except Exception as exc:  # see the module docstring
    print(f"the sweep workers' warm-up failed ({type(exc).__name__}: {exc}); each run warms up itself", file=sys.stderr)
