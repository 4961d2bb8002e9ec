"""Imported once by a sweep's fork server (``Study.worker_preload`` of diagrams/path_following.py),
before it forks the worker of each run: what every run would otherwise do at its start, done once.

* every numba kernel the blocks and the report call, loaded from its cache
  (``components.warmup.warm_up``; about 0.2 s a run);
* one small figure laid out and drawn as the report's are (the fonts, glyph and text caches).

A worker forked from the server inherits both. A warm-up that fails is reported on stderr and
changes nothing else: each run then does the same work itself (an exception here would end the
fork server and with it every run of the sweep).
"""

from __future__ import annotations

import sys


def warm_worker() -> None:
    """Load the kernels and draw one figure (see the module docstring)."""
    from components.reporting.canvas import new_figure, stack_layout
    from components.warmup import warm_up

    warm_up()
    fig, axes = new_figure(1)
    axes[0].plot([0.0, 1.0], [0.0, 1.0], label="warm-up")
    axes[0].legend(loc="best", fontsize="x-small")
    axes[0].set_title("warm-up", fontsize="medium")
    fig.suptitle("warm-up")
    stack_layout(fig)
    fig.canvas.draw()


try:
    warm_worker()
except Exception as exc:  # see the module docstring
    print(f"the sweep workers' warm-up failed ({type(exc).__name__}: {exc}); each run warms up itself", file=sys.stderr)
