"""Run a diagram file: build it with parameters, simulate, and write results, figures and a summary.

Output folder layout (``out``):

* ``result.npz``, ``result.csv`` -- every recorded signal (see ``cosim.master.result``), up to the time
  reached; an end time off the recording grid is recorded as a last sample;
* ``summary.json`` -- ``status``: "running" while the run goes on (a folder left "running" belongs
  to a process that was killed), then "completed", "interrupted" (by SIGINT or SIGTERM: ``signal``)
  or "failed" (``error``); ``t_end`` asked for and ``t_reached``; ``setup_s`` [s], the wall time of
  initialising and of the first step (where compiled kernels are compiled on a fresh machine);
  ``wall_time_s`` [s], that of the rest of the run, and ``real_time_factor``, the simulated time of
  the rest over it (null when there was no rest); the scenario and parameters; ``config``, what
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
  removed when the run completes or fails. It is a pickle: resume only folders you wrote.

Every file is written atomically (``cosim.files``): a temporary name in the folder, then a rename,
so a kill or a full disk never leaves a truncated file under a final name; figures are drawn into a
temporary folder and moved in once ``summary.json`` lists them. ``out`` is checked (not a file,
creatable, writable) before anything is built, and the files of an earlier run in it (those its
``summary.json`` lists, plus the standard names above) are removed before the first step, so no
stale figure stands beside a new partial result.

Signals (``handle_signals=True``, as ``cosim run`` does): the first SIGINT or SIGTERM makes the run
stop at its next communication step and write everything above, then ``cosim.errors.Interrupted``
is raised (the CLI exits with 130 / 143); a second one skips the figures; one during setup ends
it at once.

Block swaps (``swaps={"plant": "SnakeModel.fmu"}``, ``cosim run --swap plant=SnakeModel.fmu`` or
``--plant SnakeModel.fmu``, the block the study names its plant) replace blocks of the built diagram
by ``cosim.fmi.FmuBlock``s of the same name through ``cosim.fmi.swap_block``, before anything is
simulated. The study's ``swap_parameters`` (block name -> parameter names, e.g. the scenario's
initial state) says which parameters of the native block are passed on to the FMU; every other parameter is the
FMU's own (an FMU exported with ``--set variant=heavy`` stays heavy under any scenario).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import pickle
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Mapping

from cosim.core.clock import whole_steps
from cosim.runs.diagram_file import load_study
from cosim.errors import CosimError, Interrupted, SimulationError, brief, cut, signal_name
from cosim.files import json_default, remove_temporaries, temporary_folder, write_bytes, write_json
from cosim.master.result import Result
from cosim.runs.scenarios import Scenario
from cosim.runs.study import Study, as_study

SUMMARY_FILE = "summary.json"
FMU_LOG = "fmu.log"
CHECKPOINT_FILE = "checkpoint.pkl"
RESULT_FILES = ("result.npz", "result.csv")
STANDARD_FILES = (*RESULT_FILES, SUMMARY_FILE, CHECKPOINT_FILE, "signals.png", "plot.png", FMU_LOG)
"""Files a run writes under fixed names; removed from ``out`` before a new run."""
CHECKPOINT_FORMAT = 1
_MOVED_INTO = {
    "core": ("block", "clock", "continuous", "diagram", "drawing", "graph", "integrators"),
    "master": ("algorithms", "finite", "loops", "result", "schedule", "simulation", "subsystem"),
    "runs": (
        *("dask_executor", "determinism", "diagram_file", "executors", "metrics_table", "parameter_study"),
        *("progress", "runner", "scenarios", "schema", "sensitivity", "study", "sweep", "worker_preload"),
    ),
}
MOVED_MODULES = {f"cosim.{name}": f"cosim.{package}.{name}" for package, names in _MOVED_INTO.items() for name in names}
"""Where the modules of ``cosim/`` went when they became packages (issue 22): old path -> new. A
checkpoint is a pickle, and a pickle names the module of every class it holds. Ours hold numpy
arrays and plain values, but a block's state may hold any object; ``read_checkpoint`` looks the
old paths up here, so a checkpoint written before the move (format 1, as now) still resumes. An
alias table for unpickling, not modules under the old names: nothing else can import those."""


# ----- configuration -------------------------------------------------------------------------------
def seconds(what: str, value: Any, *, positive: bool = True) -> float:
    """``value`` as a finite number of seconds (> 0 when ``positive``); ``what`` names it in the error."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0):
        raise CosimError(
            f"{what} must be a {'positive, ' if positive else ''}finite number of seconds, got {brief(value)}"
        )
    return float(value)


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def loop_solver_settings(loop_solver) -> dict[str, Any] | None:
    if loop_solver is None:
        return None
    return {"tol": loop_solver.tol, "max_iter": loop_solver.max_iter, "relaxation": loop_solver.relaxation}


