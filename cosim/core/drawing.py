"""Draw a diagram from its code: blocks as boxes with their ports, connections as arrows.

Blocks are placed in columns by their distance from the sources along connections (feedback
connections are drawn back to the left), so the picture reads left to right like a block diagram.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np

from cosim.core.diagram import split_element


def block_columns(diagram) -> dict[str, int]:
    """Column of each block: the longest path to it from a source, after dropping feedback edges."""
    graph = nx.DiGraph()
    graph.add_nodes_from(diagram.blocks)
    for src, dst in diagram.connections:
        graph.add_edge(src.split(".", 1)[0], dst.split(".", 1)[0])
    acyclic = nx.DiGraph()
    acyclic.add_nodes_from(graph.nodes)
    roots = [n for n in graph.nodes if graph.in_degree(n) == 0] or list(graph.nodes)[:1]
    for root in roots:
        for a, b, kind in nx.dfs_labeled_edges(graph, source=root):
            if kind == "forward" and a != b:
                acyclic.add_edge(a, b)
    for a, b in graph.edges:  # edges not reached from a root, kept while they add no cycle
        if a != b and not acyclic.has_edge(a, b) and not nx.has_path(acyclic, b, a):
            acyclic.add_edge(a, b)
    column: dict[str, int] = {}
    for node in nx.topological_sort(acyclic):
        preds = list(acyclic.predecessors(node))
        column[node] = 1 + max(column[p] for p in preds) if preds else 0
    return column


PORT_PITCH = 0.32  # vertical distance of two ports [drawing units]
CHAR_WIDTH = 0.085  # width of one character of a 7-point port label [drawing units]


def _port_label(port) -> str:
    return port.name if port.size == 1 else f"{port.name}[{port.size}]"


def _box_size(block) -> tuple[float, float]:
    """(width, height) of a block's box: room for its name and its longest input and output labels."""
    longest_in = max((len(_port_label(p)) for p in block.input_ports.values()), default=0)
    longest_out = max((len(_port_label(p)) for p in block.output_ports.values()), default=0)
    width = max(2.0, CHAR_WIDTH * (longest_in + longest_out) + 0.6, 0.12 * len(block.name) + 0.6)
    rows = max(len(block.input_ports), len(block.output_ports), 1)
    return width, 1.0 + PORT_PITCH * rows


@dataclass
class DiagramLayout:
    """Where ``draw_diagram`` puts everything, in drawing units (y grows upwards, tops at or below 0).

    ``column``: block -> column; ``box``: block -> (x of the left edge, y of the top, width, height);
    ``port_xy``: "block.port" -> the point on the box edge where its arrow starts (output, right edge)
    or ends (input, left edge); ``arrows``: one (source port, destination port, backward) per
    connection, backward when it is drawn right to left (feedback); ``right`` and ``bottom``: the extent.
    """

    column: dict[str, int]
    box: dict[str, tuple[float, float, float, float]]
    port_xy: dict[str, tuple[float, float]]
    arrows: list[tuple[str, str, bool]]
    right: float
    bottom: float


def diagram_layout(diagram) -> DiagramLayout:
    """The positions of the boxes, ports and arrows of ``diagram`` (see ``DiagramLayout``)."""
    column = block_columns(diagram)
    size = {name: _box_size(block) for name, block in diagram.blocks.items()}
    n_columns = max(column.values(), default=0) + 1
    widths = [max([size[n][0] for n in diagram.blocks if column[n] == c], default=2.0) for c in range(n_columns)]
    lefts = np.concatenate([[0.0], np.cumsum([w + 1.8 for w in widths])])
    tops = [0.0] * n_columns
    box: dict[str, tuple[float, float, float, float]] = {}
    for name in diagram.blocks:  # insertion order fixes the order within a column
        c, (w, h) = column[name], size[name]
        box[name] = (float(lefts[c] + (widths[c] - w) / 2), tops[c], w, h)
        tops[c] -= h + 0.9
    port_xy: dict[str, tuple[float, float]] = {}
    for name, block in diagram.blocks.items():
        x, top, w, _ = box[name]
        for ports, px in ((block.input_ports, x), (block.output_ports, x + w)):
            for k, port in enumerate(ports.values()):
                port_xy[f"{name}.{port.name}"] = (px, top - 0.9 - PORT_PITCH * k)
    arrows = []
    for src, dst in diagram.connections:
        src_port, dst_port = split_element(src)[0], split_element(dst)[0]
        arrows.append((src_port, dst_port, not port_xy[dst_port][0] > port_xy[src_port][0]))
    return DiagramLayout(column, box, port_xy, arrows, float(lefts[-1]), min(tops))


def draw_diagram(diagram, out: str | Path) -> Path:
    """Write a picture of ``diagram`` to ``out`` (PNG, SVG or PDF by suffix); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    layout = diagram_layout(diagram)
    fig, ax = plt.subplots(figsize=(1.1 * layout.right + 1.0, 0.9 * max(-layout.bottom, 2.0) + 1.2))
    for name, block in diagram.blocks.items():
        x, top, w, h = layout.box[name]
        ax.add_patch(FancyBboxPatch((x, top - h), w, h, boxstyle="round,pad=0.05", fc="#e8f0fb", ec="#2c5d9e"))
        ax.text(x + w / 2, top - 0.22, name, ha="center", va="center", fontsize=9, weight="bold")
        ax.text(x + w / 2, top - 0.5, type(block).__name__, ha="center", va="center", fontsize=7, color="#555")
        for side, ports in (("in", block.input_ports), ("out", block.output_ports)):
            for port in ports.values():
                px, py = layout.port_xy[f"{name}.{port.name}"]
                ax.text(
                    px + (0.07 if side == "in" else -0.07),
                    py,
                    _port_label(port),
                    fontsize=7,
                    ha="left" if side == "in" else "right",
                    va="center",
                )
    for src, dst, backward in layout.arrows:
        style = "arc3,rad=-0.35" if backward else "arc3,rad=0.0"
        ax.annotate(
            "",
            xy=layout.port_xy[dst],
            xytext=layout.port_xy[src],
            arrowprops=dict(arrowstyle="->", color="#333", lw=1.0, connectionstyle=style),
        )
    ax.set_xlim(-0.5, layout.right - 1.3)
    ax.set_ylim(layout.bottom + 0.4, 0.5)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"diagram '{diagram.name}'")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out
