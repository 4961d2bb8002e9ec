"""Thesis 8.1 items 3, 6, 7: body shapes beyond (5.12), the tail-thruster robot, and robots read from
TOML files (docs/robots.md) by the plant and the controllers alike."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import BlockError
from cosim.runs.diagram_file import load_diagram_file
from cosim.runs.runner import run_file
from cosim.runs.schema import SchemaError
from components.direction_control import DirectionControl, base_angle_limit, joint_references, shape_factors
from components.snake_model import SnakeModel
from components.usm.kinematics import link_poses
from components.usm.params import UsmParams, UsmParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]
DIAGRAM = ROOT / "diagrams" / "path_following.py"
ROBOTS = ROOT / "diagrams" / "robots"


@pytest.fixture(scope="module")
def module():
    return load_diagram_file(DIAGRAM)


# ----- robot files -------------------------------------------------------------------------------
def test_the_appendix_c_robot_file_equals_the_built_in_robot_field_for_field_and_array_for_array():
    P, built_in = load_params(ROBOTS / "appendix-c.toml"), UsmParams()
    assert P == built_in
    for name, a, b in zip(P.arrays._fields, P.arrays, built_in.arrays):
        assert np.array_equal(a, b), name


def test_the_appendix_c_robot_file_gives_the_built_in_closed_loop_trace_bit_for_bit():
    """variant-8.1-robot-appendix-c (robot file) against 6.2-linear (built-in variant): every
    recorded signal over 2 s (600 recorded samples of 29 states and all controller outputs)."""
    file_run, _ = run_file(DIAGRAM, scenario="variant-8.1-robot-appendix-c", t_end=2.0)
    built_in, _ = run_file(DIAGRAM, scenario="6.2-linear", t_end=2.0)
    assert file_run.signals == built_in.signals
    for signal in built_in.signals:
        np.testing.assert_array_equal(file_run[signal], built_in[signal], err_msg=signal)
    assert np.ptp(built_in["plant.theta"]) > 0.0  # the joints moved: the comparison is not trivial


def test_a_robot_file_reaches_the_plant_and_every_controller_model(module):
    d = module.build(robot="robots/thesis-ref-39.toml")
    P = load_params(ROBOTS / "thesis-ref-39.toml")
    assert (P.n_links, P.n_thrusters) == (13, 2)
    assert d.blocks["plant"].P == P and d.blocks["joints"].model == P and d.blocks["thrusters"].model == P
    assert d.blocks["plant"].input_ports["u"].size == 2 and d.blocks["plant"].output_ports["theta"].size == 12
    assert d.blocks["direction"].output_ports["theta_ref"].size == 12


def test_robot_key_errors_name_the_key(module):
    with pytest.raises(ValueError, match=r"robot = 'robots/none.toml': no such file"):
        module.build(robot="robots/none.toml")
    with pytest.raises(ValueError, match=r"robot = .* and variant = 'heavy'"):
        module.build(robot="robots/appendix-c.toml", variant="heavy")


def test_thruster_table_and_joint_axes_errors_name_the_key_and_the_file(tmp_path):
    path = tmp_path / "robot.toml"
    cases = {
        "thruster_links = [1]\n[[thrusters]]\nlink = 1\ndirection = [1, 0, 0]\nposition = [0, 0, 0]\n": "not both",
        "[[thrusters]]\nlink = 1\ndirection = [1, 0, 0]\n": r"thruster 1 has the keys \['direction', 'link'\]",
        "thrusters = [1, 2]\n": "'thrusters'.* must be an array of tables",
        'joint_axis_names = "zyzyzyz"\n': r"joint_axis_names: expected 8 letters z or y",
        'joint_axis_names = "zyzyzyzx"\n': r"joint_axis_names: expected 8 letters z or y",
        "name = 3\n": "'name'.* must be a string",
        "[[thrusters]]\nlink = 10\ndirection = [1, 0, 0]\nposition = [0, 0, 0]\n": r"thruster_links.*links are 1..9",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(UsmParamsError, match=message) as info:
            load_params(path)
        if "joint_axis" in message or "thruster_links" in message:
            assert str(path) in str(info.value)


def test_joint_axes_from_a_file_reach_the_kinematics(tmp_path):
    """All-z joints bend a 3-link robot in the horizontal plane only; default zy bends it out of it."""
    path = tmp_path / "planar.toml"
    path.write_text(
        'link_masses = [1.0, 1.0, 1.0]\nlink_lengths = [1.0, 1.0, 1.0]\njoint_axis_names = ["z", "z"]\n'
        "[[thrusters]]\nlink = 1\ndirection = [1, 0, 0]\nposition = [0, 0, 0]\n"
    )
    planar, default = load_params(path), dataclasses.replace(load_params(path), joint_axis_names=None)
    assert planar.joint_axes == (2, 2) and default.joint_axes == (2, 1)
    head_axis_z = {  # z-component of the head link's x-axis
        name: link_poses(P, np.zeros(3), np.array([1.0, 0, 0, 0]), np.array([0.5, 0.5]))[0][-1][2, 0]
        for name, P in (("planar", planar), ("default", default))
    }
    assert head_axis_z["planar"] == 0.0 and abs(head_axis_z["default"]) > 0.1


# ----- shapes (8.1) --------------------------------------------------------------------------------
def test_linear_slope_one_is_5_12b_bit_for_bit_and_slope_zero_is_uniform():
    for m in (1, 2, 4, 6):
        k = np.arange(1, m + 1, dtype=float)
        assert np.array_equal(shape_factors("linear", m, slope=1.0), (m + 1 - k) / m)
        assert np.array_equal(shape_factors("linear", m, slope=0.0), np.ones(m))
    np.testing.assert_allclose(shape_factors("linear", 4, slope=0.5), [1.0, 0.875, 0.75, 0.625])
    np.testing.assert_allclose(shape_factors("linear", 4, slope=4 / 3), [1.0, 2 / 3, 1 / 3, 0.0], atol=1e-15)
    for bad in (-0.1, 1.34, np.nan):
        with pytest.raises(ValueError, match="^slope: "):
            shape_factors("linear", 4, slope=bad)


def test_front_straight_bends_only_the_two_rearmost_joint_pairs_up_to_90_degrees():
    g = shape_factors("front-straight", 4)
    assert g.tolist() == [1.0, 1.0, 0.0, 0.0]
    assert base_angle_limit(g, np.pi / 2) == pytest.approx(np.pi / 2)  # pi/2 from (5.13), = the joint limit
    theta_ref = joint_references(np.array([0.3, -2.0]), g, base_angle_limit(g, np.pi / 2))
    np.testing.assert_allclose(theta_ref, [-np.pi / 2, 0.3, -np.pi / 2, 0.3, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="front-straight needs m >= 2"):
        shape_factors("front-straight", 1)


@pytest.mark.parametrize(
    "vector, message",
    [
        ([1.0, 0.5, 0.0], "expected 4 numbers"),
        ([1.0, 0.5, 0.0, 0.0, 0.0], "expected 4 numbers"),
        ([1.0, np.nan, 0.0, 0.0], "finite number >= 0"),
        ([1.0, np.inf, 0.0, 0.0], "finite number >= 0"),
        ([1.0, -0.5, 0.0, 0.0], "finite number >= 0"),
        ([0.0, 0.0, 0.0, 0.0], "not all 0"),
        (["a", 1, 1, 1], "expected numbers"),
    ],
)
def test_a_bad_shape_vector_is_refused_naming_the_key(vector, message):
    with pytest.raises(BlockError, match=f"block 'direction' parameter shape_vector: .*{message}"):
        DirectionControl("direction", shape="vector", shape_vector=vector)


def test_shape_vector_is_used_as_given_and_only_with_the_vector_shape():
    block = DirectionControl("direction", shape="vector", shape_vector=[1.0, 0.5, 0.0, 0.0])
    assert block.factors.tolist() == [1.0, 0.5, 0.0, 0.0] and block.limit == pytest.approx(np.pi / 2)
    with pytest.raises(BlockError, match="shape_vector: is given, but the shape is 'linear'"):
        DirectionControl("direction", shape="linear", shape_vector=[1.0, 0.5, 0.0, 0.0])
    with pytest.raises(BlockError, match="shape_vector: expected 4 numbers"):
        DirectionControl("direction", shape="vector")


def test_a_non_finite_shape_vector_in_a_scenario_is_named(module):
    with pytest.raises(SchemaError, match="shape_vector"):
        module.build(shape="vector", shape_vector=[1.0, float("nan"), 0.0, 0.0])


def test_joint_axes_map_the_base_angles_to_the_named_joints():
    """Joints "yzyz..": the y base angle lands on the odd joints (index 0, 2, ..) now."""
    g = shape_factors("linear", 2)
    default = DirectionControl("d", joints_per_axis=2)
    swapped = DirectionControl("d", joints_per_axis=2, joint_axes="yzyz")
    theta_default = joint_references(np.array([0.2, -0.4]), g, 1.0, default.joints)
    theta_swapped = joint_references(np.array([0.2, -0.4]), g, 1.0, swapped.joints)
    np.testing.assert_array_equal(theta_default, [-0.4, 0.2, -0.2, 0.1])
    np.testing.assert_array_equal(theta_swapped, [0.2, -0.4, 0.1, -0.2])
    with pytest.raises(BlockError, match="joint_axes: expected 4 letters, 2 z and 2 y"):
        DirectionControl("d", joints_per_axis=2, joint_axes="zzzy")


# ----- tail thrusters (8.1) -------------------------------------------------------------------------
def test_tail_thrusters_turn_with_the_whole_body_centre_thrusters_with_its_front_half():
    """8.1: "placing the thrusters at the tail makes it more difficult to direct the thrust along the
    pointing direction of the head". In a planar bend of every z-joint by 0.2 rad the surge
    thrusters of link 5 (Table C.2) point 2 x 0.2 rad off the head's axis, those of link 1 4 x 0.2."""
    tail, centre = load_params(ROBOTS / "tail-thrusters.toml"), UsmParams()
    assert tail.thruster_links == (3, 3, 1, 1, 5, 7, 7)
    moved_back = dataclasses.replace(
        tail, thruster_links=centre.thruster_links, thruster_positions=centre.thruster_positions
    )
    assert moved_back == centre
    theta = np.zeros(8)
    theta[0::2] = 0.2
    for P, expected in ((tail, 0.8), (centre, 0.4)):
        R_I = link_poses(P, np.zeros(3), np.array([1.0, 0, 0, 0]), theta)[0]
        x_head, x_thruster = R_I[-1][:, 0], R_I[P.thruster_links[2] - 1][:, 0]
        assert np.arccos(np.clip(x_head @ x_thruster, -1, 1)) == pytest.approx(expected, rel=1e-12)


# ----- FMU ------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_plant_from_a_robot_file_exports_as_an_fmu_equal_to_the_native_block(tmp_path):
    from cosim.fmi import FmuBlock
    from cosim.fmi.export import export_fmu
    from cosim.testing import drive_block

    arguments = {"params_path": str(ROBOTS / "thesis-ref-39.toml"), "nu0": [0.45, 0.0, 0.0, 0.0, 0.0, 0.0]}
    path = export_fmu("components.snake_model:SnakeModel", tmp_path / "Ref39.fmu", arguments)

    def actuation(t):
        return {"u": np.array([3.0, 2.0 + np.sin(t)]), "tau": np.sin(2.0 * np.pi * t - 0.5 * np.arange(12.0))}

    block = FmuBlock("plant", path)
    try:
        native = SnakeModel("plant", **arguments)
        imported, expected = (drive_block(b, actuation, 200, 1e-3) for b in (block, native))
    finally:
        block.terminate()
    for a, b in zip(imported, expected):
        for port in b:
            np.testing.assert_array_equal(a[port], b[port], err_msg=port)
