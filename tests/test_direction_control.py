"""Direction control (5.9)-(5.14): Table 6.3, the saturation, the sign of the bend at any roll."""

import numpy as np
import pytest

from cosim.errors import BlockError
from components.direction_control import DirectionControl, base_angle_limit, joint_references, shape_factors
from components.usm.so3 import axis_rotation, rot_to_quat

TABLE_6_3 = {  # joints 3&4, 5&6, 7&8 (k = 2, 3, 4); joints 1&2 (k = 1) are always 1
    ("uniform", None): (1, 1, 1),
    ("linear", None): (0.75, 0.5, 0.25),
    ("exponential", 0.1): (0.90, 0.82, 0.74),
    ("exponential", 0.3): (0.74, 0.55, 0.41),
    ("exponential", 0.5): (0.61, 0.37, 0.22),
    ("exponential", 0.7): (0.50, 0.25, 0.12),
    ("exponential", 1.0): (0.37, 0.14, 0.05),
    ("exponential", 1.5): (0.22, 0.05, 0.01),
}


@pytest.mark.parametrize("shape, alpha", list(TABLE_6_3))
def test_scaling_factors_match_table_6_3_to_two_decimals(shape, alpha):
    g = shape_factors(shape, 4, 0.0 if alpha is None else alpha)
    assert g[0] == 1.0
    np.testing.assert_array_equal(np.round(g[1:], 2), TABLE_6_3[(shape, alpha)])


@pytest.mark.parametrize(
    "shape, alpha, expected_deg",
    [
        ("uniform", 0.0, 45.0),  # pi / 4
        ("linear", 0.0, 72.0),  # pi / 2.5
        ("exponential", 0.1, 180.0 / (1 + np.exp(-0.1) + np.exp(-0.2) + np.exp(-0.3))),  # 51.9
        ("exponential", 0.7, 90.0),  # pi / 1.82 = 98.8 deg, capped
        ("exponential", 1.5, 90.0),  # pi / 1.28 = 140 deg, capped
    ],
)
def test_base_angle_saturation_per_shape(shape, alpha, expected_deg):
    limit = base_angle_limit(shape_factors(shape, 4, alpha), np.pi / 2)
    assert np.rad2deg(limit) == pytest.approx(expected_deg, rel=1e-12)


def test_uniform_shape_at_the_limit_bends_the_body_into_a_u():
    g = shape_factors("uniform", 4)
    theta_ref = joint_references(np.array([0.0, 10.0]), g, base_angle_limit(g, np.pi / 2))
    assert np.sum(theta_ref[0::2]) == pytest.approx(np.pi)  # head turned 180 deg from the tail
    np.testing.assert_array_equal(theta_ref[1::2], np.zeros(4))


def test_joint_references_place_z_and_y_joints_and_saturate_both_signs():
    g = shape_factors("linear", 4)
    theta_ref = joint_references(np.array([-0.1, 5.0]), g, 1.0)
    np.testing.assert_allclose(theta_ref[0::2], g * 1.0)  # z-joints 1, 3, 5, 7: saturated
    np.testing.assert_allclose(theta_ref[1::2], g * -0.1)  # y-joints 2, 4, 6, 8
    assert joint_references(np.array([-3.0, 0.0]), g, 1.0)[1] == -1.0


def outputs(
    roll,
    x_ref_I,
    *,
    heading=0.0,
    pitch=0.0,
    omega_e=np.zeros(3),
    omega_ref_e=np.zeros(3),
    alpha_ref_e=np.zeros(3),
    **params,
):
    block = DirectionControl(**params)
    R_I_e = axis_rotation(2, heading) @ axis_rotation(1, pitch) @ axis_rotation(0, roll)
    out = block.compute_outputs(
        0.0,
        {
            "q_e": rot_to_quat(R_I_e),
            "nu_e": np.concatenate([np.zeros(3), omega_e]),
            "x_ref_I": np.asarray(x_ref_I, float),
            "omega_ref_e": omega_ref_e,
            "alpha_ref_e": alpha_ref_e,
        },
    )
    return R_I_e, out


ROLLS = [0.0, 0.4, np.pi / 2, 2.0, np.pi, -2.5, -np.pi / 2]


