"""The build parameters of the path-following diagram: their ranges and choices, from which the
schema of its TOML scenarios and ``--set`` values is derived (``parameter_schema(build)``: one
``cosim.runs.schema.Field`` per keyword argument of ``build``, so the two cannot drift apart)."""

from __future__ import annotations

from typing import Callable

from cosim.runs.schema import Field, signature_schema
from components.direction_control import SHAPES
from components.paths import path_problems
from components.thruster_allocation import FRAME_CHANGES, THRUSTER_SETS
from components.usm.centre_of_mass import POINTS

THRUST_MODES = ("surge-ee", "surge-base", "allocation", "none")
COMPENSATIONS = ("none", "ilos", "ilos-depth")
JOINT_REFERENCES = ("direction", "zero", "z-step")

FIELDS = {
    "shape": Field(str, "body shape (5.12)", choices=SHAPES),
    "alpha": Field(float, "decay of the exponential shape (5.12c)", low=0.0, high=10.0),
    "joint_mode": Field(int, "joint control mode, Table 6.4", low=1, high=4),
    "joint_reference": Field(str, "direction control or a fixed reference (7.6)", choices=JOINT_REFERENCES),
    "thrust": Field(str, "thruster controller", choices=THRUST_MODES),
    "combination": Field(int, "thrust allocation combination, Table 6.5", low=1, high=4),
    "thrusters": Field(str, "thrusters used by the allocation (5.22)", choices=THRUSTER_SETS),
    "frame_change": Field(str, "how a_c reaches the frame of the forces (SPEC 4: rotate)", choices=FRAME_CHANGES),
    "p0": Field(list, "initial base position [m]", low=-1000.0, high=1000.0, length=3),
    "heading_deg": Field(float, "initial heading about z [deg]", low=-180.0, high=180.0),
    "surge0": Field(float, "initial base surge [m/s]", low=-2.0, high=2.0),
    "variant": Field(str, "model variant", choices=("standard", "heavy")),
    "rigid_inertia_scale": Field(float, "s in M = s M_R + M_A (SPEC 7)", low=0.1, high=20.0),
    "u_d": Field(float, "desired surge [m/s]", low=0.01, high=2.0),
    # lambda^2 regularises B_nu B_nu' in (5.18), which is singular with the longitudinal thrusters:
    # lam = 0 (or so small that lam^2 vanishes next to its entries) makes the allocation singular.
    "lam": Field(float, "damping factor lambda of the allocation (5.17)-(5.18)", low=1e-4, high=100.0),
    "K_lin_P": Field(list, "diagonal of K_lin,P [1/s]", low=0.0, high=100.0, length=3),
    "direction_period": Field(float, "sample period of direction control [s]", low=0.0005, high=0.1),
    "control_period": Field(float, "sample period of guidance and thrusters [s]", low=0.0005, high=0.1),
    "current_I": Field(list, "constant ocean current, inertial frame [m/s]", low=-2.0, high=2.0, length=3),
    "compensation": Field(str, "cross-track compensation: integral LOS", choices=COMPENSATIONS),
    "ilos_sigma": Field(list, "ILOS integral gains (y, z) [m/s]", low=0.0, high=10.0, length=2),
    "k_e_z": Field(float, "depth gain of (5.1) [1/s], 0: k_e", low=0.0, high=10.0),
    "path": Field(dict, "the path (components.paths): waypoints or helix; not given: the x-axis", check=path_problems),
    "forces_wrt": Field(str, "allocation about Table 6.5's reference or the CM", choices=("combination",) + POINTS),
    "slope": Field(float, "slope of the linear shape, 1 = (5.12b) (thesis 8.1)", low=0.0, high=10.0),
    "shape_vector": Field(list, "g(k) of the shape 'vector', k = 1..m tail to head (8.1)", low=0.0, high=10.0),
    "robot": Field(str, "robot TOML file (docs/robots.md), relative to the diagram's folder"),
    # thesis 8.1: thruster dynamics and energy (components/thruster_dynamics.py, components/effort.py)
    "thruster_time_constant": Field(float, "thrust time constant [s] (0: no lag)", low=0.0, high=10.0),
    "thruster_rate_limit": Field(float, "limit on the rate of the thrust command [N/s]", low=0.0, above=True),
    "thruster_max": Field(float, "thrust limit of every thruster [N]", low=0.0, above=True),
}
"""Ranges and choices of build's parameters; every other parameter is a number >= 0 or a string."""


def parameter_schema(build: Callable) -> dict[str, Field]:
    """One ``Field`` per parameter of ``build``: ``FIELDS``'s, else its default's kind (>= 0 for numbers)."""
    return signature_schema(build, FIELDS, source="path_following")
