"""A robot file may give one radius per link (docs/robots.md, "Links"). The radius
enters the rigid-body inertia (4.16) and its rod placement (SPEC 2.1), the added mass (4.17) and the
damping (SPEC 2.3) of its own link only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.runs.runner import run_file
from components.usm import dynamics as Dyn
from components.usm import kinematics as K
from components.usm.damping import link_damping_kernel
from components.usm.link_model import added_mass_matrix, rigid_body_matrix
from components.usm.params import UsmParams, UsmParamsError, load_params
from components.usm.rk4 import rk4_step_kernel
from components.usm.so3 import skew

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
BUILT_IN = UsmParams()
LINK_3_RADIUS = 0.11  # [m], link 3 (index 2) fatter than the 0.085 m of the others
MIXED = UsmParams(radius=[0.085, 0.085, LINK_3_RADIUS, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085])


def random_state(P, seed):
    """A plant state x with a random unit quaternion, joint angles and velocities."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return np.concatenate(
        [rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-0.5, 0.5, P.n_joints), rng.normal(0, 0.3, P.n_dof)]
    )


def open_loop_trace(P, x0, steps=200, h=1e-3):
    """RK4 (the plant's compiled step) with constant thrust and joint torques, one state per step."""
    u, tau = np.linspace(-20.0, 20.0, P.n_thrusters), np.linspace(-3.0, 3.0, P.n_joints)
    states = [x0]
    for _ in range(steps):
        states.append(rk4_step_kernel(states[-1], u, tau, h, 1, P.arrays))
    return np.array(states)


# ----- the per-link form with equal radii is the one-number form, bit for bit ---------------------
@pytest.mark.parametrize("radius", [[0.085] * 9, (0.085,), [0.085]])
def test_equal_per_link_radii_give_the_built_in_link_model_bit_for_bit(radius):
    P = UsmParams(radius=radius)
    assert P.link_radii == BUILT_IN.link_radii == (0.085,) * 9
    for name, a, b in zip(P.arrays._fields, P.arrays, BUILT_IN.arrays):
        assert np.array_equal(a, b), name


def test_equal_per_link_radii_give_the_built_in_open_loop_trace_bit_for_bit():
    x0 = random_state(BUILT_IN, 3)
    per_link, built_in = open_loop_trace(UsmParams(radius=[0.085] * 9), x0), open_loop_trace(BUILT_IN, x0)
    np.testing.assert_array_equal(per_link, built_in)
    assert np.abs(built_in[-1] - x0).max() > 1e-3  # it moved


def test_a_robot_file_with_equal_per_link_radii_gives_the_built_in_closed_loop_trace_bit_for_bit(tmp_path):
    """The plant and every controller model read the file (docs/robots.md): 1 s of 6.2-linear (~1 s)."""
    robot = tmp_path / "per-link.toml"
    robot.write_text("radius = [0.085, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085]\n")
    file_run, _ = run_file(DIAGRAM, scenario="6.2-linear", overrides={"robot": str(robot)}, t_end=1.0)
    built_in, _ = run_file(DIAGRAM, scenario="6.2-linear", t_end=1.0)
    assert file_run.signals == built_in.signals
    for signal in built_in.signals:
        np.testing.assert_array_equal(file_run[signal], built_in[signal], err_msg=signal)
    assert np.ptp(built_in["plant.theta"]) > 0.0


# ----- another radius on link 3 changes link 3 only ----------------------------------------------
def test_a_fatter_link_3_changes_its_inertia_and_added_mass_only():
    A, B, i = MIXED.arrays, BUILT_IN.arrays, 2
    m, l, d = MIXED.link_masses[i], MIXED.link_lengths[i], MIXED.cg_below_cb
    M_A = added_mass_matrix(l, LINK_3_RADIUS, MIXED.rho, MIXED.C_a, MIXED.alpha)
    np.testing.assert_array_equal(A.MA_links[i], M_A)
    np.testing.assert_allclose(A.MA_links[i], (LINK_3_RADIUS / 0.085) ** 2 * B.MA_links[i], rtol=1e-14)
    np.testing.assert_array_equal(A.M_links[i], rigid_body_matrix(m, l, LINK_3_RADIUS, d) + M_A)
    # the rod of SPEC 2.1 lies at z = -r: a fatter link carries a lighter rod, its CG stays at z = -d
    fat, thin = rigid_body_matrix(m, l, LINK_3_RADIUS, d), rigid_body_matrix(m, l, 0.085, d)
    np.testing.assert_allclose(fat[3:, :3], m * skew(np.array([l / 2, 0.0, -d])), rtol=1e-15)
    np.testing.assert_array_equal(fat[:, :3], thin[:, :3])
    assert fat[3, 3] > thin[3, 3]  # the roll inertia grows with r
    others = [k for k in range(9) if k != i]
    for name in ("M_links", "MA_links", "hydro"):
        np.testing.assert_array_equal(getattr(A, name)[others], getattr(B, name)[others], err_msg=name)
        assert not np.array_equal(getattr(A, name)[i], getattr(B, name)[i]), name
    for name in ("lengths", "G_links", "thruster_wrench", "gamma0"):  # no radius in hydrostatics or thrust
        np.testing.assert_array_equal(getattr(A, name), getattr(B, name), err_msg=name)


