"""Block swaps: blocks of a built diagram replaced by ``cosim.fmi.FmuBlock``s of the same name
(``cosim run --swap plant=SnakeModel.fmu``, ``--plant``), before anything is simulated.

The study's ``swap_parameters`` (block name -> parameter names, e.g. the scenario's initial state)
says which parameters of the native block are passed on to the FMU; every other parameter is the
FMU's own (an FMU exported with ``--set variant=heavy`` stays heavy under any scenario).
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import Any, Mapping

from cosim.errors import CosimError, brief
from cosim.runs.study import Study, as_study


def swap_blocks(
    diagram, study: Study | ModuleType, swaps: Mapping[str, str | Path], isolate: bool = False
) -> dict[str, Any]:
    """Replace each block named in ``swaps`` by an ``FmuBlock`` of its FMU file (``swap_block``,
    in a child process when ``isolate``), copying the parameters the study's ``swap_parameters``
    names; returns the new blocks by name.

    Every block and parameter name is checked before any FMU is opened; when one swap fails, the FMUs opened before it
    are terminated and the error (naming block, port and file) is raised.
    """
    if not swaps:
        return {}
    from cosim.fmi.block import swap_block

    study = as_study(study)
    unknown = [name for name in swaps if name not in diagram.blocks]
    if unknown:
        raise CosimError(
            f"--swap: diagram '{diagram.name}' of '{study.source}' has no block(s) "
            f"{', '.join(u if u.isidentifier() else brief(u) for u in unknown)}; "
            f"its blocks: {', '.join(diagram.blocks)}"
        )
    copied = study.swaps()
    missing = [
        f"'{name}.{key}'"
        for name in swaps
        for key in copied.get(name, ())
        if key not in diagram.blocks[name].parameters
    ]
    if missing:
        raise CosimError(
            f"SWAP_PARAMETERS of '{study.source}' names parameters the native blocks do not have: {', '.join(missing)}"
        )
    swapped: dict[str, Any] = {}
    try:
        for name, fmu in swaps.items():
            swapped[name] = swap_block(diagram, name, fmu, copy_parameters=copied.get(name, ()), isolate=isolate)
    except BaseException:
        for block in swapped.values():
            block.terminate()
        raise
    return swapped
