"""Chain kinematics (4.1)-(4.9), (4.26)-(4.31) against independent constructions and finite differences."""

import numpy as np
import pytest
from scipy.linalg import expm

from components.usm import kinematics as K
from components.usm.params import UsmParams
from components.usm.so3 import axis_rotation, quat_to_rot, rot_to_quat, skew, unit_quaternion

P9 = UsmParams()


def random_configuration(P, seed):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-1.2, 1.2, P.n_joints), rng.normal(size=P.n_dof)


def homogeneous(R, p):
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R, p
    return H


def poses_by_matrix_products(P, p_1_I, q, theta):
    """H_{i+1} = H_i A_i(0) [R(lambda_i, theta_i), 0; 0, 1] (4.2)-(4.3) with 4x4 matrices."""
    H = [homogeneous(quat_to_rot(q), p_1_I)]
    for j, axis in enumerate(P.joint_axes):
        H.append(
            H[-1]
            @ homogeneous(np.eye(3), [P.link_lengths[j], 0, 0])
            @ homogeneous(axis_rotation(axis, theta[j]), np.zeros(3))
        )
    return H


def body_twist(H_minus, H_plus, H, eps):
    """nu = vee(H^-1 H_dot) by central differences: [R' p_dot; vee(R' R_dot)]."""
    Hd = np.linalg.inv(H) @ (H_plus - H_minus) / (2 * eps)
    return np.array([Hd[0, 3], Hd[1, 3], Hd[2, 3], Hd[2, 1], Hd[0, 2], Hd[1, 0]])


def moved(P, p_1_I, q, theta, zeta, t):
    """Poses after moving for time t with constant base twist and joint rates."""
    nu_hat = np.zeros((4, 4))
    nu_hat[:3, :3], nu_hat[:3, 3] = skew(zeta[3:6]), zeta[:3]
    H1 = homogeneous(quat_to_rot(q), p_1_I) @ expm(t * nu_hat)
    H = [H1]
    th = theta + t * zeta[6:]
    for j, axis in enumerate(P.joint_axes):
        H.append(
            H[-1]
            @ homogeneous(np.eye(3), [P.link_lengths[j], 0, 0])
            @ homogeneous(axis_rotation(axis, th[j]), np.zeros(3))
        )
    return H


@pytest.mark.parametrize("seed", range(3))
def test_link_poses_equal_the_product_of_joint_transforms(seed):
    p, q, theta, _ = random_configuration(P9, seed)
    R_I, p_I = K.link_poses(P9, p, q, theta)
    for i, H in enumerate(poses_by_matrix_products(P9, p, q, theta)):
        np.testing.assert_allclose(R_I[i], H[:3, :3], atol=1e-13)
        np.testing.assert_allclose(p_I[i], H[:3, 3], atol=1e-13)


def test_end_effector_of_the_straight_robot_is_at_the_total_length():
    R_I_e, p_e_I = K.end_effector_pose(P9, [1.0, 2.0, -5.0], [1, 0, 0, 0], np.zeros(8))
    np.testing.assert_allclose(p_e_I, [1.0 + 3.3, 2.0, -5.0], atol=1e-13)
    np.testing.assert_allclose(R_I_e, np.eye(3), atol=1e-15)
    # rotated +90 deg about z (SPEC 6.3a): the head points along +y
    c = np.sqrt(0.5)
    _, p_e_I = K.end_effector_pose(P9, [0.0, 10.0, -5.0], [c, 0, 0, c], np.zeros(8))
    np.testing.assert_allclose(p_e_I, [0.0, 13.3, -5.0], atol=1e-12)


