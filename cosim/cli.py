"""The ``cosim`` command line: run diagram files and draw them.

    cosim run FILE.py [--scenario NAME] [--set name=value ...] [--t-end T] [--step H] [--out DIR]
                      [--swap BLOCK=PATH.fmu ...] [--plant PATH.fmu] [--checkpoint-every S]
                      [--loop-solver] [--loop-tol TOL] [--loop-max-iter N] [--loop-relaxation R]
                      [--loop-method fixed-point|newton] [--format npz,csv,mat,h5] [--record PATTERN ...]
                      [--plot SIGNAL ...] [--real-time [FACTOR]] [--log-level info|warning|error]
                      [--isolate-fmus] [--no-progress] [--input INPUT.csv] [--start INPUT=VALUE ...]
                      [--scenario-events SCENARIO.json|.yaml]
    cosim run --resume DIR [--checkpoint-every S] [--real-time [FACTOR]] [--log-level LEVEL]
    cosim sweep FILE.py [--scenarios GLOB [GLOB ...] | --scenario NAME] [--jobs N] [--set name=value ...]
                        [--grid KEY=V1,V2,... ...] [--samples N --range KEY=LOW:HIGH ... [--seed S]
                        [--method lhs|sobol] [--sensitivity METRIC]] [--executor process|dask
                        [--scheduler ADDRESS]] [--out DIR] [--swap BLOCK=PATH.fmu ...] [--plant PATH.fmu]
                        [--timeout S] [--resume] [--checkpoint-every S] [--loop-solver ...]
                        [--format npz,csv,mat,h5] [--record PATTERN ...] [--log-level LEVEL]
                        [--isolate-fmus] [--full-report] [--no-progress] [--input INPUT.csv]
                        [--start INPUT=VALUE ...] [--scenario-events SCENARIO.json|.yaml]
    cosim graph FILE.py [--set name=value ...] --out diagram.png
    cosim export-fmu MODULE:CLASS --out PATH.fmu [--set name=value ...]
    cosim export-ssp FILE.py [--scenario NAME] [--set name=value ...] --out SYSTEM.ssp [--osp]
    cosim check-determinism FILE.py [--scenario NAME | --scenarios GLOB ...] [--set name=value ...] [--t-end T]
                            [--libm]
    cosim run X.fmu [--input INPUT.csv] [--set VARIABLE=value ...] [--t-end T] [--step H] [--out DIR]
                    [--start INPUT=VALUE ...] [--scenario-events FILE]
    cosim info X.fmu
    cosim validate X.fmu
    cosim view RUN_OR_SWEEP_DIR [--port PORT] [--no-browser] [--html OUT.html]

``--isolate-fmus`` hosts each swapped-in FMU in a child process (a crash in it fails the run, with
its partial result written); ``--full-report`` draws each sweep run's full report (figures and the
3D animation) instead of the study's sweep report (the path-following study's: no figures);
``--no-progress`` shows no progress bar.

``--input INPUT.csv`` feeds unconnected inputs over time (diagram files, system files and FMUs
alike), ``--start INPUT=VALUE`` gives an unconnected input its start value, ``--scenario-events``
reads a libcosim scenario (JSON or YAML) of timed events; a TOML scenario's ``start`` and
``[[events]]`` do the same (docs/inputs.md). Events have a flag of their own, not ``--input``: they
set parameters as well as inputs, at instants, and a run may take both files at once.

``--log-level info|warning|error`` (run and sweep, default warning) picks the FMU messages written to the
run's ``fmu.log`` and shown on stderr (``cosim.fmi.logs``).

``--format`` chooses the result files (default npz,csv; mat: the Dymola/OpenModelica layout; h5: HDF5
with units, needs h5py), ``--record`` the outputs recorded (names or glob patterns, for diagram and
system files), ``--real-time [FACTOR]`` paces a run to wall-clock time (FACTOR simulated seconds per
second, default 1; overruns in summary.json), ``--plot`` draws chosen signals into plot.png.

Errors are reported as one ``cosim: error: ...`` message and exit status 1 (``--traceback`` shows
the Python traceback); no line of it is longer than ``LINE_LIMIT`` characters. A run or sweep
stopped by SIGINT or SIGTERM writes what it computed and exits with 130 or 143 (see
``cosim.runs.runner`` and ``cosim.runs.sweep``).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from cosim.errors import CosimError, Interrupted, brief, cut

LINE_LIMIT = 1000
"""Characters of one line of an error message; longer ones are cut with '...'."""

SWAP_HELP = (
    "replace block BLOCK of the built diagram by the FMI 2.0 co-simulation FMU PATH.fmu "
    "(repeatable); only the parameters the diagram file's study lists in swap_parameters (e.g. the "
    "initial state) are copied from the native block, the model parameters are the FMU's own"
)


def _add_common(parser: argparse.ArgumentParser, optional_file: bool = False) -> None:
    parser.add_argument(
        "file",
        nargs="?" if optional_file else None,
        help="diagram file: a Python file defining STUDY = cosim.runs.study.Study(build=...) or "
        "build(**params) -> Diagram; or a system file (.ssp, .ssd, OspSystemStructure.xml); or an "
        "FMU (.fmu: run alone with its default experiment, --set naming its parameters)",
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        metavar="NAME=VALUE",
        default=[],
        help="override a build parameter (repeatable); VALUE is a Python literal or text",
    )
    parser.add_argument("--scenario", help="a named scenario of the diagram file")


def _add_swaps(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--swap", dest="swaps", action="append", metavar="BLOCK=PATH.fmu", default=[], help=SWAP_HELP)
    parser.add_argument(
        "--plant",
        type=Path,
        metavar="PATH.fmu",
        help="shorthand for --swap PLANT=PATH.fmu, PLANT the block the diagram file's study names "
        "its plant (Study(plant=...); 'plant' in a file without STUDY)",
    )
    parser.add_argument(
        "--isolate-fmus",
        action="store_true",
        help="host each swapped-in FMU in a child process: a crash in the FMU becomes an "
        "error naming FMU, call and signal, with the partial result written",
    )


def parse_swaps(pairs: list[str], plant: Path | None = None, study=None) -> dict[str, Path]:
    """``["plant=a.fmu"]`` and ``--plant a.fmu`` -> ``{"plant": Path("a.fmu")}``; each block at most
    once. ``--plant`` swaps the block ``study`` (a ``cosim.runs.study.Study``) names its plant."""
    swaps: dict[str, Path] = {}
    plant_pair = [] if plant is None else [study.plant_swap(plant) if study is not None else f"plant={plant}"]
    for pair in pairs + plant_pair:
        block, sep, fmu = pair.partition("=")
        if not sep or not block.strip() or not fmu.strip():
            raise CosimError(f"--swap expects BLOCK=PATH.fmu, got {brief(pair)}")
        if block.strip() in swaps:
            raise CosimError(f"block {brief(block.strip())} is swapped twice (--swap / --plant)")
        swaps[block.strip()] = Path(fmu.strip())
    return swaps


def _add_loop_solver(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--loop-solver",
        action="store_true",
        help="solve algebraic loops (cosim.LoopSolver; any --loop-* option enables it too)",
    )
    parser.add_argument("--loop-tol", type=float, metavar="TOL", help="loop tolerance, relative to 1 + |y| (1e-10)")
    parser.add_argument("--loop-max-iter", type=int, metavar="N", help="loop iterations at most (100)")
    parser.add_argument("--loop-relaxation", type=float, metavar="R", help="relaxation in (0, 1] (1)")
    parser.add_argument(
        "--loop-method", choices=("fixed-point", "newton"), help="fixed-point (default) or newton (any loop gain)"
    )


def parse_loop_solver(args: argparse.Namespace):
    """The ``LoopSolver`` the --loop-* options ask for, or None."""
    from cosim.master.loops import LoopSolver

    given = {
        key: value
        for key, value in (
            ("tol", args.loop_tol),
            ("max_iter", args.loop_max_iter),
            ("relaxation", args.loop_relaxation),
            ("method", args.loop_method),
        )
        if value is not None
    }
    if not args.loop_solver and not given:
        return None
    return LoopSolver(**given)


def _add_results(parser: argparse.ArgumentParser) -> None:
    """``--format`` and ``--record``: which result files, and which signals in them."""
    from cosim.runs.options import DEFAULT_FORMATS, FORMATS

    parser.add_argument(
        "--format",
        dest="formats",
        metavar="FORMATS",
        help=f"result files to write, comma-separated of {','.join(FORMATS)} (default {','.join(DEFAULT_FORMATS)}): "
        "mat in the Dymola/OpenModelica result layout (scipy.io.loadmat, DyMat), h5 HDF5 with units "
        "and descriptions as attributes (needs h5py: pip install usm-cosim[hdf5]); csv's units go to "
        "result.units.csv",
    )
    parser.add_argument(
        "--record",
        nargs="+",
        metavar="PATTERN",
        help="record only these outputs (block.port names or glob patterns, e.g. 'plant.*'), for a "
        "system file as for a diagram file (default: the file's SIMULATION['record'], else every output)",
    )


def _add_inputs(parser: argparse.ArgumentParser) -> None:
    """--input, --scenario-events and --start: what feeds the unconnected inputs (run and sweep)."""
    parser.add_argument(
        "--input",
        type=Path,
        metavar="INPUT.csv",
        help="feed unconnected inputs from a CSV file: first column time [s], the others named by "
        "inputs (block.port, block.port[2], an FMU variable as the system names it; X.fmu: the bare "
        "names, as fmpy's); real inputs interpolated linearly, integer/boolean ones (and columns "
        "ending in :hold) held; end values held outside the file's times (docs/inputs.md)",
    )
    parser.add_argument(
        "--scenario-events",
        type=Path,
        metavar="FILE",
        help="a libcosim scenario file (.json, .yaml) of timed events: at time t set a model's input "
        "or tunable parameter (override, bias, reset); times must be communication points",
    )
    parser.add_argument(
        "--start",
        dest="starts",
        action="append",
        metavar="INPUT=VALUE",
        default=[],
        help="the start value of an unconnected input (block.port, block.port[2], an FMU input variable; repeatable)",
    )


def _add_log_level(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--log-level",
        choices=("info", "warning", "error"),
        default="warning",
        help="FMU messages at this level and above go to fmu.log in the run's folder and to stderr (default: "
        "warning; info shows debug messages of FMUs whose debug logging is on, e.g. --set debug_logging=True "
        "with X.fmu)",
    )


def _add_checkpoints(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint-every",
        type=float,
        metavar="SECONDS",
        help="write a checkpoint every SECONDS of wall time, from which --resume continues "
        "bit for bit (one is always written when the run is interrupted)",
    )


def _add_parameter_study(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a full-factorial grid: every combination of the values of each --grid (repeatable); "
        "each run is named by its values (k_e=0.02__shape=linear)",
    )
    parser.add_argument("--samples", type=int, metavar="N", help="N space-filling sample points in the --range box")
    parser.add_argument(
        "--range",
        dest="ranges",
        action="append",
        default=[],
        metavar="KEY=LOW:HIGH",
        help="the interval a numeric parameter is sampled in (repeatable; with --samples)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0: the same points each time)")
    parser.add_argument(
        "--method",
        choices=("lhs", "sobol"),
        default="lhs",
        help="Latin hypercube (default) or scrambled Sobol sequence (N a power of 2), scipy.stats.qmc",
    )
    parser.add_argument(
        "--sensitivity",
        metavar="METRIC",
        help="also write sensitivity.csv/.md: SALib indices of METRIC (a summary entry) to the sampled parameters",
    )


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description="Co-simulation of block diagrams.")
    parser.add_argument("--traceback", action="store_true", help="show the Python traceback on errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_run_command(commands)
    _add_sweep_command(commands)
    _add_graph_command(commands)
    _add_export_fmu_command(commands)
    _add_export_ssp_command(commands)
    _add_check_determinism_command(commands)
    _add_info_command(commands)
    _add_validate_command(commands)
    _add_view_command(commands)
    return parser


def _add_run_command(commands: argparse._SubParsersAction) -> None:
    """The ``run`` command's arguments."""
    run = commands.add_parser(
        "run",
        help="simulate a diagram file and write its results",
        description="Simulate a diagram file; write result.npz, result.csv (or the --format files), "
        "summary.json and figures to --out. SIGINT/SIGTERM stop at the next "
        "step and write what was computed (exit 130/143).",
    )
    _add_common(run, optional_file=True)  # FILE is left out with --resume
    run.add_argument("--t-end", type=float, help="end time [s] (default: the file's SIMULATION['t_end'])")
    run.add_argument("--step", type=float, help="master step [s] (default: the file's SIMULATION['step'])")
    run.add_argument("--out", type=Path, help="output folder (default: results; with --resume: DIR)")
    run.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    run.add_argument(
        "--plot",
        nargs="+",
        metavar="SIGNAL",
        help="also draw these signals (names or glob patterns, e.g. 'plant.*') into plot.png: stacked "
        "axes over time, grouped by unit, at most 6 curves and one legend (outside) each",
    )
    run.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the interrupted or killed run in DIR from its checkpoint, bit for bit "
        "(its configuration comes from the checkpoint)",
    )
    _add_inputs(run)
    _add_log_level(run)
    run.add_argument(
        "--real-time",
        nargs="?",
        const=1.0,
        type=float,
        metavar="FACTOR",
        help="pace the run to wall-clock time: at each communication step wait until t_sim/FACTOR of "
        "wall time has passed (FACTOR 1 if left out; 2 runs twice as fast as real time); steps that "
        "come late are counted in summary.json's real_time (overruns, worst lag)",
    )
    _add_results(run)
    _add_checkpoints(run)
    _add_loop_solver(run)
    _add_swaps(run)
    run.set_defaults(handler=_run)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, which a container or ``taskset`` limits;
    the machine's count where the system does not say)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _add_sweep_command(commands: argparse._SubParsersAction) -> None:
    """The ``sweep`` command's arguments."""
    sweep = commands.add_parser(
        "sweep",
        help="run a set of scenarios or a parameter study in parallel and compare them",
        description="Run the scenarios matching GLOB, each with every point of a parameter study "
        "(--grid, --samples), or the points alone on one --scenario or on build()'s defaults, in "
        "parallel processes (or on a Dask cluster); write each run into DIR/NAME/, then "
        "metrics.csv, metrics.md (metrics.parquet with pyarrow) and comparison figures into DIR.",
    )
    sweep.add_argument(
        "file", help="diagram file whose study has scenarios (STUDY, or list_scenarios and load_scenario)"
    )
    sweep.add_argument(
        "--scenarios",
        nargs="+",
        metavar="GLOB",
        help="scenario names or glob patterns (quote them: '6.2*'); with a parameter study each is a base",
    )
    sweep.add_argument("--scenario", metavar="NAME", help="the one base scenario of a parameter study")
    sweep.add_argument(
        "--jobs",
        type=int,
        default=usable_cores(),
        help="worker processes, also of the Dask LocalCluster (default: the cores this process may use)",
    )
    _add_parameter_study(sweep)
    sweep.add_argument(
        "--set",
        dest="sets",
        action="append",
        metavar="NAME=VALUE",
        default=[],
        help="override a build parameter in every scenario (repeatable)",
    )
    sweep.add_argument("--t-end", type=float, help="end time [s] of every run")
    sweep.add_argument("--out", type=Path, default=Path("results/sweep"), help="output folder")
    sweep.add_argument(
        "--no-progress",
        action="store_true",
        help="show no progress (by default: one bar on a terminal, else one line per finished run)",
    )
    sweep.add_argument(
        "--full-report",
        action="store_true",
        help="draw each run's full report, as cosim run does (by default the study's sweep report, if it "
        "has one: the path-following study's draws no figures, about 2 s of CPU a run; the comparison "
        "and cosim view show the runs)",
    )
    sweep.add_argument(
        "--timeout",
        type=float,
        metavar="SECONDS",
        help="end a scenario that runs longer than SECONDS of wall time (it is marked failed)",
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="skip the scenarios whose completed results in --out match their configuration "
        "(diagram file, scenario, parameters); continue interrupted ones from their checkpoints",
    )
    sweep.add_argument(
        "--executor",
        choices=("process", "dask"),
        default="process",
        help="where the runs execute: each in its own process here (default), or on a Dask cluster "
        "(each in its own process on a worker; the files come back here: no shared disk needed)",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="with --executor dask: the scheduler to use (e.g. tcp://10.0.0.5:8786); default: a "
        "LocalCluster of --jobs worker processes for this sweep",
    )
    _add_results(sweep)
    _add_inputs(sweep)  # the same inputs and events in every run
    _add_checkpoints(sweep)
    _add_log_level(sweep)
    _add_loop_solver(sweep)
    _add_swaps(sweep)
    sweep.set_defaults(handler=_sweep)


