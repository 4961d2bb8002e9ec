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
