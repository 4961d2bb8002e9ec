"""ConeReference: a reference direction sweeping a cone at a constant rate, with its derivatives."""

from __future__ import annotations

import numpy as np

from cosim.core.block import Block
from cosim.portable import sincos


class ConeReference(Block):
    """``x_ref_I(t) = [cos b, sin b cos(w t + c), sin b sin(w t + c)]``: a unit vector at half-angle
    ``b`` about the inertial x-axis, turning at ``w`` (a time-varying reference for (3.9)).

    Outputs (no inputs): ``x_ref_I`` (3), ``x_ref_dot_I`` (3, 1/s), ``x_ref_ddot_I`` (3, 1/s^2),
    the exact first and second time derivatives.
    Parameters: ``half_angle`` (rad), ``rate`` (rad/s), ``phase`` (rad).
    """

    def __init__(self, name: str = "reference", *, half_angle: float = 0.5, rate: float = 0.3, phase: float = 0.0):
        super().__init__(name)
        self.add_parameter("half_angle", float(half_angle), unit="rad", description="cone half-angle b")
        self.add_parameter("rate", float(rate), unit="rad/s", description="sweep rate w about the x-axis")
        self.add_parameter("phase", float(phase), unit="rad", description="sweep angle c at t = 0")
        self.add_output("x_ref_I", 3, description="reference direction in I", depends_on=())
        self.add_output("x_ref_dot_I", 3, unit="1/s", description="its time derivative", depends_on=())
        self.add_output("x_ref_ddot_I", 3, unit="1/s2", description="its second time derivative", depends_on=())

    def compute_outputs(self, t, u):
        b, w = self.parameter("half_angle"), self.parameter("rate")
        angle = w * t + self.parameter("phase")
        s, c = sincos(angle)  # cosim.portable's: the same bits on every machine
        radius, cos_b = sincos(b)
        return {
            "x_ref_I": np.array([cos_b, radius * c, radius * s]),
            "x_ref_dot_I": np.array([0.0, -radius * w * s, radius * w * c]),
            "x_ref_ddot_I": np.array([0.0, -radius * w * w * c, -radius * w * w * s]),
        }