def _add_graph_command(commands: argparse._SubParsersAction) -> None:
    """The ``graph`` command's arguments."""
    graph = commands.add_parser(
        "graph",
        help="draw a diagram file's blocks and connections",
        description="Draw the blocks, ports and connections of a diagram file.",
    )
    _add_common(graph)
    graph.add_argument("--out", type=Path, default=Path("diagram.png"), help="picture file (.png, .svg, .pdf)")
    graph.set_defaults(handler=_graph)


def _add_export_fmu_command(commands: argparse._SubParsersAction) -> None:
    """The ``export-fmu`` command's arguments."""
    export = commands.add_parser(
        "export-fmu",
        help="export a block class as an FMI 2.0 co-simulation FMU",
        description="Export MODULE:CLASS as an FMI 2.0 co-simulation FMU (pythonfmu).",
    )
    export.add_argument("target", metavar="MODULE:CLASS", help="the block class, e.g. cosim.library:Integrator")
    export.add_argument("--out", type=Path, required=True, help="the FMU file to write (.fmu)")
    export.add_argument(
        "--set",
        dest="sets",
        action="append",
        metavar="NAME=VALUE",
        default=[],
        help="a constructor argument of the block (repeatable); VALUE is a Python literal or text",
    )
    export.set_defaults(handler=_export_fmu)


