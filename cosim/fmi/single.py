"""One FMU as a whole diagram: what ``cosim run X.fmu`` simulates, as ``fmpy simulate`` does.

``fmu_diagram(path, overrides)`` is a diagram of the FMU alone (a block named after its model,
``cosim.fmi.variables.port_name`` of ``modelName``); ``cosim run --input`` feeds its inputs from
a CSV file as fmpy does (``cosim.runs.input_file``, with the FMU's bare variable names), and
inputs the file leaves out keep their start values. ``overrides`` (``--set NAME=VALUE``) name
FMU parameters by their FMI names (``k[0]=2``, ``body.m=5``) or by their grouped parameter names
(``k=[2, 3]``); one key is the run's own: ``debug_logging``, the FMU's ``debug_logging``
(``FmuBlock``: True, False, or a list of log categories).

The run's defaults (start, stop, step) come from ``cosim.fmi.inspect.default_experiment``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping


from cosim.core.diagram import Diagram
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuVariableError
from cosim.fmi.variables import port_name

RUN_KEYS = ("debug_logging",)
"""Override keys that are the run's, not FMU variables."""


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
        inputs = {v for port in block.input_ports.values() for v in port.element_names or (port.name,)}
        for key, value in overrides.items():
            if key in block.parameters:
                block.set_parameter(key, value)
            elif key in inputs:
                raise FmuVariableError(
                    f"--set {key}: '{key}' is an input; give its start value with --start {key}=VALUE, "
                    "or its values over time as a column of --input",
                    fmu=path,
                    instance=name,
                )
            else:
                block.set_variable(key, value)
        diagram = Diagram(re.sub(r"\W", "_", f"fmu_{name}"))
        diagram.add(block)
    except BaseException:
        block.terminate()
        raise
    return diagram
