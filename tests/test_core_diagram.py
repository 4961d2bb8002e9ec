"""Diagram validation, the port graph, evaluation order, algebraic loops (true and false), subsystems."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import AlgebraicLoopError, Block, Diagram, DiagramError, Simulation, Subsystem
from cosim.core.graph import Evaluation, Loop, evaluation_order, port_graph
from cosim.library import Constant, Gain, Integrator, Sum


class Adder(Block):
    """Outputs that add up the inputs they are declared to depend on: ``deps`` maps output -> inputs."""

    def __init__(self, name: str, inputs: tuple[str, ...], deps: dict[str, tuple[str, ...]], size: int = 1):
        super().__init__(name)
        for u in inputs:
            self.add_input(u, size, default=0.0)
        for y, us in deps.items():
            self.add_output(y, size, depends_on=us)
        self.deps = deps
        self.size = size

    def compute_outputs(self, t, u):
        return {y: sum((u[i] for i in us), np.zeros(self.size)) for y, us in self.deps.items()}


def problems_of(diagram: Diagram) -> list[str]:
    with pytest.raises(DiagramError) as info:
        diagram.validate()
    return info.value.problems


# ----- validation ------------------------------------------------------------------------
def test_valid_diagram_passes_and_add_returns_the_block(first_order):
    d = first_order()
    d.validate()
    extra = Gain("extra")
    assert d.add(extra) is extra
    assert list(d.blocks)[:4] == ["ref", "err", "k", "plant"]
    assert d.connections[0] == ("ref.y", "err.u1")


@pytest.mark.parametrize(
    "source, destination, expected",
    [
        ("nope.y", "k.u", "source unknown block 'nope'"),
        ("ref.y", "nope.u", "destination unknown block 'nope'"),
        ("ref.z", "k.u", "block 'ref' has no port 'z'"),
        ("ref.y", "k.v", "block 'k' has no port 'v'"),
        ("k.u", "plant.u", "'k.u' is an input, not an output"),
        ("ref.y", "k.y", "'k.y' is an output, not an input"),
        ("refy", "k.u", "'refy' is not a port name of the form 'block.port'"),
    ],
)
def test_each_bad_connection_is_named(source, destination, expected):
    d = Diagram("bad")
    d.add(Constant("ref", 1.0))
    d.add(Gain("k", 1.0))
    d.add(Integrator("plant"))
    d.connect("ref.y", "plant.u")
    d.connect(source, destination)
    problems = problems_of(d)
    assert any(expected in p and f"{source} -> {destination}" in p for p in problems), problems


def test_size_mismatch_is_named():
    d = Diagram("sizes")
    d.add(Constant("ref", [1.0, 2.0]))
    d.add(Gain("k", 1.0))
    d.connect("ref.y", "k.u")
    assert problems_of(d) == ["connection ref.y -> k.u: size mismatch (ref.y has 2, k.u has 1)"]


def test_input_with_two_sources_is_named():
    d = Diagram("two")
    d.add(Constant("a", 1.0))
    d.add(Constant("b", 2.0))
    d.add(Gain("k", 1.0))
    d.connect("a.y", "k.u")
    d.connect("b.y", "k.u")
    assert problems_of(d) == ["input k.u has 2 sources: a.y, b.y"]


def test_unconnected_input_without_default_is_named_and_default_is_fine():
    d = Diagram("open")
    d.add(Gain("k", 1.0))
    d.add(Adder("a", ("u",), {"y": ("u",)}))  # u has a default
    assert problems_of(d) == ["input k.u is not connected and has no default"]


def test_duplicate_block_name_is_named():
    d = Diagram("dup")
    d.add(Constant("a", 1.0))
    d.add(Gain("a", 1.0))
    assert problems_of(d) == ["duplicate block name 'a'"]


def test_dependency_on_undeclared_input_is_named():
    d = Diagram("deps")
    d.add(Adder("a", ("u",), {"y": ("u", "w")}))
    assert any("block 'a': output 'y' depends on unknown input(s) ['w']" in p for p in problems_of(d))


def test_every_problem_is_listed_in_one_error():
    d = Diagram("many")
    d.add(Constant("a", [1.0, 2.0]))
    d.add(Constant("a", 0.0))
    d.add(Gain("k", 1.0))
    d.add(Gain("m", 1.0))
    d.connect("a.y", "k.u")  # size mismatch
    d.connect("ghost.y", "m.u")  # unknown block
    d.add(Integrator("plant"))  # unconnected input
    with pytest.raises(DiagramError) as info:
        d.validate()
    err = info.value
    assert err.diagram == "many"
    assert len(err.problems) == 4, err.problems
    text = str(err)
    for fragment in (
        "duplicate block name 'a'",
        "size mismatch",
        "unknown block 'ghost'",
        "input plant.u is not connected",
    ):
        assert fragment in text


def test_simulation_validates_the_diagram():
    d = Diagram("open")
    d.add(Gain("k", 1.0))
    with pytest.raises(DiagramError, match="k.u is not connected"):
        Simulation(d, step=0.1)


def test_add_rejects_a_non_block():
    with pytest.raises(DiagramError, match="takes a cosim.Block, got str"):
        Diagram("d").add("ref")


# ----- port graph and order ----------------------------------------------------------------
def test_port_graph_has_connection_and_declared_feedthrough_edges(first_order):
    g = port_graph(first_order())
    assert g.nodes["err.u1"] == {"block": "err", "port": "u1", "kind": "input"}
    assert g.edges["ref.y", "err.u1"]["kind"] == "connection"
    assert g.edges["err.u2", "err.y"]["kind"] == "feedthrough"
    assert not g.has_edge("plant.u", "plant.y")  # the integrator has no direct feedthrough


def test_evaluation_order_follows_dataflow_with_name_tie_breaks(first_order):
    order = evaluation_order(port_graph(first_order()), "first_order", allow_loops=False)
    # plant.y and ref.y need no input; 'plant' < 'ref' by name; then err (needs both), then k.
    assert order == [
        Evaluation("plant", ("y",)),
        Evaluation("ref", ("y",)),
        Evaluation("err", ("y",)),
        Evaluation("k", ("y",)),
    ]


def test_order_does_not_depend_on_insertion_or_connection_order(first_order):
    reference = evaluation_order(port_graph(first_order()), "x", False)
    d = Diagram("first_order")
    for block in reversed(list(first_order().blocks.values())):
        d.add(block)
    for src, dst in reversed(first_order().connections):
        d.connect(src, dst)
    assert evaluation_order(port_graph(d), "x", False) == reference


def test_chain_is_ordered_source_to_sink_regardless_of_names():
    d = Diagram("chain")
    d.add(Constant("z_source", 1.0))
    d.add(Gain("b_mid", 2.0))
    d.add(Gain("a_last", 3.0))
    d.connect("z_source.y", "b_mid.u")
    d.connect("b_mid.y", "a_last.u")
    order = evaluation_order(port_graph(d), "chain", False)
    assert [e.block for e in order] == ["z_source", "b_mid", "a_last"]


# ----- algebraic loops -------------------------------------------------------------------------
def two_block_loop() -> Diagram:
    d = Diagram("loop")
    d.add(Adder("a", ("u",), {"y": ("u",)}))
    d.add(Adder("b", ("u",), {"z": ("u",)}))
    d.connect("a.y", "b.u")
    d.connect("b.z", "a.u")
    return d


def test_true_loop_is_found_and_its_ports_named():
    with pytest.raises(AlgebraicLoopError) as info:
        Simulation(two_block_loop(), step=0.1)
    assert info.value.cycle == ["a.y", "b.u", "b.z", "a.u"]
    assert "a.y -> b.u -> b.z -> a.u -> a.y" in str(info.value)


def test_loop_through_a_longer_chain_is_named_from_its_first_output():
    d = Diagram("ring")
    for name in ("c", "a", "b"):
        d.add(Gain(name, 0.5))
    d.connect("a.y", "b.u")
    d.connect("b.y", "c.u")
    d.connect("c.y", "a.u")
    with pytest.raises(AlgebraicLoopError) as info:
        evaluation_order(port_graph(d), "ring", allow_loops=False)
    assert info.value.cycle == ["a.y", "b.u", "b.y", "c.u", "c.y", "a.u"]


def test_loop_becomes_one_loop_item_when_a_solver_is_allowed():
    order = evaluation_order(port_graph(two_block_loop()), "loop", allow_loops=True)
    assert order == [Loop((Evaluation("a", ("y",)), Evaluation("b", ("z",))), ("a.y", "b.u", "b.z", "a.u"))]


def test_stateful_and_feedthrough_paths_of_one_block_make_no_false_loop():
    # blk.x depends on nothing (state), blk.y on blk.u; blk.x -> g -> blk.u closes no algebraic loop.
    d = Diagram("false_loop")
    d.add(Adder("blk", ("u", "w"), {"x": ("w",), "y": ("u",)}))
    d.add(Gain("g", 3.0))
    d.connect("blk.x", "g.u")
    d.connect("g.y", "blk.u")
    order = evaluation_order(port_graph(d), "false_loop", allow_loops=False)
    assert order == [Evaluation("blk", ("x",)), Evaluation("g", ("y",)), Evaluation("blk", ("y",))]


def test_false_loop_block_is_evaluated_twice_and_gets_the_right_value():
    d = Diagram("false_loop")
    d.add(Adder("blk", ("u", "w"), {"x": ("w",), "y": ("u",)}))
    d.add(Gain("g", 3.0))
    d.add(Constant("w", 2.0))
    d.connect("w.y", "blk.w")
    d.connect("blk.x", "g.u")
    d.connect("g.y", "blk.u")
    res = Simulation(d, step=0.1).run(0.2)
    np.testing.assert_array_equal(res["blk.x"][:, 0], [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(res["blk.y"][:, 0], [6.0, 6.0, 6.0])


def test_integrator_in_the_feedback_path_breaks_the_loop(first_order):
    order = evaluation_order(port_graph(first_order()), "first_order", allow_loops=False)
    assert not any(isinstance(item, Loop) for item in order)


# ----- subsystems ------------------------------------------------------------------------------
def inner_loop() -> Diagram:
    d = Diagram("inner")
    d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=2.0))
    d.add(Integrator("plant", x0=0.0))
    d.add(Gain("ff", gain=0.5))
    d.connect("plant.y", "err.u2")
    d.connect("err.y", "k.u")
    d.connect("k.y", "plant.u")
    return d


def test_subsystem_ports_and_exact_direct_dependencies():
    sub = Subsystem(
        "ctrl", inner_loop(), inputs={"r": "err.u1", "v": "ff.u"}, outputs={"y": "plant.y", "e": "err.y", "f": "ff.y"}
    )
    assert list(sub.input_ports) == ["r", "v"]
    assert list(sub.output_ports) == ["y", "e", "f"]
    assert sub.direct_dependencies("y") == ()
    assert sub.direct_dependencies("e") == ("r",)
    assert sub.direct_dependencies("f") == ("v",)


def test_subsystem_in_an_outer_feedback_makes_no_false_loop():
    sub = Subsystem("ctrl", inner_loop(), inputs={"r": "err.u1", "v": "ff.u"}, outputs={"y": "plant.y", "f": "ff.y"})
    d = Diagram("outer")
    d.add(sub)
    d.add(Constant("ref", 1.0))
    d.connect("ref.y", "ctrl.r")
    d.connect("ctrl.y", "ctrl.v")  # stateful output back into the feedthrough input
    res = Simulation(d, step=0.01).run(0.5)
    np.testing.assert_allclose(res["ctrl.f"], 0.5 * res["ctrl.y"], rtol=0, atol=0)


def test_subsystem_reports_bad_exposed_ports_together():
    with pytest.raises(DiagramError) as info:
        Subsystem("ctrl", inner_loop(), inputs={"r": "err.nope", "v": "ghost.u"}, outputs={"y": "plant.u"})
    text = str(info.value)
    assert "input 'r': block 'err' has no port 'nope'" in text
    assert "input 'v': unknown block 'ghost'" in text
    assert "output 'y': 'plant.u' is an input, not an output" in text


def test_subsystem_inner_diagram_is_validated_with_its_exposed_inputs_as_connected():
    with pytest.raises(DiagramError, match="input err.u1 is not connected"):
        Subsystem("ctrl", inner_loop(), inputs={"v": "ff.u"}, outputs={"y": "plant.y"})
    d = inner_loop()
    d.add(Constant("c", 1.0))
    d.connect("c.y", "err.u1")
    with pytest.raises(DiagramError, match=r"input err.u1 has 2 sources: \(outside the diagram\), c.y"):
        Subsystem("ctrl", d, inputs={"r": "err.u1", "v": "ff.u"}, outputs={"y": "plant.y"})


def test_two_exposed_inputs_feeding_one_inner_input_are_refused():
    with pytest.raises(DiagramError, match="has 2 sources"):
        Subsystem("ctrl", inner_loop(), inputs={"a": "err.u1", "b": "err.u1"}, outputs={"y": "plant.y"})