def run_config(
    path: str | Path,
    *,
    scenario: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    t_end: float | None = None,
    step: float | None = None,
    swaps: Mapping[str, str | Path] | None = None,
    loop_solver=None,
    module: Study | ModuleType | None = None,
    isolate_fmus: bool = False,
    plot: list[str] | None = None,
) -> tuple[Study, dict[str, Any]]:
    """The diagram file's ``Study`` (``module``: one already loaded, or its module) and the checked
    configuration of one run (see the module docstring); every argument is checked here, before any
    output is touched."""
    study, config, _ = _run_config(
        path,
        scenario=scenario,
        overrides=overrides,
        t_end=t_end,
        step=step,
        swaps=swaps,
        loop_solver=loop_solver,
        study=module,
        isolate_fmus=isolate_fmus,
        plot=plot,
    )
    return study, config


def _run_config(path, *, scenario, overrides, t_end, step, swaps, loop_solver, study, isolate_fmus, plot):
    """``run_config`` and the loaded ``Scenario`` (or None)."""
    study = as_study(study) if study is not None else load_study(path)
    loaded = study.scenario(scenario)
    params = dict(loaded.params) if loaded is not None else {}
    params.update(overrides or {})
    options = study.simulation_defaults()
    where = f"SIMULATION of '{path}'"
    default_end = options.pop("t_end", None)
    if t_end is None and default_end is None:
        raise CosimError(f"no run length: pass --t-end or set SIMULATION['t_end'] in '{path}'")
    t_end = seconds(
        "--t-end" if t_end is not None else f"t_end in {where}", t_end if t_end is not None else default_end
    )
    if step is not None:
        options["step"] = seconds("--step", step)
    elif "step" not in options:
        raise CosimError(f"no step: pass --step or set SIMULATION['step'] in '{path}'")
    else:
        options["step"] = seconds(f"step in {where}", options["step"])
    steps = whole_steps(t_end, options["step"], f"t_end (--t-end {t_end:g})")
    if steps < 1:
        raise CosimError(f"t_end = {t_end!r} s is shorter than one step ({options['step']!r} s): nothing to simulate")
    swaps = {name: str(Path(fmu).resolve()) for name, fmu in (swaps or {}).items()}
    config = {
        "diagram": str(Path(path).resolve()),
        "diagram_sha256": file_sha256(path),
        "scenario": scenario,
        "params": params,
        "t_end": t_end,
        "options": options,
        "loop_solver": loop_solver_settings(loop_solver),
        "swaps": swaps,
        "isolate_fmus": bool(isolate_fmus),
        "plot": _plot_patterns(plot),
        "swaps_sha256": {
            name: file_sha256(fmu) if Path(fmu).is_file() else None  # the FMU layer
            for name, fmu in swaps.items()
        },
    }  # names a missing one
    return study, config, loaded


def _plot_patterns(plot: Any) -> list[str] | None:
    if plot is None:
        return None
    if isinstance(plot, str):
        plot = [plot]
    if not all(isinstance(p, str) and p for p in plot):
        raise CosimError(f"--plot takes signal names or glob patterns, got {brief(plot)}")
    return list(plot)


def comparable(config: Mapping[str, Any]) -> Any:
    """``config`` as it reads back from summary.json, for comparing a stored one with a new one."""
    return json.loads(json.dumps(config, default=json_default))


