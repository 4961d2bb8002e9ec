"""A one-line progress bar for runs on a terminal, shown only when a run lasts a few seconds."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Call with ``(done, total)`` (simulated seconds, or scenarios with ``unit=""``); draws on
    ``stream`` if it is a terminal, after ``delay`` seconds."""

    def __init__(
        self, stream: TextIO | None = None, *, delay: float = 2.0, width: int = 30, label: str = "", unit: str = "s"
    ):
        self.stream = stream or sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.delay, self.width, self.label, self.unit = delay, width, label, unit
        self.start: float | None = None  # time and progress of the first report: the ETA is
        self._first = 0.0  # extrapolated from the progress since then, not since setup
        self._last_draw = 0.0
        self._drawn = False
        self._latest = (0.0, 0.0)  # the last (done, total) reported, drawn or not

    def __call__(self, t: float, t_end: float) -> None:
        if not self.enabled:
            return
        self._latest = (t, t_end)
        now = time.perf_counter()
        if self.start is None:
            self.start, self._first = now, (t / t_end if t_end > 0 else 1.0)
        elapsed = now - self.start
        if elapsed < self.delay or now - self._last_draw < 0.1:
            return
        self._last_draw = now
        self._draw(t, t_end, elapsed)

    def _draw(self, t: float, t_end: float, elapsed: float) -> None:
        frac = min(max(t / t_end if t_end > 0 else 1.0, 0.0), 1.0)
        filled = int(round(frac * self.width))
        gained = frac - self._first
        eta = elapsed * (1.0 - frac) / gained if gained > 0 else float("inf")
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(
            f"\r{self.label}[{bar}] {100 * frac:5.1f}%  {t:.4g}/{t_end:.4g} {self.unit}  eta {eta:4.0f} s"
        )
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line, first drawing the last progress reported (throttling may have
        skipped it)."""
        if self._drawn:
            self._draw(*self._latest, time.perf_counter() - (self.start or 0.0))
            self.stream.write("\n")
            self.stream.flush()
