"""usm-cosim: FMU-style co-simulation of block diagrams."""

from cosim.block import Block, Parameter, Port
from cosim.continuous import ContinuousBlock
from cosim.errors import (AlgebraicLoopError, BlockError, CosimError, DiagramError,
                          SimulationError)

__all__ = [
    "Block", "Parameter", "Port", "ContinuousBlock",
    "CosimError", "BlockError", "DiagramError", "AlgebraicLoopError", "SimulationError",
]
