"""Run a diagram file: build it with parameters, simulate, and write results, figures and a summary.

Output folder layout (``out``):

* ``result.npz``, ``result.csv`` -- every recorded signal (see ``cosim.master.result``), up to the time
  reached; an end time off the recording grid is recorded as a last sample. ``formats`` (``--format``)
  chooses them among ``result.npz``, ``result.csv`` (with ``result.units.csv``, the units of its
  columns), ``result.mat`` (Dymola/OpenModelica layout) and ``result.h5`` (HDF5);
* ``summary.json`` -- ``status``: "running" while the run goes on (a folder left "running" belongs
  to a process that was killed), then "completed" (result, metrics and figures written),
  "interrupted" (by SIGINT or SIGTERM: ``signal``; ``figures_pending`` when the signal came after the
  last step, before the figures were drawn) or "failed" (``error``); ``t_end`` asked for and
  ``t_reached``; ``setup_s`` [s], the wall time of initialising and of the first step (where
  compiled kernels are compiled on a fresh machine);
  ``wall_time_s`` [s], that of the rest of the run, ``cpu_time_s`` [s], the CPU time this process
  spent in it (an isolated FMU's child not counted), and ``real_time_factor``, the simulated time of
  the rest over its wall time (null when there was no rest); ``real_time`` with ``--real-time`` (the pacing's
  factor, overruns and worst lag, ``cosim.runs.pacing``); the scenario and parameters; ``config``, what
  the run was built from (the diagram file's path and SHA-256, scenario, parameters, end time,
  simulation options, loop solver, swapped FMUs and their SHA-256), which ``cosim sweep --resume``
  compares; ``description``, the scenario's one line when it has one; ``files``, every file the
  run wrote into ``out``; plus the study's ``metrics`` and whatever its ``report`` returns
  (``cosim.runs.study``);
* ``fmu.log`` -- the messages of the run's FMUs at ``log_level`` and above (``cosim.fmi.logs``),
  when there were any;
* figures -- those of the study's ``report(result, out, params, scenario)``, or ``signals.png``
  without one; also for an interrupted or failed run (a second signal skips them);
* ``checkpoint.pkl`` -- while the run goes on (every ``checkpoint_every`` seconds of wall time)
  and after it is interrupted: the whole simulation state and the run's ``config``, from which
  ``resume_run`` (``cosim run --resume DIR``) continues bit for bit, also after a SIGKILL. It is
  removed when the run reaches its end or fails (a run whose figures are pending resumes by drawing
  them from its result files). A digest, the run it belongs to and the versions that wrote it are
  checked before it is unpickled (``cosim.runs.checkpoints``); it is a pickle, which can carry code:
  resume only folders you wrote;
* ``.cosim.lock`` -- while the run goes on (``cosim.runs.folder_lock``): a second run into ``out``
  is refused, naming this one.

Every file is written atomically (``cosim.files``): a temporary name in the folder, then a rename,
so a kill or a full disk never leaves a truncated file under a final name; figures are drawn into a
temporary folder and moved in once ``summary.json`` lists them. ``out`` is checked (not a file,
creatable, writable) before anything is built, and the files of an earlier run in it (those its
``summary.json`` lists, plus the standard names above) are removed before the first step, so no
stale figure stands beside a new partial result.

Signals (``handle_signals=True``, as ``cosim run`` does): the first SIGINT or SIGTERM makes the run
stop at its next communication step and write everything above, then ``cosim.errors.Interrupted``
is raised (the CLI exits with 130 / 143); a second one skips the figures; one during setup ends
it at once; one after the last step (or while the figures are drawn) leaves them pending.

What a run takes besides the file and ``out`` is one ``RunOptions`` (``cosim.runs.options``). The
jobs of a run are modules of their own: ``configuration`` (what the run is, checked), ``out_folder``
(the folder and its standard names), ``folder_lock``, ``swaps`` (blocks replaced by FMUs), ``signals``,
``checkpoints``, ``outputs`` (results, summary, figures); this module runs one and reports its
status and timings.
"""

from __future__ import annotations

import contextlib
import signal
import time
from pathlib import Path
from typing import Any

from cosim.core.clock import time_reached
from cosim.errors import CosimError, Interrupted, SimulationError, cut, signal_name
from cosim.master.result import Result
from cosim.runs.checkpoints import Checkpoints, check_sources, open_checkpoint
from cosim.runs.configuration import comparable, run_config
from cosim.runs.diagram_file import load_study
from cosim.runs.folder_lock import FolderLock
from cosim.runs.options import RunOptions
from cosim.runs.out_folder import (
    CHECKPOINT_FILE,
    FMU_LOG,
    SUMMARY_FILE,
    check_out,
    read_summary,
    remove_previous_outputs,
    stored_result,
)
from cosim.runs.outputs import write_figures, write_results, write_summary
from cosim.runs.pacing import Pacer
from cosim.runs.run_inputs import prepare_inputs
from cosim.runs.signals import RunSignals
from cosim.runs.study import Study
from cosim.runs.swaps import swap_blocks


