"""Control effort and consumed energy of a run: integrals of the thruster forces, the joint torques and
the actuators' power.

* ``thrust_effort(t) = int_0^t sum_i |u_i| dt'`` [N s], ``joint_effort(t) = int_0^t sum_j |tau_j| dt'``
  [N m s];
* ``thrust_energy(t) = int_0^t sum_i c |u_i|^1.5 dt'`` [J]: the ideal power of a propeller at rest,
  from momentum (actuator-disk) theory ``P = |T|^1.5 / sqrt(2 rho A)`` for a propeller of disk area
  A in water of density rho (``momentum_theory_coefficient``);
* ``joint_energy(t) = int_0^t sum_j |tau_j theta_dot_j| / eta dt'`` [J]: the mechanical power of
  each joint over a motor-and-gear efficiency eta, whatever its sign (no energy is recovered
  when a joint brakes).

The master holds every input constant over a step (zero-order hold), so sampled at the plant's
rate the rectangle rule ``E += h sum |u(t_k)|`` is the exact integral of what the plant received,
independent of how often the result is recorded; so are the thrust energy and the torque factor
of the joint energy. The joint rate ``theta_dot`` is the plant's state, not held: its rectangle
rule is first-order accurate in the step (docs/results.md, "Energy", measures the error).

The default coefficients are assumptions (the thesis gives no actuator data); docs/results.md,
"Energy", gives their sources.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cosim.core.block import Block
from cosim.core.native import MemberContext, MemberKind, NativeMember, state_element, struct_at
from cosim.errors import BlockError

PROPELLER_DIAMETER = 0.08
"""[m] assumed propeller diameter: about half the body's 0.17 m (SPEC 2: link radius 0.085 m)."""
WATER_DENSITY = 1000.0
"""[kg/m^3] rho of SPEC 2."""
JOINT_EFFICIENCY = 0.7
"""Assumed efficiency of a joint's motor and gear (mechanical power out over electrical power in)."""


def momentum_theory_coefficient(diameter: float = PROPELLER_DIAMETER, rho: float = WATER_DENSITY) -> float:
    """``c = 1 / sqrt(2 rho A)`` [W/N^1.5], A = pi diameter^2 / 4: the ideal power ``c |T|^1.5`` of a
    propeller of ``diameter`` [m] making thrust T [N] at rest in water of density ``rho`` [kg/m^3]."""
    if not (diameter > 0.0 and rho > 0.0 and math.isfinite(diameter) and math.isfinite(rho)):
        raise ValueError(f"propeller diameter and rho must be finite and > 0, got {diameter!r} m, {rho!r} kg/m^3")
    return 1.0 / math.sqrt(2.0 * rho * math.pi * (diameter * diameter) / 4.0)


