"""The block contract and continuous blocks, one block at a time (no diagram)."""

import numpy as np
import pytest

from cosim import BlockError, ContinuousBlock
from cosim.core.block import Block
from cosim.core.integrators import make_integrator


class Decay(ContinuousBlock):
    """x_dot = -a x + u, y = x."""

    def __init__(self, name, a=1.0, x0=1.0, **options):
        super().__init__(name, **options)
        self.a = self.add_parameter("a", a, unit="1/s")
        self.x0 = self.add_parameter("x0", x0)
        self.add_input("u", default=0.0)
        self.add_output("y", depends_on=())

    def initial_state(self):
        return np.array([self.parameter("x0")])

    def derivatives(self, t, x, u):
        return -self.parameter("a") * x + u["u"]

    def outputs(self, t, x, u):
        return {"y": x.copy()}


def integrate(block, t_end, h):
    block.initialize(0.0)
    u = {"u": np.zeros(1)}
    for k in range(round(t_end / h)):
        block.do_step(k * h, h, u)
    return block.compute_outputs(t_end, u)["y"][0]


def test_ports_parameters_and_default_dependencies():
    b = Block("b")
    b.add_input("u1", 2, unit="m", description="first")
    b.add_input("u2", default=[3.0])
    b.add_output("y")
    b.add_output("z", 3, depends_on=["u2"])
    assert b.input_ports["u1"].size == 2 and b.input_ports["u1"].unit == "m"
    assert np.array_equal(b.input_ports["u2"].default, [3.0])
    assert b.direct_dependencies("y") == ("u1", "u2")  # FMI: nothing declared means all inputs
    assert b.direct_dependencies("z") == ("u2",)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda b: b.add_input("u"), "declared twice"),
        (lambda b: b.add_output("bad name"), "not a valid identifier"),
        (lambda b: b.add_output("w", 0), "positive integer"),
        (lambda b: b.add_input("v", 2, default=[1, 2, 3]), "expected 2 value"),
        (lambda b: b.parameter("nope"), "has no parameter 'nope'"),
    ],
)
def test_declaration_errors_name_the_block(call, match):
    b = Block("blk")
    b.add_input("u")
    with pytest.raises(BlockError, match=match) as err:
        call(b)
    assert "blk" in str(err.value)


def test_bad_names_and_periods():
    with pytest.raises(BlockError):
        Block("a.b")
    with pytest.raises(BlockError, match="period"):
        Block("a", period=0.0)


def test_unknown_dependency_is_reported():
    b = Block("b")
    b.add_output("y", depends_on=["ghost"])
    with pytest.raises(BlockError, match="ghost"):
        b.direct_dependencies("y")


def test_rk4_converges_with_order_four():
    exact = np.exp(-2.0)
    errors = [abs(integrate(Decay("d", a=2.0), 1.0, h) - exact) for h in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.8) and np.all(orders < 4.2), orders


def test_rk4_substeps_equal_smaller_steps():
    a = integrate(Decay("d", a=2.0, substeps=4), 1.0, 0.1)
    b = integrate(Decay("d", a=2.0), 1.0, 0.025)
    assert a == pytest.approx(b, rel=1e-14)


def test_scipy_integrator_meets_its_tolerance():
    y = integrate(Decay("d", a=2.0, integrator="scipy:DOP853", rtol=1e-10, atol=1e-12), 1.0, 0.1)
    assert y == pytest.approx(np.exp(-2.0), rel=1e-8)


def test_integrator_choice_is_a_parameter_and_can_change():
    d = Decay("d", a=2.0)
    d.set_parameter("integrator", "scipy:Radau")
    assert type(d.integrator).__name__ == "ScipyIntegrator"
    with pytest.raises(BlockError, match="unknown integrator"):
        d.set_parameter("integrator", "euler")
    with pytest.raises(BlockError, match="unknown scipy method"):
        make_integrator("scipy:Magic")


def test_state_snapshot_is_a_copy_and_restores():
    d = Decay("d")
    d.initialize(0.0)
    d.do_step(0.0, 0.1, {"u": np.zeros(1)})
    snap = d.get_state()
    x_then = d.x.copy()
    d.do_step(0.1, 0.1, {"u": np.zeros(1)})
    assert not np.array_equal(snap["x"], d.x)
    d.set_state(snap)
    assert np.array_equal(d.x, x_then)
    with pytest.raises(BlockError, match="must have 1 values"):
        d.set_state({"x": [1.0, 2.0]})


def test_a_rejected_parameter_value_is_not_kept():
    from cosim.library import Gain

    g = Gain("g", [1.0, 2.0])
    with pytest.raises(BlockError, match="does not fit"):
        g.set_parameter("gain", [1.0, 2.0, 3.0])
    assert np.array_equal(g.parameter("gain"), [1.0, 2.0])


def test_continuous_block_leaves_parameters_changed_to_the_subclass():
    """ContinuousBlock.__init__ configures only its integrator: a subclass's parameters_changed
    reads its own parameters without a "still declaring" guard (it fails with "no parameter 'a'" when
    the base __init__ called the hook), and set_parameter still re-makes the integrator."""

    class Checked(Decay):
        def __init__(self, name, **options):
            super().__init__(name, **options)
            self.parameters_changed()

        def parameters_changed(self):
            super().parameters_changed()
            if not self.parameter("a") > 0:
                raise BlockError("a must be positive")

    b = Checked("b")
    with pytest.raises(BlockError, match="positive"):
        b.set_parameter("a", -1.0)
    b.set_parameter("integrator", "scipy:RK45")
    assert b._compiled_rk4 is None


# ----- constructor arguments (what SSP export rebuilds a block's FMU from) ------------------------
class _Scaled(Block):
    def __init__(self, name, gain=2.0, *extra, offset=0.0, **options):
        super().__init__(name, **options)
        self.gain, self.offset = gain, offset

    @classmethod
    def doubled(cls, name, gain):
        return cls(name, gain=2 * gain)


class _Inherits(_Scaled):
    pass


class _Narrower(_Scaled):
    def __init__(self, name, level):
        super().__init__(name, gain=level, offset=1.0, period=0.5)


def test_a_block_records_the_arguments_of_its_own_class_constructor_with_defaults():
    block = _Scaled("s", 3.0, period=0.1)
    expected = {"name": "s", "gain": 3.0, "extra": (), "offset": 0.0, "options": {"period": 0.1}}
    assert block.constructor_arguments == expected
    assert _Scaled.doubled("d", 4.0).constructor_arguments["gain"] == 8.0  # the call the factory makes
    assert _Inherits("i", offset=1.5).constructor_arguments["offset"] == 1.5  # the inherited constructor's call
    # the outermost constructor's call, not the super().__init__ calls it makes
    assert _Narrower("n", 7.0).constructor_arguments == {"name": "n", "level": 7.0}
    assert _Scaled.__new__(_Scaled).constructor_arguments is None


def test_a_wrong_call_fails_with_the_constructors_own_error():
    with pytest.raises(TypeError, match="level"):
        _Narrower("n")
