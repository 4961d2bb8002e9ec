"""The errors of the FMU layer: each names the FMU file and the instance (block) it concerns."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import CosimError


class FmuError(CosimError):
    """A problem with an FMU; ``fmu`` is the file and ``instance`` the block (instance) name (None
    for an FMU looked at without an instance: ``cosim info``, ``cosim validate``)."""

    def __init__(self, message: str, *, fmu: str | Path, instance: str | None = None):
        self.fmu = str(fmu)
        self.instance = instance
        super().__init__(f"FMU '{self.fmu}'{f' (instance {instance!r})' if instance is not None else ''}: {message}")


class FmuFileError(FmuError):
    """The file is not a usable FMU (no zip, no modelDescription.xml, unknown FMI version, no binary
    for this platform, unsafe archive entries, ...)."""


class FmuUnsupportedError(FmuFileError):
    """The FMU is valid but needs a feature that FmuBlock does not provide (FMI 3.0 clocks,
    scheduled execution, the interface kind asked for, ...); the message names the feature."""


class FmuVariableError(FmuError):
    """A variable or parameter that was asked for does not exist in the FMU, has the wrong size or
    type, or cannot be set now (a fixed parameter during a run)."""


class FmuCallError(FmuError):
    """An FMI function failed; ``call`` is its name (e.g. ``fmi2DoStep``), ``status`` the FMI status
    it returned (2 discard, 3 error, 4 fatal; None when it failed before returning one)."""

    def __init__(self, message: str, *, fmu: str | Path, instance: str, call: str, status: int | None = None):
        self.call = call
        self.status = status
        super().__init__(f"{call} failed: {message}", fmu=fmu, instance=instance)


class FmuSolverError(FmuError):
    """Integrating a model-exchange FMU failed: the solver gave up, or event iteration did not
    converge; the message names the time and the solver."""
