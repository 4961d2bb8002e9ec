"""Everything FMI, and nothing else knows its spelling.

* ``block``     -- ``FmuBlock``: an FMI 1.0 / 2.0 / 3.0 FMU, co-simulation or model exchange, as a block;
* ``isolated``  -- ``IsolatedFmuBlock`` (``FmuBlock(..., isolate=True)``): the FMU in a child process;
* ``variables`` -- model variables as ports and parameters (types, shapes, dependencies);
* ``adapter``   -- one checked call layer over fmpy's FMU1/FMU2/FMU3 classes (the version differences);
* ``exchange``  -- model exchange: integration and events inside the block;
* ``archive``   -- safe extraction of the FMU archive;
* ``logs``      -- the FMU's log messages as Python log records (a run's ``fmu.log``);
* ``inspect``   -- an FMU looked at without running it (``cosim info``, ``cosim validate``);
* ``single``    -- one FMU as a whole diagram, fed from a CSV file (``cosim run X.fmu``);
* ``export``, ``slave`` -- our blocks as FMI 2.0 co-simulation FMUs (pythonfmu); ``bundle`` -- what
  such an FMU carries and needs; ``runtime`` -- its first code (standard library only).

Belongs here: every FMI call, name and version difference; a new FMI feature is a change in this
folder alone. Not here: system files of FMUs (``cosim.ssp``), swapping a block of a diagram file's
run for an FMU (``cosim.runs.swaps``, through ``swap_block``). It imports ``cosim.core`` (an FMU is
a ``Block``) and the layers below it, never ``cosim.ssp`` or ``cosim.runs`` (tests/test_layers.py).
An exported FMU records ``cosim.fmi.runtime`` and ``cosim.fmi.slave`` in its slave script and ``MODULE:CLASS`` (e.g.
``cosim.library:Integrator``) in ``block_spec.txt``: those paths stay where they are.

The names below are imported at their first use (``cosim.facade``): an exported FMU imports
``cosim.fmi.slave``, which must not import fmpy and the importer's modules.
"""

from cosim.facade import lazy_names

_HOME = {
    "FmuBlock": "cosim.fmi.block",
    "swap_block": "cosim.fmi.block",
    "FmuError": "cosim.fmi.errors",
    "FmuFileError": "cosim.fmi.errors",
    "FmuUnsupportedError": "cosim.fmi.errors",
    "FmuVariableError": "cosim.fmi.errors",
    "FmuCallError": "cosim.fmi.errors",
    "FmuSolverError": "cosim.fmi.errors",
    "FmuHostError": "cosim.fmi.isolated",
    "IsolatedFmuBlock": "cosim.fmi.isolated",
    "group_variables": "cosim.fmi.variables",
}
"""Each public name -> the module that defines it."""

__all__ = list(_HOME)
__getattr__ = lazy_names(__name__, _HOME, globals())