def run_file(
    path: str | Path,
    options: RunOptions | None = None,
    *,
    out: str | Path | None = None,
    study: Study | None = None,
    **changes: Any,
) -> tuple[Result, dict[str, Any]]:
    """Simulate the diagram file ``path`` (``study``: the file's, already loaded) with ``options``
    (``cosim.runs.options.RunOptions``; ``changes`` replace its fields: ``run_file(path, t_end=5)``);
    returns the result and the summary (also written to ``out``, when given).

    A failed run raises its ``SimulationError`` (or ``CosimError``) after writing what it computed;
    an interrupted one raises ``Interrupted``. Every option is checked before ``out`` is touched.
    """
    options = RunOptions.of(options, changes)
    study, config, loaded = run_config(path, options, study=study)
    description = loaded.description if loaded is not None else None
    scenario_params = dict(loaded.params) if loaded is not None else None
    return _Run(study, config, out, options, description=description, scenario_params=scenario_params).execute()


def resume_run(out: str | Path, options: RunOptions | None = None, **changes: Any) -> tuple[Result, dict[str, Any]]:
    """Continue the run whose checkpoint is in ``out`` (interrupted or killed) to its end time, bit
    for bit as if it had not stopped, or draw the figures of one stopped after its last step
    (``figures_pending``: no step again); refused when the diagram file or a swapped FMU changed.
    ``options`` say how the run goes on (progress, checkpoints, signals, figures); what is run comes
    from the checkpoint, and options that would change it are refused."""
    options = RunOptions.of(options, changes)
    given = options.given_config()
    if given:
        raise CosimError(f"resume_run takes the run's configuration from its checkpoint; drop {', '.join(given)}")
    out = Path(out)
    stored = read_summary(out) or {}
    description = stored.get("description")  # as the run read it from its scenario
    point = stored.get("study_parameters")
    options = RunOptions.of(options, {"study_parameters": point if isinstance(point, dict) else None})
    if stored.get("figures_pending") is True and isinstance(stored.get("config"), dict):
        config = stored["config"]  # stopped after its last step, before its figures: only they are left to draw
        check_sources(out, config, since="the run")
        return _Run(
            load_study(config["diagram"]), config, out, options, description=description, drawing=stored
        ).execute()
    sealed = open_checkpoint(out)
    study = load_study(sealed.config["diagram"])
    loaded = study.scenario(sealed.config["scenario"])
    scenario_params = dict(loaded.params) if loaded is not None else None
    if comparable(scenario_params) != sealed.scenario_params:
        raise CosimError(
            f"cannot resume '{out}' bit for bit: scenario {sealed.config['scenario']!r} changed since the "
            f"checkpoint (its parameters were {cut(sealed.scenario_params, 200)}, now {cut(scenario_params, 200)})"
        )
    saved = sealed.load()
    run = _Run(
        study, saved["config"], out, options, description=description, resume=saved, scenario_params=scenario_params
    )
    return run.execute()


