"""The 3D figure of a run on a path other than the x-axis: the path, the end-effector
trajectory ``plant.p_e`` and the body (links from ``plant.p``, ``plant.q``, ``plant.theta``, as in
the animation) at a few instants; x and y at equal scale, z up (SPEC 1) and stretched when the
depth range is small (``MIN_Z_BOX``).

``write_path_figure(result, out_dir, params, usm_params)`` writes ``path_3d.png``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from components.paths import make_path
from components.reporting.canvas import agg_figure, save_figure, scenario_title
from components.reporting.scene_geometry import BODY_SIGNALS, TRAIL_SIGNAL, link_segments, path_points
from components.usm.params import UsmParams

N_BODIES = 6
"""How many instants the body is drawn at, spread over the run."""
MIN_Z_BOX = 0.3
"""The height of the box at least this fraction of its larger horizontal side: x and y are drawn at
equal scale, z stretched (and the title says by how much) when the run's depth range is smaller."""


def write_path_figure(
    result, out_dir: str | Path, params: Mapping[str, Any], usm_params: UsmParams | None = None
) -> Path | None:
    """Write ``out_dir/path_3d.png`` for ``params["path"]`` (None: no figure, the x-axis runs have
    the animation); None when the result has no ``plant.p_e``."""
    if params.get("path") is None or TRAIL_SIGNAL not in result:
        return None
    P = usm_params if usm_params is not None else UsmParams()
    p_e_I = result[TRAIL_SIGNAL]
    points = path_points(make_path(params["path"]), p_e_I)
    fig = agg_figure(7.0, 6.0)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.9), projection="3d")
    ax.plot(*points.T, color="0.3", linestyle="--", linewidth=1.2, label="path")
    if isinstance(params["path"], Mapping) and params["path"].get("type") == "waypoints":
        waypoints = np.asarray(params["path"]["points"], dtype=float)
        ax.scatter(*waypoints.T, color="0.3", s=12, label="waypoints")
    ax.plot(*p_e_I.T, color="C3", linewidth=1.0, label="end-effector")
    drawn = [points, p_e_I[np.all(np.isfinite(p_e_I), axis=1)]]
    if all(name in result for name in BODY_SIGNALS):
        body = [result[name] for name in BODY_SIGNALS]
        for k in np.linspace(0, len(result.t) - 1, N_BODIES).round().astype(int):
            if not all(np.isfinite(b[k]).all() for b in body):
                continue
            segments = link_segments(P, *(b[k] for b in body))
            for i, (start, end) in enumerate(segments):
                ax.plot(*np.column_stack([start, end]), color="C0" if i % 2 == 0 else "C1", linewidth=2.5)
            ax.text(*segments[0, 0], f" {result.t[k]:.0f} s", fontsize="x-small")
            drawn.append(segments.reshape(-1, 3))
    everything = np.concatenate(drawn)
    low, high = everything.min(axis=0) - 1.0, everything.max(axis=0) + 1.0
    for axis, set_limits in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_limits(low[axis], high[axis])
    spans = high - low
    z_box = max(spans[2], MIN_Z_BOX * max(spans[0], spans[1]))
    ax.set_box_aspect((spans[0], spans[1], z_box))
    stretch = z_box / spans[2]
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=30.0, azim=-60.0)
    ax.locator_params(nbins=5)
    ax.legend(loc="upper left", fontsize="x-small")
    what = "Path, end-effector and body" + (f" (z stretched {stretch:.1f}x)" if stretch > 1.01 else "")
    fig.suptitle(scenario_title(params, what), fontsize="small")
    return save_figure(fig, Path(out_dir) / "path_3d.png")
