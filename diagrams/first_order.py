"""A first-order loop: the smallest closed loop, y(t) = 1 - exp(-k t) for a unit reference.

    ref --> (+) --> [ k ] --> [ 1/s ] --+--> y
             ^ -                        |
             +--------------------------+

| signal    | from     | to       | meaning                       |
|-----------|----------|----------|-------------------------------|
| ref.y     | ref      | err.u1   | reference (1)                 |
| plant.y   | plant    | err.u2   | the integrator's state y      |
| err.y     | err      | k.u      | tracking error ref - y        |
| k.y       | k        | plant.u  | y_dot = k (ref - y)           |
"""

from cosim import Diagram
from cosim.library import Constant, Gain, Integrator, Sum
from cosim.runs.study import Study

SIMULATION = {"step": 0.001, "t_end": 5.0}


def build(k: float = 2.0, ref: float = 1.0, x0: float = 0.0) -> Diagram:
    """The loop with gain ``k`` [1/s], reference ``ref`` and initial state ``x0``."""
    d = Diagram("first_order")
    d.add(Constant("ref", value=ref))
    d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=k))
    d.add(Integrator("plant", x0=x0))
    d.connect("ref.y", "err.u1")
    d.connect("plant.y", "err.u2")
    d.connect("err.y", "k.u")
    d.connect("k.y", "plant.u")
    return d


STUDY = Study(build=build, simulation=SIMULATION)
