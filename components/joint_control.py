"""Joint control (thesis 5.3.3, (5.15)): PD on the joint angles with optional hydrostatic
compensation, optional torque saturation (Table 6.4) and an optional joint-rate limit (7.7).

``tau = -k_theta,P (theta - theta*) - k_theta,D theta_dot + g_theta``  (5.15)

with ``g_theta = g(q, theta)[6:]`` (4.21), computed by the controller's own model
(``components.usm.dynamics.joint_hydrostatics``). The block evaluates the law in one compiled call
(``joint_servo_kernel``, the bits of the numpy ``joint_torques``). The joint-rate
limit (30 rpm on the real robot, thesis 7.7, not applied in the thesis's runs) is written as the
same PD in velocity form: ``tau = -k_theta,D (theta_dot - sat(k_theta,P/k_theta,D (theta* - theta),
rate_max)) + g_theta``, identical to (5.15) while the commanded rate is within the limit, and
steering the joint rate to +-rate_max beyond it. Torque saturation clips the total torque.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from cosim.core.block import Block
from cosim.core.native import MemberContext, MemberKind, NativeMember, struct_at
from cosim.errors import BlockError
from components.usm.compiled import CompiledCalls, ModelWork, entry_point
from components.usm.dynamics import derivative_work, joint_hydrostatics_into
from components.usm.params import UsmParams, UsmParamsError, load_params

JOINT_MODES = {1: (True, False), 2: (False, False), 3: (True, True), 4: (False, True)}
"""Table 6.4: mode -> (hydrostatic compensation, torque saturation)."""

RPM = 2.0 * np.pi / 60.0


def controller_model(name: str, params: UsmParams | None, variant: str) -> UsmParams:
    """The controller's own model: ``params`` if given, else the ``variant`` ("standard", "heavy")."""
    if params is not None:
        return params
    try:
        return load_params(None, variant=variant)
    except UsmParamsError as exc:
        raise BlockError(f"block '{name}': {exc}") from None


def joint_torques(
    theta, theta_dot, theta_ref, g_theta, k_P: float, k_D: float, rate_max: float | None, torque_max: float | None
) -> np.ndarray:
    """(5.15) [N m], in velocity form with the commanded rate clipped to +-rate_max [rad/s] when
    given, and the result clipped to +-torque_max [N m] when given; ``g_theta`` [N m] is added
    (pass zeros for no compensation)."""
    if rate_max is None:
        tau = -k_P * (theta - theta_ref) - k_D * theta_dot + g_theta
    else:
        rate_command = np.clip((k_P / k_D) * (theta_ref - theta), -rate_max, rate_max)
        tau = -k_D * (theta_dot - rate_command) + g_theta
    return tau if torque_max is None else np.clip(tau, -torque_max, torque_max)


@njit(cache=True)
def joint_servo_kernel(x, theta_ref, servo, compensate, k_P, k_D, limit_rate, rate_max, saturate, torque_max, tau_out):
    """``joint_torques`` of the plant state x = [p_1_I, q, theta, nu_1, theta_dot] in one compiled
    call, bit for bit: the same operations in the same order per joint, with g_theta of
    ``joint_hydrostatics_into`` of the controller's model when ``compensate`` (else 0.0 is added, as
    the zeros were); ``servo`` is the block's ``servo_model_work``. Fills tau_out (n-1,) [N m]."""
    nj = theta_ref.shape[0]
    if compensate:
        joint_hydrostatics_into(x, servo.model, servo.work, tau_out)
    else:
        for j in range(nj):
            tau_out[j] = 0.0
    gain = k_P / k_D if limit_rate else 0.0
    for j in range(nj):
        theta = x[7 + j]
        theta_dot = x[13 + nj + j]
        if limit_rate:
            rate = min(max(gain * (theta_ref[j] - theta), -rate_max), rate_max)
            tau = -k_D * (theta_dot - rate) + tau_out[j]
        else:
            tau = -k_P * (theta - theta_ref[j]) - k_D * theta_dot + tau_out[j]
        tau_out[j] = min(max(tau, -torque_max), torque_max) if saturate else tau


