"""Integral line-of-sight (ILOS) compensation of the cross-track errors.

The guidance (5.1) ``mu = u_d e1 - K (e_p + e_bias_p)`` points the end-effector at an angle
``atan(k_e (e + b) / u_d) = atan((e + b) / Delta)`` from the path in each cross-track channel, with the
look-ahead distance ``Delta = u_d / k_e`` (thesis 5.2). Under a constant ocean current, or any other
constant disturbance of the direction of motion, the proportional law leaves a steady cross-track error.
The integral LOS law of Borhaug, Pavlov and Pettersen (CDC 2008, the thesis's [8]) for surface vessels,
extended to 3D by Caharija et al. (the thesis's [10]) and used for underwater snake robots by Kelasidi,
Pettersen and Gravdahl (IEEE T-RO 2017, the thesis's [16]), adds the integral of the cross-track error
inside the arctangent,

    psi_los = -atan((e + sigma e_int) / Delta),
    e_int_dot = Delta e / ((e + sigma e_int)^2 + Delta^2),

per channel (y and z of the path frame). In the vector guidance that is the bias
``b = sigma e_int`` [m] added to the error (``e_bias_p``). The denominator shrinks the integration far
from the path (less wind-up during the approach); near the path ``b_dot ~ (sigma / Delta) e``. The
integral gain ``sigma`` [m/s] is the speed at which the bias can grow; a channel with ``sigma = 0`` has
no integral action. The steady state of the closed loop has ``e = 0`` with ``b`` the bias that the
disturbance needs (docs/controllers.md, "Current compensation").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.core.block import Block
from cosim.errors import BlockError


def channel_values(value: Any, what: str, unit: str) -> np.ndarray:
    """[y, z] from a scalar or two non-negative finite values; ValueError naming ``what``."""
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.size == 1:
        v = np.repeat(v, 2)
    if v.size != 2 or not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise ValueError(
            f"{what}: expected one or two (y, z) non-negative values [{unit}], got {np.asarray(value).tolist()}"
        )
    return v


def ilos_rate(e: np.ndarray, e_int: np.ndarray, sigma: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """e_int_dot = Delta e / ((e + sigma e_int)^2 + Delta^2) [1] per channel (Borhaug et al. 2008)."""
    return delta * e / ((e + sigma * e_int) ** 2 + delta**2)


class IntegralLos(Block):
    """The ILOS integrators of the module docstring as a sampled block.

    Input: ``e_p`` (3, m) the end-effector's position error in the path frame (along-track first; from
    the guidance). Output (no direct feedthrough, the state only): ``e_bias_p`` (3, m) =
    [0, sigma_y e_int,y, sigma_z e_int,z], to the guidance. State ``e_int`` (2, s): the integrals,
    forward Euler over each sample period (held input, as the guidance's sampling).
    Parameters: ``sigma`` (m/s, scalar or (y, z)), ``lookahead`` Delta (m, scalar or (y, z), positive:
    u_d / k_e of the guidance), ``period`` (s; None: every master step).
    """

    def __init__(
        self, name: str = "compensation", *, sigma: Any = 0.1, lookahead: Any = 15.0, period: float | None = 0.01
    ):
        super().__init__(name, period=period)
        self.add_parameter("sigma", sigma, unit="m/s", description="ILOS integral gain: scalar or (y, z)")
        self.add_parameter(
            "lookahead", lookahead, unit="m", description="look-ahead distance u_d/k_e: scalar or (y, z)"
        )
        self.add_input("e_p", 3, unit="m", description="end-effector position error, path frame")
        self.add_output("e_bias_p", 3, unit="m", description="bias sigma e_int added to e_p in (5.1)", depends_on=())
        self.e_int = np.zeros(2)
        self.declare_state("e_int")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        try:
            self.sigma = channel_values(self.parameter("sigma"), "sigma", "m/s")
            self.delta = channel_values(self.parameter("lookahead"), "lookahead", "m")
        except ValueError as exc:
            raise BlockError(f"block '{self.name}' parameter {exc}") from None
        if np.any(self.delta <= 0.0):
            raise BlockError(
                f"block '{self.name}' parameter lookahead: must be positive [m], got {self.delta.tolist()}"
            )

    def initialize(self, t0: float) -> None:
        self.e_int = np.zeros(2)

    def compute_outputs(self, t, u):
        return {"e_bias_p": np.concatenate([[0.0], self.sigma * self.e_int])}

    def do_step(self, t, h, u):
        e = np.asarray(u["e_p"], dtype=float)[1:]
        self.e_int = self.e_int + h * ilos_rate(e, self.e_int, self.sigma, self.delta)
