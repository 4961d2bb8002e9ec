"""The plant's RK4 step in one compiled call: the framework's ``cosim.integrators.RK4``, bit for bit.

Same stages and order of floating-point operations as ``RK4.step``, with the quaternion
renormalised after every substep as ``SnakeModel.project_state`` does. Saves the Python overhead
of four derivative calls and the stage arithmetic (about a quarter of a plant step).
``plant_step_kernel`` also evaluates the plant's outputs at the new state in the same call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from components.usm.dynamics import derivative_work, state_derivative_into
from components.usm.kinematics import plant_outputs_kernel


@njit(cache=True)
def normalize_quaternion(x):
    """x[3:7] /= |x[3:7]| in place, summing the squares left to right."""
    norm = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] = x[i] / norm


@njit(cache=True)
def rk4_step_kernel(x, u, tau, h, substeps, model):
    """The state after ``substeps`` classical RK4 substeps of h/substeps [s] with u, tau held;
    ``model`` is the ``LinkModel`` (``UsmParams.arrays``)."""
    n = x.shape[0]
    dt = h / substeps
    half = 0.5 * dt
    sixth = dt / 6.0
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    stage = np.empty(n)
    work = derivative_work(model.lengths.shape[0])
    x = x.copy()
    for _ in range(substeps):
        state_derivative_into(x, u, tau, model, work, k1)
        for i in range(n):
            stage[i] = x[i] + half * k1[i]
        state_derivative_into(stage, u, tau, model, work, k2)
        for i in range(n):
            stage[i] = x[i] + half * k2[i]
        state_derivative_into(stage, u, tau, model, work, k3)
        for i in range(n):
            stage[i] = x[i] + dt * k3[i]
        state_derivative_into(stage, u, tau, model, work, k4)
        for i in range(n):
            x[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        normalize_quaternion(x)
    return x


@njit(cache=True)
def plant_step_kernel(x, u, tau, h, substeps, model, out):
    """``rk4_step_kernel``, and the plant outputs [x, p_e_I, q_e, nu_e] of the new state into ``out``
    (``kinematics.plant_outputs_kernel``): the whole 1 kHz work of the plant in one call."""
    x_next = rk4_step_kernel(x, u, tau, h, substeps, model)
    plant_outputs_kernel(model.lengths, model.axes, x_next, out)
    return x_next