SERVO_LAW = (
    ("hydrostatic_compensation", bool),
    ("k_theta_P", float),
    ("k_theta_D", float),
    ("limit_rate", bool),
    ("rate_limit", float),
    ("saturate_torque", bool),
    ("torque_limit", float),
)
"""The parameters that are ``joint_servo_kernel``'s arguments after the model, in its order, with the
type each is passed as: one list for the block's arguments and for the types its entry point is
compiled for (the entry point does not check them)."""


@njit(cache=True)
def servo_model_work(model):
    """The ``ModelWork`` of a joint servo: its controller's ``LinkModel`` and ``derivative_work``."""
    return ModelWork(model, derivative_work(model.lengths.shape[0]))


def servo_calls(model) -> tuple:
    """A joint servo's ``ModelWork`` for ``model`` (``servo_model_work``) and the entry point of
    ``joint_servo_kernel`` for the argument types the block passes (``components.usm.compiled``)."""
    n = model.lengths.shape[0]
    x, theta_ref, work = np.zeros(2 * n + 11), np.zeros(n - 1), servo_model_work(model)
    law = tuple(kind(1) for _, kind in SERVO_LAW)  # of the types JointControl._law has
    return work, (entry_point(joint_servo_kernel, x, theta_ref, work, *law, theta_ref),)


@njit(cache=True)
def servo_member_context(servo, x, theta_ref, tau, compensate, k_P, k_D, limit_rate, rate_max, saturate, torque_max):
    """The ``MemberContext`` of a joint servo: its ``ModelWork``, the buffers x, theta_ref, tau, the law."""
    return MemberContext((servo, x, theta_ref, tau, compensate, k_P, k_D, limit_rate, rate_max, saturate, torque_max))


SERVO_CONTEXT = None
"""The numba type of a joint servo's context (set by ``SERVO_MEMBER`` before it compiles)."""


def servo_outputs(address, t, h):
    """tau <- ``joint_servo_kernel`` of the buffers x and theta_ref; 0."""
    servo, x, theta_ref, tau, compensate, k_P, k_D, limit_rate, rate_max, saturate, torque_max = struct_at(
        address, SERVO_CONTEXT
    ).data
    joint_servo_kernel(x, theta_ref, servo, compensate, k_P, k_D, limit_rate, rate_max, saturate, torque_max, tau)
    return 0


SERVO_MEMBER = MemberKind(None, servo_outputs, "SERVO_CONTEXT")
"""The joint servo's native member (stateless: outputs only)."""