# ----- the output folder ---------------------------------------------------------------------------
def check_out(out: str | Path) -> Path:
    """``out`` as a folder that exists and can be written, else a ``CosimError`` saying why."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CosimError(f"--out '{out}' is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CosimError(f"--out '{out}' cannot be created: {exc.strerror or exc}") from exc
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CosimError(f"--out '{out}' is not writable: {exc.strerror or exc}") from exc
    return out


def read_summary(out: Path) -> dict[str, Any] | None:
    """``out/summary.json`` as a dict, or None when there is none or it cannot be read."""
    try:
        summary = json.loads((out / SUMMARY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def remove_previous_outputs(out: Path, keep: tuple[str, ...] = ()) -> None:
    """Remove what an earlier run wrote into ``out``: the files its summary lists (only inside
    ``out``), the standard names and leftover temporary files; but not those named in ``keep``."""
    previous = read_summary(out) or {}
    ours = isinstance(previous.get("config"), dict) and "diagram_sha256" in previous["config"]
    listed = previous.get("files") if ours and isinstance(previous.get("files"), list) else []
    root = out.resolve()
    for name in [*listed, *STANDARD_FILES]:
        if not isinstance(name, str) or name in keep:
            continue
        path = (out / name).resolve()
        if root in path.parents and path.is_file():
            path.unlink()
    remove_temporaries(out)


# ----- signals -------------------------------------------------------------------------------------
class _Signals:
    """SIGINT/SIGTERM handling of one run (see the module docstring). ``phase`` is "setup", "stepping",
    "writing" or "figures": while stepping the first signal asks the simulation to stop at its next
    step; in setup and figures (and at a second signal while stepping) ``KeyboardInterrupt`` is
    raised; while the results are written signals are only noted."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signum: int | None = None
        self.repeated = False
        self.simulation = None
        self.phase = "setup"
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "_Signals":
        if self.enabled:
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            if self.phase == "stepping" and self.simulation is not None:
                self.simulation.request_stop()
                return
        else:
            self.repeated = True
        if self.phase in ("setup", "stepping", "figures"):
            raise KeyboardInterrupt


