"""Continuous blocks: the author writes the model, the framework steps it."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from cosim.core.block import Block, Signals
from cosim.errors import BlockError
from cosim.core.extrapolation import taylor_inputs
from cosim.core.integrators import make_integrator


class ContinuousBlock(Block):
    """A block whose state obeys ``x_dot = derivatives(t, x, u)``, with outputs ``outputs(t, x, u)``.

    Subclasses implement ``initial_state()``, ``derivatives(t, x, u)`` and ``outputs(t, x, u)``, and
    may implement ``project_state(x)`` (applied after every integrator step, e.g. to renormalise a
    quaternion). The integrator is chosen by the parameters ``integrator`` ("rk4" or
    "scipy:METHOD"), ``substeps`` (rk4), ``rtol`` and ``atol`` (scipy); see ``cosim.core.integrators``.

    A block whose model is compiled may also implement ``rk4_step(t, x, h, u, substeps)``: the same
    classical RK4 (same stages, same order of operations, ``project_state`` after each substep) in
    one compiled call. It is used when the chosen integrator is "rk4" and must give the bits of
    ``cosim.core.integrators.RK4`` (test it against that); the user's choice of method is unchanged.

    With input extrapolation (``Simulation(..., extrapolation=1 or 2)``) the integrator evaluates
    ``derivatives(ti, x, u(ti))`` with the inputs along their Taylor polynomials over the step
    (``set_input_derivatives``; the compiled ``rk4_step`` is then not used, it holds its inputs).
    """

    input_derivative_order = 2

    def __init__(
        self,
        name: str,
        *,
        integrator: str = "rk4",
        substeps: int = 1,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        period: float | None = None,
    ):
        super().__init__(name, period=period)
        self.add_parameter("integrator", integrator, description="'rk4' or 'scipy:METHOD'")
        self.add_parameter("substeps", substeps, description="rk4 substeps per communication interval")
        self.add_parameter("rtol", rtol, description="relative tolerance of scipy integrators")
        self.add_parameter("atol", atol, description="absolute tolerance of scipy integrators")
        self.x = np.zeros(0)
        self._input_derivatives: Mapping[str, tuple[np.ndarray, ...]] = {}
        """The latest ``set_input_derivatives`` (reset by ``initialize``)."""
        # Only the integrator's own part: a subclass's parameters_changed runs after its parameters
        # are declared, so the subclass calls it at the end of its __init__ (no "still declaring" guards).
        self._configure_integrator()

    # ----- to be written by the model's author -------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The state at ``initialize`` time, from the parameters."""
        raise NotImplementedError(f"block '{self.name}' does not implement initial_state")

    def derivatives(self, t: float, x: np.ndarray, u: Signals) -> np.ndarray:
        """The state derivative ``x_dot`` at time ``t`` [s]."""
        raise NotImplementedError(f"block '{self.name}' does not implement derivatives")

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        """The outputs at time ``t`` [s]."""
        raise NotImplementedError(f"block '{self.name}' does not implement outputs")

    def project_state(self, x: np.ndarray) -> np.ndarray:
        """Map a state back onto its manifold after each step (default: unchanged)."""
        return x

    rk4_step = None
    """Optional compiled RK4, ``rk4_step(t, x, h, u, substeps) -> x_next`` (see the class docstring)."""

    # ----- the block contract ------------------------------------------------------------
    def parameters_changed(self) -> None:
        """Re-make the integrator; a subclass that overrides this calls ``super().parameters_changed()``
        and calls ``self.parameters_changed()`` at the end of its own ``__init__`` if it validates or
        derives anything (``ContinuousBlock.__init__`` does not call it: the subclass is not ready)."""
        self._configure_integrator()

    def _configure_integrator(self) -> None:
        p = self.parameter
        self.integrator = make_integrator(p("integrator"), substeps=p("substeps"), rtol=p("rtol"), atol=p("atol"))
        self._compiled_rk4 = self.rk4_step if p("integrator") == "rk4" else None

    def initialize(self, t0: float) -> None:
        self.x = np.array(self.initial_state(), dtype=float).reshape(-1)
        self._input_derivatives = {}

    def set_input_derivatives(self, t: float, derivatives: Mapping[str, tuple[np.ndarray, ...]]) -> None:
        self._input_derivatives = derivatives

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        return self.outputs(t, self.x, u)

    def do_step(self, t: float, h: float, u: Signals) -> None:
        if self._input_derivatives:
            inputs_at = taylor_inputs(u, self._input_derivatives, t)
            self.x = self.integrator.step(
                lambda ti, xi: self.derivatives(ti, xi, inputs_at(ti)), t, self.x, h, self.project_state
            )
            return
        if self._compiled_rk4 is not None:
            self.x = self._compiled_rk4(t, self.x, h, u, self.integrator.substeps)
            return
        self.x = self.integrator.step(lambda ti, xi: self.derivatives(ti, xi, u), t, self.x, h, self.project_state)

    def get_state(self) -> dict[str, Any]:
        return {"x": self.x.copy()}

    def set_state(self, state: Mapping[str, Any]) -> None:
        if set(state) != {"x"}:
            raise BlockError(f"block '{self.name}': state must have the key 'x', got {sorted(state)}")
        x = np.array(state["x"], dtype=float).reshape(-1)
        if self.x.size and x.size != self.x.size:
            raise BlockError(f"block '{self.name}': state x must have {self.x.size} values, got {x.size}")
        self.x = x
