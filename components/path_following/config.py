"""The path-following diagram's configuration, grouped by block: ``configure(params, folder)`` turns
the flat keyword arguments of ``build`` (the TOML keys and ``--set`` names, already checked against
the schema) into one ``PathFollowingConfig`` of

* ``plant``: the snake model (chapter 4), its robot and initial state; its ``model`` is the one the
  plant and every controller share;
* ``guidance``: (5.1)-(5.8) and the path;
* ``direction``: direction control (5.9)-(5.14), the body shape (5.12);
* ``joints``: joint control (5.15), Table 6.4's mode;
* ``thrust``: the ``thrusters`` block, the surge PI (5.16) or the allocation (5.17)-(5.22);
* ``options``: the blocks beyond Appendix D's, each None when the diagram goes without it: a fixed
  joint reference in place of direction control (7.6.1, 7.6.2), thruster dynamics (8.1), integral LOS
  (Borhaug et al. 2008, docs/controllers.md).

Every translation of a flat option into what a block takes (a heading into a quaternion, ``thrust =
"none"`` into zero gains, ``k_e_z`` into a pair of gains, ...) is here, once; the block factories of
``diagrams/path_following.py`` only pass a group on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from components.path_following.initial_state import heading_quaternion
from components.usm.params import UsmParams, load_params


@dataclass(frozen=True)
class PlantConfig:
    """``SnakeModel``: the robot (``params_path`` a robot file, or "" and the built-in ``variant``),
    ``rigid_inertia_scale`` s in M = s M_R + M_A (SPEC 7), the ocean current ``current_I`` [m/s] and
    the initial base position ``p0`` [m], quaternion ``q0`` and twist ``nu0`` [m/s, rad/s]."""

    model: UsmParams
    params_path: str
    variant: str
    rigid_inertia_scale: float
    current_I: Any
    p0: Any
    q0: np.ndarray
    nu0: tuple[float, ...]


@dataclass(frozen=True)
class GuidanceConfig:
    """``Guidance`` (5.1)-(5.8): desired surge ``u_d`` [m/s], cross-track gain ``k_e`` [1/s] (a number,
    or (y, z) when a depth gain is given), ``path`` (None: the inertial x-axis), sample ``period`` [s]."""

    u_d: float
    k_e: float | tuple[float, float]
    path: dict | None
    period: float


@dataclass(frozen=True)
class DirectionConfig:
    """``DirectionControl`` (5.9)-(5.14): gains ``k_P``, ``k_D`` [s], the body ``shape`` (5.12) with its
    ``alpha``, ``slope`` and ``shape_vector``, sample ``period`` [s]."""

    k_P: float
    k_D: float
    shape: str
    alpha: float
    slope: float
    shape_vector: Any
    period: float


@dataclass(frozen=True)
class JointConfig:
    """``JointControl`` (5.15) in Table 6.4's ``mode`` with gains ``k_theta_P`` [N m/rad] and
    ``k_theta_D`` [N m s/rad]; it runs at the master step."""

    mode: int
    k_theta_P: float
    k_theta_D: float


@dataclass(frozen=True)
class ThrustConfig:
    """The ``thrusters`` block, sampled every ``period`` [s] towards the desired surge ``u_d`` [m/s]:
    with ``allocation`` ``ThrustAllocation`` (5.17)-(5.22) of Table 6.5's ``combination`` (its
    reference of the forces unless ``forces_wrt`` names another), else ``SurgeControl`` (5.16), the PI
    ``k_u_P`` [N s/m], ``k_u_I`` [N/m] of the velocity of ``velocity_of`` ("end" or "base")."""

    allocation: bool
    u_d: float
    period: float
    k_u_P: float
    k_u_I: float
    velocity_of: str
    combination: int
    thrusters: str
    frame_change: str
    forces_wrt: str | None
    K_lin_P: Any
    k_u_I_allocation: float
    k_ang_P: float
    k_ang_D: float
    lam: float


@dataclass(frozen=True)
class FixedReferenceConfig:
    """``FixedJointReference`` in place of direction control: the joint angles ``theta_ref`` [rad]
    (straight, or 1 rad on every z-joint), sampled every ``period`` [s] like direction control."""

    theta_ref: np.ndarray
    period: float


@dataclass(frozen=True)
class ThrusterDynamicsConfig:
    """``ThrusterDynamics`` (8.1) between ``thrusters`` and the plant: lag ``time_constant`` [s], rate
    limit ``rate_limit`` [N/s], saturation ``u_max`` [N]."""

    time_constant: float
    rate_limit: float
    u_max: float


@dataclass(frozen=True)
class CompensationConfig:
    """``IntegralLos``: integral gains ``sigma`` (y, z) [m/s] and the lookahead distances
    u_d / k_e (y, z) [m] of the guidance it corrects, sampled every ``period`` [s]."""

    sigma: Any
    lookahead: tuple[float, float]
    period: float


@dataclass(frozen=True)
class Options:
    """The blocks beyond Appendix D's five, each None when the diagram goes without it."""

    fixed_reference: FixedReferenceConfig | None
    thruster_dynamics: ThrusterDynamicsConfig | None
    compensation: CompensationConfig | None