# ----- checkpoints ---------------------------------------------------------------------------------
class _Checkpoints:
    """Writes ``out/checkpoint.pkl`` every ``every`` seconds of wall time (when given) and on demand."""

    def __init__(self, out: Path, config: dict[str, Any], every: float | None):
        self.path, self.config, self.every = out / CHECKPOINT_FILE, config, every
        self.due = time.monotonic() + every if every else math.inf
        self.count, self.seconds, self.size = 0, 0.0, 0

    def tick(self, simulation) -> None:
        if time.monotonic() >= self.due:
            self.save(simulation)
            self.due = time.monotonic() + self.every

    def save(self, simulation) -> None:
        start = time.perf_counter()
        data = pickle.dumps(
            {
                "format": CHECKPOINT_FORMAT,
                "config": self.config,
                "t": simulation.t,
                "simulation": simulation.save_checkpoint(),
            },
            protocol=pickle.HIGHEST_PROTOCOL,
        )
        write_bytes(self.path, data)
        self.count += 1
        self.seconds += time.perf_counter() - start
        self.size = len(data)

    def remove(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


class _CheckpointUnpickler(pickle.Unpickler):
    """Unpickles a checkpoint, finding classes under their module paths of before issue 22 too."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(MOVED_MODULES.get(module, module), name)


def read_checkpoint(out: str | Path) -> dict[str, Any]:
    """The checkpoint in ``out`` (see ``resume_run``), checked."""
    out = Path(out)
    path = out / CHECKPOINT_FILE
    summary = read_summary(out) or {}
    if not path.is_file():
        if summary.get("status") == "completed":
            raise CosimError(f"the run in '{out}' is completed: nothing to resume")
        raise CosimError(
            f"'{out}' holds no {CHECKPOINT_FILE}: nothing to resume (a run writes one every "
            "--checkpoint-every seconds and when it is interrupted)"
        )
    try:
        with open(path, "rb") as f:
            saved = _CheckpointUnpickler(f).load()
    except Exception as exc:
        raise CosimError(f"checkpoint '{path}' cannot be read: {type(exc).__name__}: {cut(exc)}") from exc
    if not isinstance(saved, dict) or saved.get("format") != CHECKPOINT_FORMAT:
        raise CosimError(f"'{path}' is not a checkpoint of this version of cosim")
    return saved


# ----- running -------------------------------------------------------------------------------------
def run_file(
    path: str | Path,
    *,
    scenario: str | None = None,
    overrides: dict[str, Any] | None = None,
    t_end: float | None = None,
    step: float | None = None,
    out: str | Path | None = None,
    progress: Callable[[float, float], None] | None = None,
    swaps: Mapping[str, str | Path] | None = None,
    loop_solver=None,
    checkpoint_every: float | None = None,
    handle_signals: bool = False,
    figures_when_stopped: bool = True,
    sweep_report: bool = False,
    isolate_fmus: bool = False,
    plot: list[str] | None = None,
    study: Study | None = None,
    study_parameters: Mapping[str, Any] | None = None,
    log_level: str = "warning",
) -> tuple[Result, dict[str, Any]]:
    """Simulate the diagram file ``path`` (its ``study`` when already loaded); returns the result and
    the summary (also written to ``out``).

    ``swaps`` maps block names to FMU files that replace those blocks, ``loop_solver`` (a
    ``cosim.LoopSolver``) enables solving algebraic loops, ``checkpoint_every`` [s of wall time]
    writes periodic checkpoints into ``out`` (see the module docstring). A failed run raises its
    ``SimulationError`` (or ``CosimError``) after writing what it computed; an interrupted one
    raises ``Interrupted``. ``figures_when_stopped=False`` draws no figures for those;
    ``sweep_report`` draws the study's ``sweep_report`` (a run of a sweep), if it has one.
    ``isolate_fmus`` hosts each swapped-in FMU in a child process (``FmuBlock(..., isolate=True)``):
    a crash in the FMU is then an error with the partial result written. ``plot`` (signal names
    or glob patterns) also draws those signals into ``plot.png``. ``study_parameters`` (the point of a
    parameter study that named the run, ``cosim.runs.parameter_study``) goes into summary.json as is.
    ``log_level`` ("info", "warning", "error"): the FMU messages written to ``fmu.log`` and stderr.
    """
    if checkpoint_every is not None:
        checkpoint_every = seconds("--checkpoint-every", checkpoint_every)
    study, config, loaded = _run_config(
        path,
        scenario=scenario,
        overrides=overrides,
        t_end=t_end,
        step=step,
        swaps=swaps,
        loop_solver=loop_solver,
        study=study,
        isolate_fmus=isolate_fmus,
        plot=plot,
    )
    return _run(
        study,
        config,
        out,
        progress=progress,
        checkpoint_every=checkpoint_every,
        handle_signals=handle_signals,
        figures_when_stopped=figures_when_stopped,
        sweep_report=sweep_report,
        description=loaded.description if loaded is not None else None,
        study_parameters=study_parameters,
        log_level=log_level,
    )


def resume_run(
    out: str | Path,
    *,
    progress: Callable[[float, float], None] | None = None,
    checkpoint_every: float | None = None,
    handle_signals: bool = False,
    figures_when_stopped: bool = True,
    sweep_report: bool = False,
) -> tuple[Result, dict[str, Any]]:
    """Continue the run whose checkpoint is in ``out`` (interrupted or killed) to its end time, bit
    for bit as if it had not stopped; refused when the diagram file or a swapped FMU changed."""
    if checkpoint_every is not None:
        checkpoint_every = seconds("--checkpoint-every", checkpoint_every)
    out = Path(out)
    saved = read_checkpoint(out)
    config = saved["config"]
    changed = (
        [config["diagram"]]
        if not Path(config["diagram"]).is_file() or file_sha256(config["diagram"]) != config["diagram_sha256"]
        else []
    )
    changed += [
        fmu
        for name, fmu in config["swaps"].items()
        if not Path(fmu).is_file() or file_sha256(fmu) != config["swaps_sha256"][name]
    ]
    if changed:
        raise CosimError(
            f"cannot resume '{out}' bit for bit: {', '.join(repr(c) for c in changed)} changed or "
            "disappeared since the checkpoint"
        )
    study = load_study(config["diagram"])
    stored = read_summary(out) or {}
    description = stored.get("description")  # as the run read it from its scenario
    point = stored.get("study_parameters")
    return _run(
        study,
        config,
        out,
        progress=progress,
        checkpoint_every=checkpoint_every,
        handle_signals=handle_signals,
        figures_when_stopped=figures_when_stopped,
        sweep_report=sweep_report,
        resume=saved,
        description=description if isinstance(description, str) else None,
        study_parameters=point if isinstance(point, dict) else None,
    )


def _run(
    study: Study,
    config: dict[str, Any],
    out: str | Path | None,
    *,
    progress,
    checkpoint_every,
    handle_signals: bool,
    figures_when_stopped: bool,
    sweep_report: bool = False,
    resume: dict[str, Any] | None = None,
    description: str | None = None,
    study_parameters: Mapping[str, Any] | None = None,
    log_level: str = "warning",
):
    from cosim.fmi.logs import capture
    from cosim.master.loops import LoopSolver
    from cosim.master.simulation import Simulation

    out = check_out(out) if out is not None else None
    params, options, t_end = config["params"], dict(config["options"]), config["t_end"]
    loop_solver = LoopSolver(**config["loop_solver"]) if config["loop_solver"] else None
    summary: dict[str, Any] = {
        "diagram": str(config["diagram"]),
        "scenario": config["scenario"],
        "params": params,
        "step": options["step"],
        "t_end": t_end,
        "status": "running",
    }
    if description is not None:
        summary["description"] = description
    if study_parameters:
        summary["study_parameters"] = dict(study_parameters)
    result = simulation = failure = None
    swapped: dict[str, Any] = {}
    checkpoints = _Checkpoints(out, config, checkpoint_every) if out is not None else None
    start = warm = time.perf_counter()
    t_warm = None
    prepared = False  # whether out has been cleared for this run: errors before that write nothing
    with _Signals(handle_signals) as signals, capture(out / FMU_LOG if out is not None else None, log_level):
        try:
            diagram = study.build_diagram(params)
            swapped = swap_blocks(diagram, study, config["swaps"], isolate=config.get("isolate_fmus", False))
            if swapped:
                summary["swaps"] = {name: str(block.path) for name, block in swapped.items()}
            if out is not None:  # from here on the folder is this run's
                remove_previous_outputs(out, keep=(CHECKPOINT_FILE,) if resume is not None else ())
                if resume is not None:
                    summary["resumed_from"] = resume["t"]
                write_json(
                    out / SUMMARY_FILE,
                    {**summary, "config": config, "files": [SUMMARY_FILE] + ([CHECKPOINT_FILE] if resume else [])},
                )
                prepared = True
            start = warm = time.perf_counter()
            simulation = Simulation(diagram, **options, loop_solver=loop_solver)
            if resume is not None:
                simulation.restore_checkpoint(resume["simulation"])
            signals.simulation = simulation
            signals.phase = "stepping"
            if signals.signum is None:  # the first step compiles the blocks' kernels: timed apart
                simulation.run(min(simulation.t + simulation.step, t_end))
            warm, t_warm = time.perf_counter(), simulation.t

            def tick(t: float, t_end: float) -> None:
                if progress is not None:
                    progress(t, t_end)
                if checkpoints is not None and checkpoint_every:
                    checkpoints.tick(simulation)

            if signals.signum is None:
                simulation.run(t_end, progress=tick)
            signals.phase = "writing"
            result = simulation.result()
        except SimulationError as exc:
            signals.phase = "writing"
            failure, result = exc, exc.result
        except KeyboardInterrupt:  # a signal in setup, or a second one while stepping
            signals.phase = "writing"
            signals.signum = signals.signum or signal.SIGINT
            signals.repeated = True
            result = simulation.result() if simulation is not None else None
        except Exception as exc:
            signals.phase = "writing"
            failure = exc
        finally:  # let every block release what it holds (FMU instances and their folders)
            if (
                simulation is not None
                and checkpoints is not None
                and prepared
                and failure is None
                and signals.signum is not None
                and not signals.repeated
                and simulation.t < t_end - 0.5 * options["step"]
            ):
                try:  # before terminate: an FMU gives its state only while it is running
                    checkpoints.save(simulation)  # the step where it stopped: resume goes on from here
                except CosimError as exc:
                    summary["checkpoint_error"] = cut(exc, 2000)
            if simulation is not None:
                simulation.terminate()
            else:
                for block in swapped.values():
                    block.terminate()
        wall = time.perf_counter() - warm
        stepped = simulation.t - t_warm if simulation is not None and t_warm is not None else 0.0
        t_reached = simulation.t if simulation is not None else None
        if failure is not None:
            status = "failed"
            summary["error"] = cut(
                failure if isinstance(failure, CosimError) else f"{type(failure).__name__}: {failure}", 2000
            )
        elif signals.signum is not None and (t_reached is None or t_reached < t_end - 0.5 * options["step"]):
            status = "interrupted"
            summary["signal"] = signal_name(signals.signum)
        else:
            status = "completed"
        summary.update(
            status=status,
            t_reached=t_reached,
            setup_s=(warm if t_warm is not None else time.perf_counter()) - start,
            wall_time_s=wall if t_warm is not None else 0.0,
            real_time_factor=stepped / wall if stepped > 0 and wall > 0 else None,
        )
        if prepared:  # figures: not after a signal came once the run had completed, nor after a second one
            draw = signals.signum is None if status == "completed" else figures_when_stopped and not signals.repeated
            if not draw and signals.signum is not None:
                summary["figures_skipped"] = f"{signal_name(signals.signum)}{' (twice)' if signals.repeated else ''}"
            _write_outputs(
                study, result, summary, config, out, checkpoints, simulation, signals, draw=draw, in_sweep=sweep_report
            )
    if failure is not None:
        raise failure
    if status == "completed" and signals.signum is not None:  # the signal came after the last step
        raise Interrupted(
            f"{signal_name(signals.signum)} after the run completed: "
            f"{'figures skipped; ' if 'figures_skipped' in summary else ''}results in {out}/",
            signal=signals.signum,
            result=result,
            summary=summary,
        )
    if status == "interrupted":
        where = (
            f"; results so far in {out}/ (continue with: cosim run --resume {out})"
            if prepared and (out / CHECKPOINT_FILE).exists()
            else f"; results so far in {out}/"
            if prepared
            else ""
        )
        at = f" at t = {t_reached:.6g} s of {t_end:g} s" if t_reached is not None else " during setup"
        raise Interrupted(
            f"interrupted by {summary['signal']}{at}{where}", signal=signals.signum, result=result, summary=summary
        )
    return result, summary


def _write_outputs(
    study: Study,
    result,
    summary,
    config,
    out: Path,
    checkpoints: _Checkpoints,
    simulation,
    signals: _Signals,
    draw: bool,
    in_sweep: bool = False,
) -> None:
    """Result files, checkpoint, summary and figures of a run that has ended (see the module docstring)."""
    files = [SUMMARY_FILE]
    if result is not None:
        try:
            for name in RESULT_FILES:
                result.save(out / name)
        except CosimError as exc:  # a full disk: say so in the summary if it still fits (the failed
            summary.update(
                status="failed",
                error=cut(exc, 2000),  # file's temporary copy is gone)
                files=[n for n in (*RESULT_FILES, SUMMARY_FILE) if (out / n).exists() or n == SUMMARY_FILE],
            )
            with contextlib.suppress(CosimError):
                write_json(out / SUMMARY_FILE, {**summary, "config": config})
            raise
        files[:0] = list(RESULT_FILES)
    if checkpoints.path.exists():
        if summary["status"] == "interrupted":
            files.append(CHECKPOINT_FILE)
            summary["checkpoint"] = CHECKPOINT_FILE
        else:
            checkpoints.remove()
    if checkpoints.count:  # nested: not a metric of the run
        summary["checkpoints"] = {
            "written": checkpoints.count,
            "seconds": checkpoints.seconds,
            "bytes": checkpoints.size,
        }
    summary["files"] = files + ([FMU_LOG] if (out / FMU_LOG).exists() else [])
    write_json(out / SUMMARY_FILE, {**summary, "config": config})
    if not draw or result is None or not len(result):
        return
    if signals.enabled and summary["status"] != "completed":
        print(
            f"cosim: results written to {out}/; drawing the figures (a second Ctrl-C skips them)",
            file=sys.stderr,
            flush=True,
        )
    signals.phase = "figures"
    try:
        scenario = (
            Scenario(summary["scenario"], description=summary.get("description"))
            if summary["scenario"] is not None
            else None
        )  # its parameters are in params
        figures, entries = _draw(study, result, out, summary["params"], scenario, config.get("plot"), in_sweep)
    except KeyboardInterrupt:
        signals.phase = "writing"
        summary["figures_skipped"] = signal_name(signals.signum or signal.SIGINT)
    except Exception as exc:
        signals.phase = "writing"
        if summary["status"] != "completed":  # the run's own failure or interruption stays the news
            summary["report_error"] = cut(f"{type(exc).__name__}: {exc}", 2000)
        else:
            summary.update(status="failed", error=cut(f"report() failed: {type(exc).__name__}: {exc}", 2000))
            write_json(out / SUMMARY_FILE, {**summary, "config": config})
            raise CosimError(
                f"the run completed and its results are in {out}/, but report() of "
                f"'{config['diagram']}' failed: {type(exc).__name__}: {cut(exc, 300)}"
            ) from exc
    else:
        signals.phase = "writing"
        summary.update(entries)
        summary["files"] = summary["files"] + [name for name in figures if name not in files]
    write_json(out / SUMMARY_FILE, {**summary, "config": config})


def _draw(
    study: Study,
    result: Result,
    out: Path,
    params,
    scenario: Scenario | None,
    plot: list[str] | None = None,
    in_sweep: bool = False,
) -> tuple[list[str], dict[str, Any]]:
    """Draw the figures into a temporary folder in ``out``, then move them in; returns their names
    (relative to ``out``) and the report's summary entries (its paths pointed at ``out``)."""
    import shutil

    staging = temporary_folder(out, "figures")
    try:
        entries = study.summary_entries(result, staging, params, scenario, in_sweep)
        if study.report is None:
            _default_figure(result, staging / "signals.png")
        if plot:
            if not result.select(plot):
                raise CosimError(
                    f"--plot {' '.join(plot)} matches no recorded signal; recorded: "
                    f"{cut(', '.join(result.signals), 400)}"
                )
            _default_figure(result, staging / "plot.png", plot)
        names = sorted(str(p.relative_to(staging)) for p in staging.rglob("*") if p.is_file())
        entries = _relocated(entries, str(staging), str(out))
        for name in names:
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / name, out / name)
        return names, entries
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _relocated(value: Any, old: str, new: str) -> Any:
    """``value`` with every string that starts with the folder ``old`` starting with ``new`` instead."""
    if isinstance(value, str) and (value == old or value.startswith(old + os.sep)):
        return new + value[len(old) :]
    if isinstance(value, dict):
        return {k: _relocated(v, old, new) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_relocated(v, old, new) for v in value)
    return value


