"""AttitudeControl: the reduced-attitude tracking law (3.9) of thesis chapter 3 (Theorem 1)."""

from __future__ import annotations

import numpy as np

from cosim.core.block import Block
from cosim.errors import BlockError
from cosim.portable import matvec, matvec_transposed, quadratic_form
from components.attitude.error_geometry import (
    error_rotation_twist,
    pd_command,
    reduced_attitude_error,
    reference_angular_velocity,
    velocity_error,
)
from components.attitude.inertia import check_assumption_1, inertia_matrix
from components.usm.kinematics import base_rotation
from components.usm.so3 import cross


class AttitudeControl(Block):
    """Two body-axis torques that make the body x-axis track ``x_ref_I(t)`` (3.9):

    ``u = H'(-k_P phi/sin(phi) (x_ref_b x e1) - k_D (omega_b - R_tilde omega_ref_b)
    + J R_tilde R_I_b' (x_ref_I x x_ref_ddot_I) - f)``

    with ``omega_ref_b`` from (3.4), ``phi``, ``R_tilde`` from (3.6)-(3.8) (Remarks 2-3 at
    phi = 0, pi). It also outputs the Lyapunov function (B.5) ``V = k_P phi^2/2 + w~' J22 w~/2``,
    which obeys ``V_dot = -k_D |w~|^2`` (B.15, with ``twist_compensation``); the region of attraction (3.10) is
    ``V(0) < k_P pi^2 / 2``.

    Inputs: ``q`` (4) attitude of b in I; ``omega_b`` (3, rad/s); ``f_b`` (3, N m) the remaining
    dynamics of (3.1), assumed known; ``x_ref_I`` (3); ``x_ref_dot_I`` (3, 1/s);
    ``x_ref_ddot_I`` (3, 1/s^2).
    Outputs (all depend directly on every input): ``u`` (2, N m) torques about e2, e3;
    ``phi`` (1, rad); ``V`` (1, J); ``omega_tilde`` (2, rad/s) the velocity error w~.

    Erratum in the proof: (B.7) takes ``R_tilde_dot = R_tilde S(omega_b - omega_ref_b)``, but the
    minimal rotation R_tilde turns about x_ref_b at a different rate (see
    ``error_rotation_twist``), which adds ``-c w~' J22 H' R_tilde (x_ref_b x omega_ref_b)`` to
    V_dot. It vanishes for a constant reference (omega_ref = 0), where (3.9) is exact; for a moving
    reference the printed law can stall at a residual error. With ``twist_compensation`` (the
    default) the law adds ``c J22 H' R_tilde (x_ref_b x omega_ref_b)``, and V_dot = -k_D |w~|^2
    holds exactly; ``twist_compensation=False`` is (3.9) as printed.

    Parameters: ``k_P`` (N m/rad), ``k_D`` (N m s/rad), ``J`` (3 or 9 values, kg m^2, the
    controller's model of the inertia; must satisfy Assumption 1), ``twist_compensation`` (bool,
    default True), ``period`` (s or None: every master step).
    """

    def __init__(
        self,
        name: str = "attitude_control",
        *,
        k_P: float = 2.0,
        k_D: float = 3.0,
        J=(1.0, 2.0, 1.5),
        twist_compensation: bool = True,
        period: float | None = None,
    ):
        super().__init__(name, period=period)
        self.add_parameter("k_P", float(k_P), unit="N m/rad", description="proportional gain of (3.9)")
        self.add_parameter("k_D", float(k_D), unit="N m s/rad", description="derivative gain of (3.9)")
        self.add_parameter(
            "J",
            np.asarray(J, dtype=float).reshape(-1),
            unit="kg m2",
            description="model inertia, 3 (diagonal) or 9 (row-major) values, Assumption 1",
        )
        self.add_parameter(
            "twist_compensation",
            bool(twist_compensation),
            description="add the term that the proof's (B.7) misses (see module docs)",
        )
        self.add_input("q", 4, description="attitude quaternion of b in I", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("omega_b", 3, unit="rad/s", description="angular velocity in b")
        self.add_input("f_b", 3, unit="N m", description="remaining dynamics f of (3.1)")
        self.add_input("x_ref_I", 3, description="reference direction in I", default=[1.0, 0.0, 0.0])
        self.add_input("x_ref_dot_I", 3, unit="1/s", description="its time derivative")
        self.add_input("x_ref_ddot_I", 3, unit="1/s2", description="its second time derivative")
        self.add_output("u", 2, unit="N m", description="torques about e2, e3 (3.9)")
        self.add_output("phi", 1, unit="rad", description="error angle (3.6)")
        self.add_output("V", 1, unit="J", description="Lyapunov function (B.5)")
        self.add_output("omega_tilde", 2, unit="rad/s", description="velocity error H'(omega - R~ omega_ref)")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        what = f"block '{self.name}' parameter J"
        try:
            self.J = inertia_matrix(self.parameter("J"), what=what)
            check_assumption_1(self.J, what=what)
            self.J22 = np.ascontiguousarray(self.J[1:, 1:])
        except ValueError as exc:
            raise BlockError(str(exc)) from None
        for gain in ("k_P", "k_D"):
            if not self.parameter(gain) > 0.0:
                raise BlockError(f"block '{self.name}': {gain} must be positive, got {self.parameter(gain)!r}")

    def compute_outputs(self, t, u):
        k_P, k_D = self.parameter("k_P"), self.parameter("k_D")
        R_I_b = base_rotation(u["q"])
        x_ref_I = u["x_ref_I"]
        x_ref_b = matvec_transposed(R_I_b, x_ref_I)
        omega_ref_b = reference_angular_velocity(x_ref_b, matvec_transposed(R_I_b, u["x_ref_dot_I"]))
        alpha_ref_b = matvec_transposed(R_I_b, cross(x_ref_I, u["x_ref_ddot_I"]))
        error = reduced_attitude_error(x_ref_b)
        feedforward_b = matvec(self.J, matvec(error.R_tilde, alpha_ref_b))
        command_b = pd_command(error, u["omega_b"], omega_ref_b, k_P, k_D) + feedforward_b - u["f_b"]
        if self.parameter("twist_compensation"):
            c = error_rotation_twist(error, u["omega_b"], omega_ref_b)
            command_b += c * matvec(self.J, matvec(error.R_tilde, cross(error.x_ref_b, omega_ref_b)))
        omega_tilde = velocity_error(error, u["omega_b"], omega_ref_b)
        V = 0.5 * k_P * error.phi * error.phi + 0.5 * quadratic_form(omega_tilde, self.J22)
        return {
            "u": command_b[1:3].copy(),
            "phi": np.array([error.phi]),
            "V": np.array([V]),
            "omega_tilde": omega_tilde,
        }
