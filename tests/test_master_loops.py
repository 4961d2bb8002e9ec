"""Algebraic loops (cosim.master.loops, cosim.master.schedule.LoopCall): the Newton solver next to
the fixed point, and the warning for loops that close through outputs without dependency data."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cosim import CosimError, Diagram, LoopSolver, Simulation, SimulationError, UndeclaredLoopWarning
from cosim.cli import make_parser, parse_loop_solver
from cosim.fmi import FmuBlock
from cosim.library import Constant, Gain, Sum


def gain_loop(k: float, size: int = 1) -> Diagram:
    """s = r - g, g = k s with r = 3: s = 3 / (1 + k); a gain of magnitude k around the loop."""
    d = Diagram("gain_loop")
    d.add(Constant("r", [3.0] * size))
    d.add(Sum("s", signs="+-", size=size))
    d.add(Gain("g", k, size=size))
    d.connect("r.y", "s.u1")
    d.connect("s.y", "g.u")
    d.connect("g.y", "s.u2")
    return d


def test_newton_solves_the_gain_2_loop_that_the_fixed_point_refuses():
    with pytest.raises(SimulationError) as refused:
        Simulation(gain_loop(2.0), step=0.1, loop_solver=LoopSolver())
    message = str(refused.value)
    assert "algebraic loop g.y -> s.u2 -> s.y -> g.u -> g.y did not converge in 100 iterations at t = 0 s" in message
    assert "diverges" in message and "method='newton'" in message
    res = Simulation(gain_loop(2.0), step=0.1, loop_solver=LoopSolver(method="newton", tol=1e-13)).run(0.3)
    np.testing.assert_allclose(res["s.y"][:, 0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(res["g.y"][:, 0], 2.0, rtol=1e-12)


def test_newton_solves_a_vector_loop_and_agrees_with_the_fixed_point_where_both_converge():
    newton = Simulation(gain_loop(0.5, size=3), step=0.1, loop_solver=LoopSolver(method="newton", tol=1e-14))
    fixed = Simulation(gain_loop(0.5, size=3), step=0.1, loop_solver=LoopSolver(tol=1e-14))
    a, b = newton.run(0.2), fixed.run(0.2)
    np.testing.assert_allclose(a["s.y"], 2.0, rtol=1e-13)
    np.testing.assert_allclose(a["s.y"], b["s.y"], rtol=1e-13)


def test_newton_counts_its_sweeps():
    """A linear loop of two outputs (g.y, s.y): one Newton step (a sweep and one per output for the
    Jacobian), then the sweep that confirms it: g is evaluated 4 times at t0."""
    calls = []
    diagram = gain_loop(2.0)
    original = diagram.blocks["g"].compute_outputs
    diagram.blocks["g"].compute_outputs = lambda t, u: calls.append(t) or original(t, u)
    Simulation(diagram, step=0.1, loop_solver=LoopSolver(method="newton"))
    assert len(calls) == 4


def test_a_loop_without_a_solution_is_named_by_newton():
    """g = -1: s = r + s has no solution; Newton's Jacobian is singular."""
    with pytest.raises(SimulationError, match=r"algebraic loop g\.y -> s\.u2 -> s\.y -> g\.u -> g\.y at t = 0 s: "):
        Simulation(gain_loop(-1.0), step=0.1, loop_solver=LoopSolver(method="newton"))


def test_newton_gives_up_after_max_iter():
    """A loop Newton needs several steps for (tanh) with one iteration allowed."""

    class Tanh(Gain):
        def compute_outputs(self, t, u):
            return {"y": np.tanh(3.0 * u["u"])}

    d = gain_loop(1.0)
    d.blocks["g"] = Tanh("g", 1.0)
    with pytest.raises(SimulationError, match="did not converge in 1 iterations"):
        Simulation(d, step=0.1, loop_solver=LoopSolver(method="newton", max_iter=1))


def test_loop_method_is_checked():
    with pytest.raises(CosimError, match="method must be one of fixed-point, newton, got 'broyden'"):
        LoopSolver(method="broyden")


def test_cli_loop_method_flag():
    args = make_parser().parse_args(["run", "x.py", "--loop-method", "newton"])
    assert parse_loop_solver(args) == LoopSolver(method="newton")
    assert parse_loop_solver(make_parser().parse_args(["run", "x.py"])) is None


# ----- outputs without dependency data in a loop ---------------------------------------------------
def nodeps_loop(c_fmu, version: str) -> Diagram:
    d = Diagram("nodeps_loop")
    for name in ("a", "b"):
        d.add(FmuBlock(name, c_fmu("nodeps", version, "cs" if version == "1.0" else "both"), kind="cs"))
    d.connect("a.y2", "b.u")
    d.connect("b.y2", "a.u")
    return d


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_a_loop_through_outputs_without_dependency_data_warns_once_naming_the_ports(c_fmu, version):
    diagram = nodeps_loop(c_fmu, version)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulation(diagram, step=0.01)
        sim.run(0.1)
        sim.terminate()
    loops = [w for w in caught if issubclass(w.category, UndeclaredLoopWarning)]
    assert len(loops) == 1 and loops[0].filename == __file__  # points at the Simulation(...) line
    assert "the loop a.y2 -> b.u -> b.y2 -> a.u -> a.y2 closes through a.y2, b.y2" in str(loops[0].message)


def test_declared_outputs_in_a_loop_do_not_warn(c_fmu):
    d = Diagram("lag_loop")
    for name in ("a", "b"):
        d.add(FmuBlock(name, c_fmu("lag", "2.0"), kind="cs"))
    d.connect("a.y", "b.u")
    d.connect("b.y", "a.u")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UndeclaredLoopWarning)
        sim = Simulation(d, step=0.01)
        sim.run(0.05)
        sim.terminate()


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_newton_solves_a_gain_2_loop_through_an_fmu(c_fmu, kind):
    """The C model types: y.real = k*u.real + offset (k = 2, offset 0.5) fed back to u.real:
    y = 2 y + 0.5, so y = -0.5; the fixed point diverges."""

    def fmu_loop() -> Diagram:
        d = Diagram("fmu_loop")
        d.add(FmuBlock("t", c_fmu("types", "3.0"), kind=kind))
        d.connect("t.y_real", "t.u_real")
        return d

    refused = fmu_loop()
    with pytest.raises(SimulationError, match="diverges"):
        Simulation(refused, step=0.1, loop_solver=LoopSolver())
    refused.blocks["t"].terminate()
    sim = Simulation(fmu_loop(), step=0.1, loop_solver=LoopSolver(method="newton", tol=1e-13))
    res = sim.run(0.3)
    sim.terminate()
    np.testing.assert_allclose(res["t.y_real"][:, 0], -0.5, rtol=1e-12)