def test_a_fatter_link_3_has_the_damping_of_the_single_radius_kernel_with_its_radius():
    """D zeta = sum_i J_i' d_i(J_i zeta): link 3's d_3 from the one-radius robot of radius 0.11 m,
    the other links' from the 0.085 m robot."""
    x = random_state(MIXED, 7)
    theta, zeta = x[7:15], x[15:]
    J = K.link_jacobians(MIXED, theta)
    fat = UsmParams(radius=LINK_3_RADIUS)
    expected, d = np.zeros(14), np.empty(6)
    for i in range(9):
        link_damping_kernel(J[i] @ zeta, MIXED.link_lengths[i], (fat if i == 2 else BUILT_IN).arrays.hydro[i], 10, d)
        expected += J[i].T @ d
    D_zeta = Dyn.damping_vector(MIXED, theta, zeta)
    np.testing.assert_allclose(D_zeta, expected, rtol=1e-12, atol=1e-12)
    assert np.abs(D_zeta - Dyn.damping_vector(BUILT_IN, theta, zeta)).max() > 1e-3
    # the link's own kernel row is the one-radius robot's row
    np.testing.assert_array_equal(MIXED.arrays.hydro[2], fat.arrays.hydro[2])


def test_a_robot_file_reads_the_per_link_radii(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(f"radius = [0.085, 0.085, {LINK_3_RADIUS}, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085]\n")
    P = load_params(path)
    assert P == MIXED and P.link_radii[2] == LINK_3_RADIUS
    for name, a, b in zip(P.arrays._fields, P.arrays, MIXED.arrays):
        assert np.array_equal(a, b), name


# ----- bad radii are named ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "radius, message",
    [
        ([0.085] * 8, r"UsmParams.radius: expected 1 or n_links = 9 values .* got 8"),
        ([0.085, 0.085], r"UsmParams.radius: expected 1 or n_links = 9 values .* got 2"),
        ([], r"UsmParams.radius: expected 1 or n_links = 9 values .* got 0"),
        ([0.085, 0.085, 0.0, 0.085, 0.085, 0.085, 0.085, 0.085, 0.085], r"UsmParams.radius: must be positive, link 3"),
        ([0.085] * 8 + [-0.1], r"UsmParams.radius: must be positive, link 9"),
        ([0.085] * 4 + [float("nan")] + [0.085] * 4, r"UsmParams.radius: must be a finite number .* link 5"),
        ([float("inf")], r"UsmParams.radius: must be a finite number"),
        ([0.085] * 8 + ["wide"], r"UsmParams.radius: must be a finite number .* link 9"),
        ([True] * 9, r"UsmParams.radius: must be a finite number"),
        (-0.085, r"UsmParams.radius: must be positive"),
        (float("nan"), r"UsmParams.radius: must be a finite number"),
        ("0.085", r"UsmParams.radius: must be a finite number"),
        ([0.085] * 2 + [0.04] + [0.085] * 6, r"UsmParams.cg_below_cb: 0.0425 m is deeper than link 3's radius 0.04"),
    ],
)
def test_bad_radii_are_rejected_naming_radius(radius, message):
    with pytest.raises(UsmParamsError, match=message):
        UsmParams(radius=radius)


def test_a_bad_radius_list_in_a_robot_file_names_radius_and_the_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("radius = [0.085, 0.085, 0.085]\n")
    with pytest.raises(UsmParamsError, match=r"UsmParams.radius: expected 1 or n_links = 9 values.*robot.toml"):
        load_params(path)
