"""SUNDIALS CVODE (the SUNDIALS 7 libraries that fmpy bundles) for one model-exchange FMU.

fmpy's own ``CVodeSolver`` fixes the method (BDF), the absolute tolerances (``rtol * nominal``)
and cannot stop exactly at a time; this class drives the same libraries through fmpy's ctypes
bindings with what the importer needs:

* ``method``: "bdf" (variable order 1-5, for stiff models) or "adams" (Adams-Moulton, order 1-12,
  for smooth non-stiff ones); both with a dense direct linear solver in the Newton iteration;
* ``rtol`` and per-state absolute tolerances ``atol`` [units of each state];
* ``max_step`` [s] (``inf``: no limit);
* ``advance(tout, tstop)``: CVODE steps over ``tout`` and interpolates back (its normal mode: the
  history is kept, so a communication point costs no step), but never beyond ``tstop`` (a time
  event: the model's right-hand side may jump there);
* ``restart(t)``: a new start (order 1, a new first step) from the FMU's states at ``t``, for
  where the states or the right-hand side jumped (events, changed inputs, a restored state);
* ``steps``, ``rhs_evaluations``, ``restarts``: counters, for tests and reports (a restart
  before CVODE took a step since its start is not counted: it changes nothing).

An exception raised by a callback into the FMU (CVODE's C code cannot pass it on) makes the
callback report an unrecoverable failure to CVODE; ``advance`` then raises that exception.
"""

from __future__ import annotations

import ctypes
from typing import Any, Callable

import numpy as np

METHODS = ("bdf", "adams")
_CV_TSTOP_RETURN = 1

_MAX_STEPS_PER_CALL = 100_000
"""CVODE's limit of internal steps per ``advance`` (its own default, 500, is short for a long
communication step of a stiff model); reaching it is an error that names the interval."""


def _sundials() -> Any:
    """fmpy's bindings, imported when a solver is made (fmpy loads the libraries on import)."""
    import fmpy.sundials as sundials
    from fmpy.sundials import cvode
    from fmpy.sundials.libraries import sundials_core, sundials_cvode

    for library, name, argtypes in (
        (sundials_cvode, "CVodeSetStopTime", [ctypes.c_void_p, ctypes.c_double]),
        (sundials_cvode, "CVodeGetNumSteps", [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]),
        (sundials_cvode, "CVodeGetNumRhsEvals", [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]),
        (sundials_core, "SUNLinSolFree", [ctypes.c_void_p]),
        (sundials_core, "SUNMatDestroy", [ctypes.c_void_p]),
        (sundials_core, "N_VDestroy", [ctypes.c_void_p]),
        (sundials_core, "SUNContext_Free", [ctypes.POINTER(ctypes.c_void_p)]),
    ):
        function = getattr(library, name)
        function.argtypes, function.restype = argtypes, ctypes.c_int
        setattr(cvode, name, function)
    return sundials, cvode


class CvodeError(RuntimeError):
    """CVODE gave up (its message), or set up failed."""


