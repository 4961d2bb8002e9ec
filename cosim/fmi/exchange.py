"""Model exchange: a model-exchange FMU integrated inside its block over each communication step.

The master holds the block's inputs over a step (zero-order hold), as for any block. Inside the
step, ``ModelExchange.step(t, h)`` integrates the FMU's continuous states from t to t + h and
handles its events as the FMI standard asks:

* **time events**: the integration stops exactly at the next event time the FMU announced;
* **state events**: a sign change of an event indicator (z > 0 against z <= 0) within an
  integrator step is located, and the event handled there;
* **step events**: after every integrator step when the FMU asks for ``completedIntegratorStep``;
* **event iteration**: event mode, then ``newDiscreteStates`` (FMI 2.0) / ``updateDiscreteStates``
  (3.0) / ``eventUpdate`` (1.0) until the FMU needs no more (at most ``max_event_iterations``,
  else ``FmuSolverError``), then continuous-time mode again;
* **terminate requests** (from an event update or ``completedIntegratorStep``) end the step at the
  time reached; the block turns them into ``cosim.StopSimulation``.

Two integrators, a parameter of the block (``integrator=``):

* ``"cvode"`` (default): SUNDIALS CVODE as bundled with fmpy (``cosim.fmi.cvode``), ``method``
  "bdf" (default, as fmpy) or "adams", relative tolerance ``rtol``, absolute tolerance
  ``atol * nominal`` per state (``atol`` None: ``rtol``, as fmpy) in the state's unit, and
  ``max_step`` [s]. CVODE keeps its history across communication points: it is restarted
  (``CVodeReInit``: order 1, a new first step) only where the model's right-hand side or states
  may jump, that is after an event (which includes changed discrete inputs and tunable
  parameters), where a continuous input changed, and where the block's state was saved or
  restored. Saving a checkpoint is thus a restart point: a run that saves one at t_c and goes on
  gives the same bits as a run restored from it (both restart CVODE at t_c from the same states);
  a run that saves none differs from them within the tolerances. CVODE never steps past the next
  time event (a stop time), finds state events by root finding, and steps over communication
  points and interpolates back (as fmpy's ``simulate_fmu``), so a communication point where
  nothing happens costs no step.
* ``"rk4"``: classical fixed-step RK4 with ``substeps`` equal substeps per communication step
  (shorter where a time event cuts the step); deterministic and cheap. A state event within a
  substep is located by bisection of the substep length to ``event_tolerance`` [s], and the
  event is handled at the end of the bracketing interval (just after the crossing).
"""

from __future__ import annotations

import ctypes
import math
from typing import Any, Callable

import numpy as np

from cosim.fmi.adapter import Adapter, EventInfo
from cosim.fmi.cvode import METHODS, Cvode, CvodeError
from cosim.fmi.errors import FmuSolverError

INTEGRATORS = ("cvode", "rk4")

_Pointer = ctypes.POINTER(ctypes.c_double)


def _same_time(a: float, b: float) -> bool:
    """Times equal up to round-off (event times are computed by the FMU, step ends by the master)."""
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


