"""usm-cosim: FMU-style co-simulation of block diagrams.

This module is the public facade: the names below, from the packages that define them. The
packages, by job (each one's docstring says what belongs there): ``cosim.core`` (what a diagram
is), ``cosim.master`` (how it is stepped), ``cosim.fmi`` (FMUs in and out), ``cosim.ssp`` (system
files <-> Diagram), ``cosim.runs`` (diagram files and what is done with them), ``cosim.cli``; and
the modules ``errors``, ``files``, ``portable``, ``library`` and ``testing``. Nothing inside
``cosim`` imports this facade; its modules import each other by their real paths.
"""

from cosim.core.block import Block, Parameter, Port
from cosim.core.continuous import ContinuousBlock
from cosim.core.diagram import Diagram
from cosim.errors import (
    AlgebraicLoopError,
    BlockError,
    CosimError,
    CosimWarning,
    DiagramError,
    Interrupted,
    SimulationError,
    StopSimulation,
    UndeclaredLoopWarning,
)
from cosim.core.graph import port_graph
from cosim.master.loops import LoopSolver
from cosim.master.simulation import Simulation
from cosim.master.subsystem import Subsystem
from cosim.master.result import Result

__all__ = [
    "Block",
    "Parameter",
    "Port",
    "ContinuousBlock",
    "CosimError",
    "CosimWarning",
    "UndeclaredLoopWarning",
    "BlockError",
    "DiagramError",
    "AlgebraicLoopError",
    "SimulationError",
    "StopSimulation",
    "Interrupted",
    "Diagram",
    "Simulation",
    "Subsystem",
    "LoopSolver",
    "Result",
    "port_graph",
]
