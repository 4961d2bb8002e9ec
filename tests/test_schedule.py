"""The schedule's rate table and the choice of algorithm by method name."""

from __future__ import annotations

import pytest

from cosim import CosimError, Diagram, DiagramError
from cosim.algorithms import GaussSeidel, Jacobi, create_master
from cosim.library import Constant, Gain, UnitDelay
from cosim.schedule import DueTable, steps_per_sample


def test_due_table_lists_the_entries_whose_steps_per_sample_divide_k_in_their_order():
    table = DueTable([("a", 1), ("b", 2), ("c", 3)])
    assert [table.due(k) for k in range(7)] == [
        ["a", "b", "c"],
        ["a"],
        ["a", "b"],
        ["a", "c"],
        ["a", "b"],
        ["a"],
        ["a", "b", "c"],
    ]
    assert table.due(6 * 1000 + 4) == ["a", "b"]  # the cached pattern repeats with the period 6
    assert DueTable([]).due(5) == []


def diagram(period: float | None = 0.3) -> Diagram:
    d = Diagram("rates")
    d.add(Constant("c", value=1.0))
    d.add(UnitDelay("z", period=period) if period else Gain("z", gain=1.0))
    d.connect("c.y", "z.u")
    return d


def test_steps_per_sample_and_periods_off_the_grid():
    assert steps_per_sample(diagram(), 0.1) == {"c": 1, "z": 3}
    with pytest.raises(DiagramError, match="block 'z' period"):
        steps_per_sample(diagram(0.25), 0.1)
    with pytest.raises(DiagramError, match="needs a step"):
        steps_per_sample(diagram(), None)


@pytest.mark.parametrize("method, algorithm", [("jacobi", Jacobi), ("gauss-seidel", GaussSeidel)])
def test_create_master_picks_one_class_per_method(method, algorithm):
    master = create_master(diagram(None), 0.1, method)
    assert type(master) is algorithm and master.method == method


def test_an_unknown_method_names_the_known_ones():
    with pytest.raises(CosimError, match="unknown method 'rk4'; choose one of jacobi, gauss-seidel"):
        create_master(diagram(None), 0.1, "rk4")
