"""FMU log messages: every message an FMU passes to its logger callback, with its status and
category, as a record of the Python logger ``cosim.fmi.logs``.

==============================  ==============  ====================================
FMI status of the message       log level       ``--log-level`` that shows it
==============================  ==============  ====================================
OK (and FMI 2.0 Pending)        INFO            info
Warning, Discard                WARNING         info, warning (the default)
Error, Fatal                    ERROR           info, warning, error
==============================  ==============  ====================================

A record's ``fmu_instance``, ``fmu_status`` (the status's name, "Warning"; ``fmu_status_code``
the number) and ``fmu_category``
(the FMU's log category, "logStatusWarning"; "" in FMI 1.0 when the FMU gives none) are set;
its message is the FMU's text, whitespace collapsed. ``capture(path, level)`` writes the records
at ``level`` and above, one line each, to a file (a run's ``fmu.log``) and to standard error for
the time of a ``with`` block. An FMU passes messages of status OK only when debug logging is on
(``FmuBlock(..., debug_logging=True)`` or a list of its log categories); warnings and errors it
passes always.
"""

from __future__ import annotations

import contextlib
import logging
import logging.handlers
import sys
from pathlib import Path
from typing import Iterator

LOGGER = logging.getLogger(__name__)  # "cosim.fmi.logs"
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_STATUS_LEVELS = (logging.INFO, logging.WARNING, logging.WARNING, logging.ERROR, logging.ERROR, logging.INFO)
LEVELS = {"info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}
"""``--log-level`` names -> logging levels."""
LINE = "%(fmu_status)s [%(fmu_instance)s] %(fmu_category)s: %(message)s"
"""One message in ``fmu.log`` and on the terminal: ``Warning [plant] logStatusWarning: ...``."""


def status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def emit(instance: str, status: int, category: str, text: str) -> None:
    """Log one FMU message (see the module docstring)."""
    level = _STATUS_LEVELS[status] if 0 <= status < len(_STATUS_LEVELS) else logging.ERROR
    if LOGGER.isEnabledFor(level):
        extra = {
            "fmu_instance": instance,
            "fmu_status": status_name(status),
            "fmu_status_code": status,
            "fmu_category": category,
        }
        LOGGER.log(level, "%s", text, extra=extra)


def level_of(name: str) -> int:
    """The logging level of a ``--log-level`` name; ValueError naming the choices."""
    try:
        return LEVELS[name]
    except KeyError:
        raise ValueError(f"log level must be one of {', '.join(LEVELS)}, got {name!r}") from None


@contextlib.contextmanager
def capture(path: str | Path | None, level: str = "warning", terminal: bool = True) -> Iterator[None]:
    """Write the FMU messages at ``level`` ("info", "warning", "error") and above to the file
    ``path`` (None: none) and (``terminal``) to standard error while the block runs. The file is
    created at the first message only (or appended to), so a new one exists afterwards exactly when
    some message reached it; it is written message by message (not atomically: a killed run keeps
    what its FMUs said), and opened anew when it was removed meanwhile (a run clearing its folder
    after building its diagram, ``cosim.runs.runner``: messages of the build are then lost from
    the file, not from the terminal)."""
    threshold = level_of(level)
    handlers: list[logging.Handler] = []
    if path is not None:
        handlers.append(logging.handlers.WatchedFileHandler(path, mode="a", encoding="utf-8", delay=True))
    if terminal:
        handlers.append(logging.StreamHandler(sys.stderr))
    for handler in handlers:
        handler.setLevel(threshold)
        handler.setFormatter(logging.Formatter(LINE))
        LOGGER.addHandler(handler)
    previous = LOGGER.level
    LOGGER.setLevel(min(threshold, previous) if previous else threshold)
    LOGGER.propagate = False  # the messages go where this says, not also to the root logger
    try:
        yield
    finally:
        for handler in handlers:
            LOGGER.removeHandler(handler)
            handler.close()
        LOGGER.setLevel(previous)
        LOGGER.propagate = not LOGGER.handlers
