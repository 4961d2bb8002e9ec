"""SIGINT and SIGTERM during a run or a sweep: caught while one goes on, the previous handlers back after.

Handlers can be installed in the main thread only; elsewhere (a run in a worker thread) the
catchers are inert and signals keep their previous meaning.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


class SignalCatcher:
    """A context manager installing ``handle`` for SIGINT and SIGTERM (when ``enabled`` and in the
    main thread); ``signum`` is the first signal caught."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self):
        if self.enabled:
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self.handle)
        return self

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def handle(self, signum: int, frame) -> None:
        raise NotImplementedError


class RunSignals(SignalCatcher):
    """The signals of one run (``cosim.runs.runner``). ``phase`` is "setup", "stepping", "writing" or
    "figures": while stepping the first signal asks the simulation to stop at its next step; in setup
    and figures (and at a second signal while stepping) ``KeyboardInterrupt`` is raised; while the
    results are written signals are only noted (``repeated`` says a second one came)."""

    def __init__(self, enabled: bool):
        super().__init__(enabled)
        self.repeated = False
        self.simulation = None
        self.phase = "setup"

    def handle(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            if self.phase == "stepping" and self.simulation is not None:
                self.simulation.request_stop()
                return
        else:
            self.repeated = True
        if self.phase in ("setup", "stepping", "figures"):
            raise KeyboardInterrupt


class SweepInterrupted(BaseException):
    """Raised by a sweep's signal handler (a BaseException, so no task's ``except Exception``
    swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class SweepSignals(SignalCatcher):
    """The signals of a sweep (``cosim.runs.sweep``): the first one ends the loop over the runs."""

    def handle(self, signum: int, frame) -> None:
        self.signum = self.signum or signum
        raise SweepInterrupted(signum)