@pytest.mark.parametrize("roll", ROLLS)
def test_end_effector_left_of_the_path_bends_the_body_to_the_right(roll):
    """The end-effector is left (+y) of the path: the guidance points right (-y). The joints must
    bend the head clockwise seen from above: the bend axis R_I_e H [theta_y0, theta_z0] is -z_I."""
    a = 0.3
    R_I_e, out = outputs(roll, [np.cos(a), -np.sin(a), 0.0])
    bend_axis_I = R_I_e @ np.array([0.0, *out["base_angles"]])
    np.testing.assert_allclose(bend_axis_I, [0.0, 0.0, -2.0 * a], atol=1e-12)  # k_P phi along -z
    if roll == 0.0:
        assert out["base_angles"][1] < 0.0 and np.all(out["theta_ref"][0::2] < 0.0)
        np.testing.assert_array_equal(out["theta_ref"][1::2], np.zeros(4))


@pytest.mark.parametrize("roll", ROLLS)
def test_end_effector_above_the_path_pitches_the_head_down(roll):
    """Above the path the reference points down (-z): nose down is a positive rotation about +y_I."""
    a = 0.2
    R_I_e, out = outputs(roll, [np.cos(a), 0.0, -np.sin(a)])
    bend_axis_I = R_I_e @ np.array([0.0, *out["base_angles"]])
    np.testing.assert_allclose(bend_axis_I, [0.0, 2.0 * a, 0.0], atol=1e-12)
    if roll == 0.0:
        assert out["base_angles"][0] > 0.0 and np.all(out["theta_ref"][1::2] > 0.0)


