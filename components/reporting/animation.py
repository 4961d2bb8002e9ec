"""3D animation (GIF) of the USM body moving along the path (the inertial x axis, z up; SPEC 1).

Each frame draws every link i as a segment from its frame origin p_i_I to p_i_I + l_i R_I_i e1
(the poses of (4.1)-(4.3) by ``components.usm.kinematics.link_poses`` from the recorded
``plant.p``, ``plant.q``, ``plant.theta``), the path, and the end-effector trail ``plant.p_e``
up to that time, with grey shadows of body, trail and path on the floor of the view for depth.
The view follows the body along x: x is drawn relative to the body's middle (the axis reads
``x - x_body``, the title gives ``x_body``), so axes, panes, ticks, path and legend are the same in
every frame. They are drawn once; each frame restores that background and draws only the body,
the trail and their shadows on it (blitting), then writes the time line of the title onto the
picture with PIL in matplotlib's font (DejaVu Sans at matplotlib's "small" size), about 5x
cheaper than matplotlib's text drawing; all frames share one palette: about 10x cheaper than
redrawing the 3D axes and quantizing every frame. The y and z ranges hold the
whole run and the path, with equal scale on all axes. Given the points of another path
(``path_points``), the view holds the whole run and that path instead, fixed (x is then
drawn relative to the middle of the whole view).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
from matplotlib.font_manager import FontProperties, findfont
from PIL import Image, ImageDraw, ImageFont

from components.reporting.canvas import DPI, agg_figure, finite_limits, scenario_title
from components.reporting.scene_geometry import BODY_SIGNALS, TRAIL_SIGNAL, link_segments
from components.usm.params import UsmParams

MIN_SPAN = 2.0  # m, smallest extent of a view axis
HEADING_Y = 0.9  # figure fraction of the time line's baseline, below the title
PALETTE_COLOURS = 255  # of the one GIF palette shared by every frame (256 at most)


def frame_samples(n_samples: int, n_frames: int) -> np.ndarray:
    """Indices of ``n_frames`` samples spread evenly from the first to the last (fewer if the
    result has fewer samples)."""
    if n_frames < 1:
        raise ValueError(f"n_frames must be at least 1, got {n_frames}")
    return np.unique(np.linspace(0, n_samples - 1, min(n_frames, n_samples)).round().astype(int))


class BodyView:
    """The figure of the animation; ``draw(k)`` shows sample k of ``result`` and ``frame()`` is the
    picture as an (height, width, 3) uint8 array.

    ``P`` gives the link lengths (default ``UsmParams()``), ``params`` may carry ``scenario`` and
    ``description`` for the title, ``size`` is (width, height) in pixels, ``samples`` the sample
    indices whose body poses are computed (default all): ``draw`` shows the body only at those;
    ``path_points`` ((n, 3) [m]) a path other than the x-axis, drawn as a polyline.
    The lines hold x - ``x_centre`` (the view's centre at the sample drawn last), y and z [m].
    """

    def __init__(
        self,
        result,
        P: UsmParams | None = None,
        params: Mapping[str, Any] | None = None,
        size: tuple[int, int] = (480, 360),
        samples: np.ndarray | None = None,
        path_points: np.ndarray | None = None,
    ):
        self.path_points = path_points
        self.P = P if P is not None else UsmParams()
        self.t = result.t
        self.title = scenario_title(params, "USM along the path", width=0)
        has_body = all(name in result for name in BODY_SIGNALS)
        body = tuple(result[name] for name in BODY_SIGNALS) if has_body else ()
        if has_body and body[2].shape[1] != self.P.n_joints:
            raise ValueError(
                f"plant.theta has {body[2].shape[1]} joint angles but the USM parameters "
                f"describe {self.P.n_joints} joints"
            )
        self.trail = result[TRAIL_SIGNAL] if TRAIL_SIGNAL in result else None
        samples = np.arange(len(self.t)) if samples is None else samples
        self.segments = {
            int(k): link_segments(self.P, *(s[k] for s in body))
            for k in samples
            if has_body and all(np.isfinite(s[k]).all() for s in body)
        }
        self.x_centre = 0.0

        self.fig = agg_figure(size[0] / DPI, size[1] / DPI)
        self.ax = self.fig.add_axes((0.0, 0.0, 1.0, 0.88), projection="3d")
        self.ax.set_xlabel("x - x_body [m]")
        self.ax.set_ylabel("y [m]")
        self.ax.set_zlabel("z [m]")
        self.ax.view_init(elev=25.0, azim=-60.0)
        self.ax.locator_params(nbins=4)
        self.ax.tick_params(labelsize="x-small", pad=0)
        self._set_extent()
        floor = self.z_limits[0]
        if self.path_points is None:
            path = np.array([[-self.half_x, 0.0, 0.0], [self.half_x, 0.0, 0.0]])
        else:
            path = self.path_points - np.array([self.x_centre, 0.0, 0.0])
        self.ax.plot(*path.T, color="0.4", linestyle="--", linewidth=1.0, label="path")
        shadow = {"color": "0.75", "linewidth": 1.0}
        self.ax.plot(path[:, 0], path[:, 1], np.full(len(path), floor), linestyle="--", **shadow)
        moving = {"animated": True}  # left out of the background, drawn by draw(k)
        (self.trail_line,) = self.ax.plot([], [], [], color="C3", linewidth=1.0, label="end-effector trail", **moving)
        (self.trail_shadow,) = self.ax.plot([], [], [], **shadow, **moving)
        (self.body_shadow,) = self.ax.plot([], [], [], **{**shadow, "linewidth": 3.0}, **moving)
        # links 1, 3, ... in C0 and 2, 4, ... in C1, each colour one line broken by NaN (few artists: cheap)
        self.link_lines = tuple(
            self.ax.plot([], [], [], color=color, linewidth=4.0, solid_capstyle="butt", **moving)[0]
            for color in ("C0", "C1")
        )
        self.ax.legend(loc="upper left", fontsize="x-small")
        self.fig.suptitle(self.title, fontsize="small", y=0.99)
        font = FontProperties(size="small")
        self.font = ImageFont.truetype(findfont(font), font.get_size_in_points() * DPI / 72.0)
        self.heading_at = (size[0] / 2, (1.0 - HEADING_Y) * size[1])  # [px] centre of its baseline
        self.heading = ""
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def _set_extent(self) -> None:
        """Fixed y and z ranges over the run and the path (y = z = 0); x window as wide as needed
        for equal scale; ``self.half_x`` is its half width [m]."""
        points = [np.zeros((1, 3)) if self.path_points is None else self.path_points]
        points += [seg.reshape(-1, 3) for seg in self.segments.values()]
        if self.trail is not None:
            points.append(self.trail)
        points = np.concatenate(points)
        include = 0.0 if self.path_points is None else None
        self.y_limits = finite_limits(points[:, 1], include=include)
        self.z_limits = finite_limits(points[:, 2], include=include)
        spans = [max(high - low, MIN_SPAN) for low, high in (self.y_limits, self.z_limits)]
        self.y_limits, self.z_limits = [
            ((low + high - s) / 2, (low + high + s) / 2)
            for (low, high), s in zip((self.y_limits, self.z_limits), spans)
        ]
        body_length = float(np.sum(self.P.link_lengths))
        self.half_x = max(spans[0], 1.5 * body_length) / 2
        if self.path_points is not None:  # a fixed view of the whole run
            x_low, x_high = finite_limits(points[:, 0])
            self.half_x = max(x_high - x_low, MIN_SPAN) / 2
            self.x_centre = (x_low + x_high) / 2
        self.ax.set_xlim(-self.half_x, self.half_x)
        self.ax.set_ylim(*self.y_limits)
        self.ax.set_zlim(*self.z_limits)
        self.ax.set_box_aspect((2 * self.half_x, spans[0], spans[1]))

    def centre_x(self, k: int) -> float:
        """The x [m] the view is centred on at sample k: the body's middle, else the end-effector,
        else (non-finite samples) where it was last; with ``path_points`` the fixed centre."""
        if self.path_points is not None:
            return self.x_centre
        if k in self.segments:
            self.x_centre = float(self.segments[k][:, :, 0].mean())
        elif self.trail is not None and np.isfinite(self.trail[k, 0]):
            self.x_centre = float(self.trail[k, 0])
        return self.x_centre

    def draw(self, k: int) -> None:
        """Show sample k on the background: links, trail up to k, their shadows on the floor
        z = lower z limit, the time and the body's x in the title."""
        shift = np.array([self.centre_x(k), 0.0, 0.0])
        floor = self.z_limits[0]
        if self.trail is not None:
            trail = self.trail[: k + 1] - shift
            self.trail_line.set_data_3d(trail[:, 0], trail[:, 1], trail[:, 2])
            self.trail_shadow.set_data_3d(trail[:, 0], trail[:, 1], np.full(len(trail), floor))
        segments = self.segments[k] - shift if k in self.segments else np.empty((0, 2, 3))  # none: not finite
        for first, line in enumerate(self.link_lines):
            broken = np.concatenate([segments[first::2], np.full((len(segments[first::2]), 1, 3), np.nan)], axis=1)
            line.set_data_3d(*broken.reshape(-1, 3).T)
        outline = np.vstack([segments[:, 0], segments[-1:, 1]])
        self.body_shadow.set_data_3d(outline[:, 0], outline[:, 1], np.full(len(outline), floor))
        self.heading = f"t = {self.t[k]:.1f} s, x_body = {self.x_centre:.1f} m"
        self.fig.canvas.restore_region(self.background)
        for line in (self.trail_line, self.trail_shadow, self.body_shadow, *self.link_lines):  # as a full draw
            self.ax.draw_artist(line)

    def picture(self) -> Image.Image:
        """The picture drawn last with the time line ``heading`` of its title, an RGB image."""
        canvas = self.fig.canvas
        picture = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        picture = picture.convert("RGB")
        ImageDraw.Draw(picture).text(self.heading_at, self.heading, fill=(0, 0, 0), font=self.font, anchor="ms")
        return picture

    def frame(self) -> np.ndarray:
        """``picture()`` as an (height, width, 3) uint8 array."""
        return np.asarray(self.picture())


def write_animation(
    result,
    out_dir: str | Path,
    params: Mapping[str, Any] | None = None,
    usm_params: UsmParams | None = None,
    *,
    n_frames: int = 120,
    size: tuple[int, int] = (480, 360),
    fps: int = 15,
    path_points: np.ndarray | None = None,
) -> Path | None:
    """Write ``out_dir/animation.gif``: ``n_frames`` frames (fewer if the result has fewer samples)
    of ``size`` pixels (width, height) at ``fps`` frames per second, as the module docstring says.
    ``usm_params`` gives the link lengths (default ``UsmParams()``; the heavy variant has the same
    geometry); ``path_points`` as ``BodyView``'s. Returns None, writing nothing, when the result
    has neither the body signals (``plant.p``, ``plant.q``, ``plant.theta``) nor the trail (``plant.p_e``)."""
    if len(size) != 2 or min(size) < 16:
        raise ValueError(f"size must be (width, height) of at least 16 pixels each, got {size}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if not all(name in result for name in BODY_SIGNALS) and TRAIL_SIGNAL not in result:
        return None
    samples = frame_samples(len(result.t), n_frames)
    view = BodyView(result, usm_params, params, size, samples, path_points)
    pictures = []
    for k in samples:
        view.draw(int(k))
        pictures.append(view.picture())
    view.fig.clear()
    path = Path(out_dir) / "animation.gif"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_gif(pictures, path, fps)
    return path


def write_gif(pictures: list[Image.Image], path: Path, fps: float) -> None:
    """Write the RGB ``pictures`` as a looping GIF at ``fps``, every frame mapped without dithering
    onto one palette made from the first and the last picture (where the body and the whole trail
    are), which is deterministic and far cheaper than a palette per frame."""
    first, last = pictures[0], pictures[-1]
    both = Image.new("RGB", (first.width, first.height + last.height))
    both.paste(first, (0, 0))
    both.paste(last, (0, first.height))
    palette = both.quantize(PALETTE_COLOURS)
    frames = [p.quantize(palette=palette, dither=Image.Dither.NONE) for p in pictures]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
