"""Thruster control (5.16)-(5.22): surge PI, damped allocation, frames, longitudinal-only."""

import numpy as np
import pytest

from cosim.errors import BlockError
from components.thruster_allocation import (SurgeControl, ThrustAllocation, damped_allocation,
                                            longitudinal_thrusters)
from components.usm.dynamics import actuation_matrix
from components.usm.kinematics import base_rotation, end_effector_pose, end_effector_twist
from components.usm.params import UsmParams
from components.usm.so3 import axis_rotation, rot_to_quat

P = UsmParams()
LONGITUDINAL = np.array([False, False, True, True, False, False, False])  # thrusters 3, 4 (Table C.2)


def bent_state(seed):
    rng = np.random.default_rng(seed)
    x = np.zeros(29)
    x[0:3] = [1.0, 4.0, -2.0]
    x[3:7] = rot_to_quat(axis_rotation(2, 0.4) @ axis_rotation(0, 0.3))
    x[7:15] = rng.uniform(-0.6, 0.6, size=8)
    x[15:21] = [0.45, 0.05, -0.03, 0.02, -0.04, 0.06]
    x[21:29] = rng.normal(size=8) * 0.1
    return x


GUIDANCE = {"x_ref_I": np.array([0.9, -0.35, 0.25]) / np.linalg.norm([0.9, -0.35, 0.25]),
            "omega_ref_e": np.array([0.0, 0.01, -0.02]), "alpha_ref_e": np.array([0.0, -0.003, 0.002])}


def allocate(block, x, **inputs):
    return block.compute_outputs(0.0, {"x": x, **GUIDANCE, **inputs})


def test_longitudinal_thrusters_of_table_c2():
    np.testing.assert_array_equal(longitudinal_thrusters(P), LONGITUDINAL)