def _add_export_ssp_command(commands: argparse._SubParsersAction) -> None:
    """The ``export-ssp`` command's arguments."""
    ssp = commands.add_parser(
        "export-ssp",
        help="export a diagram file as an SSP system of FMUs",
        description="Export every block of a diagram file as an FMU and write an SSP "
        "archive (SystemStructure.ssd + resources/*.fmu) that libcosim and "
        "fmpy run; --osp adds SYSTEM/OspSystemStructure.xml with the FMUs.",
    )
    _add_common(ssp)
    ssp.add_argument("--out", type=Path, required=True, help="the SSP archive to write (.ssp)")
    ssp.add_argument(
        "--osp",
        action="store_true",
        help="also write the folder SYSTEM/ (beside SYSTEM.ssp): OspSystemStructure.xml and the FMUs",
    )
    ssp.set_defaults(handler=_export_ssp)


def _add_check_determinism_command(commands: argparse._SubParsersAction) -> None:
    """The ``check-determinism`` command's arguments."""
    determinism = commands.add_parser(
        "check-determinism",
        help="check that a diagram file gives the same bits whatever kernels the CPU selects",
        description="Run a short slice of a diagram file in child processes, once under each "
        "choice of BLAS, numpy SIMD and C math library kernels this machine can run (as other "
        "CPUs would choose them), and compare the results bit for bit; exit 1 naming the first "
        "signal, sample and time of each difference. See docs/determinism.md.",
    )
    _add_common(determinism)
    determinism.add_argument(
        "--scenarios", nargs="+", metavar="GLOB", help="every scenario whose name matches a glob, e.g. '6.*'"
    )
    determinism.add_argument("--t-end", type=float, default=1.0, help="end time of the slice [s] (1)")
    determinism.add_argument(
        "--libm",
        action="store_true",
        help="also run with the C math library's plain (non-FMA) variants, as on a CPU without FMA",
    )
    determinism.set_defaults(handler=_check_determinism)


