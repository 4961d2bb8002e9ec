"""Integral LOS compensation (components/current_compensation.py) with the guidance's e_p / e_bias_p
interface: the block's law, its place in the loop (no direct feedthrough), and the closed loop of a
kinematic vehicle in a cross current, where the proportional law leaves the steady error
Delta V / sqrt(U^2 - V^2) and ILOS removes it."""

import math

import numpy as np
import pytest

from cosim.errors import BlockError
from components.current_compensation import IntegralLos, ilos_rate
from components.guidance import Guidance

U_D, K_E = 0.5, 0.5 / 15.0
DELTA = U_D / K_E


def guidance_outputs(block, p_e, bias=None):
    u = {"p_e": np.asarray(p_e, float), "q_e": np.array([1.0, 0, 0, 0]), "nu_e": np.array([U_D, 0, 0, 0, 0, 0])}
    if bias is not None:
        u["e_bias_p"] = np.asarray(bias, float)
    return block.compute_outputs(0.0, u)


def test_guidance_adds_the_bias_to_the_path_frame_error():
    block = Guidance(u_d=U_D, k_e=K_E)
    block.initialize(0.0)
    biased = guidance_outputs(block, [3.0, 1.0, -2.0], bias=[0.0, 0.5, 0.25])
    shifted = guidance_outputs(block, [3.0, 1.5, -1.75])
    for name in ("x_ref_I", "omega_ref_e", "alpha_ref_e"):
        np.testing.assert_allclose(biased[name], shifted[name], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(biased["e_p"], [3.0, 1.0, -2.0])  # the error itself, not biased
    unbiased = guidance_outputs(block, [3.0, 1.0, -2.0])  # the input left at its default
    np.testing.assert_array_equal(
        unbiased["x_ref_I"], guidance_outputs(block, [3.0, 1.0, -2.0], bias=[0, 0, 0])["x_ref_I"]
    )


def test_the_block_integrates_the_ilos_law_and_outputs_only_its_state():
    block = IntegralLos(sigma=(0.2, 0.0), lookahead=DELTA, period=0.01)
    assert block.output_ports["e_bias_p"].depends_on == ()
    block.initialize(0.0)
    e_p = np.array([5.0, 2.0, -1.0])
    np.testing.assert_array_equal(block.compute_outputs(0.0, {"e_p": e_p})["e_bias_p"], 0.0)
    e_int = np.zeros(2)
    for k in range(100):
        block.do_step(0.01 * k, 0.01, {"e_p": e_p})
        e_int = e_int + 0.01 * DELTA * e_p[1:] / ((e_p[1:] + np.array([0.2, 0.0]) * e_int) ** 2 + DELTA**2)
    bias = block.compute_outputs(1.0, {"e_p": e_p})["e_bias_p"]
    np.testing.assert_allclose(bias, [0.0, 0.2 * e_int[0], 0.0], rtol=1e-14)
    assert bias[1] > 0.0  # the bias grows with the error's sign
    snap = block.get_state()
    block.do_step(1.0, 0.01, {"e_p": e_p})
    block.set_state(snap)
    np.testing.assert_array_equal(block.compute_outputs(1.0, {"e_p": e_p})["e_bias_p"], bias)


def test_ilos_rate_slows_far_from_the_path():
    near = ilos_rate(np.array([1.0]), np.zeros(1), np.array([0.1]), np.array([DELTA]))
    far = ilos_rate(np.array([50.0]), np.zeros(1), np.array([0.1]), np.array([DELTA]))
    assert far[0] < 50.0 * near[0] / 10.0  # sub-linear in e: the anti-wind-up of Borhaug et al.


def kinematic_loop(current_y, sigma, duration=900.0, h=0.1):
    """A point that moves at u_d along the guidance's x_ref_I through the water, plus a cross current
    (the along-track speed over ground is not controlled: irrelevant for the cross-track error)."""
    guidance = Guidance(u_d=U_D, k_e=K_E, period=h)
    ilos = IntegralLos(sigma=sigma, lookahead=DELTA, period=h)
    guidance.initialize(0.0)
    ilos.initialize(0.0)
    p = np.array([0.0, 3.0, -2.0])
    v_c = np.array([0.0, current_y, 0.0])
    for k in range(int(round(duration / h))):
        out = guidance_outputs(guidance, p, bias=ilos.compute_outputs(k * h, {})["e_bias_p"])
        ilos.do_step(k * h, h, {"e_p": out["e_p"]})
        p = p + h * (U_D * out["x_ref_I"] + v_c)
    return p


def test_in_a_cross_current_ilos_converges_where_the_proportional_law_keeps_an_offset():
    V = 0.15
    p_plain = kinematic_loop(V, sigma=0.0)
    offset = DELTA * V / math.sqrt(U_D**2 - V**2)  # sin(angle) = V / U_d with tan(angle) = y / Delta
    assert p_plain[1] == pytest.approx(offset, rel=1e-3)
    assert abs(p_plain[2]) < 1e-3
    p_ilos = kinematic_loop(V, sigma=0.2)
    assert abs(p_ilos[1]) < 1e-4 and abs(p_ilos[2]) < 1e-4


def test_bad_parameters_are_named():
    with pytest.raises(BlockError, match="sigma"):
        IntegralLos(sigma=(0.1, 0.2, 0.3))
    with pytest.raises(BlockError, match="sigma"):
        IntegralLos(sigma=-0.1)
    with pytest.raises(BlockError, match="lookahead"):
        IntegralLos(lookahead=0.0)


def test_the_path_following_diagram_closes_the_compensation_loop_without_an_algebraic_loop():
    from pathlib import Path

    from cosim import Simulation
    from cosim.runs.diagram_file import load_diagram_file

    module = load_diagram_file(Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py")
    assert "compensation" not in module.build().blocks  # the default diagram is today's
    d = module.build(compensation="ilos-depth", current_I=[0.0, 0.1, 0.0], k_e_z=0.1)
    ilos = d.blocks["compensation"]
    np.testing.assert_allclose(ilos.delta, [15.0, 5.0])
    np.testing.assert_array_equal(ilos.sigma, [0.0, 0.1])
    assert d.blocks["plant"].P.current_I == (0.0, 0.1, 0.0)
    sim = Simulation(d, 0.001, record=["compensation.e_bias_p", "guidance.e_p"], record_interval=0.01)
    try:
        result = sim.run(0.1)  # no algebraic loop: the compensation's output is its state
    finally:
        sim.terminate()
    assert result["compensation.e_bias_p"][-1, 2] < 0.0  # integrating the start's depth error (z = -5 m)
    with pytest.raises(BlockError, match="lookahead"):
        module.build(compensation="ilos", k_e=0.0)
