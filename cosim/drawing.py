"""Draw a diagram from its code: blocks as boxes with their ports, connections as arrows.

Blocks are placed in columns by their distance from the sources along connections (feedback
connections are drawn back to the left), so the picture reads left to right like a block diagram.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx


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


def draw_diagram(diagram, out: str | Path) -> Path:
    """Write a picture of ``diagram`` to ``out`` (PNG, SVG or PDF by suffix); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    column = block_columns(diagram)
    rows: dict[int, int] = {}
    position: dict[str, tuple[float, float]] = {}
    for name in diagram.blocks:  # insertion order fixes the row within a column
        c = column[name]
        position[name] = (3.2 * c, -2.0 * rows.get(c, 0))
        rows[c] = rows.get(c, 0) + 1
    fig_w = 3.0 + 3.0 * (max(column.values(), default=0) + 1)
    fig_h = 1.5 + 1.8 * max(rows.values(), default=1)
    fig, ax = plt.subplots(figsize=(fig_w, fig_h))
    port_xy: dict[str, tuple[float, float]] = {}
    for name, block in diagram.blocks.items():
        x, y = position[name]
        ins, outs = list(block.input_ports.values()), list(block.output_ports.values())
        height = 0.5 + 0.35 * max(len(ins), len(outs), 1)
        ax.add_patch(FancyBboxPatch((x - 1.0, y - height / 2), 2.0, height, boxstyle="round,pad=0.05",
                                    fc="#e8f0fb", ec="#2c5d9e"))
        ax.text(x, y + height / 2 - 0.18, name, ha="center", va="center", fontsize=9, weight="bold")
        ax.text(x, y + height / 2 - 0.42, type(block).__name__, ha="center", va="center", fontsize=7, color="#555")
        for side, ports, px in (("in", ins, x - 1.0), ("out", outs, x + 1.0)):
            for k, port in enumerate(ports):
                py = y - height / 2 + 0.3 + 0.35 * (len(ports) - 1 - k)
                port_xy[f"{name}.{port.name}"] = (px, py)
                label = port.name if port.size == 1 else f"{port.name}[{port.size}]"
                ax.text(px + (0.07 if side == "in" else -0.07), py, label, fontsize=7,
                        ha="left" if side == "in" else "right", va="center")
    for src, dst in diagram.connections:
        (x0, y0), (x1, y1) = port_xy[src], port_xy[dst]
        style = "arc3,rad=0.0" if x1 > x0 else "arc3,rad=-0.35"
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="->", color="#333", lw=1.0, connectionstyle=style))
    xs = [p[0] for p in position.values()] or [0.0]
    ys = [p[1] for p in position.values()] or [0.0]
    ax.set_xlim(min(xs) - 1.6, max(xs) + 1.6)
    ax.set_ylim(min(ys) - 1.5, max(ys) + 1.5)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"diagram '{diagram.name}'")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out
