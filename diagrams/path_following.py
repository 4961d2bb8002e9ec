"""3D path following of the underwater swimming manipulator (thesis chapters 5-6, Appendix D).

The five blocks of Appendix D close the loop around the plant; ``effort`` only measures::

                       p_e, q_e, nu_e (to guidance and direction)
          +-------------------------------------------+
          |                                           |
          v                                           |
    +----------+ x_ref_I, omega_ref_e,  +-----------+ |
    | guidance |----------------------->| direction | |
    | (5.1-8)  |   alpha_ref_e          | (5.9-14)  | |
    +----------+                        +-----------+ |
          |                                  | theta_ref
          | (allocation only)                v        |
          |        +-----------+       +----------+   |
          +------->| thrusters |       |  joints  |   |
                   | (5.16) or |       |  (5.15)  |   |
                   | (5.17-22) |       +----------+   |
                   +-----------+          |  tau      |
                        | u               v           |
                        |           +-----------+     |
                        +---------->|   plant   |-----+
                        |           |  (4.14)   |----> x (to thrusters and joints)
                        |           +-----------+
                        |  tau (from joints)
                        v      v
                   +-------------------------------+
                   | effort: int sum|u|, sum|tau|  |
                   +-------------------------------+

==========================  =========================  =====  =============================================
signal                      from -> to                 size   meaning
==========================  =========================  =====  =============================================
plant.p_e, q_e, nu_e        -> guidance, direction      3/4/6  end-effector position [m] (I), quaternion,
                                                              twist [m/s, rad/s] (frame e) (4.27)-(4.28)
plant.x                     -> joints, thrusters        29     plant state [p, q, theta, nu, theta_dot]
guidance.x_ref_I            -> direction, (allocation)  3      reference direction (5.2), frame I
guidance.omega_ref_e        -> direction, (allocation)  3      reference angular velocity (5.5) [rad/s]
guidance.alpha_ref_e        -> direction, (allocation)  3      feed-forward of (5.9), (5.21) [rad/s^2]
direction.theta_ref         -> joints                   8      joint references (5.10) [rad]
direction.phi               (recorded)                  1      pointing error angle (3.6) [rad]
joints.tau                  -> plant, effort            8      joint torques (5.15) [N m]
thrusters.u                 -> plant, effort            7      thruster forces (5.16) or (5.18) [N]
effort.thrust_effort        (recorded)                  1      int sum |u_i| dt [N s]
effort.joint_effort         (recorded)                  1      int sum |tau_j| dt [N m s]
plant.p, q, theta, nu,      (recorded)                  ...    base position [m], quaternion, joint angles
theta_dot                                                      [rad], base twist, joint rates [rad/s]
==========================  =========================  =====  =============================================

``thrusters`` is ``SurgeControl`` (surge PI of the end-effector or the base, ``thrust="surge-ee"`` /
``"surge-base"``; ``"none"`` is that PI with zero gains: no thrust), or ``ThrustAllocation``
(``thrust="allocation"``, Table 6.5 ``combination``, ``thrusters`` "all" or "longitudinal"); the
allocation also takes ``x_ref_I``, ``omega_ref_e`` and ``alpha_ref_e`` from the guidance.
``joint_reference="zero"`` or ``"z-step"`` (thesis 7.6.2, 7.6.1) replaces direction control by a
fixed reference (straight, or 1 rad on every z-joint) that still reports the pointing error.

Rates (SPEC 5): the master step (``SIMULATION["step"]`` = 1 ms) is the rate of the plant's RK4 step,
of the joint servo (its closed loop has eigenvalues near -190 1/s) and of ``effort``; direction
control is sampled every ``direction_period`` (2 ms), guidance and thrusters every ``control_period``
(10 ms), all held in between. Halving all four steps (0.5, 0.5, 1, 5 ms) changes the end-effector
cross-track errors at 200 s by less than 1 cm (``tests/test_path_following_system.py``; the measured
figures are in docs/results.md). At a 10 ms direction period the k_D loop of (5.9) through the fast joint servo flips sign every sample.

Scenarios are the TOML files in ``diagrams/scenarios/``: a one-line ``description`` naming the
thesis figure, and any of ``build``'s keyword arguments, checked against ``SCENARIO_SCHEMA`` (derived
from ``build``'s signature, so the two cannot drift apart).
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import numpy as np

from cosim import Block, Diagram
from cosim.block import as_signal
from cosim.errors import CosimError, brief
from cosim.schema import Field, SchemaError, load_toml, validate
from components.attitude.error_geometry import reduced_attitude_error
from components.direction_control import SHAPES, DirectionControl
from components.effort import EffortMeter
from components.guidance import Guidance
from components.joint_control import JointControl
from components.reporting import write_animation, write_comparison, write_figures
from components.snake_model import SnakeModel
from components.thruster_allocation import FRAME_CHANGES, THRUSTER_SETS, SurgeControl, ThrustAllocation
from components.usm.params import load_params
from components.usm.kinematics import base_rotation
from components.usm.so3 import axis_rotation, rot_to_quat

SIMULATION = {
    "step": 0.001,
    "t_end": 200.0,
    "record": ["plant.p", "plant.q", "plant.theta", "plant.nu", "plant.theta_dot", "plant.p_e", "plant.q_e",
               "plant.nu_e", "guidance.x_ref_I", "direction.theta_ref", "direction.phi", "joints.tau",
               "thrusters.u", "effort.thrust_effort", "effort.joint_effort"],
    "record_interval": 0.05,
}

SWAP_PARAMETERS = {"plant": ["p0", "q0", "theta0", "nu0", "theta_dot0"]}
"""What ``cosim run --plant PLANT.fmu`` (docs/fmu.md) passes on to the FMU: the scenario's initial state."""

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
DEFAULT_SCENARIO = "6.2-linear"
THRUST_MODES = ("surge-ee", "surge-base", "allocation", "none")
JOINT_REFERENCES = ("direction", "zero", "z-step")
LAST_WINDOW = 50.0
"""[s] the window at the end of a run over which the oscillation metrics are taken."""


