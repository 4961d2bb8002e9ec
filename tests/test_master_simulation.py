"""Who owns the state: one live Simulation per diagram object, and which blocks the master steps
(``Block.has_state``, declared or inferred)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from cosim import Block, CosimError, Diagram, DiagramError, Simulation, Subsystem
from cosim.core.block import has_state
from cosim.library import Constant, Gain, Integrator


def first_order() -> Diagram:
    d = Diagram("first_order")
    d.add(Constant("ref", value=1.0))
    d.add(Gain("k", gain=-1.0))
    d.add(Integrator("plant", x0=0.0))
    d.connect("ref.y", "plant.u")
    d.connect("plant.y", "k.u")
    return d


def test_a_second_live_simulation_of_one_diagram_is_refused_naming_it():
    d = first_order()
    first = Simulation(d, step=0.1)
    with pytest.raises(CosimError, match="diagram 'first_order' is already in use by a live Simulation"):
        Simulation(d, step=0.1)
    first.run(0.5)
    assert first.t == pytest.approx(0.5)  # the refusal left the first run's state alone
    assert first.result()["plant.y"][-1, 0] == pytest.approx(0.5)


def test_a_terminated_simulation_releases_the_diagram():
    d = first_order()
    first = Simulation(d, step=0.1)
    first.run(0.3)
    first.terminate()
    again = Simulation(d, step=0.1).run(0.3)  # initialised afresh from the parameters
    assert np.array_equal(again["plant.y"], first.result()["plant.y"])


def test_a_simulation_that_is_gone_releases_the_diagram():
    d = first_order()
    Simulation(d, step=0.1).run(0.2)
    gc.collect()
    Simulation(d, step=0.1)


def test_terminating_an_older_simulation_does_not_release_the_diagram_of_a_newer_one():
    d = first_order()
    old = Simulation(d, step=0.1)
    old.terminate()
    newer = Simulation(d, step=0.1)
    old.terminate()  # twice, after the diagram was claimed again
    with pytest.raises(CosimError, match="already in use by a live Simulation"):
        Simulation(d, step=0.1)
    newer.terminate()


def test_a_simulation_that_failed_to_start_holds_nothing():
    d = first_order()
    with pytest.raises(DiagramError):
        Simulation(d, step=0.1, record=["nothing.*"])
    Simulation(d, step=0.1)


def test_a_subsystem_holds_its_inner_diagram():
    inner = first_order()
    subsystem = Subsystem("s", inner, outputs={"y": "plant.y"})
    with pytest.raises(CosimError, match="diagram 'first_order' is already in use by a live subsystem 's'"):
        Subsystem("t", inner, outputs={"y": "plant.y"})
    with pytest.raises(CosimError, match="already in use by a live subsystem 's'"):
        Simulation(inner, step=0.1)
    outer = Diagram("outer")
    outer.add(subsystem)
    assert Simulation(outer, step=0.1).run(0.5)["s.y"][-1, 0] == pytest.approx(0.5)


def test_simulations_of_two_diagrams_are_independent():
    a, b = Simulation(first_order(), step=0.1), Simulation(first_order(), step=0.1)
    a.run(1.0)
    b.run(0.5)
    assert a.result()["plant.y"][-1, 0] == pytest.approx(1.0)
    assert b.result()["plant.y"][-1, 0] == pytest.approx(0.5)


class Counter(Block):
    """Counts its do_step calls; ``has_state`` as the test declares it."""

    def __init__(self, name: str, declared: bool | None):
        super().__init__(name)
        self.has_state = declared
        self.add_output("n", 1, depends_on=())
        self.steps = 0

    def compute_outputs(self, t, u):
        return {"n": np.array([float(self.steps)])}

    def do_step(self, t, h, u):
        self.steps += 1


class Pure(Block):
    """No do_step of its own."""

    def __init__(self, name: str, declared: bool | None = None):
        super().__init__(name)
        if declared is not None:
            self.has_state = declared
        self.add_output("y", 1, depends_on=())

    def compute_outputs(self, t, u):
        return {"y": np.ones(1)}


def test_has_state_is_declared_or_inferred_from_do_step():
    assert has_state(Counter("c", None)) and has_state(Counter("c", True))
    assert not has_state(Counter("c", False))
    assert not has_state(Pure("p")) and has_state(Pure("p", True))
    assert not has_state(Gain("k", gain=1.0)) and has_state(Integrator("i"))
    assert has_state(Subsystem("s", first_order()))


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("declared, expected_steps", [(None, 3), (True, 3), (False, 0)])
def test_the_master_steps_exactly_the_blocks_with_state(method, declared, expected_steps):
    d = Diagram("counting")
    counter = d.add(Counter("c", declared))
    Simulation(d, step=0.1, method=method).run(0.3)
    assert counter.steps == expected_steps


class Accumulator(Block):
    """``total += u * h``, its state declared once (no get_state / set_state of its own)."""

    def __init__(self, name: str):
        super().__init__(name)
        self.add_input("u", 2)
        self.add_output("total", 2, depends_on=())
        self.total = np.zeros(2)
        self.count = 0
        self.declare_state("total", "count")

    def compute_outputs(self, t, u):
        return {"total": self.total.copy()}

    def advance(self, h, u):  # not do_step: has_state follows from the declaration alone
        self.total = self.total + u * h
        self.count += 1


def test_declared_state_is_snapshot_and_restored_by_the_default_get_and_set_state():
    block = Accumulator("a")
    assert has_state(block)
    block.advance(0.5, np.array([1.0, 2.0]))
    saved = block.get_state()
    assert saved["count"] == 1 and np.array_equal(saved["total"], [0.5, 1.0])
    block.advance(0.5, np.array([1.0, 2.0]))
    assert np.array_equal(saved["total"], [0.5, 1.0])  # a copy, not the live array
    block.set_state(saved)
    assert block.count == 1 and np.array_equal(block.total, [0.5, 1.0]) and block.total is not saved["total"]
    with pytest.raises(Exception, match="state has keys"):
        block.set_state({"total": [0.0, 0.0]})
    with pytest.raises(Exception, match=r"shape \(2,\)"):
        block.set_state({"total": [0.0], "count": 0})
    with pytest.raises(Exception, match="declared twice"):
        block.declare_state("count")
    with pytest.raises(Exception, match="not an attribute"):
        block.declare_state("missing")


def test_unit_delay_state_round_trips_through_its_declaration():
    from cosim.library import UnitDelay

    delay = UnitDelay("z", x0=[1.0, 2.0])
    delay.do_step(0.0, 0.1, {"u": np.array([3.0, 4.0])})
    state = delay.get_state()
    assert list(state) == ["x"] and np.array_equal(state["x"], [3.0, 4.0])
    delay.initialize(0.0)
    delay.set_state(state)
    assert np.array_equal(delay.compute_outputs(0.1, {})["y"], [3.0, 4.0])
