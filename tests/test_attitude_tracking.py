"""The chapter 3 diagram run by the engine: convergence, V(t), and the step's effect."""

from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.runs.diagram_file import load_diagram_file

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "attitude_tracking.py"


@pytest.fixture(scope="module")
def module():
    return load_diagram_file(DIAGRAM)


def run(module, step, t_end=60.0, **params):
    sim = Simulation(module.build(**params), step, record=["attitude_control.*", "body.x_I", "reference.x_ref_I"])
    return sim.run(t_end)


def test_initial_attitude_has_the_requested_error(module):
    result = run(module, 0.01, t_end=0.01, initial_error_deg=170.0)
    assert result["attitude_control.phi"][0, 0] == pytest.approx(np.deg2rad(170.0), abs=1e-12)


@pytest.mark.slow
def test_tracks_the_cone_from_170_degrees_with_V_falling(module):
    result = run(module, 0.01)
    phi, V = result["attitude_control.phi"][:, 0], result["attitude_control.V"][:, 0]
    assert phi[-1] < 1e-3
    assert np.all(phi < np.pi)
    k_P = 2.0
    assert V[0] < k_P * np.pi**2 / 2  # (3.10)
    assert np.max(np.diff(V)) < 1e-3 * V[0]  # V falls but for the O(step) of the zero-order hold
    x_I, x_ref = result["body.x_I"][-1], result["reference.x_ref_I"][-1]
    assert np.arccos(np.clip(x_I @ x_ref, -1, 1)) == pytest.approx(phi[-1], abs=1e-7)


@pytest.mark.slow
def test_sampled_lyapunov_balance_converges_with_the_step(module):
    """V(T) - V(0) + k_D int |w~|^2 dt is O(step) for the zero-order-held controller."""

    def imbalance(step):
        result = run(module, step, t_end=10.0)
        V, w = result["attitude_control.V"][:, 0], result["attitude_control.omega_tilde"]
        w2 = np.sum(w**2, axis=1)
        dissipated = 3.0 * np.sum(0.5 * (w2[1:] + w2[:-1]) * np.diff(result.t))
        return abs(V[-1] - V[0] + dissipated)

    coarse, fine = imbalance(0.02), imbalance(0.01)
    assert fine < 0.6 * coarse
    assert fine < 0.05


def test_report_writes_the_figure(module, tmp_path):
    result = run(module, 0.05, t_end=5.0)
    summary = module.report(result, tmp_path, {})
    assert Path(summary["figure"]).stat().st_size > 10_000
    assert summary["V_final"] < summary["V_initial"]