@pytest.mark.parametrize("P", [P9, UsmParams.chain(5)], ids=["n9", "n5"])
@pytest.mark.parametrize("seed", range(3))
def test_jacobians_give_the_body_twists_of_the_moving_chain(P, seed):
    p, q, theta, zeta = random_configuration(P, seed)
    eps = 1e-6
    H_plus, H_minus = moved(P, p, q, theta, zeta, eps), moved(P, p, q, theta, zeta, -eps)
    H = poses_by_matrix_products(P, p, q, theta)
    J = K.link_jacobians(P, theta)
    nu = K.link_twists(P, theta, zeta)
    for i in range(P.n_links):
        expected = body_twist(H_minus[i], H_plus[i], H[i], eps)
        np.testing.assert_allclose(J[i] @ zeta, expected, atol=1e-7)
        np.testing.assert_allclose(nu[i], J[i] @ zeta, atol=1e-12)
    # the end-effector twist (4.28) is the body twist of H_e = H_n A_e
    A_e = homogeneous(np.eye(3), [P.link_lengths[-1], 0, 0])
    nu_e = body_twist(H_minus[-1] @ A_e, H_plus[-1] @ A_e, H[-1] @ A_e, eps)
    np.testing.assert_allclose(K.end_effector_twist(P, theta, zeta), nu_e, atol=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_jacobian_rates_times_zeta_equal_finite_differences(seed):
    _, _, theta, zeta = random_configuration(P9, seed)
    eps = 1e-6
    J_dot = (K.link_jacobians(P9, theta + eps * zeta[6:]) - K.link_jacobians(P9, theta - eps * zeta[6:])) / (2 * eps)
    expected = np.einsum("iaz,z->ia", J_dot, zeta)
    np.testing.assert_allclose(K.link_jacobian_rates_times_zeta(P9, theta, zeta), expected, atol=1e-7)
    assert np.abs(expected).max() > 0.1  # a real test: the rates are not trivially zero


@pytest.mark.parametrize("seed", range(3))
def test_end_effector_jacobians_reproduce_the_twists_propagated_down_the_chain(seed):
    _, _, theta, zeta = random_configuration(P9, seed)
    nu = K.link_twists(P9, theta, zeta)
    zeta_e = np.concatenate([K.end_effector_twist(P9, theta, zeta), zeta[6:]])
    J_end = K.end_effector_jacobians(P9, theta)
    for i in range(P9.n_links):
        np.testing.assert_allclose(J_end[i] @ zeta_e, nu[i], atol=1e-12)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="theta"):
        K.link_jacobians(P9, np.zeros(7))
    with pytest.raises(ValueError, match="zeta"):
        K.link_twists(P9, np.zeros(8), np.zeros(13))
    with pytest.raises(ValueError, match="q"):
        K.link_poses(P9, np.zeros(3), np.zeros(4), np.zeros(8))
    with pytest.raises(ValueError, match="p_1_I"):
        K.link_poses(P9, [0.0, np.nan, 0.0], [1, 0, 0, 0], np.zeros(8))


@pytest.mark.parametrize("P", [P9, UsmParams.chain(3), UsmParams.chain(17)], ids=["n9", "n3", "n17"])
def test_allocation_free_plant_outputs_give_the_end_effector_state_bit_for_bit(P):
    """plant_outputs_kernel (one pose at a time, no arrays made) against the end-effector pose, its
    quaternion and twist by the public kernels (every link pose, the twists, fresh arrays) on random
    states, some with eta < 0 and turned far."""
    rng = np.random.default_rng(P.n_links)
    out = np.empty(P.n_state + 13)
    for _ in range(20):
        q = rng.normal(size=4)
        x = np.concatenate(
            [rng.normal(size=3), 1.3 * q, rng.uniform(-np.pi, np.pi, P.n_joints), rng.normal(size=P.n_dof)]
        )
        K.plant_outputs_kernel(P.arrays.lengths, P.arrays.axes, x, out)
        lengths, axes, nj = P.arrays.lengths, P.arrays.axes, P.n_joints
        theta = x[7 : 7 + nj].copy()
        R_I_1 = quat_to_rot(unit_quaternion(x[3:7]))
        R_I_e, p_e_I = K.end_effector_pose_kernel(lengths, axes, x[0:3].copy(), R_I_1, theta)
        nu_e = K.end_effector_twist_kernel(lengths, axes, theta, x[7 + nj :].copy())
        assert np.array_equal(out, np.concatenate([x, p_e_I, rot_to_quat(R_I_e), nu_e]))
