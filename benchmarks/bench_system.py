"""Speed of the path-following system (diagrams/path_following.py): the real-time factor of the
default 200 s scenario (6.2 linear; plant and joint servo at 1 kHz, direction control at 500 Hz,
guidance and thrusters at 100 Hz), the cost of each block's call, and the wall time of the whole
chapter 6 set (the '6.*' scenarios, figures and animations included) swept over all cores.

Targets (issue 5, 2-core machine): >= 10x real time for the default scenario, < 5 minutes for the set.

Run: .venv/bin/python benchmarks/bench_system.py [--t-end T] [--skip-sweep]   (numbers for docs/results.md)
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from cosim.diagram_file import build_diagram, load_diagram_file
from cosim.runner import run_file
from cosim.sweep import sweep_file

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
STEP = 0.001


def block_costs(calls: int = 2000) -> dict[str, float]:
    """Microseconds per call of each block's compute_outputs (and do_step where it has one), at the
    default scenario's initial state: where a master step's time goes."""
    import numpy as np

    module = load_diagram_file(DIAGRAM)
    diagram = build_diagram(module, module.load_scenario(None))
    plant = diagram.blocks["plant"]
    plant.initialize(0.0)
    inputs = {"u": np.zeros(7), "tau": np.zeros(8)}
    y = plant.compute_outputs(0.0, inputs)
    guidance_in = {k: y[k] for k in ("p_e", "q_e", "nu_e")}
    guidance = diagram.blocks["guidance"]
    guidance.initialize(0.0)
    g = guidance.compute_outputs(0.0, guidance_in)
    direction_in = {"q_e": y["q_e"], "nu_e": y["nu_e"], **{k: g[k] for k in ("x_ref_I", "omega_ref_e", "alpha_ref_e")}}
    theta_ref = diagram.blocks["direction"].compute_outputs(0.0, direction_in)["theta_ref"]
    calls_of = {
        "plant.do_step (RK4)": lambda: plant.do_step(0.0, STEP, inputs),
        "plant.compute_outputs": lambda: plant.compute_outputs(0.0, inputs),
        "joints.compute_outputs": lambda: diagram.blocks["joints"].compute_outputs(
            0.0, {"x": y["x"], "theta_ref": theta_ref}
        ),
        "effort.do_step": lambda: diagram.blocks["effort"].do_step(0.0, STEP, inputs),
        "guidance.compute_outputs (100 Hz)": lambda: guidance.compute_outputs(0.0, guidance_in),
        "direction.compute_outputs (500 Hz)": lambda: diagram.blocks["direction"].compute_outputs(0.0, direction_in),
        "thrusters.compute_outputs (100 Hz)": lambda: diagram.blocks["thrusters"].compute_outputs(0.0, {"x": y["x"]}),
    }
    costs = {}
    for name, call in calls_of.items():
        call()
        start = time.perf_counter()
        for _ in range(calls):
            call()
        costs[name] = (time.perf_counter() - start) / calls * 1e6
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=200.0, help="run length of every scenario [s]")
    parser.add_argument("--skip-sweep", action="store_true", help="only the default scenario")
    args = parser.parse_args()

    run_file(DIAGRAM, t_end=1.0)  # warm start: numba caches loaded, nothing compiled in the timing
    print("cost per call [us]:")
    for name, us in block_costs().items():
        print(f"  {name:36s} {us:7.1f}")
    _, summary = run_file(DIAGRAM, t_end=args.t_end)
    rtf = summary["real_time_factor"]
    print(
        f"default scenario (6.2-linear), {args.t_end:g} s: wall {summary['wall_time_s']:.1f} s, "
        f"real-time factor {rtf:.1f} (target >= 10: {'met' if rtf >= 10 else 'MISSED'}); "
        f"{summary['wall_time_s'] / (args.t_end / STEP) * 1e6:.0f} us per 1 ms step"
    )
    if args.skip_sweep:
        return
    jobs = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        summaries = sweep_file(DIAGRAM, ["6.*"], out=out, jobs=jobs, t_end=args.t_end)
        wall = time.perf_counter() - start
    slowest = max(summaries, key=lambda n: summaries[n]["wall_time_s"])
    print(
        f"chapter 6 set: {len(summaries)} scenarios of {args.t_end:g} s on {jobs} processes in {wall:.0f} s "
        f"(target < 300 s: {'met' if wall < 300 else 'MISSED'}); slowest {slowest} "
        f"{summaries[slowest]['wall_time_s']:.1f} s"
    )


if __name__ == "__main__":
    main()
