"""Thruster dynamics (thesis 8.1): saturation, a rate limit on the commanded thrust, a first-order lag.

The thesis's plant receives the commanded thrust at once; its section 8.1 asks for thruster dynamics,
"or limiting the rate of change of the commanded thrust". Per thruster i, in continuous time::

    s_i = clip(u_c,i, -u_max,i, u_max,i)         saturation of the command [N]
    dr_i/dt = R_i sign(s_i - r_i) until r_i = s_i rate limiter: r_i moves towards s_i at R_i [N/s]
    T du_i/dt = r_i - u_i                         first-order lag, time constant T [s]

``u`` is the thrust the plant receives. Saturating the command bounds the thrust as well: the
rate limiter and the lag move between values inside [-u_max, u_max], so they never leave it.

Discretisation: exact for a command held over the step (the master's zero-order hold). Over a step
of h seconds r ramps at slope sigma = +-R for tau = min(h, |s - r| / R) seconds and then holds s.
With the lag error e = u - r, de/dt = -e / T - dr/dt, so (a = exp(-tau / T), b = exp(-(h - tau) / T))::

    e(tau) = a e(0) - sigma T (1 - a)        (the lag's exact response to the ramp)
    u(h)   = r(h) + b e(tau)                  (and to the constant that follows)

``T = 0`` is the rate limiter alone (u = r), ``R = inf`` the lag alone (r jumps to s), both the
saturation alone delayed by one step. The output at t_k is the thrust at t_k (no direct
feedthrough), which the plant then holds over its step: a hold of the continuous thrust, off by
at most ``h |du/dt|`` (h / T = 0.5 % of a step change at h = 1 ms, T = 0.2 s).

The default parameters are assumptions, not the thesis's (it gives no thruster data; SPEC 2 "no
thruster limit is given"); docs/results.md, "Thruster dynamics", gives their sources.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cosim.core.block import Block, as_signal
from cosim.core.native import MemberContext, MemberKind, NativeMember, struct_at
from cosim.errors import BlockError
from cosim.portable import exp

TIME_CONSTANT = 0.2
"""[s] assumed thrust time constant of a small electric thruster (docs/results.md, "Thruster dynamics")."""
RATE_LIMIT = 100.0
"""[N/s] assumed limit on the rate of change of the commanded thrust."""
MAX_THRUST = 50.0
"""[N] assumed thrust limit of every thruster, in both directions."""


class ThrusterDynamics(Block):
    """Saturation, rate limit and first-order lag between a thrust command and the plant.

    Input ``u_c`` (``n_thrusters``, N) the commanded thrust; output ``u`` (``n_thrusters``, N) the
    thrust produced, no direct feedthrough. Parameters: ``time_constant`` T [s] (>= 0),
    ``rate_limit`` R [N/s] (> 0, ``inf``: none), ``u_max`` [N] (> 0, ``inf``: none), each a scalar or
    one value per thruster but T; ``u0`` [N] the thrust (and rate-limited command) at the start.
    State: ``command`` (the rate-limited command r) and ``thrust`` (u).
    """

    def __init__(
        self,
        name: str = "thruster_dynamics",
        *,
        n_thrusters: int = 7,
        time_constant: float = TIME_CONSTANT,
        rate_limit=RATE_LIMIT,
        u_max=MAX_THRUST,
        u0=0.0,
        period: float | None = 0.001,
    ):
        super().__init__(name, period=period)
        if int(n_thrusters) != n_thrusters or n_thrusters < 1:
            raise BlockError(f"block '{name}': n_thrusters must be a positive integer, got {n_thrusters!r}")
        self.n = int(n_thrusters)
        self.add_parameter("time_constant", time_constant, unit="s", description="thrust time constant T")
        self.add_parameter("rate_limit", rate_limit, unit="N/s", description="limit on d(command)/dt, per thruster")
        self.add_parameter("u_max", u_max, unit="N", description="thrust limit, per thruster")
        self.add_parameter("u0", u0, unit="N", description="thrust at the start")
        self.add_input("u_c", self.n, unit="N", description="commanded thrust", default=0.0)
        self.add_output("u", self.n, unit="N", description="thrust produced", depends_on=())
        self.command = np.zeros(self.n)
        self.thrust = np.zeros(self.n)
        self.declare_state("command", "thrust")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        T = float(self.parameter("time_constant"))
        if not (math.isfinite(T) and T >= 0.0):
            raise BlockError(f"block '{self.name}': time_constant must be a finite number >= 0 s, got {T!r}")
        self.T = T
        self.R = self._positive("rate_limit", "N/s")
        self.u_max = self._positive("u_max", "N")
        self.u0 = as_signal(self.parameter("u0"), self.n, f"block '{self.name}' parameter u0")
        if not np.all(np.abs(self.u0) <= self.u_max):
            raise BlockError(f"block '{self.name}': u0 {self.u0.tolist()} exceeds u_max {self.u_max.tolist()}")

    def _positive(self, name: str, unit: str) -> np.ndarray:
        value = as_signal(self.parameter(name), self.n, f"block '{self.name}' parameter {name}")
        if not np.all(value > 0.0):  # also refuses nan
            raise BlockError(f"block '{self.name}': {name} must be > 0 {unit} (inf: no limit), got {value.tolist()}")
        return value

    def initialize(self, t0: float) -> None:
        self.command = self.u0.copy()
        self.thrust = self.u0.copy()

    def compute_outputs(self, t, u):
        return {"u": self.thrust.copy()}

    def do_step(self, t, h, u):
        self.command, self.thrust = thruster_step_kernel(
            u["u_c"], self.command, self.thrust, self.R, self.u_max, self.T, h
        )

    def native_member(self) -> NativeMember:
        """The thrusters stepped from compiled code (``thruster_member_step``: ``thruster_step_kernel``
        written into the block's ``command`` and ``thrust``)."""
        out = np.empty(self.n)

        def context(inputs):  # the state arrays and limits of the block when bound
            return thruster_member_context(inputs["u_c"], self.command, self.thrust, self.R, self.u_max, self.T, out)

        return NativeMember({"u": out}, context, THRUSTER_MEMBER)


@njit(cache=True)
def thruster_step_kernel(u_c, command, thrust, rate_limit, u_max, T, h):
    """The rate-limited command and the thrust [N] after a step of ``h`` [s] with ``u_c`` held, from
    ``command`` and ``thrust``: the exact solution of the module docstring, thruster by thruster."""
    n = u_c.size
    r1 = np.empty(n)
    u1 = np.empty(n)
    for i in range(n):
        s = min(max(u_c[i], -u_max[i]), u_max[i])
        R = rate_limit[i]
        r0 = s if R == np.inf else command[i]  # no rate limit: the command jumps to s
        d = s - r0
        if abs(d) <= R * h:
            r1[i] = s
            tau = abs(d) / R  # how long r ramps in this step
        else:
            r1[i] = r0 + math.copysign(R * h, d)
            tau = h
        if T == 0.0:
            u1[i] = r1[i]
        else:
            sigma = 0.0 if R == np.inf else math.copysign(R, d)
            a = exp(-tau / T)
            e_tau = a * (thrust[i] - r0) - sigma * T * (1.0 - a)
            u1[i] = r1[i] + exp(-(h - tau) / T) * e_tau
    return r1, u1


@njit(cache=True)
def thruster_member_context(u_c, command, thrust, rate_limit, u_max, T, out):
    """The ``MemberContext`` of thruster dynamics: the input buffer, the state arrays, the limits
    and the output buffer."""
    return MemberContext((u_c, command, thrust, rate_limit, u_max, T, out))


THRUSTER_CONTEXT = None
"""The numba type of the thruster dynamics' context (set by ``THRUSTER_MEMBER`` before it compiles)."""


def thruster_member_step(address, t, h):
    """command, thrust <- ``thruster_step_kernel`` over h [s]; 0."""
    u_c, command, thrust, rate_limit, u_max, T, _ = struct_at(address, THRUSTER_CONTEXT).data
    r1, u1 = thruster_step_kernel(u_c, command, thrust, rate_limit, u_max, T, h)
    for i in range(r1.size):
        command[i] = r1[i]
        thrust[i] = u1[i]
    return 0


def thruster_member_outputs(address, t, h):
    """out <- thrust; 0."""
    thrust, _, _, _, out = struct_at(address, THRUSTER_CONTEXT).data[2:]
    for i in range(out.size):
        out[i] = thrust[i]
    return 0


THRUSTER_MEMBER = MemberKind(thruster_member_step, thruster_member_outputs, "THRUSTER_CONTEXT")
"""The thruster dynamics' native member."""
