"""Everything FMI, and nothing else knows its spelling.

* ``block``     -- ``FmuBlock``: an FMI 1.0 / 2.0 / 3.0 FMU, co-simulation or model exchange, as a block;
* ``isolated``  -- ``IsolatedFmuBlock`` (``FmuBlock(..., isolate=True)``): the FMU in a child process;
* ``variables`` -- model variables as ports and parameters (types, shapes, dependencies);
* ``adapter``   -- one checked call layer over fmpy's FMU1/FMU2/FMU3 classes (the version differences);
* ``exchange``  -- model exchange: integration and events inside the block;
* ``archive``   -- safe extraction of the FMU archive;
* ``export``, ``slave`` -- our blocks as FMI 2.0 co-simulation FMUs (pythonfmu).
"""

from cosim.fmi.block import FmuBlock, swap_block
from cosim.fmi.errors import FmuCallError, FmuError, FmuFileError, FmuSolverError, FmuUnsupportedError, FmuVariableError
from cosim.fmi.isolated import FmuHostError, IsolatedFmuBlock
from cosim.fmi.variables import group_variables

__all__ = [
    "FmuBlock",
    "swap_block",
    "FmuError",
    "FmuFileError",
    "FmuUnsupportedError",
    "FmuVariableError",
    "FmuCallError",
    "FmuSolverError",
    "FmuHostError",
    "IsolatedFmuBlock",
    "group_variables",
]
