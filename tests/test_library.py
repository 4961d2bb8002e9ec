"""Library blocks, one at a time (no diagram)."""

import numpy as np
import pytest

from cosim import BlockError
from cosim.library import Constant, Demux, Gain, Integrator, Mux, Saturation, Step, Sum, TimeSeries, UnitDelay


def out(block, t=0.0, **u):
    block.initialize(0.0)
    return block.compute_outputs(t, {k: np.atleast_1d(np.asarray(v, float)) for k, v in u.items()})


def test_constant_sizes_and_no_feedthrough():
    c = Constant("c", value=[1.0, 2.0, 3.0])
    assert c.output_ports["y"].size == 3 and c.direct_dependencies("y") == ()
    assert np.array_equal(out(c)["y"], [1, 2, 3])
    c.set_parameter("value", [4.0, 5.0, 6.0])
    assert np.array_equal(out(c)["y"], [4, 5, 6])


def test_gain_scalar_vector_matrix():
    assert np.array_equal(out(Gain("g", 2.0), u=3.0)["y"], [6.0])
    assert np.array_equal(out(Gain("g", [1.0, -1.0]), u=[2.0, 2.0])["y"], [2.0, -2.0])
    K = np.array([[1.0, 2.0], [0.0, 1.0], [1.0, 1.0]])
    g = Gain("g", K)
    assert g.input_ports["u"].size == 2 and g.output_ports["y"].size == 3
    assert np.array_equal(out(g, u=[1.0, 1.0])["y"], [3.0, 1.0, 2.0])
    with pytest.raises(BlockError, match="'g'"):
        Gain("g", [1.0, 2.0], size=3)


def test_sum_signs():
    s = Sum("s", signs="+-+", size=2)
    assert s.direct_dependencies("y") == ("u1", "u2", "u3")
    assert np.array_equal(out(s, u1=[1, 1], u2=[3, 0], u3=[0.5, 2])["y"], [-1.5, 3.0])
    with pytest.raises(BlockError, match="signs"):
        Sum("s", signs="+*")


def test_saturation_step_and_timeseries():
    assert np.array_equal(out(Saturation("s", -1, 2, size=3), u=[-5, 0.5, 5])["y"], [-1, 0.5, 2])
    st = Step("st", t_step=1.0, before=0.0, after=2.0)
    assert out(st, t=0.999)["y"][0] == 0.0 and out(st, t=1.0)["y"][0] == 2.0
    assert out(st, t=1.0 - 1e-13)["y"][0] == 2.0  # the grid's rounding counts as reached
    ts = TimeSeries("ts", [0.0, 1.0, 3.0], [[0.0, 1.0], [10.0, 1.0], [30.0, 3.0]])
    assert np.allclose(out(ts, t=2.0)["y"], [20.0, 2.0])
    assert np.allclose(out(ts, t=9.0)["y"], [30.0, 3.0])
    hold = TimeSeries("h", [0.0, 1.0, 3.0], [0.0, 10.0, 30.0], interpolation="hold")
    assert out(hold, t=2.9)["y"][0] == 10.0 and out(hold, t=3.0)["y"][0] == 30.0
    with pytest.raises(BlockError, match="increasing"):
        TimeSeries("bad", [0.0, 0.0], [1.0, 2.0])


def test_mux_demux_round_trip():
    m = Mux("m", sizes=(1, 2))
    y = out(m, u1=[1.0], u2=[2.0, 3.0])["y"]
    parts = out(Demux("d", sizes=(1, 2)), u=y)
    assert np.array_equal(parts["y1"], [1.0]) and np.array_equal(parts["y2"], [2.0, 3.0])


def test_integrator_is_exact_for_held_inputs():
    i = Integrator("i", x0=[1.0, 0.0])
    i.initialize(0.0)
    for k in range(10):
        i.do_step(0.1 * k, 0.1, {"u": np.array([1.0, -2.0])})
    assert np.allclose(i.compute_outputs(1.0, {})["y"], [2.0, -2.0], atol=1e-14)
    assert i.direct_dependencies("y") == ()


def test_unit_delay_holds_one_sample_and_restores_state():
    d = UnitDelay("d", x0=5.0)
    d.initialize(0.0)
    assert out(d)["y"][0] == 5.0
    d.do_step(0.0, 0.1, {"u": np.array([7.0])})
    snap = d.get_state()
    assert d.compute_outputs(0.1, {})["y"][0] == 7.0
    d.do_step(0.1, 0.1, {"u": np.array([9.0])})
    d.set_state(snap)
    assert d.compute_outputs(0.1, {})["y"][0] == 7.0


def test_parameters_can_change_before_initialize():
    g = Gain("g", [1.0, 2.0])
    g.set_parameter("gain", [3.0, 4.0])
    assert np.array_equal(out(g, u=[1.0, 1.0])["y"], [3.0, 4.0])
    with pytest.raises(BlockError, match="does not fit"):
        g.set_parameter("gain", [1.0, 2.0, 3.0])
    s = Saturation("s", -1.0, 1.0)
    s.set_parameter("upper", 0.5)
    assert out(s, u=2.0)["y"][0] == 0.5
    st = Step("st", t_step=1.0)
    st.set_parameter("t_step", 2.0)
    assert out(st, t=1.5)["y"][0] == 0.0
    ts = TimeSeries("ts", [0.0, 1.0], [0.0, 1.0])
    ts.set_parameter("values", [0.0, 5.0])
    assert out(ts, t=1.0)["y"][0] == 5.0


def test_structural_parameters_refuse_to_change():
    s = Sum("s", signs="+-")
    with pytest.raises(BlockError, match="'signs' fixes the block's ports"):
        s.set_parameter("signs", "++-")
    s.set_parameter("signs", "+-")  # the same value is fine
    with pytest.raises(BlockError, match="'sizes' fixes"):
        Mux("m", sizes=(1, 2)).set_parameter("sizes", [2, 2])