def test_damping_opposes_the_end_effector_turn_rate():
    # turning left (+z) with no error: the base angle pushes right
    _, out = outputs(0.0, [1.0, 0.0, 0.0], omega_e=np.array([0.0, 0.0, 0.1]))
    np.testing.assert_allclose(out["base_angles"], [0.0, -0.3], atol=1e-15)
    # a reference turning with the body cancels the damping
    _, out = outputs(0.0, [1.0, 0.0, 0.0], omega_e=np.array([0.0, 0.0, 0.1]), omega_ref_e=np.array([0.0, 0.0, 0.1]))
    np.testing.assert_allclose(out["base_angles"], [0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("phi", [0.0, 1e-9, np.pi - 1e-9, np.pi])
def test_well_defined_at_zero_and_opposite_errors(phi):
    x_ref_I = [-1.0, 0.0, 0.0] if phi == np.pi else [np.cos(phi), np.sin(phi) * 0.6, np.sin(phi) * 0.8]
    _, out = outputs(0.7, x_ref_I, heading=0.0, omega_e=np.array([0.0, 0.01, -0.02]))
    assert all(np.isfinite(v).all() for v in out.values())
    assert out["phi"][0] == pytest.approx(phi, abs=1e-15)
    if phi == np.pi:  # Remark 3: no proportional action, R_tilde = I
        np.testing.assert_allclose(out["base_angles"], [-0.03, 0.06], atol=1e-15)
    if phi == np.pi - 1e-9:  # the proportional action is k_P * pi, not zero
        assert np.linalg.norm(out["base_angles"]) > 2.0 * 3.0


def test_bad_parameters_are_named():
    with pytest.raises(BlockError, match="shape"):
        DirectionControl(shape="sine")
    with pytest.raises(BlockError, match="alpha"):
        DirectionControl(shape="exponential", alpha=-1.0)
    with pytest.raises(BlockError, match="theta_max"):
        DirectionControl(theta_max=0.0)
    block = DirectionControl()
    block.set_parameter("shape", "linear")
    assert block.limit == pytest.approx(np.pi / 2.5)


@pytest.mark.slow
def test_closed_loop_with_the_plant_turns_the_end_effector_towards_the_path():
    """Scenario 6.2 (base at (0, 10, -5), 0.45 m/s, linear shape, end-effector surge PI) for 20 s:
    guidance -> direction control -> 1 kHz joint servo -> plant closes and reduces both errors."""
    from pathlib import Path

    from cosim import Simulation
    from cosim.runs.diagram_file import build_diagram, load_diagram_file

    module = load_diagram_file(Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py")
    d = build_diagram(module, {"shape": "linear", "thrust": "surge-ee"})
    assert isinstance(d.blocks["direction"], DirectionControl)
    result = Simulation(d, 0.001, record=["plant.p_e", "direction.phi", "plant.theta"], record_interval=0.1).run(20.0)
    p_e, phi, theta = result["plant.p_e"], result["direction.phi"][:, 0], result["plant.theta"]
    assert p_e[-1, 1] < 6.5 and p_e[-1, 2] > -4.4  # from y = 10, z = -5 towards the path
    assert phi[-1] < 0.5 * phi[0]
    assert theta[20, 0] < 0.0 and theta[20, 1] < 0.0  # first turning right (z-joints) and up (y-joints)
    assert np.abs(theta).max() < np.pi / 2


def test_default_period_is_the_diagrams_stable_2_ms():
    """At 10 ms (the old default) the k_D loop of (5.9) flips sign every sample (test_path_following_*)."""
    assert DirectionControl().period == 0.002


def numpy_direction_control(R_I_e, omega_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, g, limit):
    """An independent numpy (5.9)-(5.11): R_tilde in its angle-axis form (3.7), joints alternating."""
    x = R_I_e.T @ x_ref_I
    x /= np.linalg.norm(x)
    axis = np.cross(x, [1.0, 0.0, 0.0])
    phi = np.arctan2(np.linalg.norm(axis), x[0])
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R_tilde = np.eye(3) + np.sin(phi) * K + (1 - np.cos(phi)) * K @ K
    command = -k_P * phi * k - k_D * (omega_e - R_tilde @ omega_ref_e) + R_tilde @ alpha_ref_e
    angles = command[1:]
    theta_ref = np.empty(2 * g.size)
    theta_ref[0::2] = g * np.clip(angles[1], -limit, limit)
    theta_ref[1::2] = g * np.clip(angles[0], -limit, limit)
    return theta_ref, angles, phi


def test_the_compiled_block_gives_the_formulas_of_5_9_to_5_11_after_a_gain_change():
    rng = np.random.default_rng(7)
    block = DirectionControl(shape="exponential", alpha=0.5)
    block.set_parameter("k_P", 1.5)  # the kernel gets the gains cached by parameters_changed
    block.set_parameter("k_D", 0.7)
    for _ in range(30):
        R_I_e = axis_rotation(2, rng.uniform(-3, 3)) @ axis_rotation(1, rng.uniform(-1, 1)) @ axis_rotation(0, 2.0)
        x_ref_I = rng.normal(size=3)
        omega_e, omega_ref_e, alpha_ref_e = rng.normal(size=(3, 3))
        u = {
            "q_e": rot_to_quat(R_I_e) * 1.7,  # not normalised: the block normalises it
            "nu_e": np.concatenate([rng.normal(size=3), omega_e]),
            "x_ref_I": x_ref_I,
            "omega_ref_e": omega_ref_e,
            "alpha_ref_e": alpha_ref_e,
        }
        out = block.compute_outputs(0.0, u)
        theta_ref, angles, phi = numpy_direction_control(
            R_I_e, omega_e, x_ref_I, omega_ref_e, alpha_ref_e, 1.5, 0.7, block.factors, block.limit
        )
        np.testing.assert_allclose(out["base_angles"], angles, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(out["theta_ref"], theta_ref, rtol=1e-11, atol=1e-13)
        assert out["phi"][0] == pytest.approx(phi, rel=1e-13)


BAD_INPUTS = [
    ("q_e", np.zeros(4), "q"),
    ("q_e", np.full(4, np.nan), "q"),
    ("x_ref_I", np.zeros(3), "x_ref"),
    ("nu_e", np.zeros(3), "nu_e"),
]


@pytest.mark.parametrize("port, value, name", BAD_INPUTS)
def test_bad_inputs_raise_errors_naming_them(port, value, name):
    u = {"q_e": np.array([1.0, 0, 0, 0]), "nu_e": np.zeros(6), "x_ref_I": np.array([1.0, 0, 0])}
    u.update({"omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3), port: value})
    with pytest.raises(ValueError, match=name):
        DirectionControl().compute_outputs(0.0, u)
