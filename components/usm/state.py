"""Where each part of the plant state lives: ``x = [p_1_I, q, theta, nu_1, theta_dot]`` (4.13)-(4.14b).

=========  ============  =====================================================
part       size          meaning
=========  ============  =====================================================
p          3             base position p_1_I [m], inertial frame
q          4             base quaternion [eta, eps]
theta      n - 1         joint angles [rad]
nu         6             base twist nu_1 = [v; omega] [m/s, rad/s], base frame
theta_dot  n - 1         joint rates [rad/s]
zeta       n + 5         generalized velocity [nu_1; theta_dot]
=========  ============  =====================================================

The one place outside the compiled kernels that knows the offsets: the plant publishes these parts
as named outputs (``SnakeModel``), and the controllers that read the whole state ``x`` take the parts
with ``layout.theta`` etc. (``UsmParams.state_layout``). The numba kernels of ``dynamics`` and
``kinematics`` keep literal offsets, documented in their docstrings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateLayout:
    """Slices of the plant state of an ``n_links`` USM: ``x[layout.theta]`` are the joint angles."""

    n_links: int

    @property
    def n_joints(self) -> int:
        return self.n_links - 1

    @property
    def size(self) -> int:
        """2 n + 11."""
        return 2 * self.n_links + 11

    @property
    def p(self) -> slice:
        return slice(0, 3)

    @property
    def q(self) -> slice:
        return slice(3, 7)

    @property
    def theta(self) -> slice:
        return slice(7, 7 + self.n_joints)

    @property
    def zeta(self) -> slice:
        return slice(7 + self.n_joints, self.size)

    @property
    def nu(self) -> slice:
        return slice(7 + self.n_joints, 13 + self.n_joints)

    @property
    def theta_dot(self) -> slice:
        return slice(13 + self.n_joints, self.size)

    PARTS = ("p", "q", "theta", "nu", "theta_dot")
    """The parts in the order they are stacked in x."""

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Copies of the parts of ``x`` by name (``PARTS``)."""
        return {part: x[getattr(self, part)].copy() for part in self.PARTS}
