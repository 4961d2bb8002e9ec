"""Control effort: the integrals of the absolute thruster forces and joint torques of a run.

``thrust_effort(t) = int_0^t sum_i |u_i| dt'`` [N s] and ``joint_effort(t) = int_0^t sum_j |tau_j| dt'``
[N m s]. The master holds every input constant over a step (zero-order hold), so sampled at the
plant's rate the rectangle rule ``E += h sum |u(t_k)|`` is the exact integral of what the plant
received, independent of how often the result is recorded.
"""

from __future__ import annotations


import numpy as np

from cosim.block import Block
from cosim.errors import BlockError


class EffortMeter(Block):
    """Integrates ``sum |u_i|`` and ``sum |tau_j|`` exactly for piecewise-constant inputs.

    Inputs: ``u`` (``n_thrusters``, N) thruster forces; ``tau`` (``n_joints``, N m) joint torques.
    Outputs (no direct feedthrough; the integral up to the current time): ``thrust_effort``
    (1, N s), ``joint_effort`` (1, N m s).
    Parameters: ``n_thrusters`` (7), ``n_joints`` (8), ``period`` (s): the plant's step, so that
    every held input value is counted for exactly as long as the plant saw it.
    """

    def __init__(self, name: str = "effort", *, n_thrusters: int = 7, n_joints: int = 8, period: float | None = 0.001):
        super().__init__(name, period=period)
        for what, size in (("n_thrusters", n_thrusters), ("n_joints", n_joints)):
            if int(size) != size or size < 1:
                raise BlockError(f"block '{name}': {what} must be a positive integer, got {size!r}")
        self.add_input("u", int(n_thrusters), unit="N", description="thruster forces")
        self.add_input("tau", int(n_joints), unit="N m", description="joint torques")
        self.add_output("thrust_effort", 1, unit="N s", description="int sum |u_i| dt", depends_on=())
        self.add_output("joint_effort", 1, unit="N m s", description="int sum |tau_j| dt", depends_on=())
        self.thrust_effort = 0.0
        self.joint_effort = 0.0
        self.declare_state("thrust_effort", "joint_effort")

    def initialize(self, t0: float) -> None:
        self.thrust_effort = 0.0
        self.joint_effort = 0.0

    def compute_outputs(self, t, u):
        return {"thrust_effort": np.array([self.thrust_effort]), "joint_effort": np.array([self.joint_effort])}

    def do_step(self, t, h, u):
        self.thrust_effort += h * float(np.abs(u["u"]).sum())
        self.joint_effort += h * float(np.abs(u["tau"]).sum())
