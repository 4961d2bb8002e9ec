"""Blocks and initial states of the path-following diagram that are not controllers of chapter 5."""

from __future__ import annotations

import numpy as np

from cosim import Block
from cosim.block import as_signal
from components.attitude.error_geometry import reduced_attitude_error
from components.usm.kinematics import base_rotation
from components.usm.so3 import axis_rotation, rot_to_quat


class FixedJointReference(Block):
    """A constant joint reference ``theta_ref`` [rad] in place of direction control (thesis 7.6.1,
    7.6.2), which still reports the end-effector's pointing error ``phi`` (3.6) [rad] with respect to
    the guidance direction ``x_ref_I``. Inputs: ``q_e`` (4), ``x_ref_I`` (3)."""

    def __init__(self, name: str, theta_ref: np.ndarray, *, period: float | None):
        super().__init__(name, period=period)
        self.theta_ref = np.asarray(self.add_parameter("theta_ref", np.asarray(theta_ref, float), unit="rad",
                                                       description="the fixed joint references"))
        self.add_input("q_e", 4, description="end-effector quaternion [eta, eps]", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("x_ref_I", 3, description="reference direction (5.2)", default=[1.0, 0.0, 0.0])
        self.add_output("theta_ref", self.theta_ref.size, unit="rad", description="joint references", depends_on=())
        self.add_output("phi", 1, unit="rad", description="end-effector pointing error (3.6)")

    def parameters_changed(self) -> None:
        self.theta_ref = as_signal(self.parameter("theta_ref"), self.theta_ref.size, f"block '{self.name}' theta_ref")

    def compute_outputs(self, t, u):
        R_I_e = base_rotation(u["q_e"])
        return {"theta_ref": self.theta_ref.copy(),
                "phi": np.array([reduced_attitude_error(R_I_e.T @ u["x_ref_I"]).phi])}


def heading_quaternion(heading_deg: float) -> np.ndarray:
    """The base quaternion of a level robot turned by ``heading_deg`` [deg] about the inertial z-axis."""
    return rot_to_quat(axis_rotation(2, np.deg2rad(heading_deg)))
