"""Timed events of a run: at time t [s], set an input or a parameter of a block to a value.

Two sources, one ``Event`` list (``cosim.runs.event_schedule`` applies it):

* a TOML scenario's ``[[events]]`` tables (``cosim.runs.scenarios``)::

      [[events]]
      time = 2.0                               # [s]
      set = { "gain.k" = 3.0, "plant.u" = 1 }  # "block.name" = value

* a libcosim scenario file, JSON or YAML, as OSP's demo cases ship them (``cosim run
  --scenario-events FILE``): ``events``, a list of ``{time, model, variable, action, value}``
  (``model``, ``variable`` and ``action`` may come from ``defaults``); ``action`` is
  ``override`` (set to ``value``), ``bias`` (set to the value before the first event plus
  ``value``) or ``reset`` (back to the value before the first event); ``model`` names a
  simulator of the system (its block), ``variable`` one of its FMU's variables; ``description``
  is not used. As libcosim's scenario manager does, times count from the run's start t0 (where
  libcosim loads the scenario), and once every event has been applied and ``end`` [s] (the
  scenario's own end, not the run's) is reached, every variable the scenario set is reset (at the
  later of ``end`` and one step after the last event; without ``end``, one step after the last
  event): a scenario's changes last until its end.

Every problem is a ``CosimError`` naming the file, the event (numbered from 1) and the key.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping

from cosim.errors import CosimError, brief, cut

ACTIONS = ("override", "bias", "reset")
LIBCOSIM_KEYS = ("time", "model", "variable", "action", "value")
LIBCOSIM_SUFFIXES = (".json", ".yaml", ".yml")


@dataclass(frozen=True)
class Event:
    """At ``time`` [s] set ``name`` ("block.input" or "block.parameter") by ``action`` with
    ``value`` (None for reset); ``where`` names the file and event in errors."""

    time: float
    name: str
    value: Any
    action: str = "override"
    where: str = ""

    def as_config(self) -> dict[str, Any]:
        """The event as a run's config holds it (plain JSON)."""
        return asdict(self)

    @classmethod
    def from_config(cls, data: Mapping[str, Any]) -> "Event":
        return cls(**data)


def _time(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CosimError(f"{where}: time must be a finite number of seconds, got {brief(value)}")
    return float(value)


def _value(where: str, value: Any) -> Any:
    """An event's value: a number, boolean, text or list of numbers."""
    plain = isinstance(value, (bool, int, float, str))
    numbers = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not (plain or numbers) or (isinstance(value, float) and not math.isfinite(value)):
        raise CosimError(
            f"{where}: value must be a finite number, a boolean, text or a list of numbers, got {brief(value)}"
        )
    return value


def toml_events(tables: Any, source: str) -> list[Event]:
    """The ``[[events]]`` of a TOML scenario (``source`` names its file) as events."""
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise CosimError(f"'{source}': events must be [[events]] tables, got {brief(tables)}")
    events = []
    for i, table in enumerate(tables, start=1):
        where = f"'{source}', [[events]] {i}"
        unknown = sorted(set(table) - {"time", "set"})
        if unknown:
            raise CosimError(f"{where}: unknown key(s) {', '.join(unknown)} (an event has time and set)")
        if "time" not in table or "set" not in table:
            raise CosimError(f'{where}: an event needs time [s] and set = {{"block.name" = value, ...}}')
        time = _time(where, table["time"])
        assignments = table["set"]
        if not isinstance(assignments, dict) or not assignments:
            raise CosimError(f'{where}: set must be a table of "block.name" = value, got {brief(assignments)}')
        for name, value in assignments.items():
            events.append(Event(time, name, _value(f"{where}, '{name}'", value), "override", f"{where}, '{name}'"))
    return events


def read_libcosim_events(path: str | Path, t0: float, step: float) -> list[Event]:
    """The events of a libcosim scenario file (JSON, or YAML: needs PyYAML) of a run from ``t0``
    [s] with the communication step ``step`` [s], its resets at its end included; see the module
    docstring."""
    path = Path(path)
    if path.suffix.lower() not in LIBCOSIM_SUFFIXES:
        raise CosimError(
            f"scenario events file '{path}' must be JSON (.json) or YAML (.yaml, .yml), as libcosim reads them"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CosimError(
            f"cannot read scenario events file '{path}': {getattr(exc, 'strerror', None) or exc}"
        ) from None
    data = _parse(path, text)
    if not isinstance(data, dict) or not isinstance(data.get("events"), list):
        raise CosimError(
            f"scenario events file '{path}': needs a list 'events' at the top, got {cut(brief(data), 200)}"
        )
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict) or set(defaults) - {"model", "variable", "action"}:
        raise CosimError(
            f"scenario events file '{path}': defaults may give model, variable and action, got {brief(defaults)}"
        )
    events = []
    for i, entry in enumerate(data["events"], start=1):
        where = f"'{path}', event {i}"
        if not isinstance(entry, dict):
            raise CosimError(f"{where}: an event is a mapping of {', '.join(LIBCOSIM_KEYS)}, got {brief(entry)}")
        unknown = sorted(set(entry) - set(LIBCOSIM_KEYS))
        if unknown:
            raise CosimError(
                f"{where}: unknown key(s) {', '.join(map(str, unknown))} (known: {', '.join(LIBCOSIM_KEYS)})"
            )
        given = {**defaults, **entry}
        missing = [key for key in ("time", "model", "variable", "action") if key not in given]
        if missing:
            raise CosimError(f"{where}: no {', '.join(missing)}, neither in the event nor in defaults")
        action = given["action"]
        if action not in ACTIONS:
            raise CosimError(f"{where}: action {brief(action)} is none of {', '.join(ACTIONS)}")
        if action != "reset" and "value" not in given:
            raise CosimError(f"{where}: action {action} needs a value")
        name = f"{_block_name(given['model'])}.{given['variable']}"
        value = None if action == "reset" else _value(f"{where}, value", given["value"])
        time = t0 + _time(where, given["time"])
        events.append(Event(time, name, value, action, f"{where} ({given['model']}.{given['variable']})"))
    return events + _cleanup(path, data, events, t0, step)


def _cleanup(path: Path, data: Mapping[str, Any], events: list[Event], t0: float, step: float) -> list[Event]:
    """The resets of every variable ``events`` set, at the scenario's end (see the module docstring)."""
    if not events:
        return []
    end = t0 + _time(f"'{path}', end", data["end"]) if data.get("end") is not None else None
    after_last = max(event.time for event in events) + step
    time = after_last if end is None else max(end, after_last)
    names = dict.fromkeys(event.name for event in events)
    return [Event(time, name, None, "reset", f"'{path}', the scenario's end (reset of {name})") for name in names]


def _block_name(model: Any) -> str:
    """The block a libcosim simulator name becomes (``cosim.ssp.read`` makes names identifiers)."""
    from cosim.fmi.variables import port_name

    return port_name(str(model))


def _parse(path: Path, text: str) -> Any:
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise CosimError(f"scenario events file '{path}': not valid JSON: {exc}") from None
    try:
        import yaml
    except ImportError:
        raise CosimError(
            f"reading the YAML scenario events file '{path}' needs PyYAML (pip install 'usm-cosim[yaml]'); "
            "JSON needs nothing"
        ) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CosimError(f"scenario events file '{path}': not valid YAML: {cut(str(exc), 300)}") from None
