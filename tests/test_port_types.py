"""Typed ports: integer and boolean signals pass exactly, connections only widen, results keep types,
and a block's terminate request ends a run after the step."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import Block, Diagram, DiagramError, Simulation, Subsystem
from cosim.core.block import as_signal
from cosim.errors import BlockError, SimulationError
from cosim.library import Gain, Integrator
from cosim.master.result import Result
from fmus.example_blocks import BIG, Counter


class Sink(Block):
    """Records what its typed inputs receive."""

    def __init__(self, name: str, kind: str):
        super().__init__(name)
        self.add_input("u", type=kind, default=0)
        self.add_output("y", type=kind, depends_on=("u",))
        self.seen: list[np.ndarray] = []

    def compute_outputs(self, t, u):
        self.seen.append(u["u"].copy())
        return {"y": u["u"].copy()}


def counter_diagram(kind: str) -> Diagram:
    d = Diagram("typed")
    d.add(Counter("count"))
    d.add(Sink("sink", kind))
    d.connect("count.n", "sink.u")
    return d


def test_integer_signals_are_recorded_exactly(tmp_path):
    res = Simulation(counter_diagram("integer"), step=0.1).run(0.5)
    n = res["count.n"][:, 0]
    assert n.dtype == np.int64 and res["count.odd"].dtype == bool
    assert n.tolist() == [BIG + k for k in range(6)]
    assert res["count.odd"][:, 0].tolist() == [k % 2 == 0 for k in range(6)]  # BIG is odd
    assert res["sink.y"][:, 0].tolist() == n.tolist()
    npz = Result.load(res.save(tmp_path / "r.npz"))
    assert npz["count.n"].dtype == np.int64 and npz["count.n"][:, 0].tolist() == n.tolist()
    assert npz["count.odd"].dtype == bool
    csv = Result.load(res.save(tmp_path / "r.csv"))
    assert csv["count.n"].dtype == np.int64 and csv["count.n"][:, 0].tolist() == n.tolist()
    assert csv["count.odd"][:, 0].tolist() == [int(k % 2 == 0) for k in range(6)]
    assert csv["sink.y"].dtype == np.int64 and csv.t.dtype == float


def test_integer_into_real_is_converted_by_the_connection():
    d = counter_diagram("real")
    sim = Simulation(d, step=0.1)
    res = sim.run(0.2)
    seen = d.blocks["sink"].seen
    assert all(v.dtype == np.float64 for v in seen) and seen[-1][0] == float(BIG + 2)
    assert res["sink.y"].dtype == np.float64


def test_boolean_into_integer_is_converted():
    d = Diagram("b2i")
    d.add(Counter("count", start=0))
    d.add(Sink("sink", "integer"))
    d.connect("count.odd", "sink.u")
    res = Simulation(d, step=1.0).run(3.0)
    assert res["sink.y"][:, 0].tolist() == [0, 1, 0, 1] and res["sink.y"].dtype == np.int64


@pytest.mark.parametrize("narrowing", ["integer_into_boolean", "real_into_integer"])
def test_narrowing_connections_are_diagram_errors(narrowing):
    d = Diagram("narrow")
    d.add(Counter("count"))
    d.add(Integrator("plant"))  # a real output
    d.add(Sink("flag", "boolean"))
    d.add(Sink("whole", "integer"))
    if narrowing == "integer_into_boolean":
        d.connect("count.n", "flag.u")
        expected = r"count\.n -> flag\.u: type mismatch \(count\.n is integer, flag\.u is boolean"
    else:
        d.connect("plant.y", "whole.u")
        expected = r"plant\.y -> whole\.u: type mismatch \(plant\.y is real, whole\.u is integer"
    d.connect("count.n", "plant.u")
    with pytest.raises(DiagramError, match=expected):
        d.validate()


def test_port_declarations_check_type_shape_and_defaults():
    block = Block("b")
    port = block.add_input("K", (2, 3), type="integer", default=[1, 2, 3, 4, 5, 6])
    assert (port.size, port.shape, port.dtype) == (6, (2, 3), np.int64)
    assert port.default.tolist() == [1, 2, 3, 4, 5, 6] and port.default.dtype == np.int64
    with pytest.raises(BlockError, match="type 'text' is not one of real, integer, boolean"):
        block.add_input("s", type="text")
    with pytest.raises(BlockError, match="size must be a positive integer"):
        block.add_input("z", (2, 0))
    with pytest.raises(BlockError, match="is not integer exactly"):
        as_signal(2.5, 1, "b.n default", "integer")
    with pytest.raises(BlockError, match="is not boolean exactly"):
        as_signal(2, 1, "b.flag default", "boolean")
    assert as_signal(2.0, 2, "b.n", "integer").tolist() == [2, 2]


def test_an_output_of_the_wrong_type_is_named():
    class Liar(Counter):
        def compute_outputs(self, t, u):
            return {"n": np.array([1.0]), "odd": np.array([True])}

    d = Diagram("liar")
    d.add(Liar("count"))
    with pytest.raises(SimulationError, match="output 'n' must be a int64 array of shape \\(1,\\), got float64"):
        Simulation(d, step=0.1)


def test_a_stop_request_ends_the_run_after_the_step():
    d = counter_diagram("integer")
    d.blocks["count"].stop_at = 3
    d.add(Integrator("plant", x0=0.0))
    d.add(Gain("one", gain=0.0))
    d.connect("plant.y", "one.u")
    d.connect("one.y", "plant.u")
    sim = Simulation(d, step=0.1, record_interval=0.2)
    res = sim.run(1.0)
    assert res.t[-1] == pytest.approx(0.3) and res["count.n"][-1, 0] == BIG + 3
    assert res.meta["stopped"]["block"] == "count" and res.meta["stopped"]["time"] == pytest.approx(0.3)
    assert "counted to" in res.meta["stopped"]["reason"]
    assert len(sim.run(2.0)) == len(res)  # a stopped run stays stopped


def test_a_stop_request_inside_a_subsystem_names_both_blocks():
    inner = Diagram("inner")
    inner.add(Counter("count", stop_at=2))
    d = Diagram("outer")
    d.add(Subsystem("sub", inner, outputs={"n": "count.n"}))
    res = Simulation(d, step=0.5).run(5.0)
    assert res.meta["stopped"]["block"] == "sub.count" and res.t[-1] == 1.0
    assert res["sub.n"].dtype == np.int64


class Echo(Block):
    """y = u, with the default u = [-1, -2, -3]."""

    def __init__(self, name: str):
        super().__init__(name)
        self.add_input("u", 3, default=[-1.0, -2.0, -3.0])
        self.add_output("y", 3, depends_on=("u",))

    def compute_outputs(self, t, u):
        return {"y": u["u"].copy()}


def element_diagram() -> Diagram:
    from cosim.library import Constant

    d = Diagram("elements")
    d.add(Constant("src", value=[1.0, 2.0, 3.0]))
    d.add(Constant("one", value=7.0))
    d.add(Echo("echo"))
    return d


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_element_connections_carry_single_values(method):
    from cosim.library import Gain

    d = element_diagram()
    d.add(Gain("g", gain=np.eye(3)))
    d.connect("src.y[2]", "g.u[0]")
    d.connect("src.y[0]", "g.u[1]")
    d.connect("one.y", "g.u[2]")
    d.connect("g.y[1]", "echo.u[2]")  # the other elements of echo.u: its default
    sim = Simulation(d, step=0.1, method=method)
    res = sim.run(0.2)
    assert res["g.y"][-1].tolist() == [3.0, 1.0, 7.0]
    assert res["echo.y"][-1].tolist() == [-1.0, -2.0, 1.0]
    checkpoint = sim.save_checkpoint()
    sim.restore_checkpoint(checkpoint)
    assert sim.run(0.3)["echo.y"][-1].tolist() == [-1.0, -2.0, 1.0]


def test_element_connection_problems_are_all_named():
    from cosim.library import Gain

    d = element_diagram()
    d.add(Gain("g", gain=np.eye(2)))
    d.connect("src.y[3]", "echo.u[0]")  # out of range
    d.connect("src.y", "echo.u[1]")  # size 3 into one element
    d.connect("one.y", "echo.u")  # whole and element
    d.connect("one.y", "g.u[0]")  # g.u[1] unconnected, no default
    with pytest.raises(DiagramError) as info:
        d.validate()
    text = str(info.value)
    assert "'src.y[3]': element 3 is out of range (port 'src.y' has 3 element(s), numbered from 0)" in text
    assert "src.y -> echo.u[1]: size mismatch (src.y has 3, echo.u[1] has 1)" in text
    assert "input echo.u is connected both as a whole and element by element" in text
    assert "input g.u has no default and its elements [1] are not connected" in text
