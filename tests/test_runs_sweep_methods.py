"""Every coupling method is deterministic through the runner: a diagram file that asks for it in
its ``SIMULATION`` runs bit for bit the same in a sweep of two processes as in a serial one, as in
a rerun, and as ``Simulation`` run by hand (ecco's own sweep test is in test_master_ecco.py)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Simulation
from cosim.master.result import Result
from cosim.runs.executors import SerialExecutor
from cosim.runs.sweep import sweep_file
from cosim.testing import two_mass_oscillator

METHODS = {
    "extrapolation-2": {"extrapolation": 2},
    "adaptive": {"method": "adaptive", "rtol": 1e-3},
    "iterated-jacobi": {"iterate": True, "coupling_tol": 1e-10},
    "iterated-gauss-seidel": {"method": "gauss-seidel", "iterate": True},
}
"""Each method's ``SIMULATION`` settings besides the step and end time."""

DIAGRAM = """
from cosim.testing import two_mass_oscillator

SIMULATION = {{"step": 0.01, "t_end": 1.0, **{settings!r}}}


def build(variant: str = "stiff"):
    return two_mass_oscillator(variant)
"""


@pytest.mark.parametrize("name", METHODS)
def test_each_method_sweeps_in_two_processes_as_serially_as_by_hand_bit_for_bit(name, tmp_path):
    path = tmp_path / f"{name}.py"
    path.write_text(DIAGRAM.format(settings=METHODS[name]))
    grid = {"variant": ["stiff", "non-stiff"]}
    parallel = sweep_file(path, out=tmp_path / "parallel", jobs=2, grid=grid)
    serial = sweep_file(path, out=tmp_path / "serial", executor=SerialExecutor(), grid=grid)
    again = sweep_file(path, out=tmp_path / "again", executor=SerialExecutor(), grid=grid)
    assert sorted(parallel) == sorted(serial) == sorted(again) and len(serial) == 2
    for run, summary in serial.items():
        results = [Result.load(tmp_path / kind / run / "result.npz") for kind in ("parallel", "serial", "again")]
        simulation = Simulation(two_mass_oscillator(run.split("=", 1)[1]), 0.01, **METHODS[name])
        try:
            results.append(simulation.run(1.0))
        finally:
            simulation.terminate()
        first = results[0]
        assert first.t[-1] == 1.0 and first.signals
        for other in results[1:]:
            np.testing.assert_array_equal(other.t, first.t)
            for signal in first.signals:
                np.testing.assert_array_equal(other[signal], first[signal], err_msg=f"{name} {run} {signal}")
        steps = {key: summary[key] for key in ("macro_steps", "rejected_steps", "iterations") if key in summary}
        assert steps == {key: parallel[run][key] for key in steps}
        assert steps or name == "extrapolation-2", summary  # adaptive and iterated runs report their steps