@pytest.mark.parametrize("combination", [1, 2, 3, 4])
@pytest.mark.parametrize("thrusters", ["all", "longitudinal"])
def test_u_satisfies_the_normal_equations_of_5_17(combination, thrusters):
    block = ThrustAllocation.for_combination(combination, thrusters=thrusters)
    x = bent_state(combination)
    out = allocate(block, x)
    reference = block.parameter("forces_wrt")
    B_nu = actuation_matrix(P, x[7:15], reference)[:6]
    if thrusters == "longitudinal":
        B_nu = B_nu * LONGITUDINAL
        np.testing.assert_array_equal(out["u"][~LONGITUDINAL], 0.0)  # transverse thrusters at zero
        assert np.abs(out["u"][LONGITUDINAL]).min() > 0.0
    lam = block.parameter("lam")
    lhs = (B_nu.T @ B_nu + lam**2 * np.eye(7)) @ out["u"]
    np.testing.assert_allclose(lhs, B_nu.T @ out["tau_c"], atol=1e-10 * np.abs(B_nu.T @ out["tau_c"]).max())
    # and u is the minimiser: any perturbation raises the cost of (5.17)
    cost = lambda u: lam**2 * u @ u + np.sum((B_nu @ u - out["tau_c"]) ** 2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        du = rng.normal(size=7) * 1e-3 * (LONGITUDINAL if thrusters == "longitudinal" else 1.0)
        assert cost(out["u"] + du) >= cost(out["u"])


def test_vanishing_damping_with_full_rank_reproduces_tau_c():
    x = bent_state(5)
    for reference in ("end", "base"):
        B_nu = actuation_matrix(P, x[7:15], reference)[:6]
        assert np.linalg.matrix_rank(B_nu) == 6
        tau_c = np.array([3.0, -2.0, 1.5, 0.4, -1.2, 0.8])
        for lam, tol in ((1e-4, 1e-5), (1e-6, 1e-9)):
            u = damped_allocation(B_nu, tau_c, lam)
            np.testing.assert_allclose(B_nu @ u, tau_c, atol=tol * np.abs(tau_c).max())
        # the limit is the minimum-norm exact solution
        np.testing.assert_allclose(damped_allocation(B_nu, tau_c, 1e-7), np.linalg.pinv(B_nu) @ tau_c, rtol=1e-8)


def test_frame_changes_between_the_combinations():
    """Same velocity, forces w.r.t. the base instead of the end-effector: a_c is the same vector,
    rotated by R_1_e = R_I_1' R_I_e (combinations 1 -> 3 and 2 -> 4)."""
    x = bent_state(8)
    R_1_e = base_rotation(x[3:7]).T @ end_effector_pose(P, x[0:3], x[3:7], x[7:15])[0]
    rotate = np.kron(np.eye(2), R_1_e)
    a = {k: allocate(ThrustAllocation.for_combination(k), x)["a_c"] for k in (1, 2, 3, 4)}
    np.testing.assert_allclose(a[3], rotate @ a[1], atol=1e-15)
    np.testing.assert_allclose(a[4], rotate @ a[2], atol=1e-15)
    # the angular part is the end-effector's in every combination; the linear part follows the velocity
    np.testing.assert_allclose(a[1][3:], a[2][3:], atol=1e-15)
    v_1, v_e = x[15:18], end_effector_twist(P, x[7:15], x[15:29])[:3]
    np.testing.assert_allclose(a[4][:3], -np.array([0.2, 0.1, 0.1]) * (v_1 - [0.5, 0, 0]), atol=1e-15)
    np.testing.assert_allclose(a[1][:3], -np.array([0.2, 0.1, 0.1]) * (v_e - [0.5, 0, 0]), atol=1e-15)
    assert a[1][3] == 0.0  # diag(0, 1, 1) of (5.21): no roll acceleration is asked


def test_no_error_asks_for_no_thrust():
    x = np.zeros(29)
    x[3] = 1.0
    x[15] = 0.5  # straight, level, on course at u_d
    for k in (1, 2, 3, 4):
        out = ThrustAllocation.for_combination(k).compute_outputs(
            0.0, {"x": x, "x_ref_I": np.array([1.0, 0, 0]), "omega_ref_e": np.zeros(3), "alpha_ref_e": np.zeros(3)})
        np.testing.assert_allclose(out["u"], 0.0, atol=1e-15)


def test_turning_right_pushes_the_left_longitudinal_thruster_harder():
    """Straight robot, reference to the right (-y): with longitudinal thrusters only, the left one
    (thruster 4, at y = +0.1) pushes more than the right one (thruster 3)."""
    x = np.zeros(29)
    x[3] = 1.0
    x[15] = 0.5
    out = ThrustAllocation.for_combination(1, thrusters="longitudinal").compute_outputs(
        0.0, {"x": x, "x_ref_I": np.array([0.95, -np.sqrt(1 - 0.95**2), 0]), "omega_ref_e": np.zeros(3),
              "alpha_ref_e": np.zeros(3)})
    assert out["a_c"][5] < 0.0 and out["u"][3] > out["u"][2]


@pytest.mark.parametrize("velocity_of", ["end", "base"])
def test_surge_pi_on_the_longitudinal_thrusters(velocity_of):
    block = SurgeControl(velocity_of=velocity_of)
    block.initialize(0.0)
    x = bent_state(2)
    surge = x[15] if velocity_of == "base" else end_effector_twist(P, x[7:15], x[15:29])[0]
    out = block.compute_outputs(0.0, {"x": x})
    assert out["surge"][0] == pytest.approx(surge, rel=1e-14)
    np.testing.assert_allclose(out["u"][LONGITUDINAL], -100.0 * (surge - 0.5), rtol=1e-14)
    np.testing.assert_array_equal(out["u"][~LONGITUDINAL], 0.0)
    for k in range(10):
        block.do_step(0.01 * k, 0.01, {"x": x})
    snap = block.get_state()
    assert snap["integral"] == pytest.approx(0.1 * (surge - 0.5), rel=1e-12)
    np.testing.assert_allclose(block.compute_outputs(0.1, {"x": x})["u"][LONGITUDINAL],
                               -100.0 * (surge - 0.5) - 5.0 * snap["integral"], rtol=1e-13)
    block.do_step(0.1, 0.01, {"x": x})
    block.set_state(snap)
    assert block.get_state() == snap


def test_allocation_integral_enters_the_surge_acceleration_only():
    block = ThrustAllocation.for_combination(4)
    block.initialize(0.0)
    x = bent_state(3)
    before = allocate(block, x)["a_c"]
    block.set_state({"integral": 2.0})
    after = allocate(block, x)["a_c"]
    np.testing.assert_allclose(after - before, [-0.02, 0, 0, 0, 0, 0], atol=1e-15)


def test_bad_parameters_are_named():
    with pytest.raises(BlockError, match="combination"):
        ThrustAllocation.for_combination(0)
    with pytest.raises(BlockError, match="forces_wrt"):
        ThrustAllocation(forces_wrt="tail")
    with pytest.raises(BlockError, match="thrusters"):
        ThrustAllocation(thrusters="some")
    with pytest.raises(BlockError, match="velocity_of"):
        SurgeControl(velocity_of="middle")
    with pytest.raises(BlockError, match="K_lin_P"):
        ThrustAllocation(K_lin_P=(0.2, 0.1))
    with pytest.raises(BlockError, match="longitudinal"):
        SurgeControl(params=UsmParams(thruster_directions=((0, 0, 1),) * 7))
    with pytest.raises(BlockError, match="integral"):
        SurgeControl().set_state({})