class EffortMeter(Block):
    """Integrates ``sum |u_i|``, ``sum |tau_j|`` and the actuators' power ``sum c |u_i|^1.5``,
    ``sum |tau_j theta_dot_j| / eta`` at every step.

    Inputs: ``u`` (``n_thrusters``, N) thruster forces; ``tau`` (``n_joints``, N m) joint torques;
    ``theta_dot`` (``n_joints``, rad/s) joint rates (0 when not connected).
    Outputs (no direct feedthrough; the integral up to the current time): ``thrust_effort``
    (1, N s), ``joint_effort`` (1, N m s), ``thrust_energy`` (1, J), ``joint_energy`` (1, J).
    Parameters: ``n_thrusters`` (7), ``n_joints`` (8), ``c_thrust`` [W/N^1.5] (the momentum-theory
    coefficient of a ``PROPELLER_DIAMETER`` propeller), ``eta_joint`` (``JOINT_EFFICIENCY``, in
    (0, 1]), ``period`` (s): the plant's step, so that every held input value is counted for
    exactly as long as the plant saw it.
    """

    def __init__(
        self,
        name: str = "effort",
        *,
        n_thrusters: int = 7,
        n_joints: int = 8,
        c_thrust: float | None = None,
        eta_joint: float = JOINT_EFFICIENCY,
        period: float | None = 0.001,
    ):
        super().__init__(name, period=period)
        for what, size in (("n_thrusters", n_thrusters), ("n_joints", n_joints)):
            if int(size) != size or size < 1:
                raise BlockError(f"block '{name}': {what} must be a positive integer, got {size!r}")
        c_thrust = momentum_theory_coefficient() if c_thrust is None else c_thrust
        self.add_parameter("c_thrust", c_thrust, unit="W/N^1.5", description="thruster power c |u|^1.5")
        self.add_parameter("eta_joint", eta_joint, description="efficiency of a joint's motor and gear")
        self.add_input("u", int(n_thrusters), unit="N", description="thruster forces")
        self.add_input("tau", int(n_joints), unit="N m", description="joint torques")
        self.add_input("theta_dot", int(n_joints), unit="rad/s", description="joint rates", default=0.0)
        self.add_output("thrust_effort", 1, unit="N s", description="int sum |u_i| dt", depends_on=())
        self.add_output("joint_effort", 1, unit="N m s", description="int sum |tau_j| dt", depends_on=())
        self.add_output("thrust_energy", 1, unit="J", description="int sum c |u_i|^1.5 dt", depends_on=())
        self.add_output("joint_energy", 1, unit="J", description="int sum |tau_j theta_dot_j| / eta dt", depends_on=())
        self.integrals = np.zeros(4)
        """[thrust_effort, joint_effort, thrust_energy, joint_energy], the state (written in place)."""
        self.declare_state(*INTEGRALS)
        self.parameters_changed()

    def parameters_changed(self) -> None:
        c, eta = self.parameter("c_thrust"), self.parameter("eta_joint")
        if not (math.isfinite(c) and c >= 0.0):
            raise BlockError(f"block '{self.name}': c_thrust must be a finite number >= 0 W/N^1.5, got {c!r}")
        if not (0.0 < eta <= 1.0):
            raise BlockError(f"block '{self.name}': eta_joint must be in (0, 1], got {eta!r}")
        self.c_thrust, self.eta_joint = float(c), float(eta)

    thrust_effort = state_element("integrals", 0)
    joint_effort = state_element("integrals", 1)
    thrust_energy = state_element("integrals", 2)
    joint_energy = state_element("integrals", 3)

    def initialize(self, t0: float) -> None:
        self.integrals[:] = 0.0

    def compute_outputs(self, t, u):
        return {
            "thrust_effort": np.array([self.thrust_effort]),
            "joint_effort": np.array([self.joint_effort]),
            "thrust_energy": np.array([self.thrust_energy]),
            "joint_energy": np.array([self.joint_energy]),
        }

    def do_step(self, t, h, u):
        integrals = self.integrals
        integrals[0], integrals[1], integrals[2], integrals[3] = effort_step_kernel(
            u["u"],
            u["tau"],
            u["theta_dot"],
            h,
            self.c_thrust,
            self.eta_joint,
            integrals[0],
            integrals[1],
            integrals[2],
            integrals[3],
        )

    def native_member(self) -> NativeMember:
        """The meter stepped from compiled code (``effort_member_step``: ``effort_step_kernel`` on the
        block's ``integrals``); its four outputs are views of one buffer."""
        out = np.empty(4)

        def context(inputs):
            return effort_member_context(
                inputs["u"], inputs["tau"], inputs["theta_dot"], self.c_thrust, self.eta_joint, self.integrals, out
            )

        return NativeMember({name: out[i : i + 1] for i, name in enumerate(INTEGRALS)}, context, EFFORT_MEMBER)


INTEGRALS = ("thrust_effort", "joint_effort", "thrust_energy", "joint_energy")
"""The meter's outputs and state, in the order of ``EffortMeter.integrals``."""


