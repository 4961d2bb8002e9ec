"""A diagram file's diagram as a system file of FMUs (``cosim export-ssp``).

    cosim export-ssp diagrams/first_order.py --out build/first_order.ssp [--scenario NAME] [--set k=v] [--osp]
    export_ssp("diagrams/first_order.py", "build/first_order.ssp", osp=True)   # -> Path of the .ssp

The diagram is built as ``cosim run`` builds it (scenario, then ``--set``) while its blocks'
constructor calls are recorded, and written by ``cosim.ssp.write.write_system`` with the file's run
defaults (what goes where in the SSD and how each block is rebuilt inside its FMU: that module's
docstring). This lives in ``cosim.runs`` because it needs a diagram file; ``cosim.ssp`` converts
system files <-> ``Diagram`` only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from cosim.core.diagram import Diagram
from cosim.errors import CosimError
from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters, simulation_defaults
from cosim.ssp.write import write_system


def export_ssp(
    diagram_file: str | Path,
    out: str | Path,
    *,
    scenario: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    osp: bool = False,
) -> Path:
    """Export the diagram of ``diagram_file`` (with ``scenario`` and ``overrides`` as ``cosim run``
    applies them) as the SSP archive ``out`` (``.ssp``); with ``osp`` also the folder ``out``
    without its suffix, holding ``OspSystemStructure.xml`` and the FMUs. Returns the archive's path.
    Raises ``cosim.ssp.write.SspExportError`` listing every block that cannot be exported faithfully."""
    out = Path(out)
    if out.suffix != ".ssp":
        raise CosimError(f"output path '{out}' must end in .ssp")
    module = load_diagram_file(diagram_file)
    params = scenario_parameters(module, scenario)
    params.update(overrides or {})
    diagram = build_diagram(module, params)
    defaults = simulation_defaults(module)
    if not isinstance(diagram, Diagram):
        raise CosimError(f"build() of '{diagram_file}' returned {type(diagram).__name__}, not a Diagram")
    diagram.validate()
    return write_system(
        diagram,
        out,
        step=defaults.get("step"),
        t0=float(defaults.get("t0", 0.0)),
        t_end=defaults.get("t_end"),
        osp=osp,
        subject=f"export of '{diagram_file}'",
    )
