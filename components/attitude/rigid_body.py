"""RigidBody: the plant of thesis chapter 3, a rigid body turned by two body-axis torques."""

from __future__ import annotations

import numpy as np

from cosim.core.continuous import ContinuousBlock
from cosim.errors import BlockError
from cosim.portable import inverse, matvec, norm
from components.attitude.inertia import inertia_matrix
from components.usm.so3 import cross, quat_rate, quat_to_rot


class RigidBody(ContinuousBlock):
    """Attitude dynamics ``J omega_dot = f + H u`` (3.1) with ``f = -omega x J omega`` and
    ``H = [e2 e3]``, kinematics ``q_dot = T_q(q) omega`` (4.12), so that the reduced attitude
    ``x_I = R_I_b e1`` moves as (3.3).

    State ``[q (4), omega_b (3)]``; the quaternion is renormalised after every step.

    Inputs:
        ``u`` (2, N m): torques about the body axes e2, e3.
    Outputs (none depends directly on ``u``):
        ``q`` (4): attitude quaternion [eta, eps] of frame b in I;
        ``omega_b`` (3, rad/s): angular velocity in frame b;
        ``x_I`` (3): the reduced attitude R_I_b e1;
        ``f_b`` (3, N m): the remaining dynamics ``f`` of (3.1), the gyroscopic torque.
    Parameters:
        ``J`` (3 or 9 values, kg m^2): inertia (diagonal or row-major), symmetric positive definite;
        ``q0`` (4), ``omega0`` (3, rad/s): the initial state; plus the integrator parameters of
        ``ContinuousBlock``.
    """

    def __init__(
        self, name: str = "body", *, J=(1.0, 2.0, 1.5), q0=(1.0, 0.0, 0.0, 0.0), omega0=(0.0, 0.0, 0.0), **integrator
    ):
        super().__init__(name, **integrator)
        self.add_parameter(
            "J",
            np.asarray(J, dtype=float).reshape(-1),
            unit="kg m2",
            description="inertia about the body axes: 3 (diagonal) or 9 (row-major) values",
        )
        self.add_parameter("q0", np.asarray(q0, dtype=float), description="initial attitude quaternion [eta, eps]")
        self.add_parameter(
            "omega0", np.asarray(omega0, dtype=float), unit="rad/s", description="initial angular velocity in frame b"
        )
        self.add_input("u", 2, unit="N m", description="torques about body axes e2, e3")
        self.add_output("q", 4, description="attitude quaternion of b in I", depends_on=())
        self.add_output("omega_b", 3, unit="rad/s", description="angular velocity in b", depends_on=())
        self.add_output("x_I", 3, description="reduced attitude R_I_b e1", depends_on=())
        self.add_output("f_b", 3, unit="N m", description="gyroscopic torque -omega x J omega (3.1)", depends_on=())
        self.parameters_changed()

    def parameters_changed(self) -> None:
        super().parameters_changed()
        try:
            self.J = inertia_matrix(self.parameter("J"), what=f"block '{self.name}' parameter J")
        except ValueError as exc:
            raise BlockError(str(exc)) from None
        self.J_inv = inverse(self.J)
        q0 = np.asarray(self.parameter("q0"), dtype=float).reshape(-1)
        if q0.shape != (4,) or not np.isfinite(q0).all() or abs(norm(q0) - 1.0) > 1e-9:
            raise BlockError(f"block '{self.name}': q0 must be a unit quaternion of 4 values, got {q0.tolist()}")
        omega0 = np.asarray(self.parameter("omega0"), dtype=float).reshape(-1)
        if omega0.shape != (3,) or not np.isfinite(omega0).all():
            raise BlockError(f"block '{self.name}': omega0 must be 3 finite values, got {omega0.tolist()}")

    def initial_state(self) -> np.ndarray:
        return np.concatenate([self.parameter("q0"), self.parameter("omega0")]).astype(float)

    def gyroscopic_torque(self, omega_b: np.ndarray) -> np.ndarray:
        """``f = -omega_b x (J omega_b)`` [N m] of (3.1)."""
        return -cross(omega_b, matvec(self.J, omega_b))

    def derivatives(self, t, x, u):
        q, omega_b = x[:4], x[4:]
        torque_b = self.gyroscopic_torque(omega_b)
        torque_b[1:] += u["u"]  # + H u, H = [e2 e3]
        omega_dot = matvec(self.J_inv, torque_b)
        return np.concatenate([quat_rate(q, omega_b), omega_dot])

    def outputs(self, t, x, u):
        q, omega_b = x[:4].copy(), x[4:].copy()
        x_I = quat_to_rot(q)[:, 0].copy()  # R_I_b e1
        return {"q": q, "omega_b": omega_b, "x_I": x_I, "f_b": self.gyroscopic_torque(omega_b)}

    def project_state(self, x):
        return np.concatenate([x[:4] / norm(x[:4]), x[4:]])