def swap_blocks(
    diagram, study: Study | ModuleType, swaps: Mapping[str, str | Path], isolate: bool = False
) -> dict[str, Any]:
    """Replace each block named in ``swaps`` by an ``FmuBlock`` of its FMU file (``swap_block``,
    in a child process when ``isolate``), copying the parameters the study's ``swap_parameters``
    names; returns the new blocks by name.

    Every block and parameter name is checked before any FMU is opened; when one swap fails, the FMUs opened before it
    are terminated and the error (naming block, port and file) is raised.
    """
    if not swaps:
        return {}
    from cosim.fmi.block import swap_block

    study = as_study(study)
    unknown = [name for name in swaps if name not in diagram.blocks]
    if unknown:
        raise CosimError(
            f"--swap: diagram '{diagram.name}' of '{study.source}' has no block(s) "
            f"{', '.join(u if u.isidentifier() else brief(u) for u in unknown)}; "
            f"its blocks: {', '.join(diagram.blocks)}"
        )
    copied = study.swaps()
    missing = [
        f"'{name}.{key}'"
        for name in swaps
        for key in copied.get(name, ())
        if key not in diagram.blocks[name].parameters
    ]
    if missing:
        raise CosimError(
            f"SWAP_PARAMETERS of '{study.source}' names parameters the native blocks do not have: {', '.join(missing)}"
        )
    swapped: dict[str, Any] = {}
    try:
        for name, fmu in swaps.items():
            swapped[name] = swap_block(diagram, name, fmu, copy_parameters=copied.get(name, ()), isolate=isolate)
    except BaseException:
        for block in swapped.values():
            block.terminate()
        raise
    return swapped


def _default_figure(result: Result, path: Path, signals: list[str] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = result.plot(signals)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
