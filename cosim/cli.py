"""The ``cosim`` command line: run diagram files and draw them.

    cosim run FILE.py [--scenario NAME] [--set name=value ...] [--t-end T] [--step H] [--out DIR]
                      [--swap BLOCK=PATH.fmu ...] [--plant PATH.fmu] [--isolate-fmus]
    cosim sweep FILE.py --scenarios GLOB [GLOB ...] [--jobs N] [--set name=value ...] [--out DIR]
                        [--swap BLOCK=PATH.fmu ...] [--plant PATH.fmu] [--isolate-fmus]
    cosim graph FILE.py [--set name=value ...] --out diagram.png
    cosim export-fmu MODULE:CLASS --out PATH.fmu [--set name=value ...]

Errors are reported as one ``cosim: error: ...`` message and exit status 1 (``--traceback`` shows
the Python traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from cosim.errors import CosimError

SWAP_HELP = ("replace block BLOCK of the built diagram by the FMI 2.0 co-simulation FMU PATH.fmu "
             "(repeatable); only the parameters the diagram file lists in SWAP_PARAMETERS (e.g. the "
             "initial state) are copied from the native block, the model parameters are the FMU's own")



def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="diagram file: a Python file defining build(**params) -> Diagram")
    parser.add_argument("--set", dest="sets", action="append", metavar="NAME=VALUE", default=[],
                        help="override a build parameter (repeatable); VALUE is a Python literal or text")
    parser.add_argument("--scenario", help="a named scenario of the diagram file")


def _add_swaps(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--swap", dest="swaps", action="append", metavar="BLOCK=PATH.fmu", default=[],
                        help=SWAP_HELP)
    parser.add_argument("--plant", type=Path, metavar="PATH.fmu", help="shorthand for --swap plant=PATH.fmu")
    parser.add_argument("--isolate-fmus", action="store_true",
                        help="host each swapped-in FMU in a child process: a crash in the FMU becomes an "
                             "error naming FMU, call and signal, with the partial result written")


def parse_swaps(pairs: list[str], plant: Path | None) -> dict[str, Path]:
    """``["plant=a.fmu"]`` and ``--plant`` -> ``{"plant": Path("a.fmu")}``; each block at most once."""
    swaps: dict[str, Path] = {}
    for pair in pairs + ([f"plant={plant}"] if plant is not None else []):
        block, sep, fmu = pair.partition("=")
        if not sep or not block.strip() or not fmu.strip():
            raise CosimError(f"--swap expects BLOCK=PATH.fmu, got {pair!r}")
        if block.strip() in swaps:
            raise CosimError(f"block '{block.strip()}' is swapped twice (--swap / --plant)")
        swaps[block.strip()] = Path(fmu.strip())
    return swaps


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description="Co-simulation of block diagrams.")
    parser.add_argument("--traceback", action="store_true", help="show the Python traceback on errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="simulate a diagram file and write its results",
                              description="Simulate a diagram file; write result.npz, result.csv, "
                                          "summary.json and figures to --out.")
    _add_common(run)
    run.add_argument("--t-end", type=float, help="end time [s] (default: the file's SIMULATION['t_end'])")
    run.add_argument("--step", type=float, help="master step [s] (default: the file's SIMULATION['step'])")
    run.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    run.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    _add_swaps(run)
    run.set_defaults(handler=_run)

    sweep = commands.add_parser("sweep", help="run a set of scenarios in parallel and compare them",
                                description="Run the scenarios matching GLOB in parallel processes; write "
                                            "each into DIR/NAME/, then metrics.csv, metrics.md and "
                                            "comparison figures into DIR.")
    sweep.add_argument("file", help="diagram file defining build, list_scenarios and load_scenario")
    sweep.add_argument("--scenarios", nargs="+", required=True, metavar="GLOB",
                       help="scenario names or glob patterns (quote them: '6.2*')")
    sweep.add_argument("--jobs", type=int, default=max(1, os.cpu_count() or 1),
                       help="worker processes (default: the number of cores)")
    sweep.add_argument("--set", dest="sets", action="append", metavar="NAME=VALUE", default=[],
                       help="override a build parameter in every scenario (repeatable)")
    sweep.add_argument("--t-end", type=float, help="end time [s] of every run")
    sweep.add_argument("--out", type=Path, default=Path("results/sweep"), help="output folder")
    sweep.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    _add_swaps(sweep)
    sweep.set_defaults(handler=_sweep)

    graph = commands.add_parser("graph", help="draw a diagram file's blocks and connections",
                                description="Draw the blocks, ports and connections of a diagram file.")
    _add_common(graph)
    graph.add_argument("--out", type=Path, default=Path("diagram.png"), help="picture file (.png, .svg, .pdf)")
    graph.set_defaults(handler=_graph)

    export = commands.add_parser("export-fmu", help="export a block class as an FMI 2.0 co-simulation FMU",
                                 description="Export MODULE:CLASS as an FMI 2.0 co-simulation FMU (pythonfmu).")
    export.add_argument("target", metavar="MODULE:CLASS", help="the block class, e.g. cosim.library:Integrator")
    export.add_argument("--out", type=Path, required=True, help="the FMU file to write (.fmu)")
    export.add_argument("--set", dest="sets", action="append", metavar="NAME=VALUE", default=[],
                        help="a constructor argument of the block (repeatable); VALUE is a Python literal or text")
    export.set_defaults(handler=_export_fmu)
    return parser


def _run(args: argparse.Namespace) -> int:
    from cosim.diagram_file import parse_assignments
    from cosim.progress import ProgressBar
    from cosim.runner import run_file

    swaps = parse_swaps(args.swaps, args.plant)
    bar = None if args.no_progress else ProgressBar()
    try:
        _, summary = run_file(args.file, scenario=args.scenario, overrides=parse_assignments(args.sets),
                              t_end=args.t_end, step=args.step, out=args.out, progress=bar, swaps=swaps,
                              isolate_fmus=args.isolate_fmus)
    finally:
        if bar is not None:
            bar.close()
    print(f"simulated {summary['t_end']:g} s in {summary['setup_s'] + summary['wall_time_s']:.2f} s "
          f"({summary['setup_s']:.2f} s of it setup and first step; then "
          f"{summary['real_time_factor']:.1f}x real time); results in {args.out}/")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from cosim.diagram_file import parse_assignments
    from cosim.progress import ProgressBar
    from cosim.runner import ISOLATE_ENV
    from cosim.sweep import sweep_file

    swaps = parse_swaps(args.swaps, args.plant)
    bar = None if args.no_progress else ProgressBar(label="scenarios ", unit="", delay=0.0)
    isolate_before = os.environ.get(ISOLATE_ENV)
    if args.isolate_fmus:  # reaches run_file in the workers too
        os.environ[ISOLATE_ENV] = "1"
    try:
        summaries = sweep_file(args.file, args.scenarios, out=args.out, jobs=args.jobs,
                               overrides=parse_assignments(args.sets), t_end=args.t_end, progress=bar,
                               swaps=swaps)
    finally:
        if bar is not None:
            bar.close()
        if isolate_before is None:
            os.environ.pop(ISOLATE_ENV, None)
        else:
            os.environ[ISOLATE_ENV] = isolate_before
    print(f"ran {len(summaries)} scenario(s); metrics in {args.out}/metrics.md")
    return 0


def _graph(args: argparse.Namespace) -> int:
    from cosim.diagram_file import (build_diagram, load_diagram_file, parse_assignments,
                                    scenario_parameters)
    from cosim.drawing import draw_diagram

    module = load_diagram_file(args.file)
    params = scenario_parameters(module, args.scenario)
    params.update(parse_assignments(args.sets))
    path = draw_diagram(build_diagram(module, params), args.out)
    print(f"wrote {path}")
    return 0


def _export_fmu(args: argparse.Namespace) -> int:
    from cosim.diagram_file import parse_assignments
    from cosim.fmi.export import export_fmu

    path = export_fmu(args.target, args.out, parse_assignments(args.sets))
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one clear message instead of a traceback
        if args.traceback:
            traceback.print_exc()
        text = str(exc) if isinstance(exc, CosimError) else f"{type(exc).__name__}: {exc}"
        print(f"cosim: error: {text}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
