"""What feeds a run's unconnected inputs and changes its parameters, from its ``config``
(``cosim.runs.configuration``), wired into the built diagram before anything is written:

1. ``starts`` ("block.input" -> value: ``--start``, a TOML scenario's ``start``): the inputs'
   start values, set before the run (an FMU's input through ``FmuBlock.set_variable``, as a
   system file's start values are; a block's through ``Block.set_input_default``);
2. ``input``: the CSV input file (``cosim.runs.input_file``);
3. ``events``: the timed events (``cosim.runs.event_schedule``).

A run of one FMU (``cosim run X.fmu``, a diagram of one block) takes the names without ``BLOCK.``.
"""

from __future__ import annotations

from typing import Any, Mapping

from cosim.core.diagram import Diagram
from cosim.errors import CosimError, cut
from cosim.runs.event_schedule import EventSchedule
from cosim.runs.events import Event
from cosim.runs.input_file import add_input_file
from cosim.runs.targets import input_target, unconnected_inputs


def prepare_inputs(diagram: Diagram, config: Mapping[str, Any]) -> EventSchedule | None:
    """Wire ``config``'s start values, input file and events into ``diagram``; the events'
    schedule (None without events). Every name is checked here (``CosimError`` naming it)."""
    default_block = next(iter(diagram.blocks)) if len(diagram.blocks) == 1 else None
    set_starts(diagram, config.get("starts") or {}, default_block)
    if config.get("input") is not None:
        add_input_file(diagram, config["input"]["path"], default_block)
    events = [Event.from_config(event) for event in config.get("events") or ()]
    if not events:
        return None
    options = config["options"]
    return EventSchedule(diagram, events, float(options.get("t0", 0.0)), float(options["step"]), default_block)


def set_starts(diagram: Diagram, starts: Mapping[str, Any], default_block: str | None = None) -> None:
    """Set the start value of each unconnected input ``starts`` names."""
    for name, value in starts.items():
        where = f"start value '{name}'"
        try:
            target = input_target(diagram, name, default_block)
        except CosimError as exc:
            raise CosimError(f"{where}: {exc}") from None
        if target is None:
            free = cut(", ".join(unconnected_inputs(diagram)), 400) or "none"
            raise CosimError(
                f"{where} names no input (a start value is an input's; parameters are set with --set; "
                f"the unconnected inputs: {free})"
            )
        if target.source is not None:
            raise CosimError(f"{where}: input {target.destination} is connected (to {target.source})")
        block = diagram.blocks[target.block]
        try:
            if hasattr(block, "port_variables"):  # an FMU: its variable's start, checked against its type
                block.set_variable(block.port_variables(target.port)[target.element or 0], value)
            else:
                block.set_input_default(target.port, value, target.element)
        except CosimError as exc:
            raise CosimError(f"{where}: {exc}") from None
