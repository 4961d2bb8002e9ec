"""One FMU as a whole diagram: what ``cosim run X.fmu`` simulates, as ``fmpy simulate`` does.

``fmu_diagram(path, overrides)`` is a diagram of the FMU (a block named after its model,
``cosim.fmi.variables.port_name`` of ``modelName``) and, with an input file, a ``CsvInputs``
block feeding its inputs; inputs the file leaves out keep their start values. ``overrides``
(``--set NAME=VALUE``) name FMU parameters by their FMI names (``k[0]=2``, ``body.m=5``) or by
their grouped parameter names (``k=[2, 3]``); two keys are the run's own:

* ``input_file``: a CSV file as fmpy reads it: a header row, the first column ``time`` [s]
  (non-decreasing), one column per FMU input by its FMI name (``u[0]``); a real input of
  continuous variability is interpolated linearly between rows, any other input (discrete,
  integer, boolean) holds the value of the last row at or before t, and before the first and
  after the last row the end values are held (fmpy's ``Input``);
* ``debug_logging``: the FMU's ``debug_logging`` (``FmuBlock``: True, False, or a list of log
  categories).

The run's defaults (start, stop, step) come from ``cosim.fmi.inspect.default_experiment``.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cosim.core.block import Block, Signals
from cosim.core.diagram import Diagram
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuError, FmuFileError, FmuVariableError
from cosim.fmi.variables import port_name

RUN_KEYS = ("input_file", "debug_logging")
"""Override keys that are the run's, not FMU variables."""
INPUT_BLOCK = "input"
"""The name of the block that feeds the FMU from the input file."""


def block_name(md: Any) -> str:
    """The FMU's block name in a single-FMU diagram: its model name as an identifier."""
    return port_name(re.sub(r"\W+", "_", md.modelName).strip("_") or "fmu")


def fmu_diagram(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Diagram:
    """The diagram of the FMU at ``path`` (see the module docstring)."""
    from cosim.fmi.inspect import read

    path, overrides = Path(path), dict(overrides or {})
    name = block_name(read(path))
    block = FmuBlock(name, path, debug_logging=overrides.pop("debug_logging", None))
    try:
        clash = [key for key in RUN_KEYS if any(v.name == key for v in block.model_description.modelVariables)]
        if clash:
            raise FmuVariableError(
                f"the FMU has a variable named {', '.join(clash)}, a key cosim run keeps for itself",
                fmu=path,
                instance=name,
            )
        input_file = overrides.pop("input_file", None)
        inputs = input_names(block)
        for key, value in overrides.items():
            if key in block.parameters:
                block.set_parameter(key, value)
            elif key in inputs:
                raise FmuVariableError(
                    f"--set {key}: '{key}' is an input; give it as a column of --input (one row: a constant)",
                    fmu=path,
                    instance=name,
                )
            else:
                block.set_variable(key, value)
        diagram = Diagram(re.sub(r"\W", "_", f"fmu_{name}"))
        diagram.add(block)
        if input_file is not None:
            inputs = CsvInputs(INPUT_BLOCK, Path(input_file), block)
            diagram.add(inputs)
            for port in inputs.output_ports:
                diagram.connect(f"{INPUT_BLOCK}.{port}", f"{name}.{port}")
    except BaseException:
        block.terminate()
        raise
    return diagram


def input_names(fmu: FmuBlock) -> set[str]:
    """The FMI names of the FMU's inputs (of ports it has: numbers, not strings)."""
    return {name for port in fmu.input_ports.values() for name in port.element_names or (port.name,)}


class CsvInputs(Block):
    """The inputs of ``fmu`` (an ``FmuBlock``) from the CSV file ``path`` (see the module
    docstring): one output per input port the file names, of the port's size and type."""

    def __init__(self, name: str, path: Path, fmu: FmuBlock):
        super().__init__(name)
        times, columns = read_csv(path, fmu)
        variability = {v.name: v.variability for v in fmu.model_description.modelVariables}
        self.times = times
        self.tables: dict[str, tuple[np.ndarray, bool]] = {}
        """Port -> (values, one row per time; whether they are interpolated linearly)."""
        by_port: dict[str, dict[int, np.ndarray]] = {}
        for column, values in columns.items():
            port, element, _ = fmu.variable_port(column)
            by_port.setdefault(port, {})[element or 0] = values
        for port, elements in by_port.items():
            target = fmu.input_ports[port]
            table = np.tile(target.default, (times.size, 1)).astype(float)
            for element, values in elements.items():
                table[:, element] = values
            names = target.element_names or (port,)
            linear = target.type == "real" and all(variability[name] == "continuous" for name in names)
            if target.type != "real" and not np.array_equal(table, np.round(table)):
                bad = [name for name in names if name in columns]
                raise FmuFileError(
                    f"input file '{path}': column(s) {', '.join(bad)} need whole numbers (a {target.type} input)",
                    fmu=fmu.path,
                    instance=fmu.name,
                )
            self.tables[port] = (table, linear)
            self.add_output(
                port, target.size, type=target.type, unit=target.unit, depends_on=(), element_names=target.element_names
            )

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        times, out = self.times, {}
        row = max(int(np.searchsorted(times, t + 1e-12 * (1.0 + abs(t)), side="right")) - 1, 0)
        for port, (table, linear) in self.tables.items():
            values = np.array([np.interp(t, times, column) for column in table.T]) if linear else table[row].copy()
            out[port] = values.astype(self.output_ports[port].dtype)
        return out


def read_csv(path: Path, fmu: FmuBlock) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(times, FMI input name -> values) of an input file; ``FmuError`` naming the file and the
    offending column, row or value."""
    try:
        with path.open(newline="") as f:
            rows = [row for row in csv.reader(f) if row]
    except OSError as exc:
        raise FmuError(
            f"cannot read the input file '{path}': {exc.strerror or exc}", fmu=fmu.path, instance=fmu.name
        ) from None
    if len(rows) < 2:
        raise FmuError(
            f"input file '{path}' needs a header row and at least one row of values", fmu=fmu.path, instance=fmu.name
        )
    header = [cell.strip().strip('"') for cell in rows[0]]
    if header[0] != "time":
        raise FmuError(
            f"input file '{path}': the first column must be 'time', not {header[0]!r}", fmu=fmu.path, instance=fmu.name
        )
    inputs = input_names(fmu)
    unknown = [name for name in header[1:] if name not in inputs]
    if unknown:
        raise FmuVariableError(
            f"input file '{path}': column(s) {', '.join(unknown)} name no input of the FMU "
            f"(its inputs: {', '.join(sorted(inputs)) or 'none'})",
            fmu=fmu.path,
            instance=fmu.name,
        )
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise FmuError(
                f"input file '{path}', row {i}: {len(row)} values for {len(header)} columns",
                fmu=fmu.path,
                instance=fmu.name,
            )
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError:
                raise FmuError(
                    f"input file '{path}', row {i}, column '{header[j]}': {cell!r} is not a number",
                    fmu=fmu.path,
                    instance=fmu.name,
                ) from None
    times = values[:, 0]
    if not np.all(np.isfinite(values)) or np.any(np.diff(times) < 0):
        raise FmuError(
            f"input file '{path}': times must be non-decreasing and values finite", fmu=fmu.path, instance=fmu.name
        )
    return times, {name: values[:, j] for j, name in enumerate(header) if j}