def _add_info_command(commands: argparse._SubParsersAction) -> None:
    """The ``info`` command's arguments."""
    _add_fmu_command(
        commands,
        "info",
        _info,
        help="describe an FMU: variables, default experiment, capabilities",
        description="Print an FMU's model, FMI version, interfaces and capabilities, default experiment, "
        "log categories and every variable (type, causality, variability, start, unit, and the "
        "port or parameter it becomes here).",
    )


def _add_validate_command(commands: argparse._SubParsersAction) -> None:
    """The ``validate`` command's arguments."""
    _add_fmu_command(
        commands,
        "validate",
        _validate,
        help="check an FMU: fmpy's validation, duplicate names, dangling references, binaries",
        description="Check an FMU's modelDescription.xml (fmpy's schema and rules validation, duplicate "
        "variable names, references to variables that do not exist) and its binary for this platform; "
        "exit 1 naming each problem.",
    )


def _add_fmu_command(commands: argparse._SubParsersAction, name: str, handler, **texts: str) -> None:
    """A command whose one argument is an FMU file."""
    command = commands.add_parser(name, **texts)
    command.add_argument("fmu", type=Path, metavar="X.fmu")
    command.set_defaults(handler=handler)


def _info(args: argparse.Namespace) -> int:
    from cosim.fmi.inspect import describe

    print(describe(args.fmu))
    return 0


