"""The numba warm-up that ``make`` runs (components.warmup) leaves nothing to compile for a run.

In a copy of the source tree with no numba cache: the warm-up compiles, then a second process runs a
few steps of the default scenario and of scenarios with the other controllers (the four allocation
combinations, a fixed joint reference with the PD of mode 2), each with the standard and the heavy
robot, and counts numba compile events: none may remain (each would cost seconds at the first
run's start).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from test_reporting import FIGURE_STEMS

ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = ["6.2-linear", "6.5-comb-1", "6.5-comb-2", "6.5-comb-3", "6.5-comb-4", "7.6.1-joint-coupling"]

COUNT_COMPILES = """
import json, sys
from numba.core import event
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())
from cosim import Simulation
from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters
module = load_diagram_file("diagrams/path_following.py")
for scenario in sys.argv[1:]:
    params = scenario_parameters(module, scenario)
    for variant in ("standard", "heavy"):
        simulation = Simulation(build_diagram(module, {**params, "variant": variant}), 0.001)
        simulation.run(0.02)
        simulation.terminate()
print(json.dumps(sorted(set(compiled))))
"""


@pytest.mark.slow
def test_after_the_warm_up_a_run_compiles_no_kernel(tmp_path):
    for folder in ("cosim", "components", "diagrams"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    subprocess.run([sys.executable, "-m", "components.warmup"], cwd=tmp_path, env=env, check=True, timeout=600)
    assert list((tmp_path / "components" / "usm" / "__pycache__").glob("*.nbi")), "no cache in the source tree"
    child = subprocess.run(
        [sys.executable, "-c", COUNT_COMPILES, *SCENARIOS],
        cwd=tmp_path,
        env=env,
        check=True,
        timeout=600,
        capture_output=True,
        text=True,
    )
    assert json.loads(child.stdout.splitlines()[-1]) == []


SWEEP_WORKER = """
import json, sys
import components.sweep_worker  # what the fork server of a path-following sweep imports
from numba.core import sigutils
from numba.core.dispatcher import Dispatcher
loaded = []
compile_signature = Dispatcher.compile
def counted(self, sig):  # a kernel's first call for its argument types: compiled, or loaded from the cache
    if tuple(sigutils.normalize_signature(sig)[0]) not in self.overloads:
        loaded.append(self.py_func.__qualname__)
    return compile_signature(self, sig)
Dispatcher.compile = counted
from cosim.runs.runner import run_file
for scenario in sys.argv[2:]:
    run_file("diagrams/path_following.py", scenario=scenario, t_end=0.02, out=sys.argv[1] + "/" + scenario,
             sweep_report=True)
print(json.dumps(sorted(set(loaded))))
"""


def test_a_sweep_worker_forked_after_the_preload_loads_no_kernel_itself(tmp_path):
    """``components.sweep_worker`` (the path-following study's ``worker_preload``) leaves a run and
    its sweep report nothing to compile or load from the numba cache."""
    child = subprocess.run(
        [sys.executable, "-c", SWEEP_WORKER, str(tmp_path), "6.2-linear", "6.5-comb-3"],
        cwd=ROOT,
        check=True,
        timeout=600,
        capture_output=True,
        text=True,
    )
    assert json.loads(child.stdout.splitlines()[-1]) == []
    assert "warm-up failed" not in child.stderr


def test_a_failing_worker_warm_up_is_reported_and_leaves_the_fork_server_alive():
    """An exception in the warm-up would end the fork server, and with it every run: it is printed
    instead, and the import completes."""
    code = (
        "import components.warmup as w\n"
        "def broken(): raise RuntimeError('no cache folder')\n"
        "w.warm_up = broken\n"
        "import components.sweep_worker\n"
        "print('imported')\n"
    )
    child = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=120, capture_output=True, text=True)
    assert child.returncode == 0 and child.stdout.strip() == "imported"
    assert "the sweep workers' warm-up failed (RuntimeError: no cache folder)" in child.stderr


def test_a_warm_up_that_fails_while_drawing_keeps_no_half_drawn_figure():
    """The runs would draw on what a failed warm-up left: it keeps nothing, each run draws its own."""
    code = (
        "import components.reporting.canvas as canvas\n"
        "def broken(fig, path): raise OSError('disk full')\n"
        "canvas.save_figure = broken\n"
        "import components.sweep_worker\n"
        "from components.reporting import figures\n"
        "print(len(figures.keep_figures()))\n"  # a new, empty set: none of the warm-up's
    )
    child = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=120, capture_output=True, text=True)
    assert child.returncode == 0 and child.stdout.strip() == "0", child.stderr
    assert "the sweep workers' warm-up failed (OSError: disk full)" in child.stderr


KEPT_FIGURES = """
import json, sys, tempfile
import components.sweep_worker as worker  # what the fork server of a path-following sweep imports
from components.reporting import figures
kept = figures.keep_figures()
with tempfile.TemporaryDirectory() as folder:
    written = figures.write_figures(worker.warm_up_result(), folder)
print(json.dumps({"kept": sorted(kept), "drawn": [len(fig.axes) for fig, _ in kept.values()],
                  "written": [p.stem for p in written]}))
"""


def test_the_sweep_workers_warm_up_keeps_a_drawn_figure_of_each_size_a_run_draws():
    """The fork server's warm-up leaves the figures of 1, 2 and 3 panels kept for the runs to draw
    on, from a made-up run that has every signal of every figure."""
    child = subprocess.run(
        [sys.executable, "-c", KEPT_FIGURES], cwd=ROOT, check=True, timeout=300, capture_output=True, text=True
    )
    assert "warm-up failed" not in child.stderr
    assert json.loads(child.stdout.splitlines()[-1]) == {
        "kept": [1, 2, 3],
        "drawn": [2, 3, 1],  # made in the order the figures come: cross-track errors, positions, thrust
        "written": FIGURE_STEMS,
    }
