"""What a diagram is: the block contract and the diagram, nothing about stepping it.

* ``block``       -- ``Block``: named, sized, typed ports with units, parameters, per output the
  inputs it depends on directly, declared state (one block maps onto one FMI co-simulation slave);
* ``continuous``  -- ``ContinuousBlock``: the author writes ``derivatives(t, x, u)``, an integrator
  of ``integrators`` (a parameter of the block) steps it over one communication interval;
* ``native``      -- ``NativeMember``: what a block with compiled step and outputs offers the
  master's compiled group (one C ABI, called by address);
* ``clock``       -- time on the communication grid ``t0 + k * step``, compared in one place;
* ``diagram``     -- ``Diagram``: blocks connected by port name, validated as a whole;
* ``graph``       -- the port graph and the order of output evaluations it fixes (algebraic loops);
* ``drawing``     -- a diagram drawn from its code (``cosim graph``).

Belongs here: what a block or a diagram is, and what can be said of one without running it. Not
here: how a diagram is stepped and what a run records (``cosim.master``), the generic blocks
(``cosim.library``), anything FMI (``cosim.fmi``), files users run (``cosim.runs``). It imports
only ``cosim.errors``, ``cosim.files`` and ``cosim.portable`` (the layers: tests/test_layers.py).
"""