def _validate(args: argparse.Namespace) -> int:
    from cosim.fmi.inspect import problems

    found = problems(args.fmu)
    for problem in found:
        print(f"PROBLEM: {cut(problem, LINE_LIMIT)}")
    print(f"{args.fmu}: {len(found)} problem(s)" if found else f"{args.fmu}: valid")
    return 1 if found else 0


def _add_view_command(commands: argparse._SubParsersAction) -> None:
    """The ``view`` command's arguments."""
    view = commands.add_parser(
        "view",
        help="browse a run or a sweep in the browser: zoomable plots, metrics table, 3D motion",
        description="Serve, on 127.0.0.1 only, a page (plotly.js, no internet needed) with zoomable plots "
        "of every recorded signal of the run folder DIR, or of each run of the sweep folder DIR (choose, "
        "overlay, compare runs), the sweep's metrics table (sortable, linked to its runs) and the 3D "
        "motion of a study that defines a scene (the USM along its path), playable. Ctrl-C stops it. "
        "See docs/view.md.",
    )
    view.add_argument("folder", type=Path, metavar="RUN_OR_SWEEP_DIR", help="a run's --out folder or a sweep's")
    view.add_argument("--port", type=int, default=0, help="the port on 127.0.0.1 (default 0: a free one, printed)")
    view.add_argument("--no-browser", action="store_true", help="only print the address; open no browser")
    view.add_argument(
        "--html",
        type=Path,
        metavar="OUT.html",
        help="write the page with every signal and plotly.js into the one self-contained file OUT.html "
        "instead of serving it (opens from disk, offline)",
    )
    view.set_defaults(handler=_view)


