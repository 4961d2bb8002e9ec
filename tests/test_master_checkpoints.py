"""Checkpoints of the whole simulation: resuming reproduces the uninterrupted run bit for bit."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from cosim import LoopSolver, Simulation, SimulationError
from cosim.testing import assert_results_equal
from example_diagrams import implicit_sum, rich_diagram


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_resume_in_a_fresh_simulation_is_bit_identical(method):
    uninterrupted = Simulation(rich_diagram(), step=0.01, method=method).run(1.0)

    first = Simulation(rich_diagram(), step=0.01, method=method)
    first.run(0.43)  # between two samples of the sampled block (period 0.04): held outputs matter
    checkpoint = pickle.loads(pickle.dumps(first.save_checkpoint()))  # plain and serialisable

    resumed = Simulation(rich_diagram(seed=1), step=0.01, method=method)
    resumed.restore_checkpoint(checkpoint)
    assert resumed.t == pytest.approx(0.43)
    assert_results_equal(resumed.run(1.0), uninterrupted)


def test_restoring_rewinds_the_same_simulation():
    sim = Simulation(rich_diagram(), step=0.01)
    sim.run(0.2)
    checkpoint = sim.save_checkpoint()
    once = sim.run(0.8)
    sim.restore_checkpoint(checkpoint)
    assert len(sim.result()) == 21
    assert_results_equal(sim.run(0.8), once)


def test_checkpoint_is_a_deep_copy(first_order):
    sim = Simulation(first_order(), step=0.01)
    sim.run(0.5)
    checkpoint = sim.save_checkpoint()
    frozen = copy.deepcopy(checkpoint)
    sim.run(1.0)
    np.testing.assert_array_equal(
        checkpoint["master"]["blocks"]["plant"]["x"], frozen["master"]["blocks"]["plant"]["x"]
    )
    assert checkpoint["recorder"]["samples"].keys() == frozen["recorder"]["samples"].keys() == {"float64"}
    for dtype, samples in checkpoint["recorder"]["samples"].items():
        np.testing.assert_array_equal(samples, frozen["recorder"]["samples"][dtype])
    assert checkpoint["k"] == 50


def test_checkpoint_with_an_algebraic_loop_resumes_bit_identically():
    solver = LoopSolver(tol=1e-6, relaxation=0.3)  # loose: the iteration's starting point shows in the bits
    reference = Simulation(implicit_sum(2.0), step=0.1, loop_solver=solver).run(1.0)
    first = Simulation(implicit_sum(2.0), step=0.1, loop_solver=solver)
    first.run(0.5)
    resumed = Simulation(implicit_sum(2.0), step=0.1, loop_solver=solver)
    resumed.restore_checkpoint(first.save_checkpoint())
    assert_results_equal(resumed.run(1.0), reference)


def test_checkpoint_of_another_simulation_is_refused_with_the_differences(first_order):
    checkpoint = Simulation(first_order(), step=0.01).save_checkpoint()
    with pytest.raises(SimulationError, match=r"step: 0.01 against 0.02"):
        Simulation(first_order(), step=0.02).restore_checkpoint(checkpoint)
    with pytest.raises(SimulationError, match=r"diagram: 'first_order' against 'rich'"):
        Simulation(rich_diagram(), step=0.01).restore_checkpoint(checkpoint)
    with pytest.raises(SimulationError, match=r"record_every: 1 against 5"):
        Simulation(first_order(), step=0.01, record_interval=0.05).restore_checkpoint(checkpoint)
