"""Events (``cosim.runs.events``) applied to a built diagram during a run.

* **When.** An event at time t is applied at the communication point t, before the step from t
  (as libcosim's scenario manager applies it when that step commences): the outputs recorded at
  t are those before it. t must be a communication point ``t0 + k * step`` (to the grid's rounding,
  ``cosim.core.clock``): one off the grid is an error naming the event, the step and the two
  nearest points, not rounded, so that no event moves silently. An event before t0 is an error; one
  after the run's end is never applied.
* **Inputs.** Events that set an unconnected input become the rows of one
  ``cosim.library.TableInput`` (``events``) that holds each such input from its start value
  (``--start``, a TOML scenario's ``start``, the FMU's start) and connects to it: the inputs are
  recorded (``events.NAME``), checkpointed and resumed as any block's outputs. A connected input
  is an error naming the event and its source.
* **Parameters.** Events that set a parameter call ``Block.set_parameter`` (an FMU's: tunable
  ones only, ``cosim.fmi.block.FmuBlock.set_parameter``; checked before the run starts) between two
  ``Simulation.run`` calls. A resumed run starts with no event applied, so at its first
  communication point ``fire`` applies every parameter event before it again, in time order, after
  the checkpoint is restored: the blocks take the values they had (an FMU's state holds them
  already), and the run goes on bit for bit (tests/test_runs_inputs.py).
* **Actions.** override sets the value; bias sets the value before the first event plus the
  event's; reset sets the value before the first event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from cosim.core.clock import TIME_TOLERANCE, time_reached
from cosim.core.diagram import Diagram
from cosim.errors import CosimError, brief
from cosim.runs.events import Event
from cosim.runs.input_file import free_name, table_block
from cosim.runs.targets import InputTarget, input_target, parameter_of


@dataclass
class _Planned:
    event: Event
    apply: Callable[[], None]
    done: bool = False


class EventSchedule:
    """The parameter events of a run, in time order (ties: as given), and the ``events`` block of
    its input events, added to ``diagram``; every event checked against ``diagram`` and the grid
    ``t0 + k * step`` [s] here (``CosimError`` naming the event)."""

    def __init__(self, diagram: Diagram, events: list[Event], t0: float, step: float, default_block: str | None = None):
        self.planned: list[_Planned] = []
        inputs: list[tuple[Event, InputTarget]] = []
        for event in events:
            _check_grid(event, t0, step)
            try:
                target = input_target(diagram, event.name, default_block)
            except CosimError as exc:
                raise CosimError(f"{event.where}: {exc}") from None
            if target is None:
                self.planned.append(_Planned(event, _parameter_setter(diagram, event, default_block)))
            else:
                inputs.append((event, target))
        self.planned.sort(key=lambda p: p.event.time)  # stable: ties keep their order
        if inputs:
            _input_block(diagram, inputs, t0)

    def fire(self, t: float) -> None:
        """Apply every event not applied yet whose time ``t`` [s] has reached."""
        for planned in self.planned:
            if not planned.done and time_reached(t, planned.event.time):
                _apply(planned, t)

    def next_time(self, t: float) -> float | None:
        """The time [s] of the first event not applied yet after ``t``, None when there is none."""
        later = [p.event.time for p in self.planned if not p.done and not time_reached(t, p.event.time)]
        return min(later) if later else None


def _apply(planned: _Planned, t: float) -> None:
    try:
        planned.apply()
    except CosimError as exc:
        raise CosimError(f"{planned.event.where}, at t = {t:.12g} s: {exc}") from exc
    except (TypeError, ValueError) as exc:  # a value the block's parameters_changed cannot take
        raise CosimError(f"{planned.event.where}, at t = {t:.12g} s: {type(exc).__name__}: {exc}") from exc
    planned.done = True


def _check_grid(event: Event, t0: float, step: float) -> None:
    k = (event.time - t0) / step
    if event.time < t0 - TIME_TOLERANCE * max(1.0, abs(t0)):
        raise CosimError(f"{event.where}: time {event.time!r} s is before the run's start t0 = {t0!r} s")
    nearest = round(k)
    if abs(nearest * step - (event.time - t0)) > TIME_TOLERANCE * max(1.0, abs(event.time), step):
        below, above = t0 + math.floor(k) * step, t0 + math.ceil(k) * step
        raise CosimError(
            f"{event.where}: time {event.time!r} s is not a communication point (t0 = {t0!r} s, step "
            f"{step!r} s); the nearest are {below:.12g} s and {above:.12g} s"
        )


def _parameter_setter(diagram: Diagram, event: Event, default_block: str | None) -> Callable[[], None]:
    """A function that applies the parameter ``event``, checked now."""
    try:
        block, name = parameter_of(diagram, event.name, default_block)
    except CosimError as exc:
        raise CosimError(f"{event.where}: {exc}") from None
    where = f"{event.where}: parameter '{name}' of block '{block.name}'"
    variables = getattr(block, "parameter_variables", None)
    if variables is not None:  # an FMU: only tunable parameters change during a run
        members = variables()
        if name in block.parameters:  # by its grouped name: the whole parameter
            group, index, variability = name, None, next(v[2] for v in members.values() if v[0] == name)
        else:
            group, index, variability = members[name]
        if variability != "tunable":
            raise CosimError(f"{where} is {variability}: only tunable parameters can change during a run")
        base = block.parameter(group)
        base = base if index is None else np.asarray(base).reshape(-1)[index]
        setter = block.set_parameter if name in block.parameters else block.set_variable
    else:
        if block.parameters[name].structural:
            raise CosimError(f"{where} fixes the block's ports and cannot change during a run")
        base, setter = block.parameter(name), block.set_parameter
    value = _acted(event, base, where)
    return lambda: setter(name, value)


def _acted(event: Event, base: Any, where: str) -> Any:
    """The value ``event`` sets, from ``base``, the value before any event."""
    if event.action == "override":
        return event.value
    if event.action == "reset":
        return base
    numeric = isinstance(event.value, (int, float)) and not isinstance(event.value, bool)
    if not numeric or isinstance(base, (bool, str, bytes, np.bool_)):
        raise CosimError(f"{where}: bias adds a number to a number, not {brief(event.value)} to {brief(base)}")
    return base + event.value


def _input_block(diagram: Diagram, inputs: list[tuple[Event, InputTarget]], t0: float) -> None:
    """The ``TableInput`` that holds each input from its start value and changes it at its events."""
    columns: dict[str, list] = {}  # destination -> [label, target, base, {time: value}]
    for event, target in inputs:
        if target.source is not None:
            raise CosimError(
                f"{event.where}: input {target.destination} is connected (to {target.source}); "
                "events set unconnected inputs only"
            )
        port = diagram.blocks[target.block].input_ports[target.port]
        base = None if port.default is None else float(port.default[target.element or 0])
        label, _, base, changes = columns.setdefault(target.destination, [event.name, target, base, {}])
        if not isinstance(event.value, (bool, int, float)) and event.action != "reset":
            raise CosimError(f"{event.where}: input {target.destination} takes a number, got {brief(event.value)}")
        if base is None and (event.action != "override" or not time_reached(t0, event.time)):
            raise CosimError(
                f"{event.where}: input {target.destination} has no start value before this event: give one "
                "(--start, or an event at t0)"
            )
        value = _acted(event, base, f"{event.where}: input {target.destination}")
        whole = float(value) == round(float(value)) and (target.type != "boolean" or float(value) in (0.0, 1.0))
        if target.type != "real" and not whole:
            raise CosimError(f"{event.where}: input {target.destination} is {target.type}, got {brief(value)}")
        changes[event.time] = value
    times = sorted({t0, *(t for *_, changes in columns.values() for t in changes)})
    values = np.empty((len(times), len(columns)))
    for j, (_, _, base, changes) in enumerate(columns.values()):
        current = base
        for i, t in enumerate(times):
            current = changes.get(t, current)
            values[i, j] = float(current)
    labels = [label for label, *_ in columns.values()]
    targets = [(target, True) for _, target, *_ in columns.values()]
    table_block(diagram, free_name(diagram, "events"), labels, targets, np.array(times), values)
