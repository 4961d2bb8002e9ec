"""The ocean current in the plant (docs/plant.md, "Ocean current"): added mass and damping see each
link's velocity relative to a constant irrotational current (Fossen 2011, sec. 10.3).

The checks are physics the formulation must obey, each of which a wrong term breaks: in the frame
that moves with the current (an inertial frame) the robot is the robot in still water (Galilean
invariance, which also needs M_A's share of d/dt of the current in the link frames); a robot at rest
in the water drifts with it; relative-velocity damping dissipates the energy of the relative motion
and, without damping, that energy is conserved.
"""

import dataclasses

import numpy as np
import pytest

from cosim.errors import BlockError
from components.snake_model import SnakeModel
from components.usm import dynamics as Dyn
from components.usm.params import UsmParams, UsmParamsError
from components.usm.rk4 import rk4_step_kernel
from components.usm.so3 import quat_to_rot

CURRENT_I = np.array([0.15, -0.2, 0.05])  # [m/s]
P_STILL = UsmParams()
P_CURRENT = UsmParams(current_I=tuple(CURRENT_I))


def random_state(P, seed, speed=0.3):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return np.concatenate(
        [
            rng.normal(size=3),
            q / np.linalg.norm(q),
            rng.uniform(-1.0, 1.0, P.n_joints),
            speed * rng.normal(size=P.n_dof),
        ]
    )


def current_twist(P, x, current_I):
    """zeta_c: the generalized velocity of drifting with the current, [R_I_1' v_c; 0; 0] (each link then
    moves at [R_I_i' v_c; 0])."""
    zeta_c = np.zeros(P.n_dof)
    zeta_c[:3] = quat_to_rot(x[3:7] / np.linalg.norm(x[3:7])).T @ current_I
    return zeta_c


def with_zeta(P, x, zeta):
    return np.concatenate([x[: 7 + P.n_joints], zeta])


def simulate(P, x0, duration, h=1e-3, u=None, tau=None):
    """RK4 (the plant's compiled step) with constant inputs, zero by default."""
    u = np.zeros(P.n_thrusters) if u is None else u
    tau = np.zeros(P.n_joints) if tau is None else tau
    steps = int(round(duration / h))
    x = rk4_step_kernel(x0, u, tau, steps * h, steps, P.arrays)
    return x, steps * h


def relative_kinetic_energy(P, x):
    """1/2 zeta_r' M zeta_r with zeta_r = zeta - zeta_c [J]."""
    theta, zeta = x[7 : 7 + P.n_joints], x[7 + P.n_joints :]
    zeta_r = zeta - current_twist(P, x, np.array(P.current_I))
    return 0.5 * zeta_r @ Dyn.mass_matrix(P, theta) @ zeta_r