class _Run:
    """One run from its configuration to its outcome (see the module docstring): set up, step,
    release the blocks, report the status and timings, write the outputs, return or raise."""

    def __init__(
        self,
        study: Study,
        config: dict[str, Any],
        out: str | Path | None,
        options: RunOptions,
        *,
        description: Any = None,
        resume: dict[str, Any] | None = None,
        drawing: dict[str, Any] | None = None,
        scenario_params: dict[str, Any] | None = None,
    ):
        self.study, self.config, self.options, self.resume, self.drawing = study, config, options, resume, drawing
        self.out = check_out(out) if out is not None else None
        self.t_end, self.step = config["t_end"], config["options"]["step"]
        self.summary: dict[str, Any] = {
            "diagram": str(config["diagram"]),
            "scenario": config["scenario"],
            "params": config["params"],
            "step": self.step,
            "t_end": self.t_end,
            "status": "running",
        }
        if isinstance(description, str):
            self.summary["description"] = description
        if options.study_parameters:
            self.summary["study_parameters"] = dict(options.study_parameters)
        self.result = self.simulation = self.failure = None
        self.swapped: dict[str, Any] = {}
        self.events = None  # the run's EventSchedule, when it has events
        self.checkpoints = (
            Checkpoints(self.out, config, options.checkpoint_every, scenario_params) if self.out is not None else None
        )
        self.start = self.warm = time.perf_counter()
        self.warm_cpu = time.process_time()
        self.t_warm: float | None = None
        self.pacer: Pacer | None = None
        self.prepared = False  # whether out has been cleared for this run: errors before that write nothing
        self.signals = RunSignals(options.handle_signals)

    def execute(self) -> tuple[Result, dict[str, Any]]:
        from cosim.fmi.logs import capture

        log = self.out / FMU_LOG if self.out is not None else None
        lock = FolderLock(self.out, "a run") if self.out is not None else contextlib.nullcontext()
        with lock, self.signals, capture(log, self.options.log_level):
            if self.drawing is not None:
                self._draw_pending()
            else:
                self._simulate()
                self._report()
                if self.prepared:
                    self._write()
        return self._outcome()

    def _draw_pending(self) -> None:
        """Draw the figures of a run that stopped after its last step, before them (``drawing``: its
        summary), from its result files; then it is completed."""
        stored = self.drawing
        self.summary = {k: v for k, v in stored.items() if k not in ("config", "signal", "figures_pending")}
        self.summary["status"] = "completed"
        self.result, self.prepared = Result.load(stored_result(self.out, stored)), True
        self._draw(list(stored["files"]))

    # ----- simulating --------------------------------------------------------------------------
    def _simulate(self) -> None:
        signals = self.signals
        try:
            self._set_up()
            self._step()
            signals.phase = "writing"
            self.result = self.simulation.result()
        except SimulationError as exc:
            signals.phase = "writing"
            self.failure, self.result = exc, exc.result
        except KeyboardInterrupt:  # a signal in setup, or a second one while stepping
            signals.phase = "writing"
            signals.signum = signals.signum or signal.SIGINT
            signals.repeated = True
            self.result = self.simulation.result() if self.simulation is not None else None
        except Exception as exc:
            signals.phase = "writing"
            self.failure = exc
        finally:
            self._release()

    def _set_up(self) -> None:
        from cosim.master.loops import LoopSolver
        from cosim.master.simulation import Simulation

        config = self.config
        diagram = self.study.build_diagram(config["params"])
        self.swapped = swap_blocks(diagram, self.study, config["swaps"], isolate=config.get("isolate_fmus", False))
        self.events = prepare_inputs(diagram, config)  # input file, start values, events: checked here
        if self.swapped:
            self.summary["swaps"] = {name: str(block.path) for name, block in self.swapped.items()}
        if self.out is not None:  # from here on the folder is this run's
            remove_previous_outputs(self.out, keep=(CHECKPOINT_FILE,) if self.resume is not None else ())
            if self.resume is not None:
                self.summary["resumed_from"] = self.resume["t"]
            files = [SUMMARY_FILE] + ([CHECKPOINT_FILE] if self.resume else [])
            write_summary(self.out, {**self.summary, "files": files}, config)
            self.prepared = True
        self.start = self.warm = time.perf_counter()
        loop_solver = LoopSolver(**config["loop_solver"]) if config["loop_solver"] else None
        self.simulation = Simulation(diagram, **config["options"], loop_solver=loop_solver)
        if self.resume is not None:
            self.simulation.restore_checkpoint(self.resume["simulation"])

    def _step(self) -> None:
        simulation, signals, checkpoints = self.simulation, self.signals, self.checkpoints
        signals.simulation = simulation
        signals.phase = "stepping"
        if signals.signum is None:  # the first step compiles the blocks' kernels: timed apart
            self._run_to(self.t_end, max_steps=1)  # a point of the run's own grid (also adaptive)
        self.warm, self.warm_cpu, self.t_warm = time.perf_counter(), time.process_time(), simulation.t

        def tick(t: float, t_end: float) -> None:  # t_end: that of the run, not of a stretch between events
            if self.options.progress is not None:
                self.options.progress(t, self.t_end)
            if checkpoints is not None and self.options.checkpoint_every:
                checkpoints.tick(simulation)

        if signals.signum is None:
            self.pacer = Pacer(self.options.real_time, simulation.t) if self.options.real_time else None
            self._run_to(self.t_end, progress=tick, pace=self.pacer)

    def _run_to(self, t_stop: float, **run: Any) -> None:
        """Run to ``t_stop`` [s], applying the events on the way, each at its time before the step
        from it (``cosim.runs.event_schedule``); stop early as the simulation does."""
        simulation, events = self.simulation, self.events
        while True:
            target = t_stop
            if events is not None:
                events.fire(simulation.t)
                t_event = events.next_time(simulation.t)
                if t_event is not None and not time_reached(t_event, t_stop):
                    target = t_event
            simulation.run(target, **run)
            if target == t_stop or simulation.stopped is not None or self.signals.signum is not None:
                return
            if simulation.t < target - 0.5 * self.step:  # stopped by a request or after max_steps
                return

    def _unfinished(self, t: float | None) -> bool:
        return t is None or t < self.t_end - 0.5 * self.step

    def _release(self) -> None:
        """Checkpoint a run stopped by a signal, then let every block release what it holds (FMU
        instances and their folders)."""
        simulation, signals = self.simulation, self.signals
        stopped = signals.signum is not None and not signals.repeated and self.failure is None
        if simulation is not None and self.checkpoints is not None and self.prepared and stopped:
            if self._unfinished(simulation.t):
                try:  # before terminate: an FMU gives its state only while it is running
                    self.checkpoints.save(simulation)  # the step where it stopped: resume goes on from here
                except CosimError as exc:
                    self.summary["checkpoint_error"] = cut(exc, 2000)
        if simulation is not None:
            simulation.terminate()
        else:
            for block in self.swapped.values():
                block.terminate()

    # ----- reporting ---------------------------------------------------------------------------
    def _report(self) -> None:
        """The status and the timings into the summary."""
        wall = time.perf_counter() - self.warm
        simulation, summary, failure = self.simulation, self.summary, self.failure
        stepped = simulation.t - self.t_warm if simulation is not None and self.t_warm is not None else 0.0
        t_reached = simulation.t if simulation is not None else None
        if failure is not None:
            status = "failed"
            summary["error"] = cut(
                failure if isinstance(failure, CosimError) else f"{type(failure).__name__}: {failure}", 2000
            )
        elif self.signals.signum is not None and self._unfinished(t_reached):
            status = "interrupted"
            summary["signal"] = signal_name(self.signals.signum)
        else:
            status = "completed"
        warmed = self.t_warm is not None
        summary.update(
            status=status,
            t_reached=t_reached,
            setup_s=(self.warm if warmed else time.perf_counter()) - self.start,
            wall_time_s=wall if warmed else 0.0,
            cpu_time_s=time.process_time() - self.warm_cpu if warmed else 0.0,
            real_time_factor=stepped / wall if stepped > 0 and wall > 0 else None,
        )
        if simulation is not None:
            summary.update(simulation.statistics())  # the adaptive method's steps
        if self.pacer is not None:
            summary["real_time"] = self.pacer.statistics()

    def _write(self) -> None:
        """The outputs. A signal that came once the run had reached its end leaves its figures
        pending (``figures_pending``: the run is "interrupted", and resuming it only draws them); an
        interrupted run draws them with ``figures_when_stopped``, not after a second signal."""
        signals, summary = self.signals, self.summary
        if summary["status"] == "completed":
            draw = signals.signum is None
            if not draw:
                summary.update(status="interrupted", signal=signal_name(signals.signum), figures_pending=True)
        else:
            draw = self.options.figures_when_stopped and not signals.repeated
            if not draw and signals.signum is not None:
                summary["figures_skipped"] = f"{signal_name(signals.signum)}{' (twice)' if signals.repeated else ''}"
        files = write_results(self.result, summary, self.config, self.out, self.checkpoints)
        if draw and self.result is not None and len(self.result):
            self._draw(files)

    def _draw(self, files: list[str]) -> None:
        out, summary, signals = self.out, self.summary, self.signals
        write_figures(self.study, self.result, summary, self.config, out, signals, files, self.options.sweep_report)

    def _outcome(self) -> tuple[Result, dict[str, Any]]:
        """The result and summary of a completed run; else the run's error, or ``Interrupted``."""
        signals, summary, out = self.signals, self.summary, self.out
        if self.failure is not None:
            raise self.failure
        if summary.get("figures_pending"):  # the signal came after the last step
            raise Interrupted(
                f"{summary['signal']} after the run's last step, before its figures: results in {out}/ "
                f"(draw the figures with: cosim run --resume {out})",
                signal=signals.signum,
                result=self.result,
                summary=summary,
            )
        if summary["status"] == "interrupted":
            if not self.prepared:
                where = ""
            elif (out / CHECKPOINT_FILE).exists():
                where = f"; results so far in {out}/ (continue with: cosim run --resume {out})"
            else:
                where = f"; results so far in {out}/"
            t_reached = summary["t_reached"]
            at = f" at t = {t_reached:.6g} s of {self.t_end:g} s" if t_reached is not None else " during setup"
            raise Interrupted(
                f"interrupted by {summary['signal']}{at}{where}",
                signal=signals.signum,
                result=self.result,
                summary=summary,
            )
        return self.result, summary
