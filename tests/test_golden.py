"""Golden traces: the product's diagrams give the bits they gave when the traces were written.

A refactoring must leave every recorded signal bit for bit as it was (tolerance zero). Each trace
records the versions of Python, numpy, numba, scipy and fmpy and the machine it was written with; a
failure names those that differ from the running ones. To rewrite the traces after a change that is
meant to change results, or a dependency update that moved them: `make golden`
(COSIM_UPDATE_GOLDEN=1 on this module), and say why in the commit.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import Simulation
from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters, simulation_defaults
from cosim.testing import check_golden

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"

CASES = [
    ("first_order", None, 5.0, 0.01),
    ("attitude_tracking", None, 10.0, 0.1),
    ("path_following", "6.2-linear", 1.0, 0.01),
    ("path_following", "6.5-comb-3", 0.5, 0.01),
]
"""(diagram file, scenario, t_end [s], record interval [s])."""


@pytest.mark.parametrize("name, scenario, t_end, interval", CASES, ids=[f"{n}-{s}" for n, s, _, _ in CASES])
def test_results_equal_the_golden_traces(name, scenario, t_end, interval):
    module = load_diagram_file(ROOT / "diagrams" / f"{name}.py")
    options = simulation_defaults(module)
    options.pop("t_end", None)
    options.pop("record", None)
    options["record_interval"] = interval
    simulation = Simulation(build_diagram(module, scenario_parameters(module, scenario)), **options)
    try:
        result = simulation.run(t_end)
    finally:
        simulation.terminate()
    check_golden(result, GOLDEN / f"{name}-{scenario or 'default'}.npz", rtol=0.0, atol=0.0)
