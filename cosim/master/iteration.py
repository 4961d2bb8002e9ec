"""Iterative coupling: ``Simulation(..., iterate=True)`` repeats each macro step until the coupling
converges (waveform iteration, Jacobi or Gauss-Seidel as the method says).

Iteration 0 of a step from t_k is the method's ordinary step, with the inputs held at u(t_k). It
gives every input's value at t_{k+1}, u^(0). Each further iteration i puts every block back to its
state at t_k (``save_point``/``restore_point`` of the master: ``get_state``/``set_state``, FMI
``fmi2GetFMUstate``/``fmi3GetFMUState``) and steps again with the coupling inputs along the latest
iterate:

* a block that can take input derivatives (``input_derivative_order`` > 0: ``ContinuousBlock``, an
  FMI 2.0 FMU with ``canInterpolateInputs``), in Jacobi: the line from u(t_k) to u^(i-1)(t_{k+1}),
  so that the converged step is the trapezoidal coupling (second order);
* every other block, and every block in Gauss-Seidel (whose sweep already hands on the newest
  values): the input held at u^(i-1)(t_{k+1}) (the implicit, backward-Euler coupling, first order).

The step is converged when no input moved by more than ``coupling_tol * (1 + |u|)`` between two
iterates (element by element, over the real inputs of stepped blocks fed by unsampled sources),
or after ``max_iterations`` iterations, which is counted in ``unconverged_steps``. Strongly
coupled (stiff) loops that the explicit hold makes unstable stay bounded at large steps:
``benchmarks/bench_coupling.py``. The outputs at t_{k+1} are those of the last iteration.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from cosim.errors import CosimError, StopSimulation
from cosim.master.adaptive import coupled_inputs


class CouplingIteration:
    """Each macro step of ``master`` repeated until the coupling converges (see the module
    docstring); ``advance`` has the master's signature and replaces it in the run."""

    def __init__(self, master, coupling_tol: float = 1e-8, max_iterations: int = 20):
        if isinstance(coupling_tol, bool) or not isinstance(coupling_tol, (int, float)) or not coupling_tol > 0:
            raise CosimError(f"coupling_tol must be a positive number, got {coupling_tol!r}")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
            raise CosimError(f"max_iterations must be a positive integer, got {max_iterations!r}")
        if master.extrapolations:
            raise CosimError("iterate=True sets the inputs over each step itself: give extrapolation=0")
        self.master, self.coupling_tol, self.max_iterations = master, float(coupling_tol), max_iterations
        self.watched = coupled_inputs(master)
        """``("block.port", inputs dict, port)`` of the coupling inputs."""
        blocks = master.diagram.blocks
        self.lines = (
            {
                name
                for name in {label.split(".", 1)[0] for label, _, _ in self.watched}
                if blocks[name].input_derivative_order > 0
            }
            if master.method == "jacobi"
            else set()
        )
        """The blocks whose inputs follow the line to the iterate (Jacobi only), by name."""
        self.statistics = {"iterations": 0, "max_iterations_per_step": 0, "unconverged_steps": 0}

    def settings(self) -> dict[str, Any]:
        return {"coupling_tol": self.coupling_tol, "max_iterations": self.max_iterations}

    def advance(self, k: int, t: float, t_next: float, h: float, k_next: int | None = None) -> None:
        """The master's ``advance``, iterated until the coupling inputs converge."""
        master = self.master
        saved = master.save_point()
        self._along({}, t, h)  # iteration 0: the method's own step, inputs held
        stop = self._step(k, t, t_next, h, k_next)
        previous = [inputs[port] for _, inputs, port in self.watched]
        iterations = 1
        while True:
            if iterations > self.max_iterations:
                self.statistics["unconverged_steps"] += 1
                break
            master.restore_point(saved)
            self._along(dict(zip((label for label, _, _ in self.watched), previous)), t, h)
            stop = self._step(k, t, t_next, h, k_next)
            iterations += 1
            latest = [inputs[port] for _, inputs, port in self.watched]
            if self._converged(previous, latest):
                break
            previous = latest
        stats = self.statistics
        stats["iterations"] += iterations
        stats["max_iterations_per_step"] = max(stats["max_iterations_per_step"], iterations)
        if stop is not None:
            raise stop

    def _step(self, k: int, t: float, t_next: float, h: float, k_next: int | None) -> StopSimulation | None:
        """One pass of the method; a block's request to stop is kept for the end of the step."""
        try:
            self.master.advance(k, t, t_next, h, k_next)
        except StopSimulation as request:
            return request
        return None

    def _along(self, iterate: Mapping[str, np.ndarray], t: float, h: float) -> None:
        """Give the blocks the inputs of the next pass: the line from u(t_k) to the iterate, or the
        iterate held; with no iterate, held at u(t_k) (and no derivatives left from a pass before)."""
        derivatives: dict[str, dict[str, tuple[np.ndarray]]] = {name: {} for name in self.lines}
        for label, inputs, port in self.watched:
            if label not in iterate:
                continue
            name = label.split(".", 1)[0]
            if name in self.lines:
                derivatives[name][port] = ((np.asarray(iterate[label], dtype=float) - inputs[port]) / h,)
            else:
                inputs[port] = iterate[label]
        blocks = self.master.diagram.blocks
        for name, ders in derivatives.items():
            blocks[name].set_input_derivatives(t, ders)

    def _converged(self, previous: list[np.ndarray], latest: list[np.ndarray]) -> bool:
        tol = self.coupling_tol
        for before, after in zip(previous, latest):
            change = float((np.abs(after - before) / (1.0 + np.abs(after))).max(initial=0.0))
            if not (change <= tol) or not math.isfinite(change):
                return False
        return True

    def report(self) -> dict[str, Any]:
        """``iterations`` (over the run), ``max_iterations_per_step``, ``unconverged_steps``."""
        return dict(self.statistics)

    def get_state(self) -> dict[str, Any]:
        return {"statistics": dict(self.statistics)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.statistics = dict(state["statistics"])