def _run(args: argparse.Namespace) -> int:
    from cosim.runs.diagram_file import load_study, parse_assignments
    from cosim.runs.progress import ProgressBar
    from cosim.runs.runner import resume_run, run_file

    if args.resume is not None:
        given = [
            flag
            for flag, value in (
                ("FILE", args.file),
                ("--scenario", args.scenario),
                ("--set", args.sets),
                ("--t-end", args.t_end),
                ("--step", args.step),
                ("--swap", args.swaps),
                ("--plant", args.plant),
                ("--loop-*", parse_loop_solver(args)),
                ("--isolate-fmus", args.isolate_fmus),
                ("--plot", args.plot),
                ("--input", args.input),
                ("--scenario-events", args.scenario_events),
                ("--start", args.starts),
                ("--format", args.formats),
                ("--record", args.record),
            )
            if value
        ]
        if args.out is not None and args.out.resolve() != args.resume.resolve():
            given.append("--out")
        if given:
            raise CosimError(f"--resume takes the run's configuration from its checkpoint; drop {', '.join(given)}")
        out = args.resume
    elif args.file is None:
        raise CosimError("cosim run needs a diagram FILE (or --resume DIR)")
    else:
        out = args.out if args.out is not None else Path("results")
    study = load_study(args.file) if args.resume is None else None
    swaps = parse_swaps(args.swaps, args.plant, study)
    loop_solver = parse_loop_solver(args)
    bar = None if args.no_progress else ProgressBar()
    try:
        if args.resume is not None:
            _, summary = resume_run(
                out,
                progress=bar,
                checkpoint_every=args.checkpoint_every,
                log_level=args.log_level,
                handle_signals=True,
                real_time=args.real_time,
            )
        else:
            _, summary = run_file(
                args.file,
                scenario=args.scenario,
                overrides=parse_assignments(args.sets),
                **input_options(args),
                t_end=args.t_end,
                step=args.step,
                out=out,
                progress=bar,
                swaps=swaps,
                loop_solver=loop_solver,
                checkpoint_every=args.checkpoint_every,
                handle_signals=True,
                isolate_fmus=args.isolate_fmus,
                plot=args.plot,
                study=study,
                log_level=args.log_level,
                real_time=args.real_time,
                **result_options(args),
            )
    finally:
        if bar is not None:
            bar.close()
    factor = summary["real_time_factor"]
    span = (
        f"continued from {summary['resumed_from']:g} s to {summary['t_end']:g} s"
        if "resumed_from" in summary
        else f"simulated {summary['t_end']:g} s"
    )
    print(
        f"{span} in {summary['setup_s'] + summary['wall_time_s']:.2f} s "
        f"({summary['setup_s']:.2f} s of it setup and first step; then "
        f"{'%.1fx' % factor if factor is not None else 'no time at'} real time); results in {out}/"
    )
    paced = summary.get("real_time")
    if paced is not None:
        late = f"{paced['overruns']} of {paced['steps']} steps late"
        if paced["overruns"]:
            late += f", the worst by {paced['worst_lag_s'] * 1e3:.1f} ms at t = {paced['worst_lag_at_s']:g} s"
        print(f"paced at {paced['factor']:g}x real time: {late}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from cosim.runs.diagram_file import load_study, parse_assignments
    from cosim.runs.parameter_study import grid_from_specs, ranges_from_specs
    from cosim.runs.progress import SweepProgress
    from cosim.runs.sweep import sweep_file

    grid, ranges = grid_from_specs(args.grid), ranges_from_specs(args.ranges)
    study = load_study(args.file)
    swaps = parse_swaps(args.swaps, args.plant, study)
    executor, timeout = sweep_executor(args)
    progress = None if args.no_progress else SweepProgress()
    try:
        summaries = sweep_file(
            args.file,
            args.scenarios,
            out=args.out,
            jobs=args.jobs,
            overrides=parse_assignments(args.sets),
            t_end=args.t_end,
            executor=executor,
            progress=progress,
            swaps=swaps,
            timeout=timeout,
            resume=args.resume,
            checkpoint_every=args.checkpoint_every,
            loop_solver=parse_loop_solver(args),
            handle_signals=True,
            isolate_fmus=args.isolate_fmus,
            study=study,
            scenario=args.scenario,
            grid=grid,
            ranges=ranges,
            samples=args.samples,
            seed=args.seed,
            method=args.method,
            sensitivity=args.sensitivity,
            full_report=args.full_report,
            log_level=args.log_level,
            **input_options(args),
            **result_options(args),
        )
    finally:
        if progress is not None:
            progress.close()
    print(f"{len(summaries)} run(s) completed; metrics in {args.out}/metrics.md")
    return 0


def input_options(args: argparse.Namespace) -> dict:
    """The ``RunOptions`` fields ``--input``, ``--scenario-events`` and ``--start`` give."""
    from cosim.runs.diagram_file import parse_assignments

    return {
        "inputs": args.input,
        "scenario_events": args.scenario_events,
        "starts": parse_assignments(args.starts, flag="--start"),
    }


def result_options(args: argparse.Namespace) -> dict:
    """The ``RunOptions`` fields ``--format`` and ``--record`` give (none when left out)."""
    given = {"formats": args.formats, "record": args.record}
    return {name: value for name, value in given.items() if value is not None}


def sweep_executor(args: argparse.Namespace):
    """The executor ``--executor``/``--scheduler`` ask for (None: the default one) and the timeout
    left for ``sweep_file`` (the Dask executor enforces it itself)."""
    if args.executor != "dask":
        if args.scheduler is not None:
            raise CosimError("--scheduler is the Dask scheduler's address: give it with --executor dask")
        return None, args.timeout
    from cosim.runs.dask_executor import DaskExecutor
    from cosim.runs.options import seconds

    timeout = seconds("--timeout", args.timeout) if args.timeout is not None else None
    return DaskExecutor(args.scheduler, jobs=args.jobs, timeout=timeout), None


def _graph(args: argparse.Namespace) -> int:
    from cosim.runs.diagram_file import load_study, parse_assignments, scenario_parameters
    from cosim.core.drawing import draw_diagram
    from cosim.files import atomic_path

    study = load_study(args.file)
    params = scenario_parameters(study, args.scenario)
    params.update(parse_assignments(args.sets))
    diagram = study.build_diagram(params)
    with atomic_path(args.out) as tmp:  # no half-drawn picture under its name
        draw_diagram(diagram, tmp)
    print(f"wrote {args.out}")
    return 0


def _export_fmu(args: argparse.Namespace) -> int:
    from cosim.runs.diagram_file import parse_assignments
    from cosim.fmi.export import export_fmu, export_summary

    if os.getcwd() not in sys.path:  # MODULE may be a file in the working directory (the console
        sys.path.insert(0, os.getcwd())  # script, unlike python -m, does not put it on sys.path)
    from cosim.files import atomic_path

    arguments = keep_parameter_types(args.target, parse_assignments(args.sets))
    with atomic_path(args.out) as tmp:  # no half-written archive under its name
        export_fmu(args.target, tmp, arguments)
    print(f"wrote {args.out}: {export_summary(args.out)}")
    return 0


def keep_parameter_types(target: str, arguments: dict) -> dict:
    """``arguments`` with each whole number given for a float parameter (``--set m=2``) made a float,
    so the FMU exposes it as a Real (an Integer would refuse 2.5 later). A parameter's type is that of
    its value in the block built without ``--set`` values, else that of the constructor's default."""
    import importlib
    import inspect

    import numpy as np

    whole = {name for name, value in arguments.items() if _is_whole(value)}
    if not whole:
        return arguments
    module_name, _, class_name = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
        defaults = {
            name: p.default
            for name, p in inspect.signature(cls).parameters.items()
            if p.default is not inspect.Parameter.empty
        }
    except Exception:  # export_fmu reports a target it cannot load
        return arguments
    try:
        others = {name: value for name, value in arguments.items() if name not in whole}
        block = cls(cls.__name__.lower(), **others)
        defaults.update({name: p.value for name, p in block.parameters.items()})
    except Exception:  # the block needs the --set values to be built: the defaults decide
        pass
    kept = dict(arguments)
    for name in whole:
        reference = defaults.get(name)
        if reference is not None and np.asarray(reference).dtype.kind == "f":
            value = arguments[name]
            kept[name] = float(value) if isinstance(value, int) else [float(v) for v in value]
    return kept


def _is_whole(value) -> bool:
    """An int (not a bool), or a non-empty list or tuple of them."""

    def whole(v):
        return isinstance(v, int) and not isinstance(v, bool)

    return whole(value) or (isinstance(value, (list, tuple)) and bool(value) and all(whole(v) for v in value))


def _export_ssp(args: argparse.Namespace) -> int:
    from cosim.runs.diagram_file import parse_assignments
    from cosim.runs.export import export_ssp

    path = export_ssp(args.file, args.out, scenario=args.scenario, overrides=parse_assignments(args.sets), osp=args.osp)
    print(f"wrote {path}" + (f" and {path.with_suffix('')}/OspSystemStructure.xml" if args.osp else ""))
    return 0


def _check_determinism(args: argparse.Namespace) -> int:
    from fnmatch import fnmatch

    from cosim.runs.determinism import Case, check, kernel_settings
    from cosim.runs.diagram_file import load_study, parse_assignments

    if args.scenarios and args.scenario:
        raise CosimError("give --scenario or --scenarios, not both")
    scenarios: list[str | None] = [args.scenario]
    if args.scenarios:
        study = load_study(args.file)
        if study.scenarios is None:
            raise CosimError(f"diagram file '{args.file}' defines no scenarios for --scenarios to choose from")
        names = study.scenario_names()
        scenarios = [name for name in names if any(fnmatch(name, glob) for glob in args.scenarios)]
        if not scenarios:
            raise CosimError(f"no scenario of '{args.file}' matches {' '.join(args.scenarios)}")
    params = parse_assignments(args.sets)
    cases = [Case(str(args.file), scenario, args.t_end, params) for scenario in scenarios]
    settings = kernel_settings(libm=args.libm)
    print(f"{len(cases)} run(s) of {args.t_end:g} s under {len(settings)} kernel settings:")
    for setting in settings:
        print(f"  {setting.label}")
    differences = check(cases, settings)
    for difference in differences:
        print(f"DIFFERS: {cut(difference, LINE_LIMIT)}")
    if differences:
        print(f"{len(differences)} difference(s): see docs/determinism.md for what moves bits and how to avoid it")
        return 1
    print("same bits under every setting")
    return 0


def _view(args: argparse.Namespace) -> int:
    from cosim.runs.view import export_html, serve

    if args.html is not None:
        given = [flag for flag, value in (("--port", args.port), ("--no-browser", args.no_browser)) if value]
        if given:
            raise CosimError(f"--html writes a file and serves nothing; drop {', '.join(given)}")
        print(f"wrote {export_html(args.folder, args.html)}")
        return 0
    if not 0 <= args.port <= 65535:
        raise CosimError(f"--port must be in 0..65535 (0: a free port), got {args.port}")
    serve(args.folder, port=args.port, open_browser=not args.no_browser)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except Interrupted as exc:  # stopped by a signal after writing what it had
        print(f"cosim: {cut(exc, LINE_LIMIT)}", file=sys.stderr)
        return exc.exit_code
    except Exception as exc:  # one clear message instead of a traceback
        if args.traceback:
            traceback.print_exc()
        text = str(exc) if isinstance(exc, CosimError) else f"{type(exc).__name__}: {exc}"
        text = "\n".join(cut(line, LINE_LIMIT) for line in text.splitlines()[:50]) or type(exc).__name__
        print(f"cosim: error: {text}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
