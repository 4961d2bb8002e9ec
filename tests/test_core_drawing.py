"""The diagram drawing's layout (cosim.core.drawing.diagram_layout): columns, boxes, ports and arrows."""

import itertools

from cosim.core.drawing import diagram_layout, draw_diagram


def overlap(a, b) -> bool:
    (xa, ta, wa, ha), (xb, tb, wb, hb) = a, b
    return xa < xb + wb and xb < xa + wa and ta - ha < tb and tb - hb < ta


def test_first_order_reads_left_to_right_with_the_feedback_drawn_back(first_order, tmp_path):
    """Catches: blocks not placed by column (or stacked on one another), ports off their box's
    edge (inputs left, outputs right), an arrow missing or between the wrong ports, the feedback
    not marked backward; and that draw_diagram writes the picture of that layout."""
    d = first_order()
    layout = diagram_layout(d)
    assert layout.column == {"ref": 0, "err": 1, "k": 2, "plant": 3}
    lefts = [layout.box[n][0] for n in ("ref", "err", "k", "plant")]
    assert lefts == sorted(lefts) and len(set(lefts)) == 4
    for a, b in itertools.combinations(layout.box.values(), 2):
        assert not overlap(a, b)
    for name, block in d.blocks.items():
        x, top, w, h = layout.box[name]
        for port in block.input_ports:
            px, py = layout.port_xy[f"{name}.{port}"]
            assert px == x and top - h < py < top
        for port in block.output_ports:
            px, py = layout.port_xy[f"{name}.{port}"]
            assert px == x + w and top - h < py < top
    assert sorted(layout.arrows) == [
        ("err.y", "k.u", False),
        ("k.y", "plant.u", False),
        ("plant.y", "err.u2", True),
        ("ref.y", "err.u1", False),
    ]
    assert draw_diagram(d, tmp_path / "d.png").stat().st_size > 5000


def test_blocks_of_one_column_are_stacked_without_overlap(first_order):
    """Two sources in column 0: stacked one below the other, in insertion order."""
    from cosim.library import Constant, Sum

    d = first_order()
    d.add(Constant("bias", value=0.5))
    d.add(Sum("mix", signs="++"))
    d.connect("bias.y", "mix.u1")
    d.connect("ref.y", "mix.u2")
    layout = diagram_layout(d)
    assert layout.column["bias"] == layout.column["ref"] == 0
    assert layout.box["bias"][1] < layout.box["ref"][1] - layout.box["ref"][3]
    for a, b in itertools.combinations(layout.box.values(), 2):
        assert not overlap(a, b)