@dataclass(frozen=True)
class PathFollowingConfig:
    """The whole diagram's configuration, one group per block (module docstring)."""

    plant: PlantConfig
    guidance: GuidanceConfig
    direction: DirectionConfig
    joints: JointConfig
    thrust: ThrustConfig
    options: Options


def configure(p: Mapping[str, Any], folder: Path) -> PathFollowingConfig:
    """The groups of build's flat parameters ``p`` (every key of its signature); a ``robot`` file is
    relative to ``folder`` (the diagram file's). ``ValueError`` as ``robot_model``."""
    robot_path, variant, model = robot_model(p["robot"], p["variant"], p["rigid_inertia_scale"], folder)
    k_e_yz = (p["k_e"], p["k_e_z"] or p["k_e"])
    plant = PlantConfig(
        model=model,
        params_path=robot_path,
        variant=variant,
        rigid_inertia_scale=p["rigid_inertia_scale"],
        current_I=p["current_I"],
        p0=p["p0"],
        q0=heading_quaternion(p["heading_deg"]),
        nu0=(p["surge0"], 0.0, 0.0, 0.0, 0.0, 0.0),
    )
    guidance = GuidanceConfig(
        u_d=p["u_d"], k_e=k_e_yz if p["k_e_z"] else p["k_e"], path=p["path"], period=p["control_period"]
    )
    direction = DirectionConfig(
        k_P=p["k_P"],
        k_D=p["k_D"],
        shape=p["shape"],
        alpha=p["alpha"],
        slope=p["slope"],
        shape_vector=p["shape_vector"],
        period=p["direction_period"],
    )
    joints = JointConfig(mode=p["joint_mode"], k_theta_P=p["k_theta_P"], k_theta_D=p["k_theta_D"])
    surge_gains = (0.0, 0.0) if p["thrust"] == "none" else (p["k_u_P"], p["k_u_I"])  # "none": no thrust
    thrust = ThrustConfig(
        allocation=p["thrust"] == "allocation",
        u_d=p["u_d"],
        period=p["control_period"],
        k_u_P=surge_gains[0],
        k_u_I=surge_gains[1],
        velocity_of="base" if p["thrust"] == "surge-base" else "end",
        combination=p["combination"],
        thrusters=p["thrusters"],
        frame_change=p["frame_change"],
        forces_wrt=None if p["forces_wrt"] == "combination" else p["forces_wrt"],
        K_lin_P=p["K_lin_P"],
        k_u_I_allocation=p["k_u_I_allocation"],
        k_ang_P=p["k_ang_P"],
        k_ang_D=p["k_ang_D"],
        lam=p["lam"],
    )
    return PathFollowingConfig(plant, guidance, direction, joints, thrust, _options(p, model, k_e_yz))


def _options(p: Mapping[str, Any], model: UsmParams, k_e_yz: tuple[float, float]) -> Options:
    fixed_reference = None
    if p["joint_reference"] != "direction":  # thesis 7.6.2 ("zero"), 7.6.1 ("z-step")
        theta_ref = np.zeros(model.n_joints)
        if p["joint_reference"] == "z-step":
            theta_ref[[a == "z" for a in model.joint_axis_names]] = 1.0  # unit step on the z-joints (Figure 7.1)
        fixed_reference = FixedReferenceConfig(theta_ref, p["direction_period"])
    thruster_dynamics = None
    if p["thruster_dynamics"]:  # thesis 8.1: the thrust the plant gets lags the command
        thruster_dynamics = ThrusterDynamicsConfig(
            p["thruster_time_constant"], p["thruster_rate_limit"], p["thruster_max"]
        )
    compensation = None
    if p["compensation"] != "none":  # integral LOS on the path-frame error
        sigma = (0.0, p["ilos_sigma"][1]) if p["compensation"] == "ilos-depth" else p["ilos_sigma"]
        lookahead = tuple(p["u_d"] / k if k > 0 else float("inf") for k in k_e_yz)  # the block rejects inf
        compensation = CompensationConfig(sigma, lookahead, p["control_period"])
    return Options(fixed_reference, thruster_dynamics, compensation)


def robot_model(robot: str, variant: str, rigid_inertia_scale: float, folder: Path) -> tuple[str, str, UsmParams]:
    """(robot file path, plant variant, model) of build's ``robot``, ``variant`` and
    ``rigid_inertia_scale``: the built-in ``variant`` when ``robot`` is "", else the robot file
    (relative to ``folder``; absolute as given) with its own variant. ``ValueError`` naming the key if
    the file does not exist or a variant other than "standard" is given with it."""
    if robot == "":
        return "", variant, load_params(None, variant=variant, rigid_inertia_scale=rigid_inertia_scale)
    path = Path(robot) if Path(robot).is_absolute() else Path(folder) / robot
    if not path.is_file():
        raise ValueError(f"path_following.build: robot = {robot!r}: no such file {str(path)!r}")
    if variant != "standard":
        raise ValueError(f"path_following.build: robot = {robot!r} and variant = {variant!r}: give one of them")
    return str(path), "", load_params(path, rigid_inertia_scale=rigid_inertia_scale)
