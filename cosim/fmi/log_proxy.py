"""The FMI 1.0/2.0 logger callback: printf-formatted, then handed to the adapter of its instance.

FMI 1.0 and 2.0 pass the logger a printf format and its variadic arguments (``"%s: %d values"``,
``name``, ``n``), which a ctypes callback cannot receive. fmpy puts its native proxy
(``fmpy.logging.addLoggerProxy``) in front: a C function that formats the message with
``vsnprintf`` (at most 2047 bytes) and calls one logger, the same for the whole process (the last
one registered). So ``connect`` registers one callback that lives as long as the process,
``_dispatch``, and each adapter's callbacks struct gets the proxy: a message reaches the adapter
of its FMI 2.0 ``componentEnvironment`` (a key handed out here) or, in FMI 1.0 (which has none), of
its instance name. A message of an instance no adapter claims (fmpy's own FMUs, whose messages
also pass through the proxy once cosim registered) is printed as fmpy's default logger prints it
(``fmpy.fmi1.printLogMessage``), so that fmpy's runs in the same process show what they show
without cosim.

Where the proxy is missing (no fmpy binary for the platform), ``_dispatch`` itself is the logger
and the format is logged as the text, as the Reference FMUs pass it.
"""

from __future__ import annotations

import ctypes
import itertools
import weakref
from typing import Any, Protocol


class Receiver(Protocol):
    def logger_message(self, status: int, category: bytes | None, message: bytes | None) -> None: ...


_receivers: weakref.WeakValueDictionary[Any, Receiver] = weakref.WeakValueDictionary()
_keys = itertools.count(1)


def _dispatch(environment: int | None, instance: bytes | None, status: int, category: bytes | None, message):
    receiver = _receivers.get(environment) if environment else None
    receiver = receiver if receiver is not None else _receivers.get(instance)
    if receiver is not None:
        receiver.logger_message(status, category, message)
    else:  # an FMU of fmpy's own, which fmpy's default callbacks log so
        from fmpy.fmi1 import printLogMessage

        printLogMessage(environment, instance, status, category, message or b"")


_callback = None
"""``_dispatch`` as a C function pointer, made at the first ``connect`` and never freed."""


def connect(callbacks: Any, receiver: Receiver, instance: str, fmi1: bool) -> None:
    """Make the fmpy callbacks struct ``callbacks`` (``fmi1CallbackFunctions`` or
    ``fmi2CallbackFunctions``) log formatted messages to ``receiver.logger_message`` (see the module
    docstring); its other fields are the caller's."""
    global _callback
    if fmi1:
        from fmpy.fmi1 import fmi1CallbackLoggerTYPE as logger_type
    else:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE as logger_type
    if _callback is None:
        _callback = logger_type(_dispatch)
    callbacks.logger = ctypes.cast(_callback, type(callbacks.logger))
    _receivers[instance.encode()] = receiver
    if not fmi1:
        key = next(_keys)
        _receivers[key] = receiver
        callbacks.componentEnvironment = key
    try:
        from fmpy.logging import addLoggerProxy
    except (ImportError, OSError, AttributeError):  # no proxy: the format is the text
        return
    addLoggerProxy(ctypes.byref(callbacks))
