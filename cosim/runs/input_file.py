"""Input files: a run's unconnected inputs fed over time from a CSV file (``cosim run --input``).

The file has a header row; its first column is ``time`` [s] (non-decreasing: a time given twice
is a jump, the later row holding from it on), every other column names an input as
``cosim.runs.targets`` reads names: ``block.port``, ``block.port[2]`` (from 0), an FMU variable as
the system names it (``ship.force.x``); ``cosim run X.fmu`` also takes the FMU's bare variable
names (``u[0]``), as fmpy does. A real input is interpolated linearly between rows; an integer or
boolean one (and a real one an FMU declares discrete, or whose column ends in ``:hold``) holds the
last row at or before t. Before the first and after the last row the end values are held.
Booleans are 0/1 or true/false. Names of a connected input, unknown names, names given twice,
bad numbers, ragged rows and times that go back are errors naming the file, row and column.

``add_input_file(diagram, path)`` adds one ``cosim.library.TableInput`` (named ``input``, or
``input_2`` ... when the diagram has one) connected to the named inputs, so the inputs are
recorded (``input.COLUMN``), checkpointed and deterministic as any block is.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from cosim.core.diagram import Diagram
from cosim.errors import CosimError, cut
from cosim.library import TableInput
from cosim.runs.targets import InputTarget, input_target, unconnected_inputs

HOLD_SUFFIX = ":hold"
"""A column name ending in this holds a real input instead of interpolating it."""
TEXT_VALUES = {"true": 1.0, "false": 0.0}


class InputFileError(CosimError):
    """A problem of an input file; the message names the file, and the row and column where it is one."""

    def __init__(self, path: str | Path, message: str):
        self.path = str(path)
        super().__init__(f"input file '{path}': {message}")


def read_table(path: str | Path) -> tuple[list[str], np.ndarray, np.ndarray, list[int]]:
    """(column names after ``time``, times [s], values: one row per time, the file's line number
    of each row) of a CSV input file."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = [(i, row) for i, row in enumerate(csv.reader(f), start=1) if row and any(c.strip() for c in row)]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if len(rows) < 2:
        raise InputFileError(path, "needs a header row and at least one row of values")
    header = [cell.strip().strip('"') for cell in rows[0][1]]
    if header[0] != "time":
        raise InputFileError(path, f"the first column must be 'time' [s], not {header[0]!r}")
    seen: dict[str, int] = {}
    for j, name in enumerate(header[1:], start=2):
        if not name:
            raise InputFileError(path, f"column {j} has no name")
        if name in seen:
            raise InputFileError(path, f"column '{name}' is given twice (columns {seen[name]} and {j})")
        seen[name] = j
    values = np.empty((len(rows) - 1, len(header)))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputFileError(path, f"row {line}: {len(row)} values for {len(header)} columns")
        for j, cell in enumerate(row):
            values[r, j] = _number(path, line, header[j], cell)
    times = values[:, 0]
    back = np.flatnonzero(np.diff(times) < 0)
    if back.size:
        line = rows[1 + back[0] + 1][0]
        raise InputFileError(
            path,
            f"row {line}: time {float(times[back[0] + 1])!r} s is before the row above's (times must not decrease)",
        )
    return header[1:], times, values[:, 1:], [line for line, _ in rows[1:]]


def _number(path: Path, line: int, column: str, cell: str) -> float:
    text = cell.strip()
    try:
        value = float(text)
    except ValueError:
        value = TEXT_VALUES.get(text.lower())
        if value is None:
            raise InputFileError(path, f"row {line}, column '{column}': {cut(cell, 80)!r} is not a number") from None
    if not np.isfinite(value):
        raise InputFileError(path, f"row {line}, column '{column}': {text!r} is not a finite number")
    return value


def input_targets(diagram: Diagram, path: str | Path, columns: list[str], default_block: str | None = None):
    """The ``InputTarget`` of each column, with whether it is held (``:hold`` or not continuous)."""
    targets: list[tuple[InputTarget, bool]] = []
    fed: dict[str, str] = {}
    for column in columns:
        name = column[: -len(HOLD_SUFFIX)] if column.endswith(HOLD_SUFFIX) else column
        try:
            target = input_target(diagram, name, default_block)
        except CosimError as exc:
            raise InputFileError(path, f"column '{column}': {exc}") from None
        if target is None:
            free = unconnected_inputs(diagram)
            raise InputFileError(
                path,
                f"column '{column}' names no input (the inputs it can feed: {cut(', '.join(free), 400) or 'none'})",
            )
        if target.source is not None:
            raise InputFileError(
                path,
                f"column '{column}': input {target.destination} is connected (to {target.source}); "
                "a file feeds unconnected inputs only",
            )
        if target.destination in fed:
            raise InputFileError(
                path, f"columns '{fed[target.destination]}' and '{column}' both name input {target.destination}"
            )
        fed[target.destination] = column
        targets.append((target, column.endswith(HOLD_SUFFIX) or not target.continuous))
    return targets


def free_name(diagram: Diagram, base: str) -> str:
    """``base``, or ``base_2``, ``base_3`` ... : the first that names no block of ``diagram``."""
    name, n = base, 1
    while name in diagram.blocks:
        n += 1
        name = f"{base}_{n}"
    return name


def output_names(columns: list[str]) -> list[str]:
    """An output name (an identifier, distinct) for each column."""
    names: list[str] = []
    for column in columns:
        base = re.sub(r"\W", "_", column.removesuffix(HOLD_SUFFIX)).strip("_") or "column"
        base = f"c_{base}" if base[0].isdigit() else base
        name, n = base, 1
        while name in names:
            n += 1
            name = f"{base}_{n}"
        names.append(name)
    return names


def table_block(diagram: Diagram, name: str, columns, targets, times: np.ndarray, values: np.ndarray) -> TableInput:
    """A ``TableInput`` named ``name`` feeding ``targets`` (``(InputTarget, held)`` per column of
    ``values``), added to ``diagram`` and connected; ``CosimError`` from the block (a non-whole value
    for an integer input, say) names ``name``."""
    outputs = output_names(columns)
    block = TableInput(
        name,
        times,
        values,
        outputs,
        hold=[o for o, (_, held) in zip(outputs, targets) if held],
        types={o: target.type for o, (target, _) in zip(outputs, targets)},
        labels={o: c.removesuffix(HOLD_SUFFIX) for o, c in zip(outputs, columns)},
        units={o: diagram.blocks[t.block].input_ports[t.port].unit for o, (t, _) in zip(outputs, targets)},
    )
    diagram.add(block)
    for output, (target, _) in zip(outputs, targets):
        diagram.connect(f"{name}.{output}", target.destination)
    return block


def add_input_file(diagram: Diagram, path: str | Path, default_block: str | None = None) -> TableInput:
    """Feed the inputs the CSV file ``path`` names (see the module docstring); returns the block."""
    columns, times, values, lines = read_table(path)
    targets = input_targets(diagram, path, columns, default_block)
    for j, (column, (target, _)) in enumerate(zip(columns, targets)):
        column_values = values[:, j]
        if target.type == "boolean":
            bad, needs = np.flatnonzero((column_values != 0) & (column_values != 1)), "0 or 1 (or true, false)"
        else:
            bad, needs = np.flatnonzero(column_values != np.round(column_values)), "whole numbers"
        if target.type != "real" and bad.size:
            raise InputFileError(
                path,
                f"row {lines[bad[0]]}, column '{column}': {float(column_values[bad[0]])!r} does not fit: input "
                f"{target.destination} is {target.type} and needs {needs}",
            )
    return table_block(diagram, free_name(diagram, "input"), columns, targets, times, values)