@pytest.mark.parametrize(
    "P", [P_CURRENT, UsmParams(current_I=tuple(CURRENT_I), rigid_inertia_scale=2.0)], ids=["s1", "s2"]
)
def test_in_the_frame_moving_with_the_current_the_robot_is_the_robot_in_still_water(P):
    """x_c(t) from x0 in the current equals the still-water x(t) from the relative start, shifted by v_c t."""
    x0 = random_state(P, 3)
    x_current, t = simulate(P, x0, 3.0, u=np.linspace(-5, 5, 7), tau=np.linspace(1, -1, 8))
    still = dataclasses.replace(P, current_I=(0.0, 0.0, 0.0))
    x0_relative = with_zeta(P, x0, x0[15:] - current_twist(P, x0, CURRENT_I))
    x_still, _ = simulate(still, x0_relative, 3.0, u=np.linspace(-5, 5, 7), tau=np.linspace(1, -1, 8))
    np.testing.assert_allclose(x_current[:3] - CURRENT_I * t, x_still[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(x_current[3:15], x_still[3:15], rtol=0, atol=1e-9)
    zeta_r = x_current[15:] - current_twist(P, x_current, CURRENT_I)
    np.testing.assert_allclose(zeta_r, x_still[15:], rtol=0, atol=1e-9)
    assert np.abs(x_still[15:] - x0_relative[15:]).max() > 0.05  # the robot did manoeuvre


def test_a_robot_at_rest_in_the_water_drifts_with_the_current():
    """Neutrally buoyant, straight, level, no thrust or torque, relative velocity zero at t = 0: the
    relative velocity stays zero and the absolute velocity equals the current."""
    x0 = np.zeros(P_CURRENT.n_state)
    x0[3] = 1.0
    x0[15:] = current_twist(P_CURRENT, x0, CURRENT_I)
    x1, t = simulate(P_CURRENT, x0, 20.0)
    np.testing.assert_allclose(x1[15:] - current_twist(P_CURRENT, x1, CURRENT_I), 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(quat_to_rot(x1[3:7]) @ x1[15:18], CURRENT_I, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x1[:3], CURRENT_I * t, rtol=0, atol=1e-10)


def test_a_robot_at_rest_over_ground_is_carried_off_by_the_current():
    """Held still over ground and let go, drag accelerates it towards the current's velocity."""
    x0 = np.zeros(P_CURRENT.n_state)
    x0[3] = 1.0
    x1, _ = simulate(P_CURRENT, x0, 60.0)
    v_I = quat_to_rot(x1[3:7]) @ x1[15:18]
    assert np.linalg.norm(v_I - CURRENT_I) < 0.25 * np.linalg.norm(CURRENT_I)
    assert v_I @ CURRENT_I > 0.75 * CURRENT_I @ CURRENT_I


@pytest.mark.parametrize("seed", range(4))
def test_relative_velocity_damping_is_passive(seed):
    """zeta_r' D zeta >= 0: the damping force takes power out of the motion relative to the water
    (it would not for the absolute velocity: a robot held in a current is pushed, zeta' D = 0)."""
    x = random_state(P_CURRENT, seed)
    q, theta, zeta = x[3:7], x[7:15], x[15:]
    zeta_r = zeta - current_twist(P_CURRENT, x, CURRENT_I)
    D = Dyn.damping_vector(P_CURRENT, theta, zeta, q=q)
    assert zeta_r @ D > 0.0
    held = Dyn.damping_vector(P_CURRENT, theta, np.zeros(14), q=q)  # at rest over ground, in the current
    assert np.abs(held).max() > 1.0  # the current pushes
    np.testing.assert_allclose(Dyn.damping_vector(P_STILL, theta, zeta_r), D, rtol=1e-12, atol=1e-12)


def test_relative_energy_is_conserved_without_damping_and_dissipated_with_it():
    P = UsmParams(current_I=tuple(CURRENT_I), hydrostatics=False, damping=False)
    x0 = random_state(P, 7)
    E0 = relative_kinetic_energy(P, x0)
    x1, _ = simulate(P, x0, 5.0)
    assert abs(relative_kinetic_energy(P, x1) - E0) < 1e-8 * E0
    damped = dataclasses.replace(P, damping=True)
    energies = [E0]
    x = x0
    for _ in range(5):
        x, _ = simulate(damped, x, 1.0)
        energies.append(relative_kinetic_energy(damped, x))
    assert np.all(np.diff(energies) < 0.0)
    assert energies[-1] < 0.5 * E0


def test_zero_current_is_the_still_water_model_bit_for_bit():
    x = random_state(P_STILL, 5)
    u, tau = np.linspace(-3, 3, 7), np.linspace(2, -2, 8)
    explicit = UsmParams(current_I=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(Dyn.state_derivative(explicit, x, u, tau), Dyn.state_derivative(P_STILL, x, u, tau))
    # and a current does change the model (the switch is not dead)
    assert np.abs(Dyn.state_derivative(P_CURRENT, x, u, tau) - Dyn.state_derivative(P_STILL, x, u, tau)).max() > 1e-3


def test_the_plant_block_takes_the_current_and_names_a_bad_one():
    plant = SnakeModel("plant", current_I=[0.0, 0.2, 0.0])
    assert plant.P.current_I == (0.0, 0.2, 0.0)
    plant.set_parameter("current_I", np.array([0.1, 0.0, 0.0]))
    assert plant.P.current_I == (0.1, 0.0, 0.0)
    with pytest.raises(BlockError, match="current_I"):
        SnakeModel("plant", current_I=[0.0, 0.2])
    with pytest.raises(UsmParamsError, match="current_I"):
        UsmParams(current_I=(0.0, np.nan, 0.0))
