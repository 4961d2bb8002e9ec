"""``RunOptions``: everything one run of a diagram file takes besides the file and its output folder.

Two kinds of option, one object:

* **what is run** (``CONFIG_FIELDS``): the scenario, ``--set`` overrides, end time, step, swapped
  FMUs, loop solver, FMU isolation, extra plots, recorded signals, result file formats, the input
  file, the scenario events file and the inputs' start values. They make
  the run's ``config`` (``cosim.runs.configuration``), which summary.json records and ``--resume``
  compares, so a resumed run takes them from its checkpoint and refuses new ones. The formats are
  among them although they change no number: they change which result files a run folder holds, and
  ``cosim sweep --resume`` must not skip a completed run whose folder lacks the file now asked for;
* **how it is carried out**: progress callback, checkpoint period, signal handling, which figures
  are drawn, real-time pacing, the parameter-study point that named the run, the FMU log level.
  They change no result.

``run_file(path, options, out=..., **changes)``, ``resume_run`` and ``sweep_file`` take one, or its
fields as keywords (``run_file(path, t_end=5.0)``), or both: the keywords replace the fields.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from cosim.errors import CosimError, brief
from cosim.fmi.logs import LEVELS

CONFIG_FIELDS = (
    "scenario",
    "overrides",
    "t_end",
    "step",
    "swaps",
    "loop_solver",
    "isolate_fmus",
    "plot",
    "record",
    "formats",
    "inputs",
    "scenario_events",
    "starts",
)
"""The fields that say what is run (see the module docstring)."""

FORMATS = ("npz", "csv", "mat", "h5")
"""The result file formats (``--format``): ``result.npz``, ``result.csv``, ``result.mat``, ``result.h5``."""
DEFAULT_FORMATS = ("npz", "csv")


def seconds(what: str, value: Any, *, positive: bool = True) -> float:
    """``value`` as a finite number of seconds (> 0 when ``positive``); ``what`` names it in the error."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0):
        raise CosimError(
            f"{what} must be a {'positive, ' if positive else ''}finite number of seconds, got {brief(value)}"
        )
    return float(value)


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """The options of one run; every one checked when the object is made (``CosimError``).

    What is run:

    * ``scenario``: the diagram file's scenario to run (None: ``build``'s defaults);
    * ``overrides``: parameter values over the scenario's (``--set NAME=VALUE``);
    * ``t_end``, ``step`` [s]: end time and communication step (None: the file's ``SIMULATION``);
    * ``swaps``: block name -> FMU file replacing that block (``--swap``, ``--plant``);
    * ``loop_solver``: a ``cosim.LoopSolver`` for algebraic loops (None: loops are an error);
    * ``isolate_fmus``: host each swapped-in FMU in a child process (a crash is then an error);
    * ``plot``: signal names or glob patterns also drawn into ``plot.png``;
    * ``record``: the outputs recorded, names or glob patterns (None: the file's
      ``SIMULATION['record']``, else every output), for system files as for diagram files;
    * ``formats``: the result files written, of ``FORMATS`` (``--format npz,csv,mat,h5``);
    * ``inputs``: a CSV file feeding unconnected inputs over time (``--input``,
      ``cosim.runs.input_file``);
    * ``scenario_events``: a libcosim scenario file (JSON or YAML) of timed events
      (``--scenario-events``, ``cosim.runs.events``);
    * ``starts``: start values of unconnected inputs, "block.input" -> value (``--start``).

    How it is carried out:

    * ``progress(t, t_end)``: called after every step;
    * ``checkpoint_every`` [s of wall time]: period of ``checkpoint.pkl`` (one is always written
      when the run is interrupted);
    * ``handle_signals``: SIGINT/SIGTERM stop the run at its next step (``cosim run`` does this);
    * ``figures_when_stopped``: draw figures for an interrupted or failed run too;
    * ``sweep_report``: draw the study's ``sweep_report`` (a run of a sweep), if it has one;
    * ``real_time``: pace the run to wall-clock time, FACTOR simulated seconds per second of wall
      time (``--real-time [FACTOR]``, ``cosim.runs.pacing``; None: as fast as it goes);
    * ``study_parameters``: the parameter-study point that named the run, into summary.json as is;
    * ``log_level``: "info", "warning" or "error": the FMUs' messages from it up go to ``fmu.log``
      and standard error (``cosim.fmi.logs``).
    """

    scenario: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    t_end: float | None = None
    step: float | None = None
    swaps: Mapping[str, str | Path] = field(default_factory=dict)
    loop_solver: Any = None
    isolate_fmus: bool = False
    plot: tuple[str, ...] | None = None
    record: tuple[str, ...] | None = None
    formats: tuple[str, ...] = DEFAULT_FORMATS
    inputs: str | Path | None = None
    scenario_events: str | Path | None = None
    starts: Mapping[str, Any] = field(default_factory=dict)

    progress: Callable[[float, float], None] | None = None
    checkpoint_every: float | None = None
    handle_signals: bool = False
    figures_when_stopped: bool = True
    sweep_report: bool = False
    real_time: float | None = None
    study_parameters: Mapping[str, Any] | None = None
    log_level: str = "warning"

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the checked values replace the given ones once, here
        if self.scenario is not None and not isinstance(self.scenario, str):
            raise CosimError(f"--scenario takes a scenario name, got {brief(self.scenario)}")
        set_(self, "overrides", dict(self.overrides or {}))
        set_(self, "swaps", dict(self.swaps or {}))
        for name, flag in (("t_end", "--t-end"), ("step", "--step"), ("checkpoint_every", "--checkpoint-every")):
            if getattr(self, name) is not None:
                set_(self, name, seconds(flag, getattr(self, name)))
        set_(self, "plot", _patterns("--plot", self.plot))
        set_(self, "record", _patterns("--record", self.record))
        set_(self, "formats", result_formats(self.formats))
        set_(self, "starts", dict(self.starts or {}))
        for name in ("inputs", "scenario_events"):
            if getattr(self, name) is not None:
                set_(self, name, Path(getattr(self, name)))
        if self.inputs is not None and self.inputs.suffix.lower() in (".json", ".yaml", ".yml"):
            raise CosimError(
                f"--input takes a CSV file of input signals; '{self.inputs}' is a scenario of events: "
                "give it with --scenario-events"
            )
        if self.real_time is not None:
            ok = isinstance(self.real_time, (int, float)) and not isinstance(self.real_time, bool)
            if not ok or not math.isfinite(self.real_time) or self.real_time <= 0:
                raise CosimError(
                    f"--real-time takes a positive, finite factor (simulated s per wall-clock s), "
                    f"got {brief(self.real_time)}"
                )
            set_(self, "real_time", float(self.real_time))
        if self.log_level not in LEVELS:
            raise CosimError(f"--log-level must be one of {', '.join(LEVELS)}, got {brief(self.log_level)}")

    @classmethod
    def of(cls, options: "RunOptions | None", changes: Mapping[str, Any]) -> "RunOptions":
        """``options`` (None: the defaults) with the fields named in ``changes`` replaced."""
        return dataclasses.replace(options if options is not None else cls(), **changes)

    def given_config(self) -> list[str]:
        """The what-is-run fields that differ from their defaults (refused by ``resume_run``)."""
        defaults = RunOptions()
        return [name for name in CONFIG_FIELDS if getattr(self, name) != getattr(defaults, name)]


def _patterns(flag: str, patterns: Any) -> tuple[str, ...] | None:
    if patterns is None:
        return None
    if isinstance(patterns, str):
        patterns = [patterns]
    if not all(isinstance(p, str) and p for p in patterns):
        raise CosimError(f"{flag} takes signal names or glob patterns, got {brief(patterns)}")
    return tuple(patterns)


def result_formats(formats: Any) -> tuple[str, ...]:
    """``formats`` ("csv,mat" or a sequence of names, of ``FORMATS``) as a tuple without repeats."""
    if isinstance(formats, str):
        formats = formats.split(",")
    names = [f.strip().lower() if isinstance(f, str) else f for f in (formats or ())]
    unknown = [f for f in names if f not in FORMATS]
    if unknown or not names:
        raise CosimError(
            f"--format takes a comma-separated list of {', '.join(FORMATS)}; got {brief(formats)}"
            + (f" ({', '.join(map(brief, unknown))} unknown)" if unknown else "")
        )
    return tuple(dict.fromkeys(names))
