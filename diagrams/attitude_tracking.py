"""Thesis chapter 3: a rigid body tracks a reference direction sweeping a cone with two torques.

::

    +-----------+ x_ref_I, x_ref_dot_I,   +------------------+  u (2)   +------+
    | reference |------------------------>| attitude_control |--------->| body |--+
    | (cone)    |  x_ref_ddot_I           |      (3.9)       |          | (3.1)|  |
    +-----------+                         +------------------+          +------+  |
                                             ^  q, omega_b, f_b                    |
                                             +-------------------------------------+

=============================  ==========================  =====  =========================================
signal                         from -> to                  size   meaning
=============================  ==========================  =====  =========================================
reference.x_ref_I              -> attitude_control         3      reference direction, inertial frame
reference.x_ref_dot_I          -> attitude_control         3      its derivative [1/s]
reference.x_ref_ddot_I         -> attitude_control         3      its second derivative [1/s^2]
body.q                         -> attitude_control         4      attitude quaternion of b in I
body.omega_b                   -> attitude_control         3      angular velocity, frame b [rad/s]
body.f_b                       -> attitude_control         3      gyroscopic torque f of (3.1) [N m]
attitude_control.u             -> body                     2      torques about e2, e3 [N m]
attitude_control.phi           (recorded)                  1      error angle (3.6) [rad]
attitude_control.V             (recorded)                  1      Lyapunov function (B.5) [J]
attitude_control.omega_tilde   (recorded)                  2      velocity error w~ [rad/s]
body.x_I                       (recorded)                  3      the body x-axis in I
=============================  ==========================  =====  =========================================

Parameters of ``build``: ``J`` (9 values, kg m^2, plant and controller model; Assumption 1),
``k_P``, ``k_D`` (Table 6.1 values by default), ``initial_error_deg`` (angle between the body x-axis
and the reference at t = 0), ``initial_roll`` (rad), ``half_angle`` (rad), ``rate`` (rad/s) of the
cone, ``twist_compensation`` (the correction of the proof's (B.7), see docs/controllers.md).

The controller is evaluated at every master step and held in between (zero-order hold), so
V_dot = -k_D |w~|^2 holds up to O(step); tests/test_attitude_tracking.py checks the convergence in
the step. ``report`` plots the error angle and V(t).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cosim import Diagram
from cosim.portable import atan2, matmul
from cosim.runs.study import Study
from components.attitude.attitude_control import AttitudeControl
from components.attitude.cone_reference import ConeReference
from components.attitude.rigid_body import RigidBody
from components.usm.so3 import axis_rotation, rot_to_quat

SIMULATION = {"step": 0.01, "t_end": 60.0}

J_DEFAULT = (1.2, 0.0, 0.0, 0.0, 2.0, 0.3, 0.0, 0.3, 1.5)


def initial_attitude(x_ref_I: np.ndarray, error: float, roll: float) -> np.ndarray:
    """A quaternion whose x-axis points along ``x_ref_I`` turned by ``error`` [rad] about the
    inertial z-axis, then rolled by ``roll`` [rad] about its own x-axis. The angle to ``x_ref_I``
    is ``error`` only for a level ``x_ref_I`` (as ``build`` uses: the cone starts level)."""
    z = min(max(float(x_ref_I[2]), -1.0), 1.0)
    heading = atan2(x_ref_I[1], x_ref_I[0])
    tilt = atan2(z, math.sqrt((1.0 - z) * (1.0 + z)))  # asin z
    R_I_b = matmul(matmul(axis_rotation(2, heading + error), axis_rotation(1, -tilt)), axis_rotation(0, roll))
    return rot_to_quat(R_I_b)


def build(
    J=J_DEFAULT,
    k_P: float = 2.0,
    k_D: float = 3.0,
    initial_error_deg: float = 170.0,
    initial_roll: float = 0.3,
    half_angle: float = 0.5,
    rate: float = 0.3,
    twist_compensation: bool = True,
) -> Diagram:
    """The closed loop of the module docstring."""
    d = Diagram("attitude_tracking")
    reference = d.add(ConeReference("reference", half_angle=half_angle, rate=rate))
    x_ref0 = reference.compute_outputs(0.0, {})["x_ref_I"]
    d.add(RigidBody("body", J=J, q0=initial_attitude(x_ref0, np.deg2rad(initial_error_deg), initial_roll)))
    d.add(AttitudeControl("attitude_control", k_P=k_P, k_D=k_D, J=J, twist_compensation=twist_compensation))
    for signal in ("x_ref_I", "x_ref_dot_I", "x_ref_ddot_I"):
        d.connect(f"reference.{signal}", f"attitude_control.{signal}")
    for signal in ("q", "omega_b", "f_b"):
        d.connect(f"body.{signal}", f"attitude_control.{signal}")
    d.connect("attitude_control.u", "body.u")
    return d


def report(result, out_dir, params, scenario=None) -> dict:
    """Plot the error angle and V(t) (log scale) to attitude_tracking.png; return summary figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, phi, V = result.t, result["attitude_control.phi"][:, 0], result["attitude_control.V"][:, 0]
    fig, (ax_phi, ax_V) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax_phi.semilogy(t, np.rad2deg(np.maximum(phi, 1e-12)))
    ax_phi.set_ylabel("error angle phi [deg]")
    ax_V.semilogy(t, np.maximum(V, 1e-16))
    ax_V.set_ylabel("V = k_P phi^2/2 + w~'J22 w~/2")
    ax_V.set_xlabel("t [s]")
    for ax in (ax_phi, ax_V):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Reduced-attitude tracking (3.9) of a cone-sweeping reference")
    path = Path(out_dir) / "attitude_tracking.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return {
        "phi_final_rad": float(phi[-1]),
        "V_initial": float(V[0]),
        "V_final": float(V[-1]),
        "V_largest_rise": float(max(0.0, np.max(np.diff(V)))),
        "figure": str(path),
    }


STUDY = Study(build=build, simulation=SIMULATION, report=report)
