"""The port graph of a diagram and the order of output evaluations it fixes.

The graph (a networkx DiGraph) has one node per port, ``"block.port"``, with the attributes
``block``, ``port`` and ``kind`` ("input" or "output"), and two kinds of edges (attribute ``kind``):

* ``"connection"``: source output -> destination input;
* ``"feedthrough"``: input -> output of the same block, for each direct dependency the block declares.

An output is computable once every input it depends on directly has its value, so a topological
order of this graph is an order in which outputs can be computed. Ties are broken by port name, so
the order depends only on the names, never on the order in which blocks were added or connected.
A cycle in the graph is an algebraic loop; a block whose output ``y`` has state only (declares no
dependency on ``u``) contributes no edge ``u -> y`` and so creates no false loop.

Blocks compute all their outputs in one call, ``compute_outputs``. When a block has outputs that
become computable at different points of the order (a stateful output that feeds a loop back into
its own feedthrough path), the block is evaluated more than once per communication point; each
``Evaluation`` says which outputs it takes from that call.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx

from cosim.core.diagram import split_element
from cosim.errors import AlgebraicLoopError


@dataclass(frozen=True)
class Evaluation:
    """Call ``compute_outputs`` of ``block`` and take the outputs ``outputs`` from it."""

    block: str
    outputs: tuple[str, ...]


@dataclass(frozen=True)
class Loop:
    """An algebraic loop: ``evaluations`` repeated until their outputs converge. ``cycle`` is one
    cycle of ports through the loop, for messages."""

    evaluations: tuple[Evaluation, ...]
    cycle: tuple[str, ...]


def port_graph(diagram) -> nx.DiGraph:
    """The port graph of a validated ``diagram``, nodes and edges inserted in name order."""
    nodes, edges = [], []
    for block_name, block in diagram.blocks.items():
        for port in block.input_ports:
            nodes.append((f"{block_name}.{port}", {"block": block_name, "port": port, "kind": "input"}))
        for port in block.output_ports:
            nodes.append((f"{block_name}.{port}", {"block": block_name, "port": port, "kind": "output"}))
            for dep in block.direct_dependencies(port):
                edges.append((f"{block_name}.{dep}", f"{block_name}.{port}", "feedthrough"))
    # an element connection is an edge between the whole ports (conservative for loop detection)
    edges.extend((split_element(src)[0], split_element(dst)[0], "connection") for src, dst in diagram.connections)
    graph = nx.DiGraph()
    graph.add_nodes_from(sorted(nodes, key=lambda n: n[0]))
    graph.add_edges_from((a, b, {"kind": k}) for a, b, k in sorted(edges))
    return graph


def loop_cycle(graph: nx.DiGraph, component: set[str]) -> list[str]:
    """One cycle through the strongly connected ``component``, starting at its first output by name."""
    outputs = sorted(n for n in component if graph.nodes[n]["kind"] == "output")
    edges = nx.find_cycle(graph.subgraph(component), source=outputs[0])
    cycle = [a for a, _ in edges]
    first = min(range(len(cycle)), key=lambda i: (graph.nodes[cycle[i]]["kind"] != "output", cycle[i]))
    return cycle[first:] + cycle[:first]


def undeclared_loops(diagram, graph: nx.DiGraph) -> list[tuple[list[str], list[str]]]:
    """The loops that would close if the blocks' ``undeclared_outputs`` depended on all their
    inputs (loops ``graph`` does not have): per loop, a cycle through such an output (starting at
    it) and the undeclared outputs on that cycle."""
    assumed = sorted(
        (f"{name}.{i}", f"{name}.{o}")
        for name, block in diagram.blocks.items()
        for o in block.undeclared_outputs
        for i in block.input_ports
    )
    if not assumed:
        return []
    widened = graph.copy()
    widened.add_edges_from(assumed, kind="assumed")
    known = {frozenset(c) for c in nx.strongly_connected_components(graph) if len(c) > 1}
    undeclared = {o for _, o in assumed}
    loops = []
    for component in sorted(
        (c for c in nx.strongly_connected_components(widened) if len(c) > 1 and frozenset(c) not in known), key=min
    ):
        source, output = next((i, o) for i, o in assumed if i in component and o in component)
        cycle = nx.shortest_path(widened.subgraph(component), output, source)
        loops.append((cycle, [n for n in cycle if n in undeclared]))
    return loops


def evaluation_order(graph: nx.DiGraph, diagram_name: str, allow_loops: bool) -> list[Evaluation | Loop]:
    """The evaluations, in order, that compute every output of the diagram at one time point.

    Raises ``AlgebraicLoopError`` naming the ports of a cycle when there is an algebraic loop and
    ``allow_loops`` is false; otherwise each loop becomes one ``Loop`` item.
    """
    components = list(nx.strongly_connected_components(graph))
    loops = sorted((c for c in components if len(c) > 1), key=min)
    if loops and not allow_loops:
        raise AlgebraicLoopError(diagram_name, loop_cycle(graph, loops[0]))
    condensed = nx.condensation(graph, scc=components)
    first_name = {c: min(condensed.nodes[c]["members"]) for c in condensed.nodes}

    items: list[list | Loop] = []  # plain evaluations as [block, [outputs]] while building
    last_evaluation: dict[str, int] = {}
    ready: dict[str, int] = {}  # output port -> index of the item that computes it

    def ready_index(output: str) -> int:
        sources = [s for dep in graph.predecessors(output) for s in graph.predecessors(dep)]
        return max((ready[s] for s in sources), default=-1)

    for c in nx.lexicographical_topological_sort(condensed, key=first_name.__getitem__):
        component = condensed.nodes[c]["members"]
        outputs = sorted(n for n in component if graph.nodes[n]["kind"] == "output")
        if len(component) > 1:
            by_block: dict[str, list[str]] = {}
            for name in outputs:
                by_block.setdefault(graph.nodes[name]["block"], []).append(graph.nodes[name]["port"])
            index = len(items)
            items.append(
                Loop(
                    tuple(Evaluation(b, tuple(p)) for b, p in sorted(by_block.items())),
                    tuple(loop_cycle(graph, component)),
                )
            )
            ready.update((name, index) for name in outputs)
            continue
        for name in outputs:
            block, port = graph.nodes[name]["block"], graph.nodes[name]["port"]
            index = last_evaluation.get(block)
            if index is None or index <= ready_index(name):
                index = last_evaluation[block] = len(items)
                items.append([block, []])
            items[index][1].append(port)
            ready[name] = index
    return [item if isinstance(item, Loop) else Evaluation(item[0], tuple(item[1])) for item in items]
