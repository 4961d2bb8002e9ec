"""How a diagram is stepped: the master, one class per algorithm, and what a run records.

* ``schedule``    -- rates (a block's ``period`` in whole steps), the calls due at point k, compiled;
* ``algorithms``  -- ``Master`` and one class per method (``Jacobi``, ``GaussSeidel``), each saying
  exactly which input values a block sees; ``create_master`` picks one by name (``METHODS``);
* ``extrapolation`` -- which inputs follow a polynomial over each step, and their derivatives;
* ``adaptive``    -- ``method="adaptive"``: steps sized by the coupling error, rejected ones rolled back;
* ``ecco``        -- ``method="ecco"``: libcosim's energy-conservation step control over power bonds;
* ``loops``       -- ``LoopSolver``: the fixed-point iteration for algebraic loops;
* ``finite``      -- the NaN/Inf check of the outputs computed at a communication point;
* ``compiled_group`` -- the fast path: blocks with native members stepped by one compiled call per
  point (``group_call``: that call), where the method allows it;
* ``compiled_run`` -- the run loop in compiled code, where the group is the whole run;
* ``simulation``  -- ``Simulation``: a run on the grid, with recording, checkpoints, stop requests;
* ``subsystem``   -- ``Subsystem``: a diagram stepped by its own master, as one block;
* ``result``      -- ``Recorder`` (what the master writes into) and ``Result`` (the recorded
  signals; saved and loaded as NPZ or CSV).

A new co-simulation algorithm is a class in ``algorithms``. Not here: what a block or a diagram is
(``cosim.core``), FMUs (``cosim.fmi``: an FMU is just another block to the master), files users run
and output folders (``cosim.runs``). It imports only the layers below it: ``cosim.errors``,
``cosim.files``, ``cosim.portable`` and ``cosim.core`` (tests/test_layers.py).
"""