@njit(cache=True)
def abs_sum(a):
    """sum |a_i| in numpy's order, ``np.abs(a).sum()`` bit for bit: numpy's pairwise summation
    (``pairwise_sum``, numpy/_core/src/umath/loops_utils.h.src) splits more than 128 values into halves
    (the first a multiple of 8) and adds the halves' sums; done here with an explicit stack (numba's
    cache cannot hold recursive functions)."""
    if a.size <= 128:  # one block (every thruster set and joint count): no stack to allocate
        return _block_abs_sum(a, 0, a.size)
    start = np.empty(64, np.int64)  # the segments still to sum, depth-first; 2^64 values at most
    size = np.empty(64, np.int64)
    stage = np.empty(64, np.int64)  # 0: split, 1: left half summed, 2: both halves summed
    sums = np.empty(64)
    start[0], size[0], stage[0] = 0, a.size, 0
    top = 1
    done = 0
    while top > 0:
        s, n = start[top - 1], size[top - 1]
        if n <= 128:
            sums[done] = _block_abs_sum(a, s, n)
            done += 1
            top -= 1
            continue
        half = n // 2
        half -= half % 8
        if stage[top - 1] < 2:
            first = stage[top - 1] == 0
            stage[top - 1] += 1
            start[top], size[top], stage[top] = (s, half, 0) if first else (s + half, n - half, 0)
            top += 1
        else:
            sums[done - 2] = sums[done - 2] + sums[done - 1]
            done -= 1
            top -= 1
    return sums[0]


@njit(cache=True)
def _block_abs_sum(a, start, n):
    """numpy's sum of |a[start:start+n]| for n <= 128: left to right below 8 values, else 8 running
    sums (every 8th value) combined as a tree, then the remaining n % 8 values."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += abs(a[i])
        return res
    r = np.empty(8)
    for k in range(8):
        r[k] = abs(a[start + k])
    i = 8
    while i < n - n % 8:
        for k in range(8):
            r[k] += abs(a[start + i + k])
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for k in range(i, n):
        res += abs(a[start + k])
    return res


@njit(cache=True)
def effort_step_kernel(
    u, tau, theta_dot, h, c_thrust, eta_joint, thrust_effort, joint_effort, thrust_energy, joint_energy
):
    """The four integrals after one step of h [s] (rectangle rule, see the module docstring), in the
    operations and order of the numpy form ``E += h * np.abs(u).sum()``, ``E += h * c * sum |u_i|^1.5``,
    ``E += h / eta * sum |tau_j theta_dot_j|``."""
    thrust_power = 0.0
    for i in range(u.size):
        thrust_power += abs(u[i]) * math.sqrt(abs(u[i]))
    joint_power = 0.0
    for j in range(tau.size):
        joint_power += abs(tau[j] * theta_dot[j])
    return (
        thrust_effort + h * abs_sum(u),
        joint_effort + h * abs_sum(tau),
        thrust_energy + h * c_thrust * thrust_power,
        joint_energy + h / eta_joint * joint_power,
    )


@njit(cache=True)
def effort_member_context(u, tau, theta_dot, c_thrust, eta_joint, integrals, out):
    """The ``MemberContext`` of an effort meter: the buffers u, tau, theta_dot, the coefficients, its
    ``integrals`` and the output buffer."""
    return MemberContext((u, tau, theta_dot, c_thrust, eta_joint, integrals, out))


EFFORT_CONTEXT = None
"""The numba type of an effort meter's context (set by ``EFFORT_MEMBER`` before it compiles)."""


def effort_member_step(address, t, h):
    """integrals <- ``effort_step_kernel`` over h [s]; 0."""
    u, tau, theta_dot, c_thrust, eta_joint, i, _ = struct_at(address, EFFORT_CONTEXT).data
    i[0], i[1], i[2], i[3] = effort_step_kernel(u, tau, theta_dot, h, c_thrust, eta_joint, i[0], i[1], i[2], i[3])
    return 0


def effort_member_outputs(address, t, h):
    """out <- integrals; 0."""
    integrals, out = struct_at(address, EFFORT_CONTEXT).data[5:]
    for k in range(4):
        out[k] = integrals[k]
    return 0


EFFORT_MEMBER = MemberKind(effort_member_step, effort_member_outputs, "EFFORT_CONTEXT")
"""The effort meter's native member."""
