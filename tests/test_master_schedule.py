"""The schedule's rate table and the choice of algorithm by method name."""

from __future__ import annotations

import pytest

from cosim import CosimError, Diagram, DiagramError
from cosim.master.algorithms import GaussSeidel, Jacobi, create_master
from cosim.library import Constant, Gain, UnitDelay
import numpy as np

from cosim.master.finite import CHUNK, FiniteCheck
from cosim.master.schedule import DueTable, plain_router, steps_per_sample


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


def test_due_table_combines_each_phase_once():
    made = []
    table = DueTable([("a", 1), ("b", 2)], combine=lambda due: made.append(due) or "+".join(due))
    assert [table.due(k) for k in range(5)] == ["a+b", "a", "a+b", "a", "a+b"]
    assert made == [["a", "b"], ["a"]]
    assert DueTable([("a", 1)], combine=tuple).due(7) == ("a",)


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("names", [["v"], ["v", "s"], ["s", "v", "w"]])
def test_finite_check_finds_a_nan_or_inf_in_any_output_and_reads_the_latest_values(names):
    values = {"v": np.array([1.0, -2.0, 3.0]), "s": np.array([0.5]), "w": np.zeros(2)}
    check = FiniteCheck(names, values)
    assert check()
    for bad in (np.nan, np.inf, -np.inf):
        for name in names:
            replaced = values[name].copy()
            replaced[-1] = bad
            values[name], kept = replaced, values[name]  # the master replaces arrays, never writes into them
            assert not check(), (name, bad)
            values[name] = kept
    values[names[0]] = np.full(values[names[0]].size, 1e200)  # finite, but its square overflows
    assert check()
    assert FiniteCheck([], values)()


def test_finite_check_covers_more_outputs_than_one_compiled_call_takes():
    values = {f"y{i}": np.full(i % 4 + 1, float(i)) for i in range(2 * CHUNK + 3)}
    check = FiniteCheck(list(values), values)
    assert check()
    for name in ("y0", f"y{CHUNK}", f"y{2 * CHUNK + 2}"):  # first, second and last chunk
        kept, values[name] = values[name], np.append(values[name][:-1], np.nan)
        assert not check(), name
        values[name] = kept


def test_finite_check_takes_arrays_the_compiled_call_does_not_fit():
    strided = np.arange(6.0)[::2]  # not contiguous
    values = {"a": np.ones(2), "s": strided, "f": np.ones(3, dtype=np.float32)}
    check = FiniteCheck(["a", "s", "f"], values)
    assert check()
    values["s"] = np.array([0.0, np.inf, 1.0, 2.0])[::2]
    assert check()  # the Inf is not in the view
    values["f"] = np.array([1.0, np.nan], dtype=np.float32)
    assert not check()


def test_plain_router_sends_each_output_to_every_target_of_it():
    values, a, b = {}, {}, {}
    route = plain_router([("y", values, "blk.y"), ("y", a, "u"), ("z'", b, 'w"'), ("y", b, "v")])
    y, z = np.ones(2), np.zeros(1)
    route({"y": y, "z'": z, "unrouted": np.ones(3)})
    assert values == {"blk.y": y} and a == {"u": y} and b == {'w"': z, "v": y}
    assert values["blk.y"] is y and b['w"'] is z  # the arrays themselves, not copies
    plain_router([])({"y": y})  # nothing to route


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