class JointControl(Block):
    """The joint servo (5.15); see the module docstring.

    Inputs: ``x`` (2n+11) the plant state [p_1_I, q, theta, nu_1, theta_dot]; ``theta_ref``
    (n-1, rad) the references of direction control (5.10).
    Output: ``tau`` (n-1, N m), depends directly on both inputs.
    Parameters: ``k_theta_P`` (N m/rad, Table 6.1: 30), ``k_theta_D`` (N m s/rad, 50),
    ``hydrostatic_compensation`` (bool), ``saturate_torque`` (bool), ``torque_limit`` (N m, 11),
    ``limit_rate`` (bool), ``rate_limit`` (rad/s, 30 rpm), ``variant`` of the controller's model
    ("standard" or "heavy"; or pass ``params``, a ``UsmParams``, from Python), ``period`` (s;
    1 ms by default: SPEC 5, the closed joint loop is stiff). ``JointControl.for_mode(k)`` sets
    the two flags of Table 6.4's mode k.
    """

    def __init__(
        self,
        name: str = "joint_control",
        *,
        k_theta_P: float = 30.0,
        k_theta_D: float = 50.0,
        hydrostatic_compensation: bool = True,
        saturate_torque: bool = False,
        torque_limit: float = 11.0,
        limit_rate: bool = False,
        rate_limit: float = 30.0 * RPM,
        params: UsmParams | None = None,
        variant: str = "standard",
        period: float | None = 0.001,
    ):
        super().__init__(name, period=period)
        self.model = controller_model(name, params, variant)
        self.add_parameter("k_theta_P", float(k_theta_P), unit="N m/rad", description="joint stiffness (5.15)")
        self.add_parameter("k_theta_D", float(k_theta_D), unit="N m s/rad", description="joint damping (5.15)")
        self.add_parameter(
            "hydrostatic_compensation", bool(hydrostatic_compensation), description="add g_theta (5.15), Table 6.4"
        )
        self.add_parameter("saturate_torque", bool(saturate_torque), description="clip tau, Table 6.4")
        self.add_parameter("torque_limit", float(torque_limit), unit="N m", description="joint torque limit")
        self.add_parameter("limit_rate", bool(limit_rate), description="limit the commanded joint rate (7.7)")
        self.add_parameter("rate_limit", float(rate_limit), unit="rad/s", description="joint rate limit, 30 rpm")
        self.add_parameter(
            "variant",
            "python" if params is not None else variant,
            description="controller model: 'standard', 'heavy' ('python': given as params)",
        )
        n_j = self.model.n_joints
        self.add_input("x", self.model.n_state, unit="mixed", description="plant state [p, q, theta, nu, theta_dot]")
        self.add_input("theta_ref", n_j, unit="rad", description="joint references (5.10)")
        self.add_output("tau", n_j, unit="N m", description="joint torques (5.15)")
        self.parameters_changed()

    @classmethod
    def for_mode(cls, mode: int, name: str = "joint_control", **kwargs: Any) -> "JointControl":
        """The controller in joint-control mode 1-4 of Table 6.4."""
        if mode not in JOINT_MODES:
            raise BlockError(f"block '{name}': joint control mode must be one of 1, 2, 3, 4 (Table 6.4), got {mode!r}")
        compensation, saturation = JOINT_MODES[mode]
        return cls(name, hydrostatic_compensation=compensation, saturate_torque=saturation, **kwargs)

    def parameters_changed(self) -> None:
        p = self.parameter
        if p("variant") != "python":
            self.model = controller_model(self.name, None, p("variant"))
        for name in ("k_theta_P", "k_theta_D", "torque_limit", "rate_limit"):
            if not (np.isfinite(p(name)) and p(name) >= 0.0):
                raise BlockError(f"block '{self.name}': {name} must be finite and >= 0, got {p(name)!r}")
        if p("limit_rate") and not (p("k_theta_D") > 0.0 and p("rate_limit") > 0.0):
            raise BlockError(f"block '{self.name}': limit_rate needs k_theta_D > 0 and rate_limit > 0")
        self._law = tuple(kind(p(name)) for name, kind in SERVO_LAW)
        """The arguments of ``joint_servo_kernel`` after x, theta_ref and the model: the law."""
        self._sizes = (self.model.n_state, self.model.n_joints)
        self._compile()

    def _compile(self) -> None:
        self._compiled = CompiledCalls(servo_calls, self.model.arrays)
        """The block's ``ModelWork`` and ``joint_servo_kernel`` (``servo_calls``)."""

    def native_member(self) -> NativeMember | None:
        """The servo evaluated from compiled code (``servo_outputs``): ``joint_servo_kernel``, as
        ``compute_outputs`` calls it."""
        tau = np.empty(self.model.n_joints)

        def context(x, theta_ref):  # the law and model of the block's parameters when bound
            return servo_member_context(self._compiled.work, x, theta_ref, tau, *self._law)

        if SERVO_MEMBER.addresses(context(np.zeros(self._sizes[0]), np.zeros(self._sizes[1]))) is None:
            return None

        return NativeMember({"tau": tau}, lambda inputs: context(inputs["x"], inputs["theta_ref"]), SERVO_MEMBER)

    def compute_outputs(self, t, u):
        x, theta_ref = np.ascontiguousarray(u["x"], dtype=float), np.ascontiguousarray(u["theta_ref"], dtype=float)
        n_state, n_joints = self._sizes
        if x.shape != (n_state,) or theta_ref.shape != (n_joints,):  # the kernel does not check its indices
            raise BlockError(
                f"block '{self.name}': inputs x and theta_ref must have {n_state} and {n_joints} values, "
                f"got shapes {x.shape} and {theta_ref.shape}"
            )
        tau = np.empty(n_joints)
        compiled = self._compiled
        compiled.calls[0](x, theta_ref, compiled.work, *self._law, tau)
        return {"tau": tau}
