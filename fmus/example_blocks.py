"""Small blocks exported in the FMU tests and docs/fmu.md (``Counter`` and ``Switch``: Integer and Boolean ports).

::

    f [N] --->+-----------------+---> x = [position, velocity] [m, m/s]   (no feedthrough)
              | MassSpringDamper|---> a, acceleration [m/s^2]              (depends on f)
              +-----------------+
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.core.block import Block, Signals, as_signal
from cosim.core.continuous import ContinuousBlock
from cosim.errors import BlockError, StopSimulation

BIG = 2**62 + 1
"""An int64 that a float64 cannot hold (it would round to 2**62)."""


class MassSpringDamper(ContinuousBlock):
    """``m a = f - k x - c v``: mass ``m`` [kg], stiffness ``k`` [N/m], damping ``c`` [N s/m], initial
    state ``x0`` = [position, velocity] [m, m/s]."""

    def __init__(
        self, name: str, m: float = 1.0, k: float = 4.0, c: float = 0.4, x0: Any = (1.0, 0.0), **integrator_options: Any
    ):
        super().__init__(name, **integrator_options)
        self.add_parameter("m", float(m), unit="kg", description="mass")
        self.add_parameter("k", float(k), unit="N/m", description="spring stiffness")
        self.add_parameter("c", float(c), unit="N.s/m", description="damping coefficient")
        self.add_parameter("x0", np.asarray(x0, float), description="initial [position, velocity]")
        self.add_input("f", 1, unit="N", description="applied force", default=0.0)
        self.add_output("x", 2, description="[position m, velocity m/s]", depends_on=())
        self.add_output("a", 1, unit="m/s2", description="acceleration", depends_on=("f",))
        self.parameters_changed()

    def parameters_changed(self) -> None:
        super().parameters_changed()
        if not self.parameter("m") > 0:
            raise BlockError(f"block '{self.name}': mass m must be positive, got {self.parameter('m')!r}")

    def initial_state(self) -> np.ndarray:
        return as_signal(self.parameter("x0"), 2, f"block '{self.name}' x0")

    def _acceleration(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        p = self.parameter
        return (f - p("k") * x[0:1] - p("c") * x[1:2]) / p("m")

    def derivatives(self, t: float, x: np.ndarray, u: Signals) -> np.ndarray:
        return np.concatenate([x[1:2], self._acceleration(x, u["f"])])

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        return {"x": x.copy(), "a": self._acceleration(x, u["f"])}


class Counter(Block):
    """Counts its steps (integer), says whether the count is odd (boolean); stops at ``stop_at``."""

    def __init__(self, name: str, start: int = BIG, stop_at: int | None = None):
        super().__init__(name)
        self.start, self.stop_at, self.n = start, stop_at, start
        self.declare_state("n")
        self.add_output("n", type="integer", depends_on=())
        self.add_output("odd", type="boolean", depends_on=())

    def initialize(self, t0: float) -> None:
        self.n = self.start

    def compute_outputs(self, t, u):
        return {"n": np.array([self.n], dtype=np.int64), "odd": np.array([self.n % 2 == 1])}

    def do_step(self, t, h, u):
        self.n += 1
        if self.stop_at is not None and self.n - self.start >= self.stop_at:
            raise StopSimulation(f"counted to {self.n}")


class Switch(Block):
    """Integer and Boolean ports both ways, direct feedthrough, no state: ``shifted = count + offset``
    (integers, 2 values), ``state = on xor invert`` (booleans), ``level = gain * (count[0] + count[1])``
    when ``on``, else 0 (a real, no unit)."""

    def __init__(self, name: str, offset: int = 1, invert: bool = False, gain: float = 0.5):
        super().__init__(name)
        self.add_parameter("offset", int(offset), description="added to each count")
        self.add_parameter("invert", bool(invert), description="inverts on")
        self.add_parameter("gain", float(gain), description="level per count")
        self.add_input("count", 2, type="integer", description="two counts", default=[3, -4])
        self.add_input("on", 1, type="boolean", description="switch", default=True)
        self.add_output("shifted", 2, type="integer", description="count + offset", depends_on=("count",))
        self.add_output("state", 1, type="boolean", description="on xor invert", depends_on=("on",))
        self.add_output("level", 1, description="gain * sum of counts when on", depends_on=("count", "on"))

    def compute_outputs(self, t, u):
        p = self.parameter
        level = p("gain") * float(u["count"].sum()) if u["on"][0] else 0.0
        return {
            "shifted": u["count"] + p("offset"),
            "state": np.array([bool(u["on"][0]) != p("invert")]),
            "level": np.array([level]),
        }
