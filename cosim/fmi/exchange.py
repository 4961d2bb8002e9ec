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

* ``"cvode"`` (default): SUNDIALS CVODE (BDF, dense Newton) as bundled with fmpy
  (``fmpy.sundials.CVodeSolver``), with relative tolerance ``rtol`` and absolute tolerances
  ``rtol * nominal`` per state, restarted at every communication point (the inputs may jump
  there, and a run resumed from a checkpoint then gives the same bits). Chosen over scipy's
  ``solve_ivp`` because it runs in C, locates state events itself by root finding (to about the
  solver's round-off in time), and is what fmpy's own ``simulate_fmu`` uses, so results can be
  compared tightly.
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
from cosim.fmi.errors import FmuSolverError

INTEGRATORS = ("cvode", "rk4")

_Pointer = ctypes.POINTER(ctypes.c_double)


def _same_time(a: float, b: float) -> bool:
    """Times equal up to round-off (event times are computed by the FMU, step ends by the master)."""
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


class _Inputs:
    """CVodeSolver's input hook: the block's inputs are held over the step, so nothing to apply."""

    def apply(self, time: float, **_: Any) -> None:
        return None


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
        if not (rtol > 0 and event_tolerance > 0 and max_event_iterations >= 1):
            raise ValueError("rtol and event_tolerance must be positive and max_event_iterations at least 1")
        self.adapter, self.nx, self.nz = adapter, nx, nz
        self.integrator, self.substeps, self.rtol = integrator, int(substeps), float(rtol)
        self.event_tolerance, self.max_event_iterations = float(event_tolerance), int(max_event_iterations)
        self.completed_step_needed = completed_step_needed
        self.functions = adapter.me_functions()
        self.x, self.dx, self.z = np.zeros(max(nx, 1)), np.zeros(max(nx, 1)), np.zeros(max(nz, 1))
        self.px, self.pdx, self.pz = (a.ctypes.data_as(_Pointer) for a in (self.x, self.dx, self.z))
        self.next_time: float | None = None
        self.solver = None
        self.pending_error: Exception | None = None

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
        raise FmuSolverError(
            f"event iteration at t = {t:.12g} s did not converge in {self.max_event_iterations} "
            "iterations (the FMU kept asking for new discrete states)",
            fmu=self.adapter.fmu_path,
            instance=self.adapter.instance,
        )

    # ----- integration -----------------------------------------------------------------------
    def step(self, t: float, h: float) -> float | None:
        """Integrate from ``t`` to ``t + h`` [s] handling every event on the way; returns the time
        of a terminate request, or None when the step was completed."""
        t_end = t + h
        self._restart_solver(t)  # the inputs may jump here; and a restored state resumes bit for bit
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

    def _start_solver(self, t: float) -> None:
        if self.integrator != "cvode":
            return
        from fmpy.sundials import CVodeSolver

        guard = self._guard
        self.solver = CVodeSolver(
            nx=self.nx,
            nz=self.nz,
            get_x=guard("getContinuousStates", "get_x"),
            set_x=guard("setContinuousStates", "set_x"),
            get_dx=guard("getDerivatives", "get_dx"),
            get_z=guard("getEventIndicators", "get_z"),
            get_nominals=guard("getNominalsOfContinuousStates", "get_nominals"),
            set_time=guard("setTime", "set_time"),
            input=_Inputs(),
            startTime=t,
            relativeTolerance=self.rtol,
        )

    def _restart_solver(self, t: float) -> None:
        if self.solver is not None:
            self.solver.reset(t)

    def _guard(self, call: str, key: str) -> Callable:
        """The FMU function ``key`` for a callback from CVODE's C code, where an exception cannot
        propagate: a failure is kept (``_cvode`` raises it once CVODE has returned) and the
        values CVODE reads are poisoned with NaN, so that it gives up."""
        function, adapter = self.functions[key], self.adapter

        def guarded(*args: Any) -> Any:
            try:
                return adapter.call(call, function, *args)
            except Exception as exc:
                self.pending_error = self.pending_error or exc
                if len(args) == 2:  # (buffer, n)
                    buffer, n = args
                    for i in range(n):
                        buffer[i] = math.nan
                return None

        return guarded

    def _cvode(self, t: float, target: float, h: float) -> tuple[float, bool]:
        if self.solver is None:
            self._start_solver(t)
        try:
            state_event, _, reached = self.solver.step(t, target)
        except RuntimeError as exc:
            error, self.pending_error = self.pending_error, None
            if error is not None:
                raise error from exc
            raise FmuSolverError(
                f"CVODE failed on [{t:.12g}, {target:.12g}] s: {exc}",
                fmu=self.adapter.fmu_path,
                instance=self.adapter.instance,
            ) from exc
        if self.pending_error is not None:
            error, self.pending_error = self.pending_error, None
            raise error
        reached = target if not state_event else float(reached)
        self._set_time(reached)
        return reached, bool(state_event)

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
        return {"next_time": math.nan if self.next_time is None else self.next_time}

    def set_state(self, state: dict[str, Any], t: float) -> None:
        next_time = float(state["next_time"])
        self.next_time = None if math.isnan(next_time) else next_time
        self._restart_solver(t)
