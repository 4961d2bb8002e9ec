"""A run: a diagram on the time grid ``t0 + k * step``, with recording, checks, checkpoints and stop
requests. How the blocks are stepped between two points is the algorithm's (``cosim.master.algorithms``).

The blocks are the diagram's own objects and hold their state, so one diagram object has at most
one live ``Simulation`` (or ``Subsystem``): a second one is refused with a ``CosimError`` naming the
diagram until the first is terminated (``terminate()``) or garbage (see ``cosim.master.algorithms.Master``).
"""

from __future__ import annotations

import fnmatch
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from cosim.master.adaptive import AdaptiveSteps, StepControl
from cosim.master.ecco import NANOSECOND, EccoConfiguration, EccoSteps, power_bonds as as_power_bonds
from cosim.master.algorithms import create_master
from cosim.master.iteration import CouplingIteration
from cosim.core.block import snapshot
from cosim.core.clock import whole_steps
from cosim.core.diagram import Diagram
from cosim.errors import CosimError, DiagramError, SimulationError, StopSimulation, cut
from cosim.master.loops import LoopSolver
from cosim.master.compiled_run import CHUNK, compiled_run
from cosim.master.result import Recorder, Result


class Simulation:
    """Simulate ``diagram`` with the master step ``step`` [s] from ``t0`` [s].

    ``method`` is "jacobi" or "gauss-seidel" (see ``cosim.master.algorithms``), or "adaptive": steps
    sized by an estimate of the coupling error, rejected and repeated when it is above the
    tolerance (``cosim.master.adaptive``: ``step`` is then the first step, and ``rtol``, ``atol``,
    ``min_step``, ``max_step`` [s], ``rollback`` and ``tick`` [s] are its settings), or "ecco":
    libcosim's energy-conservation step control over the ``power_bonds`` (``cosim.master.ecco``:
    ``step`` is the first step, the fields of ``EccoConfiguration`` its settings). ``iterate=True``
    (with "jacobi" or "gauss-seidel") repeats each step from the blocks' saved states until the
    coupling inputs converge to ``coupling_tol`` or ``max_iterations`` passes are made
    (``cosim.master.iteration``). ``record`` is None (every
    output) or a list of "block.port" names or glob patterns ("plant.*"); ``record_interval`` [s],
    a whole multiple of ``step``, thins the recording (default: every step). ``loop_solver`` (a
    ``LoopSolver``) enables solving algebraic loops. ``extrapolation`` (0, 1 or 2, or a mapping of
    input "block.port" -> order) makes the inputs follow, over each step, the polynomial through
    their values at the last 1-3 communication points instead of being held (blocks that can use
    it: ``cosim.master.extrapolation``); 0, the default, holds them. ``compiled_group`` (default True)
    lets the blocks that offer native members be stepped by one compiled call per communication
    point where the method allows it (``cosim.master.compiled_group``: "jacobi", no extrapolation,
    no iteration); the results are the same bits either way, False keeps every block in Python.

    The constructor initialises every block at t0 and computes and records the outputs at t0;
    ``run(t_end)`` advances to ``t_end`` and may be called again to continue. The blocks are the
    diagram's own objects, so a diagram has one live simulation at a time: a second is refused
    (``CosimError`` naming the diagram) until ``terminate()`` releases the first.
    """

    def __init__(
        self,
        diagram: Diagram,
        step: float,
        *,
        method: str = "jacobi",
        t0: float = 0.0,
        record: Iterable[str] | None = None,
        record_interval: float | None = None,
        loop_solver: LoopSolver | None = None,
        extrapolation: int | Mapping[str, int] = 0,
        iterate: bool = False,
        coupling_tol: float = 1e-8,
        max_iterations: int = 20,
        power_bonds: Iterable[Any] | None = None,
        compiled_group: bool = True,
        **step_control: Any,
    ):
        self.step, self.t0 = self._seconds("step", step), self._seconds("t0", t0)
        if not self.step > 0:
            raise CosimError(f"step must be a positive number of seconds, got {step!r}")
        control = self._step_control(method, extrapolation, step_control)
        if power_bonds is not None and method != "ecco":
            raise CosimError(f"power_bonds apply to method='ecco' only, not to method={method!r}")
        bonds = as_power_bonds(power_bonds) if method == "ecco" else None
        self.tick = (
            self.step if control is None else NANOSECOND if isinstance(control, EccoConfiguration) else control.tick
        )
        """The unit of ``k`` [s]: the step, or the adaptive method's tick, or ecco's nanosecond."""
        algorithm = "jacobi" if control is not None else method
        self.master = create_master(
            diagram,
            self.tick,
            algorithm,
            loop_solver,
            extrapolation=extrapolation,
            compiled_group=bool(compiled_group) and control is None and not iterate,  # those roll steps back
        )
        try:
            self.adaptive = self._variable_steps(control, bonds)
            """The step control of the adaptive or the ecco method, or None on the fixed grid."""
            self.iteration = self._iteration(iterate, coupling_tol, max_iterations)
            """The iteration of each step until the coupling converges, or None (one pass)."""
            self._prepare(diagram, method, record, record_interval)
        except BaseException:
            self.master.release()  # a simulation that failed to start holds nothing
            raise

    @staticmethod
    def _step_control(
        method: str, extrapolation: int | Mapping[str, int], settings: Mapping[str, Any]
    ) -> StepControl | EccoConfiguration | None:
        """The adaptive or the ecco method's settings (None for the fixed-step methods, which take none)."""
        kinds = {"adaptive": StepControl, "ecco": EccoConfiguration}
        unknown = sorted(
            set(settings) - set(StepControl.__dataclass_fields__) - set(EccoConfiguration.__dataclass_fields__)
        )
        if unknown:
            raise CosimError(f"Simulation got unexpected keyword arguments {', '.join(map(repr, unknown))}")
        if method not in kinds:
            if settings:
                raise CosimError(
                    f"{', '.join(sorted(settings))} apply to method='adaptive' or 'ecco' only, not to method={method!r}"
                )
            return None
        foreign = sorted(set(settings) - set(kinds[method].__dataclass_fields__))
        if foreign:
            raise CosimError(f"{', '.join(foreign)} do not apply to method={method!r}")
        if extrapolation:
            raise CosimError(f"method={method!r} holds the inputs over each step: give extrapolation=0")
        return kinds[method](**settings)

    def _variable_steps(self, control, bonds) -> AdaptiveSteps | EccoSteps | None:
        if control is None:
            return None
        if isinstance(control, EccoConfiguration):
            return EccoSteps(self.master, control, bonds, self.step, self.t0)
        return AdaptiveSteps(self.master, control, self.step, self.t0)

    def _iteration(self, iterate: bool, coupling_tol: float, max_iterations: int) -> CouplingIteration | None:
        if not isinstance(iterate, bool):
            raise CosimError(f"iterate must be True or False, got {iterate!r}")
        if not iterate:
            return None
        if self.adaptive is not None:
            raise CosimError("iterate=True repeats steps of a fixed size: use method 'jacobi' or 'gauss-seidel'")
        return CouplingIteration(self.master, coupling_tol, max_iterations)

    def _prepare(
        self, diagram: Diagram, method: str, record: Iterable[str] | None, record_interval: float | None
    ) -> None:
        """The rest of the constructor: recording, and the blocks initialised at t0."""
        self.diagram = diagram
        self.recorded = self._select(record)
        self.record_every = 1 if record_interval is None else whole_steps(record_interval, self.tick, "record_interval")
        if self.record_every < 1:
            raise CosimError(f"record_interval must be at least one step, got {record_interval!r}")
        self.recorder = Recorder(
            {name: self.master.sizes[name] for name in self.recorded},
            dtypes={name: self.master.ports[name].dtype for name in self.recorded},
        )
        self.k = 0
        self.stopped: dict[str, Any] | None = None
        """Who ended the run early (``StopSimulation``): block, time [s], reason; None while it runs."""
        self._stop_requested = False
        self._off_grid_point: tuple[int, dict] | None = None
        """(k, outputs) of the last point reached off the recording grid."""
        ports = self.master.ports
        self.meta = {
            "diagram": diagram.name,
            "step": self.step,
            "t0": self.t0,
            "method": method,
            **self._extrapolation(),
            **self._adaptive_settings(),
            "units": {name: ports[name].unit for name in self.recorded},
            "descriptions": {name: ports[name].description for name in self.recorded if ports[name].description},
        }
        named = {
            name: [f"{name.partition('.')[0]}.{label}" for label in ports[name].element_labels()]
            for name in self.recorded
            if ports[name].element_names is not None
        }
        if named:  # an FMU's variable names for the columns of its ports (cosim.master.result)
            self.meta["element_names"] = named
        try:
            self.master.initialize(self.t0)
            self._check_finite(self.t0)
        except SimulationError as exc:
            exc.result = self.result()
            raise
        if isinstance(self.adaptive, AdaptiveSteps):
            self.adaptive.check_rollback()
        self.master.publish()
        self.recorder.record(self.t0, self.master.values)
        self._publish_recorded = self.master.publisher(self.recorded)
        """``values`` of the recorded outputs brought up to date (the compiled group's own buffers)."""
        fixed_steps = self.adaptive is None and self.iteration is None
        self.compiled_run = compiled_run(self.master.fast, self.recorder) if fixed_steps else None
        """The run loop in compiled code (``cosim.master.compiled_run``), or None: point by point."""

    @staticmethod
    def _seconds(what: str, value: Any) -> float:
        try:
            seconds = float(value)
        except (TypeError, ValueError):
            seconds = np.nan
        if not np.isfinite(seconds):
            raise CosimError(f"{what} must be a finite number of seconds, got {value!r}")
        return seconds

    def _select(self, record: Iterable[str] | None) -> list[str]:
        names = sorted(self.master.sizes)
        if record is None:
            return names
        if isinstance(record, str):
            record = [record]
        patterns = list(record)
        unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(n, p) for n in names)]
        if unmatched:
            raise DiagramError(self.diagram.name, [f"record pattern '{p}' matches no output" for p in unmatched])
        return [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]

    @property
    def t(self) -> float:
        """The current communication point [s]."""
        return self._time(self.k)

    def _time(self, k: int) -> float:
        """The time of point ``k`` [s]: t0 + k * step, or the step control's tick ``k``."""
        return self.t0 + k * self.tick if self.adaptive is None else self.adaptive.time(k)

    def _check_finite(self, t: float, k: int | None = None, failure: SimulationError | None = None) -> None:
        """Raise a ``SimulationError`` naming the block and port that produced the first NaN or Inf
        among the outputs computed at communication point ``k`` (every output when None); with
        ``failure``, the error of a block that raised on such a value, which it then names too."""
        if not self.master.all_finite(k):
            bad = self.master.first_nonfinite()
            block, port = bad.split(".", 1)
            reached = [n for n, v in self.master.values.items() if n != bad and not np.isfinite(v).all()]
            downstream = f"; also non-finite: {cut(', '.join(reached), 160)}" if reached else ""
            then = f"; then {failure}" if failure is not None else ""
            raise SimulationError(
                f"output {bad} is not finite ({cut(self.master.values[bad], 80)}) at t = {t:.12g} s "
                f"(block '{block}', port '{port}' produced it{downstream}){then}",
                block=block,
                port=port,
                time=t,
            ) from failure

    def run(
        self,
        t_end: float,
        progress: Callable[[float, float], None] | None = None,
        pace: Callable[[float], None] | None = None,
        max_steps: int | None = None,
    ) -> Result:
        """Advance to ``t_end`` [s] (a communication point), or by ``max_steps`` steps if that comes
        first; returns everything recorded since t0.

        ``progress(t, t_end)`` is called about every 0.1 % of the run; ``pace(t)`` after every
        communication step, once its outputs are recorded (real-time pacing waits in it). On failure the
        ``SimulationError`` carries the partial result in ``error.result``, up to the last
        communication point completed. After ``request_stop()`` the run returns at the next
        communication point (``self.t`` tells which). With the adaptive method ``t_end`` is a
        breakpoint (the last step ends there), so ``run(0.4); run(1)`` is not the grid of ``run(1)``;
        a run stopped at one of its own points (``request_stop``, ``max_steps``) continues on it.
        """
        k_end = whole_steps(t_end - self.t0, self.tick, f"t_end - t0 (t_end = {t_end!r} s)")
        if k_end < self.k:
            raise SimulationError(f"t_end = {t_end!r} s is before the current time {self.t:.12g} s")
        if self.stopped is not None:
            return self.result()
        if self.k % self.record_every:
            self._off_grid_point = (self.k, self.master.point_values())
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise CosimError(f"max_steps must be a positive integer or None, got {max_steps!r}")
        try:
            self.master.bind_changed_members()
            if self.adaptive is None:
                k_stop = k_end if max_steps is None else min(k_end, self.k + max_steps)
                self._run_fixed(k_stop, t_end, progress, pace)
            else:
                self._run_adaptive(k_end, t_end, progress, pace, max_steps)
        except SimulationError as exc:
            exc.result = self.result()
            raise
        finally:
            self.master.publish()  # values and inputs as the Python path leaves them
        return self.result()

    def _run_fixed(self, k_end: int, t_end: float, progress, pace) -> None:
        """``run`` on the grid t0 + k * step."""
        if self.compiled_run is not None and pace is None:
            self._run_compiled(k_end, t_end, progress)
            return
        master = self.master
        advance = master.advance if self.iteration is None else self.iteration.advance
        t0, step = self.t0, self.step
        k_start = self.k
        report_every = max(1, (k_end - k_start) // 1000)
        for k in range(self.k, k_end):
            if self._stop_requested:
                self._stop_requested = False
                break
            k_next = k + 1
            t_next = t0 + k_next * step
            if not self._advanced(advance, k, t0 + k * step, k_next, t_next):
                break
            self._reached(k_next, t_next)
            if pace is not None:
                pace(t_next)
            if progress is not None and ((k_next - k_start) % report_every == 0 or k_next == k_end):
                progress(t_next, t_end)

    def _run_compiled(self, k_end: int, t_end: float, progress) -> None:
        """``_run_fixed`` with the run loop in compiled code, stretches of points ending where
        ``progress`` is due (``cosim.master.compiled_run``)."""
        compiled, fast = self.compiled_run, self.master.fast
        t0, step, every = self.t0, self.step, self.record_every
        k_start = self.k
        report_every = max(1, (k_end - k_start) // 1000)
        while self.k < k_end:
            if self._stop_requested:
                self._stop_requested = False
                break
            k_stop = min(k_end, self.k + CHUNK)
            if progress is not None:
                k_stop = min(k_stop, k_start + ((self.k - k_start) // report_every + 1) * report_every)
            done, row = compiled.run(self.k, k_stop, t0, step, every)
            self.k += done
            if row >= 0:  # the next point's program failed: finished as the loop point by point would

                def finish(k, t, t_next, h, row=row):
                    fast.finish_failed(row, k, t, t_next, h)

                k_next = self.k + 1
                t_next = t0 + k_next * step
                if not self._advanced(finish, self.k, t0 + self.k * step, k_next, t_next):
                    break
                self._reached(k_next, t_next)
            elif self.k % every:
                self._off_grid_point = (self.k, self.master.point_values())
            else:  # the recorded outputs in values, as the loop point by point leaves them
                self._publish_recorded()
            if progress is not None and ((self.k - k_start) % report_every == 0 or self.k == k_end):
                progress(t0 + self.k * step, t_end)

    def _advanced(self, advance, k: int, t: float, k_next: int, t_next: float) -> bool:
        """``advance`` from point ``k`` (time ``t`` [s]) to point ``k_next`` and the check of its
        outputs; False when a block asked to stop (the run has ended at ``k_next``)."""
        try:
            advance(k, t, t_next, self.step)
        except StopSimulation as stop:
            self._stop(stop, k_next)
            return False
        except SimulationError as failure:  # a block that consumed a NaN or Inf: name its producer
            self._check_finite(t_next if failure.time is None else failure.time, None, failure)
            raise
        if not self.master.all_finite(k_next):
            self._check_finite(t_next, k_next)
        return True

    def _reached(self, k: int, t: float) -> None:
        """Point ``k`` (time ``t`` [s]) completed: recorded when it is on the recording grid."""
        self.k = k
        if k % self.record_every == 0:
            self._publish_recorded()
            self.recorder.record(t, self.master.values)
        else:  # the arrays, not copies: the master replaces them, never writes into them
            self._off_grid_point = (k, self.master.point_values())

    def _run_adaptive(self, k_end: int, t_end: float, progress, pace, max_steps: int | None) -> None:
        """``run`` with the adaptive or the ecco method: steps of whole ticks, each up to the next breakpoint."""
        adaptive, values, every = self.adaptive, self.master.values, self.record_every
        report_every, next_report = max(1, (k_end - self.k) // 1000), self.k
        steps_left = -1 if max_steps is None else max_steps
        while self.k < k_end and steps_left:
            steps_left -= 1
            if self._stop_requested:
                self._stop_requested = False
                break
            try:
                k_next, stop = adaptive.step(self.k, adaptive.next_breakpoint(self.k, k_end, every))
            except SimulationError as failure:  # a block that consumed a NaN or Inf: name its producer
                self._check_finite(self.t if failure.time is None else failure.time, None, failure)
                raise
            t_next = adaptive.time(k_next)
            if stop is not None:
                self._stop(stop, k_next)
                break
            if not self.master.all_finite(k_next):
                self._check_finite(t_next, k_next)
            self.k = k_next
            if k_next % every == 0:
                self.recorder.record(t_next, values)
            else:
                self._off_grid_point = (k_next, values.copy())
            if pace is not None:
                pace(t_next)
            if progress is not None and (k_next >= next_report or k_next == k_end):
                next_report = k_next + report_every
                progress(t_next, t_end)

    def _stop(self, stop: StopSimulation, k_next: int) -> None:
        """End the run at point ``k_next`` as a block asked: the outputs there are recorded (also
        off the recording grid) and later ``run`` calls return the same result."""
        t_next = self._time(k_next)
        self._check_finite(t_next)
        self.k = k_next
        self.master.publish()
        self.recorder.record(t_next, self.master.values)
        self._off_grid_point = None
        self.stopped = {"block": stop.block, "time": stop.time, "reason": stop.reason}
        self.meta["stopped"] = self.stopped

    def request_stop(self) -> None:
        """Make the running (or next) ``run`` return at its next communication point; safe to call
        from a signal handler."""
        self._stop_requested = True

    def result(self) -> Result:
        """Everything recorded so far, ending at the current communication point: a point off the
        recording grid (an end time or a failure between two recording points) is appended."""
        statistics = self.statistics()
        meta = {**self.meta, "steps": statistics} if statistics else self.meta
        result = self.recorder.result(meta=meta)
        last = self._off_grid_point
        if last is None or last[0] != self.k or not self.k % self.record_every:
            return result
        return Result(
            np.append(result.t, self.t),
            {n: np.vstack([result[n], last[1][n][None, :]]) for n in result.signals},
            result.meta,
        )

    def terminate(self) -> None:
        """End the run: let every block release its resources, and release the diagram for
        another ``Simulation``."""
        try:
            self.master.terminate()
        finally:
            self.master.release()

    # ----- checkpoints -------------------------------------------------------------------
    def save_checkpoint(self) -> dict[str, Any]:
        """A plain, deep-copied snapshot of the whole simulation at the current communication point."""
        return snapshot(
            {
                **self._settings(),
                "k": self.k,
                **({"step_control_state": self.adaptive.get_state()} if self.adaptive is not None else {}),
                **({"iteration_state": self.iteration.get_state()} if self.iteration is not None else {}),
                "master": self.master.get_state(),
                "recorder": self.recorder.get_state(),
            }
        )

    def _settings(self) -> dict[str, Any]:
        """What a checkpoint must share with the simulation that restores it."""
        return {
            "diagram": self.diagram.name,
            "step": self.step,
            "t0": self.t0,
            "method": self.master.method,
            **self._extrapolation(),
            **self._adaptive_settings(),
            "record": self.recorded,
            "record_every": self.record_every,
        }

    def _adaptive_settings(self) -> dict[str, Any]:
        """``{"step_control": settings}`` with the adaptive method, ``{"iteration": settings}`` with
        ``iterate``, else nothing."""
        if isinstance(self.adaptive, EccoSteps):
            return {"step_control": self.adaptive.settings()}
        if self.adaptive is not None:
            return {"step_control": self.adaptive.control.settings()}
        return {"iteration": self.iteration.settings()} if self.iteration is not None else {}

    def statistics(self) -> dict[str, Any]:
        """The adaptive method's ``macro_steps``, ``rejected_steps``, ``steps_at_min_step``,
        ``step_min`` and ``step_max`` [s] so far, or the iteration's ``macro_steps``,
        ``iterations``, ``max_iterations_per_step`` and ``unconverged_steps``; empty on the
        fixed grid with one pass per step (k steps of ``step``)."""
        if self.adaptive is not None:
            return self.adaptive.report()
        return {"macro_steps": self.k, **self.iteration.report()} if self.iteration is not None else {}

    def _extrapolation(self) -> dict[str, Any]:
        """``{"extrapolation": block -> {input -> order}}`` when any input is extrapolated, else
        nothing (results and checkpoints of held runs are as they always were)."""
        return {"extrapolation": self.master.extrapolated} if self.master.extrapolated else {}

    def restore_checkpoint(self, checkpoint: Mapping[str, Any]) -> None:
        """Continue from ``checkpoint`` (of a simulation of the same diagram and settings)."""
        mine = self._settings()
        wrong = [
            f"{key}: {checkpoint.get(key)!r} against {value!r}"
            for key, value in mine.items()
            if checkpoint.get(key) != value
        ]
        if wrong:
            raise SimulationError("checkpoint is of another simulation (" + "; ".join(wrong) + ")")
        self.master.set_state(checkpoint["master"])
        self.recorder.set_state(snapshot(checkpoint["recorder"]))
        self.k = int(checkpoint["k"])
        if self.adaptive is not None:
            self.adaptive.set_state(checkpoint["step_control_state"])
        if self.iteration is not None:
            self.iteration.set_state(checkpoint["iteration_state"])
        self._off_grid_point = None