class ModelExchange:
    """The integration of one model-exchange FMU instance (see the module docstring)."""

    def __init__(
        self,
        adapter: Adapter,
        *,
        nx: int,
        nz: int,
        integrator: str,
        substeps: int,
        rtol: float,
        atol: float | None,
        max_step: float,
        method: str,
        event_tolerance: float,
        max_event_iterations: int,
        completed_step_needed: bool,
    ):
        if integrator not in INTEGRATORS:
            raise ValueError(
                f"integrator must be one of {', '.join(INTEGRATORS)} for a model-exchange FMU, got {integrator!r}"
            )
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        atol = rtol if atol is None else atol
        if not (rtol > 0 and atol > 0 and max_step > 0 and event_tolerance > 0 and max_event_iterations >= 1):
            raise ValueError(
                "rtol, atol, max_step and event_tolerance must be positive and max_event_iterations at least 1, "
                f"got rtol={rtol!r}, atol={atol!r}, max_step={max_step!r}, event_tolerance={event_tolerance!r}, "
                f"max_event_iterations={max_event_iterations!r}"
            )
        self.adapter, self.nx, self.nz = adapter, nx, nz
        self.integrator, self.substeps, self.rtol = integrator, int(substeps), float(rtol)
        self.atol, self.max_step, self.method = float(atol), float(max_step), method
        self.event_tolerance, self.max_event_iterations = float(event_tolerance), int(max_event_iterations)
        self.completed_step_needed = completed_step_needed
        self.functions = adapter.me_functions()
        self.x, self.dx, self.z = np.zeros(max(nx, 1)), np.zeros(max(nx, 1)), np.zeros(max(nz, 1))
        self.px, self.pdx, self.pz = (a.ctypes.data_as(_Pointer) for a in (self.x, self.dx, self.z))
        self.next_time: float | None = None
        self.solver: Cvode | None = None
        self.restart_due = False
        """CVODE is to restart at the next step's start (see the module docstring)."""

    # ----- FMU calls -------------------------------------------------------------------------
    def _checked(self, call: str, function: Callable, *args: Any) -> Any:
        return self.adapter.call(call, function, *args)

    def _set_time(self, t: float) -> None:
        self._checked("setTime", self.functions["set_time"], t)

    def _read_x(self) -> np.ndarray:
        if self.nx:
            self._checked("getContinuousStates", self.functions["get_x"], self.px, self.nx)
        return self.x[: self.nx].copy()

    def _write_x(self, x: np.ndarray) -> None:
        if self.nx:
            self.x[: self.nx] = x
            self._checked("setContinuousStates", self.functions["set_x"], self.px, self.nx)

    def _derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        self._set_time(t)
        self._write_x(x)
        if not self.nx:
            return np.zeros(0)
        self._checked("getDerivatives", self.functions["get_dx"], self.pdx, self.nx)
        return self.dx[: self.nx].copy()

    def _indicators(self) -> np.ndarray:
        if self.nz:
            self._checked("getEventIndicators", self.functions["get_z"], self.pz, self.nz)
        return self.z[: self.nz].copy()

    # ----- events ----------------------------------------------------------------------------
    def start(self, t0: float, info: EventInfo | None) -> bool:
        """After initialisation (still in event mode): the initial event iteration, then
        continuous-time mode and the solver. True when the FMU asks to terminate already."""
        if info is None or info.more:
            info = self._iterate(t0)
        return self._leave_event_mode(t0, info, self._start_solver)

    def event(self, t: float, action: Callable[[], None] | None = None) -> bool:
        """Handle an event at ``t``: event mode, ``action`` (e.g. set discrete inputs or tunable
        parameters), iteration, continuous-time mode. True when the FMU asks to terminate."""
        self.adapter.enter_event_mode()
        if action is not None:
            action()
        return self._leave_event_mode(t, self._iterate(t), self._restart_solver)

    def _leave_event_mode(self, t: float, info: EventInfo, solver: Callable[[float], None]) -> bool:
        """After event iteration at ``t``: keep the next time event, then (unless the FMU asks to
        terminate: True) continuous-time mode and ``solver(t)`` (start or restart)."""
        self.next_time = info.next_time
        if info.terminate:
            return True
        self.adapter.enter_continuous_time_mode()
        solver(t)
        return False

    def _iterate(self, t: float) -> EventInfo:
        for _ in range(self.max_event_iterations):
            info = self.adapter.update_discrete_states()
            if info.terminate or not info.more:
                return info
        raise self._solver_error(
            f"event iteration at t = {t:.12g} s did not converge in {self.max_event_iterations} "
            "iterations (the FMU kept asking for new discrete states)"
        )

    # ----- integration -----------------------------------------------------------------------
    def step(self, t: float, h: float) -> float | None:
        """Integrate from ``t`` to ``t + h`` [s] handling every event on the way; returns the time
        of a terminate request, or None when the step was completed."""
        t_end = t + h
        if self.restart_due:
            self._restart_solver(t)
        while not _same_time(t, t_end) and t < t_end:
            target = t_end
            if self.next_time is not None and self.next_time < t_end and not _same_time(self.next_time, t_end):
                target = max(self.next_time, t)
            t, state_event = (self._cvode if self.integrator == "cvode" else self._rk4)(t, target, h)
            step_event, terminate = (
                self.adapter.completed_integrator_step() if self.completed_step_needed else (False, False)
            )
            if terminate:
                return t
            time_event = self.next_time is not None and _same_time(t, self.next_time)
            if (state_event or time_event or step_event) and self.event(t):
                return t
        self._set_time(t_end)
        return None

    def inputs_changed(self) -> None:
        """A continuous input was set: the right-hand side may jump, CVODE restarts at the next step."""
        self.restart_due = True

    def statistics(self) -> dict[str, int]:
        """CVODE's internal ``steps``, ``rhs_evaluations`` (getDerivatives calls) and ``restarts``
        so far (zeros for rk4)."""
        solver = self.solver
        if solver is None:
            return {"steps": 0, "rhs_evaluations": 0, "restarts": 0}
        return {"steps": solver.steps, "rhs_evaluations": solver.rhs_evaluations, "restarts": solver.restarts}

    def _start_solver(self, t: float) -> None:
        if self.integrator != "cvode":
            return
        calls = {
            "set_time": "setTime",
            "get_x": "getContinuousStates",
            "set_x": "setContinuousStates",
            "get_dx": "getDerivatives",
            "get_z": "getEventIndicators",
        }
        nominal = np.ones(max(self.nx, 1))
        if self.nx:
            self._checked(
                "getNominalsOfContinuousStates",
                self.functions["get_nominals"],
                nominal.ctypes.data_as(_Pointer),
                self.nx,
            )
        try:
            self.solver = Cvode(
                nx=self.nx,
                nz=self.nz,
                callbacks={key: self._callback(call, key) for key, call in calls.items()},
                t0=t,
                method=self.method,
                rtol=self.rtol,
                atol=self.atol * np.abs(nominal),
                max_step=self.max_step,
            )
        except CvodeError as exc:
            raise self._solver_error(f"CVODE could not start at t = {t:.12g} s: {exc}") from exc

    def _solver_error(self, message: str) -> FmuSolverError:
        return FmuSolverError(message, fmu=self.adapter.fmu_path, instance=self.adapter.instance)

    def _callback(self, call: str, key: str) -> Callable:
        function, adapter = self.functions[key], self.adapter
        return lambda *args: adapter.call(call, function, *args)

    def _restart_solver(self, t: float) -> None:
        self.restart_due = False
        if self.solver is not None:
            self.solver.restart(t)

    def _cvode(self, t: float, target: float, h: float) -> tuple[float, bool]:
        if self.solver is None:
            self._start_solver(t)
        stop = self.next_time if self.next_time is not None and self.next_time > t else None
        try:
            reached, state_event = self.solver.advance(target, stop)
        except CvodeError as exc:
            raise self._solver_error(f"CVODE failed on [{t:.12g}, {target:.12g}] s: {exc}") from exc
        reached = target if not state_event else reached
        self._set_time(reached)
        return reached, state_event

    def _rk4(self, t: float, target: float, h: float) -> tuple[float, bool]:
        n = max(1, math.ceil((target - t) / (h / self.substeps) - 1e-9))
        dt = (target - t) / n
        x = self._read_x()
        z = self._indicators()
        for i in range(n):
            ti = t + i * dt
            x_new = self._rk4_stage(ti, x, dt)
            self._set_time(ti + dt if i < n - 1 else target)
            self._write_x(x_new)
            z_new = self._indicators()
            if np.any((z > 0) != (z_new > 0)):
                return self._locate(ti, x, z, dt), True
            x, z = x_new, z_new
        return target, False

    def _rk4_stage(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        k1 = self._derivatives(t, x)
        k2 = self._derivatives(t + 0.5 * dt, x + (0.5 * dt) * k1)
        k3 = self._derivatives(t + 0.5 * dt, x + (0.5 * dt) * k2)
        k4 = self._derivatives(t + dt, x + dt * k3)
        return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)

    def _locate(self, t: float, x: np.ndarray, z: np.ndarray, dt: float) -> float:
        """Bisect the substep from (t, x) to the first crossing of an indicator; leaves the FMU at
        the end of the bracket (just after the crossing) and returns its time."""
        low, high = 0.0, dt
        while high - low > self.event_tolerance:
            middle = 0.5 * (low + high)
            x_mid = self._rk4_stage(t, x, middle)
            self._set_time(t + middle)
            self._write_x(x_mid)
            if np.any((z > 0) != (self._indicators() > 0)):
                high = middle
            else:
                low = middle
        x_high = self._rk4_stage(t, x, high)
        self._set_time(t + high)
        self._write_x(x_high)
        return t + high

    # ----- state -----------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """What the FMU state lacks; saving it makes the next step restart CVODE (so that a run
        restored from it takes the same steps)."""
        self.restart_due = True
        return {"next_time": math.nan if self.next_time is None else self.next_time}

    def set_state(self, state: dict[str, Any]) -> None:
        next_time = float(state["next_time"])
        self.next_time = None if math.isnan(next_time) else next_time
        self.restart_due = True
