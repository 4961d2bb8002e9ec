"""usm-cosim: FMU-style co-simulation of block diagrams."""

from cosim.block import Block, Parameter, Port
from cosim.continuous import ContinuousBlock
from cosim.diagram import Diagram
from cosim.errors import (
    AlgebraicLoopError,
    BlockError,
    CosimError,
    DiagramError,
    Interrupted,
    SimulationError,
    StopSimulation,
)
from cosim.graph import port_graph
from cosim.loops import LoopSolver
from cosim.simulation import Simulation
from cosim.subsystem import Subsystem
from cosim.result import Result

__all__ = [
    "Block",
    "Parameter",
    "Port",
    "ContinuousBlock",
    "CosimError",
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
