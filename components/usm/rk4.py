"""The plant's RK4 step in one compiled call: the framework's ``cosim.core.integrators.RK4``, bit for bit.

Same stages and order of floating-point operations as ``RK4.step``, with the quaternion
renormalised after every substep as ``SnakeModel.project_state`` does. Saves the Python overhead
of four derivative calls and the stage arithmetic (about a quarter of a plant step).
``plant_step_kernel`` also evaluates the plant's outputs at the new state in the same call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from components.usm.compiled import ModelWork
from components.usm.dynamics import derivative_work, state_derivative_into
from components.usm.kinematics import plant_outputs_into, plant_outputs_work


@njit(cache=True, error_model="numpy")  # x / |x| of a zero q: NaN (a non-finite output), as the array division gave
def normalize_quaternion(x):
    """x[3:7] /= |x[3:7]| in place, summing the squares left to right."""
    norm = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] = x[i] / norm


@njit(cache=True)
def rk4_work(n):
    """Work arrays of ``rk4_into`` for n links: the stages k1..k4 and the stage state (5, 2n+11),
    ``derivative_work(n)`` and (for ``plant_step_kernel``) ``kinematics.plant_outputs_work(n)``."""
    return np.empty((5, 2 * n + 11)), derivative_work(n), plant_outputs_work(n)


@njit(cache=True)
def rk4_step_kernel(x, u, tau, h, substeps, model):
    """The state after ``substeps`` classical RK4 substeps of h/substeps [s] with u, tau held;
    ``model`` is the ``LinkModel`` (``UsmParams.arrays``)."""
    return rk4_into(x, u, tau, h, substeps, model, rk4_work(model.lengths.shape[0]))


@njit(cache=True)
def rk4_into(x, u, tau, h, substeps, model, work):
    """``rk4_step_kernel`` with its work arrays ``work`` = ``rk4_work(n)``; returns a new state array."""
    n = x.shape[0]
    dt = h / substeps
    half = 0.5 * dt
    sixth = dt / 6.0
    stages, derivative, _ = work
    k1, k2, k3, k4, stage = stages[0], stages[1], stages[2], stages[3], stages[4]
    x = x.copy()
    for _ in range(substeps):
        state_derivative_into(x, u, tau, model, derivative, k1)
        for i in range(n):
            stage[i] = x[i] + half * k1[i]
        state_derivative_into(stage, u, tau, model, derivative, k2)
        for i in range(n):
            stage[i] = x[i] + half * k2[i]
        state_derivative_into(stage, u, tau, model, derivative, k3)
        for i in range(n):
            stage[i] = x[i] + dt * k3[i]
        state_derivative_into(stage, u, tau, model, derivative, k4)
        for i in range(n):
            x[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        normalize_quaternion(x)
    return x


@njit(cache=True)
def plant_model_work(model):
    """The ``ModelWork`` of a plant block: its ``LinkModel`` and ``rk4_work``."""
    return ModelWork(model, rk4_work(model.lengths.shape[0]))


@njit(cache=True)
def plant_step_kernel(x, u, tau, h, substeps, plant, out):
    """``rk4_step_kernel`` with the model and work arrays of ``plant`` (``plant_model_work``), and the
    plant outputs [x, p_e_I, q_e, nu_e] of the new state into ``out`` (``kinematics.plant_outputs_kernel``,
    with the work arrays of ``plant``): the whole 1 kHz work of the plant in one call."""
    model = plant.model
    x_next = rk4_into(x, u, tau, h, substeps, model, plant.work)
    plant_outputs_into(model.lengths, model.axes, x_next, plant.work[2], out)
    return x_next
