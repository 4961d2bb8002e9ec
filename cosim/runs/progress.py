"""Progress on the terminal: a one-line bar of a run (``ProgressBar``, shown only when the run lasts a
few seconds), and the progress of a sweep (``SweepProgress``: one bar, or one line per finished run
in a log)."""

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


class SweepProgress:
    """The progress of a sweep, called as ``progress(name, value, done, total)`` (``cosim.runs.sweep``):
    on a terminal one bar for the whole sweep (runs done of total, failed, ETA), redrawn in place;
    elsewhere (a log file, CI) one line per finished run: ``[done/total] NAME status (simulation T
    s)`` (setup and stepping, not the figures), its error if it did not complete, and the ETA. The
    ETA is the mean time per finished run so far times the runs left (runs in parallel finish
    faster, and so does the mean)."""

    def __init__(self, stream: TextIO | None = None, *, width: int = 30, clock=time.monotonic):
        self.stream = stream or sys.stderr
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.width, self.clock = width, clock
        self.start = clock()
        self.done = self.total = self.failed = 0
        self._drawn = False

    def __call__(self, name: str | None, value, done: int, total: int) -> None:
        if name is None:
            self.start, self.total = self.clock(), total
            if self.terminal and total:
                self._draw()
            return
        self.done, self.total = done, total
        status = value.get("status", "completed") if isinstance(value, dict) else "failed"
        self.failed += status != "completed"
        if self.terminal:
            self._draw()
        else:
            self.stream.write(self._line(name, value, status) + "\n")
            self.stream.flush()

    def eta(self) -> float | None:
        """Seconds until the last run is expected to finish (None before the first one)."""
        if not self.done:
            return None
        return (self.clock() - self.start) / self.done * (self.total - self.done)

    def _eta_text(self) -> str:
        eta = self.eta()
        return "eta --" if eta is None else f"eta {eta:.0f} s"

    def _draw(self) -> None:
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        failed = f", {self.failed} failed" if self.failed else ""
        self.stream.write(f"\rsweep [{bar}] {self.done}/{self.total} done{failed}  {self._eta_text()} ")
        self.stream.flush()
        self._drawn = True

    def _line(self, name: str, value, status: str) -> str:
        took = ""
        if isinstance(value, dict) and isinstance(value.get("wall_time_s"), (int, float)):
            took = f" (simulation {value.get('setup_s', 0.0) + value['wall_time_s']:.1f} s)"
        error = ""
        if status != "completed" and isinstance(value, dict) and value.get("error"):
            error = ": " + " ".join(str(value["error"]).split())[:200]
        width = len(str(self.total))
        return f"[{self.done:>{width}}/{self.total}] {name} {status}{took}{error}  ({self._eta_text()})"

    def close(self) -> None:
        """End the bar's line on a terminal."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