class FixedJointReference(Block):
    """A constant joint reference ``theta_ref`` [rad] in place of direction control (thesis 7.6.1,
    7.6.2), which still reports the end-effector's pointing error ``phi`` (3.6) [rad] with respect to
    the guidance direction ``x_ref_I``. Inputs: ``q_e`` (4), ``x_ref_I`` (3)."""

    def __init__(self, name: str, theta_ref: np.ndarray, *, period: float | None):
        super().__init__(name, period=period)
        self.theta_ref = np.asarray(self.add_parameter("theta_ref", np.asarray(theta_ref, float), unit="rad",
                                                       description="the fixed joint references"))
        self.add_input("q_e", 4, description="end-effector quaternion [eta, eps]", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("x_ref_I", 3, description="reference direction (5.2)", default=[1.0, 0.0, 0.0])
        self.add_output("theta_ref", self.theta_ref.size, unit="rad", description="joint references", depends_on=())
        self.add_output("phi", 1, unit="rad", description="end-effector pointing error (3.6)")

    def parameters_changed(self) -> None:
        self.theta_ref = as_signal(self.parameter("theta_ref"), self.theta_ref.size, f"block '{self.name}' theta_ref")

    def compute_outputs(self, t, u):
        R_I_e = base_rotation(u["q_e"])
        return {"theta_ref": self.theta_ref.copy(),
                "phi": np.array([reduced_attitude_error(R_I_e.T @ u["x_ref_I"]).phi])}


def heading_quaternion(heading_deg: float) -> np.ndarray:
    """The base quaternion of a level robot turned by ``heading_deg`` [deg] about the inertial z-axis."""
    return rot_to_quat(axis_rotation(2, np.deg2rad(heading_deg)))


def build(shape: str = "linear", alpha: float = 1.0, joint_mode: int = 1, joint_reference: str = "direction",
          thrust: str = "surge-ee", combination: int = 1, thrusters: str = "all", frame_change: str = "rotate",
          p0: list = (0.0, 10.0, -5.0), heading_deg: float = 0.0, surge0: float = 0.45,
          variant: str = "standard", rigid_inertia_scale: float = 1.0,
          u_d: float = 0.5, k_e: float = 0.5 / 15.0, k_P: float = 2.0, k_D: float = 3.0,
          k_theta_P: float = 30.0, k_theta_D: float = 50.0, k_u_P: float = 100.0, k_u_I: float = 5.0,
          K_lin_P: list = (0.2, 0.1, 0.1), k_u_I_allocation: float = 0.01, k_ang_P: float = 0.2,
          k_ang_D: float = 1.0, lam: float = 0.02, direction_period: float = 0.002,
          control_period: float = 0.01) -> Diagram:
    """The closed loop of the module docstring.

    Initial state: base at ``p0`` [m], level, turned ``heading_deg`` [deg] about z, straight, moving
    forward at ``surge0`` [m/s] (base frame). Model: ``variant`` ("standard", Appendix C; "heavy",
    Appendix E) with ``rigid_inertia_scale`` s in M = s M_R + M_A (SPEC 7); plant and controllers
    share it. Gains: Table 6.1 (``u_d`` [m/s], ``k_e`` [1/s], ``k_P``, ``k_D`` [s], ``k_theta_P``
    [N m/rad], ``k_theta_D`` [N m s/rad]) and Table 6.2 (``k_u_P`` [N s/m], ``k_u_I`` [N/m] of the
    PI; ``K_lin_P`` [1/s], ``k_u_I_allocation`` [1/s^2], ``k_ang_P`` [1/s^2], ``k_ang_D`` [1/s],
    ``lam`` of the allocation; ``frame_change`` "rotate" (SPEC 4) or "none", the thesis's literal
    reading of how a_c reaches the frame of the forces). ``joint_mode`` 1-4 is Table 6.4. ``control_period`` [s] samples
    guidance and thrusters, ``direction_period`` [s] direction control.
    """
    check_arguments(locals())
    model = load_params(None, variant=variant, rigid_inertia_scale=rigid_inertia_scale)
    d = Diagram("path_following")
    d.add(SnakeModel("plant", variant=variant, rigid_inertia_scale=rigid_inertia_scale, p0=p0,
                     q0=heading_quaternion(heading_deg), nu0=(surge0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    d.add(Guidance("guidance", u_d=u_d, k_e=k_e, period=control_period))
    if joint_reference == "direction":
        d.add(DirectionControl("direction", k_P=k_P, k_D=k_D, shape=shape, alpha=alpha, period=direction_period))
        for signal in ("q_e", "nu_e"):
            d.connect(f"plant.{signal}", f"direction.{signal}")
        for signal in ("x_ref_I", "omega_ref_e", "alpha_ref_e"):
            d.connect(f"guidance.{signal}", f"direction.{signal}")
    else:
        theta_ref = np.zeros(model.n_joints)
        if joint_reference == "z-step":
            theta_ref[0::2] = 1.0  # unit step on the z-joints 1, 3, 5, 7 (thesis Figure 7.1)
        d.add(FixedJointReference("direction", theta_ref, period=direction_period))
        d.connect("plant.q_e", "direction.q_e")
        d.connect("guidance.x_ref_I", "direction.x_ref_I")
    d.add(JointControl.for_mode(joint_mode, "joints", k_theta_P=k_theta_P, k_theta_D=k_theta_D, params=model,
                                period=None))
    d.add(_thruster_block(thrust, combination, thrusters, frame_change, model, u_d, k_u_P, k_u_I, K_lin_P,
                          k_u_I_allocation, k_ang_P, k_ang_D, lam, control_period))
    d.add(EffortMeter("effort", n_thrusters=model.n_thrusters, n_joints=model.n_joints, period=None))
    for signal in ("p_e", "q_e", "nu_e"):
        d.connect(f"plant.{signal}", f"guidance.{signal}")
    d.connect("plant.x", "joints.x")
    d.connect("direction.theta_ref", "joints.theta_ref")
    d.connect("joints.tau", "plant.tau")
    d.connect("plant.x", "thrusters.x")
    d.connect("thrusters.u", "plant.u")
    d.connect("thrusters.u", "effort.u")
    d.connect("joints.tau", "effort.tau")
    if thrust == "allocation":
        for signal in ("x_ref_I", "omega_ref_e", "alpha_ref_e"):
            d.connect(f"guidance.{signal}", f"thrusters.{signal}")
    return d


def _thruster_block(thrust, combination, thrusters, frame_change, model, u_d, k_u_P, k_u_I, K_lin_P,
                    k_u_I_allocation, k_ang_P, k_ang_D, lam, period) -> Block:
    """The ``thrusters`` block of the thrust mode (see the module docstring)."""
    if thrust == "allocation":
        return ThrustAllocation.for_combination(combination, "thrusters", K_lin_P=K_lin_P, k_u_I=k_u_I_allocation,
                                                k_ang_P=k_ang_P, k_ang_D=k_ang_D, lam=lam, u_d=u_d,
                                                thrusters=thrusters, frame_change=frame_change, params=model,
                                                period=period)
    gains = (0.0, 0.0) if thrust == "none" else (k_u_P, k_u_I)
    return SurgeControl("thrusters", k_u_P=gains[0], k_u_I=gains[1], u_d=u_d,
                        velocity_of="base" if thrust == "surge-base" else "end", params=model, period=period)


# ----- scenarios --------------------------------------------------------------------------------
_LIMITS = {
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
}
"""Ranges and choices of build's parameters; every other parameter is a number >= 0 or a string."""


def _scenario_schema() -> dict[str, Field]:
    """One ``Field`` per parameter of ``build`` (kind from its default), plus ``description``."""
    schema = {"description": Field(str, "one line naming the thesis figure")}
    for name, parameter in inspect.signature(build).parameters.items():
        default = parameter.default
        kind = list if isinstance(default, (list, tuple)) else type(default)
        schema[name] = _LIMITS.get(name) or Field(kind, name, low=0.0 if kind in (int, float) else None)
    stray = set(_LIMITS) - set(schema)
    if stray:
        raise CosimError(f"path_following: _LIMITS names parameters build() does not have: {sorted(stray)}")
    return schema


SCENARIO_SCHEMA = _scenario_schema()


def check_arguments(arguments: dict[str, Any]) -> None:
    """Check ``build``'s arguments (from a scenario or ``--set``) against ``SCENARIO_SCHEMA``;
    ``SchemaError`` names every bad one."""
    values = {k: list(v) if isinstance(v, (tuple, np.ndarray)) else v for k, v in arguments.items()}
    validate(values, SCENARIO_SCHEMA, "path_following.build")


def list_scenarios() -> list[str]:
    """The scenario names: the stems of ``diagrams/scenarios/*.toml``, sorted."""
    return sorted(path.stem for path in SCENARIO_DIR.glob("*.toml"))


def scenario_file(name: str) -> Path:
    """The file of scenario ``name``, one of ``list_scenarios()`` (so no name reaches outside
    ``SCENARIO_DIR``)."""
    known = list_scenarios()
    if not isinstance(name, str) or name not in known:
        raise CosimError(f"unknown scenario {brief(name)}; known: {', '.join(known)}")
    return SCENARIO_DIR / f"{name}.toml"


def load_scenario(name: str | None = None) -> dict[str, Any]:
    """The build parameters of scenario ``name`` (default 6.2 linear), validated against
    ``SCENARIO_SCHEMA``; ``SchemaError`` lists every problem with file and key."""
    path = scenario_file(name or DEFAULT_SCENARIO)
    return validate_scenario(load_toml(path), str(path))


def validate_scenario(data: dict[str, Any], source: str) -> dict[str, Any]:
    """``data`` checked against ``SCENARIO_SCHEMA`` (``description`` required), without it."""
    checked = validate(data, SCENARIO_SCHEMA, source, required=("description",))
    description = checked.pop("description")
    if "\n" in description or not description.strip():
        raise SchemaError(source, [f"description must be one non-empty line, got {brief(description)}"])
    return checked


# ----- after a run --------------------------------------------------------------------------------
def metrics(result) -> dict[str, float]:
    """The summary figures of a run: end-effector cross-track errors y, z [m] at the end, the
    peak-to-peak of y and the mean of z over the last ``LAST_WINDOW`` s, and the efforts."""
    t, p_e_I = result.t, result["plant.p_e"]
    last = t >= t[-1] - LAST_WINDOW
    return {"y_final": float(p_e_I[-1, 1]), "z_final": float(p_e_I[-1, 2]),
            "y_peak_to_peak_last_50s": float(np.ptp(p_e_I[last, 1])),
            "z_mean_last_50s": float(np.mean(p_e_I[last, 2])),
            "thrust_effort": float(result["effort.thrust_effort"][-1, 0]),
            "joint_effort": float(result["effort.joint_effort"][-1, 0])}


def report(result, out_dir, params, scenario=None) -> dict[str, Any]:
    """Thesis-style figures and the 3D animation (``components.reporting``) into ``out_dir``, titled
    with the scenario's name and description; returns ``metrics(result)`` and the written files
    for summary.json."""
    summary: dict[str, Any] = metrics(result)
    full = {**{k: v.default for k, v in inspect.signature(build).parameters.items()}, **params}
    if scenario is not None:
        full.update(scenario=scenario, description=load_toml(scenario_file(scenario))["description"])
    usm_params = load_params(None, variant=full["variant"], rigid_inertia_scale=full["rigid_inertia_scale"])
    figures = write_figures(result, Path(out_dir), full)
    summary["figures"] = [str(p) for p in figures]
    animation = write_animation(result, Path(out_dir), full, usm_params)
    summary["animation"] = None if animation is None else str(animation)
    return summary


def compare(results, out_dir, summaries) -> list[Path]:
    """Overlay figures of several runs (thesis Figures 6.2-6.6)."""
    return write_comparison(results, Path(out_dir), summaries)
