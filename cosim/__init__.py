"""usm-cosim: FMU-style co-simulation of block diagrams.

This module is the public facade: the names below, from the packages that define them. The
packages, by job (each one's docstring says what belongs there): ``cosim.core`` (what a diagram
is), ``cosim.master`` (how it is stepped), ``cosim.fmi`` (FMUs in and out), ``cosim.ssp`` (system
files <-> Diagram), ``cosim.runs`` (diagram files and what is done with them), ``cosim.cli``; and
the modules ``errors``, ``files``, ``portable``, ``library`` and ``testing``. Nothing inside
``cosim`` imports this facade; its modules import each other by their real paths.

The names are imported at their first use (``cosim.facade``): importing a module of ``cosim``, as an
exported FMU does, does not import all of them.
"""

from cosim.facade import lazy_names

_HOME = {
    "Block": "cosim.core.block",
    "Parameter": "cosim.core.block",
    "Port": "cosim.core.block",
    "ContinuousBlock": "cosim.core.continuous",
    "CosimError": "cosim.errors",
    "CosimWarning": "cosim.errors",
    "UndeclaredLoopWarning": "cosim.errors",
    "BlockError": "cosim.errors",
    "DiagramError": "cosim.errors",
    "AlgebraicLoopError": "cosim.errors",
    "SimulationError": "cosim.errors",
    "StopSimulation": "cosim.errors",
    "Interrupted": "cosim.errors",
    "Diagram": "cosim.core.diagram",
    "Simulation": "cosim.master.simulation",
    "Subsystem": "cosim.master.subsystem",
    "LoopSolver": "cosim.master.loops",
    "PowerBond": "cosim.master.ecco",
    "Result": "cosim.master.result",
    "port_graph": "cosim.core.graph",
}
"""Each public name -> the module that defines it."""

__all__ = list(_HOME)
__getattr__ = lazy_names(__name__, _HOME, globals())