class Cvode:
    """CVODE on the FMU's continuous states (see the module docstring).

    The callbacks are the FMU's: ``set_time(t)``, ``get_x(buffer, n)``, ``set_x(buffer, n)``,
    ``get_dx(buffer, n)``, ``get_z(buffer, n)`` (``buffer`` a ctypes double pointer). A model
    without states gets one dummy state of derivative 0, so that CVODE still finds its roots.
    """

    def __init__(
        self,
        *,
        nx: int,
        nz: int,
        callbacks: dict[str, Callable],
        t0: float,
        method: str,
        rtol: float,
        atol: np.ndarray,
        max_step: float,
    ):
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        sundials, self._cv = _sundials()
        self.nx, self.nz, self.states = max(nx, 1), nz, nx
        self.set_time, self.get_x, self.set_x = callbacks["set_time"], callbacks["get_x"], callbacks["set_x"]
        self.get_dx, self.get_z = callbacks["get_dx"], callbacks["get_z"]
        self.error: BaseException | None = None
        self.message = ""
        self.restarts = 0
        self._before_restarts = {"CVodeGetNumSteps": 0, "CVodeGetNumRhsEvals": 0}
        """The counters of the runs before the last restart (CVodeReInit sets them to 0)."""
        s, cv = sundials, self._cv
        self._data = s.NV_DATA_S
        self._context = ctypes.c_void_p()
        self._check(s.SUNContext_Create(s.SUN_COMM_NULL, ctypes.byref(self._context)), "SUNContext_Create")
        self._x = s.N_VNew_Serial(self.nx, self._context)
        self._abstol = s.N_VNew_Serial(self.nx, self._context)
        self._px = s.NV_DATA_S(self._x)
        self.x = np.ctypeslib.as_array(self._px, (self.nx,))
        np.ctypeslib.as_array(s.NV_DATA_S(self._abstol), (self.nx,))[:] = atol if nx else 1.0
        self._read_states()
        self._mem = cv.CVodeCreate(cv.CV_BDF if method == "bdf" else cv.CV_ADAMS, self._context)
        self._rhs = cv.CVRhsFn(self._f)  # kept: CVODE holds the pointers
        self._root = cv.CVRootFn(self._g)
        self._handler = s.SUNErrHandlerFn(self._on_error)
        self._check(cv.CVodeInit(self._mem, self._rhs, t0, self._x), "CVodeInit")
        self._check(cv.CVodeSVtolerances(self._mem, rtol, self._abstol), "CVodeSVtolerances")
        self._check(cv.CVodeRootInit(self._mem, nz, self._root), "CVodeRootInit")
        self._matrix = s.SUNDenseMatrix(self.nx, self.nx, self._context)
        self._linear = s.SUNLinSol_Dense(self._x, self._matrix, self._context)
        self._check(s.CVodeSetLinearSolver(self._mem, self._linear, self._matrix), "CVodeSetLinearSolver")
        self._check(cv.CVodeSetMaxStep(self._mem, max_step), "CVodeSetMaxStep")
        self._check(cv.CVodeSetMaxNumSteps(self._mem, _MAX_STEPS_PER_CALL), "CVodeSetMaxNumSteps")
        self._check(cv.CVodeSetNoInactiveRootWarn(self._mem), "CVodeSetNoInactiveRootWarn")
        self._check(s.SUNContext_PushErrHandler(self._context, self._handler, None), "SUNContext_PushErrHandler")
        self._stop: float | None = None
        self._advanced = False
        """CVODE stepped since it started or restarted (a restart before that is not counted)."""

    def _check(self, flag: int, call: str) -> None:
        if flag != 0:
            raise CvodeError(f"{call} failed (flag {flag}){f': {self.message}' if self.message else ''}")

    def _on_error(self, line: int, function: bytes, file: bytes, message: bytes, code: int, *_: Any) -> None:
        self.message = f"{(function or b'').decode()}: {(message or b'').decode()}"

    def _read_states(self) -> None:
        if self.states:
            self.get_x(self._px, self.nx)
        else:
            self.x[:] = 1.0

    # ----- callbacks from CVODE's C code: an exception cannot cross it ----------------------
    def _f(self, t: float, y: Any, ydot: Any, _: Any) -> int:
        try:
            self.set_time(t)
            if self.states:
                self.set_x(self._data(y), self.nx)
                self.get_dx(self._data(ydot), self.nx)
            else:
                self._data(ydot)[0] = 0.0
            return 0
        except BaseException as exc:  # KeyboardInterrupt too: ctypes would print and drop it
            self.error = self.error or exc
            return -1

    def _g(self, t: float, y: Any, gout: Any, _: Any) -> int:
        try:
            self.set_time(t)
            if self.states:
                self.set_x(self._data(y), self.nx)
            self.get_z(gout, self.nz)
            return 0
        except BaseException as exc:  # KeyboardInterrupt too: ctypes would print and drop it
            self.error = self.error or exc
            return -1

    # ----- integration ----------------------------------------------------------------------
    def advance(self, tout: float, tstop: float | None = None) -> tuple[float, bool]:
        """Integrate to ``tout`` [s] (never past ``tstop`` [s]); returns (time reached, a root
        found). Leaves the FMU at that time with the solution's states."""
        if tstop is not None and tstop != self._stop:
            self._check(self._cv.CVodeSetStopTime(self._mem, tstop), "CVodeSetStopTime")
            self._stop = tstop
        reached = ctypes.c_double()
        self._advanced = True
        flag = self._cv.CVode(self._mem, tout, self._x, ctypes.byref(reached), self._cv.CV_NORMAL)
        if flag < 0:
            error, self.error = self.error, None
            if error is not None:
                raise error
            raise CvodeError(f"CVode flag {flag}: {self.message}")
        if flag == _CV_TSTOP_RETURN:  # CVODE forgets a stop time once it stopped there
            self._stop = None
        if self.states:
            self.set_x(self._px, self.nx)
        self.set_time(reached.value)
        return reached.value, flag == self._cv.CV_ROOT_RETURN

    def restart(self, t: float) -> None:
        """Start afresh at ``t`` [s] from the FMU's states (``CVodeReInit``)."""
        for name in self._before_restarts:
            self._before_restarts[name] += self._counter(name)
        self._read_states()
        self._check(self._cv.CVodeReInit(self._mem, t, self._x), "CVodeReInit")
        self._stop = None
        self.restarts += self._advanced
        self._advanced = False

    def _counter(self, name: str) -> int:
        value = ctypes.c_long()
        self._check(getattr(self._cv, name)(self._mem, ctypes.byref(value)), name)
        return value.value

    @property
    def steps(self) -> int:
        """Internal steps taken so far (over all restarts)."""
        return self._before_restarts["CVodeGetNumSteps"] + self._counter("CVodeGetNumSteps")

    @property
    def rhs_evaluations(self) -> int:
        """Right-hand side (getDerivatives) evaluations so far, the Jacobian's included."""
        return self._before_restarts["CVodeGetNumRhsEvals"] + self._counter("CVodeGetNumRhsEvals")

    def __del__(self) -> None:
        cv = getattr(self, "_cv", None)
        if cv is None or not getattr(self, "_context", None):
            return
        if getattr(self, "_mem", None):
            cv.CVodeFree(ctypes.byref(ctypes.c_void_p(self._mem)))
        for name, handle in (("SUNLinSolFree", "_linear"), ("SUNMatDestroy", "_matrix")):
            if getattr(self, handle, None):
                getattr(cv, name)(getattr(self, handle))
        for handle in ("_x", "_abstol"):
            if getattr(self, handle, None):
                cv.N_VDestroy(getattr(self, handle))
        cv.SUNContext_Free(ctypes.byref(self._context))
