"""3D path following of the underwater swimming manipulator (thesis chapters 5-6, Appendix D).

The five blocks of Appendix D close the loop around the plant; ``effort`` only measures;
``thruster_dynamics`` (thesis 8.1, only with ``thruster_dynamics=True``) sits at ``[td]``::

                       p_e, q_e, nu_e (to guidance and direction)
          +-------------------------------------------+
          |                                           |
          v                                           |
    +----------+ x_ref_I, omega_ref_e,  +-----------+ |
    | guidance |----------------------->| direction | |
    | (5.1-8), |   alpha_ref_e          | (5.9-14)  | |
    | path     |--> e_p (recorded)      +-----------+ |
    +----------+                                      |
          |                                  | theta_ref
          | (allocation only)                v        |
          |        +-----------+       +----------+   |
          +------->| thrusters |       |  joints  |   |
                   | (5.16) or |       |  (5.15)  |   |
                   | (5.17-22) |       +----------+   |
                   +-----------+          |  tau      |
                        | u               v           |
                      [td]          +-----------+     |
                        +---------->|   plant   |-----+
                        |           |  (4.14)   |----> x (to thrusters and joints)
                        |           +-----------+----> theta_dot (to effort)
                        |  tau (from joints)
                        v      v
                   +----------------------------------------+
                   | effort: int sum|u|, sum|tau|, energy   |
                   +----------------------------------------+

With ``compensation`` "ilos" or "ilos-depth" a sixth controller closes a slow loop around the
guidance; its output is its state only (no direct feedthrough), so the loop is not algebraic::

    +----------+  e_p (path-frame error)   +--------------------------+
    | guidance |-------------------------->| compensation             |
    | (5.1-8)  |<--------------------------| integral LOS (Borhaug    |
    +----------+  e_bias_p (sigma e_int)   | et al. 2008), no feedthr.|
                                           +--------------------------+

==========================  =========================  =====  =============================================
signal                      from -> to                 size   meaning
==========================  =========================  =====  =============================================
plant.p_e, q_e, nu_e        -> guidance, direction      3/4/6  end-effector position [m] (I), quaternion,
                                                              twist [m/s, rad/s] (frame e) (4.27)-(4.28)
plant.x                     -> joints, thrusters        29     plant state [p, q, theta, nu, theta_dot]
guidance.x_ref_I            -> direction, (allocation)  3      reference direction (5.2), frame I
guidance.omega_ref_e        -> direction, (allocation)  3      reference angular velocity (5.5) [rad/s]
guidance.alpha_ref_e        -> direction, (allocation)  3      feed-forward of (5.9), (5.21) [rad/s^2]
guidance.e_p                -> (compensation), recorded 3      end-effector error in the path frame [m]
                                                              (along-track, normal, binormal; p_e on x)
direction.theta_ref         -> joints                   8      joint references (5.10) [rad]
direction.phi               (recorded)                  1      pointing error angle (3.6) [rad]
joints.tau                  -> plant, effort            8      joint torques (5.15) [N m]
thrusters.u                 -> plant, effort            7      thruster forces (5.16) or (5.18) [N]
                            (-> thruster_dynamics)             (the command, with thruster dynamics)
thruster_dynamics.u         -> plant, effort            7      thrust produced (saturation, rate limit,
                                                              lag; components/thruster_dynamics.py) [N]
plant.theta_dot             -> effort                   8      joint rates, for the joint power [rad/s]
effort.thrust_effort        (recorded)                  1      int sum |u_i| dt [N s]
effort.joint_effort         (recorded)                  1      int sum |tau_j| dt [N m s]
compensation.e_bias_p       -> guidance                 3      ILOS bias sigma e_int added to e_p in (5.1) [m]
effort.thrust_energy        (recorded)                  1      int sum c |u_i|^1.5 dt [J]
effort.joint_energy         (recorded)                  1      int sum |tau_j theta_dot_j| / eta dt [J]
plant.p, q, theta, nu,      (recorded)                  ...    base position [m], quaternion, joint angles
theta_dot                                                      [rad], base twist, joint rates [rad/s]
==========================  =========================  =====  =============================================

``guidance`` follows ``path`` (``components.paths``: the inertial x-axis of the thesis by default,
waypoints or a helix); its input ``e_bias_p`` stays at its default 0 unless ``compensation`` is on.

``thrusters`` is ``SurgeControl`` (surge PI of the end-effector or the base, ``thrust="surge-ee"`` /
``"surge-base"``; ``"none"`` is that PI with zero gains: no thrust), or ``ThrustAllocation``
(``thrust="allocation"``, Table 6.5 ``combination``, ``thrusters`` "all", "longitudinal" or
"longitudinal+vertical", ``forces_wrt`` "cm" / "cm-straight" for moments about the centre of mass); the
allocation also takes ``x_ref_I``, ``omega_ref_e`` and ``alpha_ref_e`` from the guidance.
``joint_reference="zero"`` or ``"z-step"`` (thesis 7.6.2, 7.6.1) replaces direction control by a
fixed reference (straight, or 1 rad on every z-joint) that still reports the pointing error.
``robot`` (a robot TOML file, docs/robots.md) replaces the built-in model in the plant and in every
controller; the sizes in the table are then that robot's (13 links: theta 12, u its thrusters).

Rates (SPEC 5): the master step (``SIMULATION["step"]`` = 1 ms) is the rate of the plant's RK4 step,
of the joint servo (its closed loop has eigenvalues near -190 1/s), of ``effort`` and ``thruster_dynamics``; direction
control is sampled every ``direction_period`` (2 ms), guidance and thrusters every ``control_period``
(10 ms), all held in between. Halving all four steps (0.5, 0.5, 1, 5 ms) changes the end-effector
cross-track errors at 200 s by less than 0.1 mm (measured 8 um and 31 um, docs/results.md;
``tests/test_path_following_system.py`` holds the bound). At a 10 ms direction period the k_D loop
of (5.9) through the fast joint servo flips sign every sample.

The code reads as the figure, top to bottom: ``CONNECTIONS`` is its arrows as a table, one row
per wire (source -> destination) in the order the figure reads (guidance -> direction -> joints ->
plant, thrusters -> plant, the plant's feedback; then integral LOS and the effort meter), each with
the condition ``when`` it is wired under (``WHEN``: direction control rather than a fixed reference,
allocation, thruster dynamics or not, compensation). ``build``'s flat keyword arguments, the TOML
keys and ``--set`` names, are grouped by block in one place (``components.path_following.config``:
plant, guidance, direction, joints, thrust, and options for the optional blocks); ``wire`` makes each
block with one small factory taking its group, then connects the table's rows that hold.

``STUDY`` is what ``cosim run`` and ``cosim sweep`` get from this file (``cosim.runs.study``): the
scenarios are the TOML files in ``scenarios/`` beside it, a one-line ``description`` naming the
thesis figure and any of ``build``'s keyword arguments, checked against ``SCENARIO_SCHEMA`` (derived
from ``build``'s signature, ``components.path_following.parameters``); metrics, report and sweep
comparison are ``components.path_following``'s; ``--plant PATH.fmu`` swaps the ``plant`` and hands
it the scenario's initial state.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from cosim import Block, Diagram
from cosim.core.block import as_signal
from cosim.portable import matvec_transposed
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.schema import check_arguments
from cosim.runs.study import Study
from components.attitude.error_geometry import reduced_attitude_error
from components.direction_control import DirectionControl
from components.current_compensation import IntegralLos
from components.effort import EffortMeter
from components.guidance import Guidance
from components.joint_control import JointControl
from components.path_following import Report, compare, metrics, parameter_schema
from components.paths import make_path
from components.reporting.scene_geometry import BODY_SIGNALS, TRAIL_SIGNAL, link_segments, path_points
from components.path_following.config import (
    CompensationConfig,
    DirectionConfig,
    FixedReferenceConfig,
    GuidanceConfig,
    JointConfig,
    PathFollowingConfig,
    PlantConfig,
    ThrustConfig,
    ThrusterDynamicsConfig,
    configure,
    robot_model,
)
from components.snake_model import SnakeModel
from components.thruster_allocation import SurgeControl, ThrustAllocation
from components.thruster_dynamics import MAX_THRUST, RATE_LIMIT, TIME_CONSTANT, ThrusterDynamics
from components.usm.kinematics import base_rotation
from components.usm.params import UsmParams

HERE = Path(__file__).resolve().parent
"""This file's folder: scenarios and robot files are relative to it."""

SIMULATION = {
    "step": 0.001,
    "t_end": 200.0,
    "record": [
        "plant.p",
        "plant.q",
        "plant.theta",
        "plant.nu",
        "plant.theta_dot",
        "plant.p_e",
        "plant.q_e",
        "plant.nu_e",
        "guidance.x_ref_I",
        "guidance.e_p",
        "guidance.s",
        "direction.theta_ref",
        "direction.phi",
        "joints.tau",
        "thruster*.u",  # thrusters.u, and thruster_dynamics.u when there is one
        "effort.thrust_effort",
        "effort.joint_effort",
        "effort.thrust_energy",
        "effort.joint_energy",
    ],
    "record_interval": 0.05,
}


# ----- the wiring of Appendix D, as the code walks it -------------------------------------------
class Wire(NamedTuple):
    """One connection of the diagram: output ``source`` -> input ``destination`` ("block.port"),
    made only when the condition ``when`` of ``WHEN`` holds ("": always)."""

    source: str
    destination: str
    when: str = ""


# fmt: off
CONNECTIONS: tuple[Wire, ...] = (
    # guidance (5.1)-(5.8) -> direction control (5.9)-(5.14): direction, its rate and acceleration
    Wire("guidance.x_ref_I",       "direction.x_ref_I"),
    Wire("guidance.omega_ref_e",   "direction.omega_ref_e",   "direction control"),
    Wire("guidance.alpha_ref_e",   "direction.alpha_ref_e",   "direction control"),
    # direction control -> joint control (5.15) -> plant (4.14)
    Wire("direction.theta_ref",    "joints.theta_ref"),
    Wire("joints.tau",             "plant.tau"),
    # guidance -> thrust allocation (5.17)-(5.22) -> [thruster dynamics (8.1)] -> plant
    Wire("guidance.x_ref_I",       "thrusters.x_ref_I",       "allocation"),
    Wire("guidance.omega_ref_e",   "thrusters.omega_ref_e",   "allocation"),
    Wire("guidance.alpha_ref_e",   "thrusters.alpha_ref_e",   "allocation"),
    Wire("thrusters.u",            "plant.u",                 "no thruster dynamics"),
    Wire("thrusters.u",            "thruster_dynamics.u_c",   "thruster dynamics"),
    Wire("thruster_dynamics.u",    "plant.u",                 "thruster dynamics"),
    # plant feedback: the end-effector (4.27)-(4.28) to guidance and direction, the state to the rest
    Wire("plant.p_e",              "guidance.p_e"),
    Wire("plant.q_e",              "guidance.q_e"),
    Wire("plant.nu_e",             "guidance.nu_e"),
    Wire("plant.q_e",              "direction.q_e"),
    Wire("plant.nu_e",             "direction.nu_e",          "direction control"),
    Wire("plant.x",                "joints.x"),
    Wire("plant.x",                "thrusters.x"),
    # integral LOS around the guidance (docs/controllers.md): no direct feedthrough, so no algebraic loop
    Wire("guidance.e_p",           "compensation.e_p",        "compensation"),
    Wire("compensation.e_bias_p",  "guidance.e_bias_p",       "compensation"),
    # the effort meter, not in Appendix D: it only measures the actuators
    Wire("thrusters.u",            "effort.u",                "no thruster dynamics"),
    Wire("thruster_dynamics.u",    "effort.u",                "thruster dynamics"),
    Wire("joints.tau",             "effort.tau"),
    Wire("plant.theta_dot",        "effort.theta_dot"),
)
"""Appendix D's connections in the order its diagram reads (the figure of the module docstring):
what ``build`` wires, row by row, when the row's ``when`` holds."""
# fmt: on

WHEN: dict[str, Callable[[PathFollowingConfig], bool]] = {
    "": lambda config: True,
    "direction control": lambda config: config.options.fixed_reference is None,  # not 7.6.1, 7.6.2
    "allocation": lambda config: config.thrust.allocation,  # the surge PI (5.16) takes no reference
    "thruster dynamics": lambda config: config.options.thruster_dynamics is not None,
    "no thruster dynamics": lambda config: config.options.thruster_dynamics is None,
    "compensation": lambda config: config.options.compensation is not None,
}
"""The conditions of ``CONNECTIONS``'s rows, on the grouped configuration."""


def connections(config: PathFollowingConfig) -> list[tuple[str, str]]:
    """The rows of ``CONNECTIONS`` that hold for ``config``, as (source, destination), in order."""
    return [(row.source, row.destination) for row in CONNECTIONS if WHEN[row.when](config)]


def build(
    shape: str = "linear",
    alpha: float = 1.0,
    joint_mode: int = 1,
    joint_reference: str = "direction",
    thrust: str = "surge-ee",
    combination: int = 1,
    thrusters: str = "all",
    frame_change: str = "rotate",
    p0: list = (0.0, 10.0, -5.0),
    heading_deg: float = 0.0,
    surge0: float = 0.45,
    variant: str = "standard",
    rigid_inertia_scale: float = 1.0,
    u_d: float = 0.5,
    k_e: float = 0.5 / 15.0,
    k_P: float = 2.0,
    k_D: float = 3.0,
    k_theta_P: float = 30.0,
    k_theta_D: float = 50.0,
    k_u_P: float = 100.0,
    k_u_I: float = 5.0,
    K_lin_P: list = (0.2, 0.1, 0.1),
    k_u_I_allocation: float = 0.01,
    k_ang_P: float = 0.2,
    k_ang_D: float = 1.0,
    lam: float = 0.02,
    direction_period: float = 0.002,
    control_period: float = 0.01,
    path: dict | None = None,
    current_I: list = (0.0, 0.0, 0.0),
    compensation: str = "none",
    ilos_sigma: list = (0.1, 0.1),
    k_e_z: float = 0.0,
    forces_wrt: str = "combination",
    slope: float = 1.0,
    shape_vector: list = (),
    robot: str = "",
    thruster_dynamics: bool = False,
    thruster_time_constant: float = TIME_CONSTANT,
    thruster_rate_limit: float = RATE_LIMIT,
    thruster_max: float = MAX_THRUST,
) -> Diagram:
    """The closed loop of ``CONNECTIONS`` (the figure of the module docstring).

    Initial state: base at ``p0`` [m], level, turned ``heading_deg`` [deg] about z, straight, moving
    forward at ``surge0`` [m/s] (base frame). Model: ``variant`` ("standard", Appendix C; "heavy",
    Appendix E) with ``rigid_inertia_scale`` s in M = s M_R + M_A (SPEC 7); plant and controllers
    share it. Gains: Table 6.1 (``u_d`` [m/s], ``k_e`` [1/s], ``k_P``, ``k_D`` [s], ``k_theta_P``
    [N m/rad], ``k_theta_D`` [N m s/rad]) and Table 6.2 (``k_u_P`` [N s/m], ``k_u_I`` [N/m] of the
    PI; ``K_lin_P`` [1/s], ``k_u_I_allocation`` [1/s^2], ``k_ang_P`` [1/s^2], ``k_ang_D`` [1/s],
    ``lam`` of the allocation; ``frame_change`` "rotate" (SPEC 4) or "none", the thesis's literal
    reading of how a_c reaches the frame of the forces). ``joint_mode`` 1-4 is Table 6.4. ``control_period`` [s] samples
    guidance and thrusters, ``direction_period`` [s] direction control. ``path`` is a table of
    ``components.paths.make_path`` (waypoints or a helix; None: the inertial x-axis of the thesis).

    Ocean current and its compensation (docs/plant.md, docs/controllers.md): ``current_I``
    [m/s] the constant current in the inertial frame (plant only; the controllers do not know it);
    ``compensation`` "none", "ilos" (integral LOS in both cross-track channels, block
    ``compensation``) or "ilos-depth" (in the depth channel only), with the integral gains
    ``ilos_sigma`` (y, z) [m/s]; ``k_e_z`` [1/s] a depth gain of (5.1) other than ``k_e`` (0: ``k_e``).

    ``forces_wrt`` "cm" or "cm-straight" takes the allocation's forces and moments about the centre
    of mass (thesis 8.1) instead of the combination's end-effector or base, keeping its controlled
    velocity; "combination" (the default) is Table 6.5's.

    Thesis 8.1: ``slope`` of the linear shape (1 = (5.12b)), ``shape_vector`` g(k) of the shape
    "vector"; ``robot``, a robot TOML file (docs/robots.md; relative to this file's folder, e.g.
    "robots/tail-thrusters.toml") in place of ``variant``, for the plant and the controllers' models.

    Thesis 8.1 (defaults: docs/results.md, "Thruster dynamics" and "Energy"): ``thruster_dynamics``
    puts ``ThrusterDynamics`` between ``thrusters`` and ``plant`` (saturation at ``thruster_max``
    [N], rate limit ``thruster_rate_limit`` [N/s], lag ``thruster_time_constant`` [s], 0: none);
    ``effort`` counts the actuators' energy with its default power models (components/effort.py).
    """
    parameters = dict(locals())  # exactly the keyword arguments above: the TOML keys and --set names
    check_arguments(parameters, SCENARIO_SCHEMA, "path_following.build")
    return wire(configure(parameters, HERE))


def wire(config: PathFollowingConfig) -> Diagram:
    """The diagram of ``config``: one block per factory (the optional ones when ``config.options``
    holds them), connected by the rows of ``CONNECTIONS`` that hold."""
    model, options = config.plant.model, config.options
    d = Diagram("path_following")
    d.add(plant_block(config.plant))
    d.add(guidance_block(config.guidance))
    if options.fixed_reference is None:
        d.add(direction_block(config.direction, model))
    else:
        d.add(fixed_reference_block(options.fixed_reference))
    d.add(joints_block(config.joints, model))
    d.add(thrusters_block(config.thrust, model))
    d.add(effort_block(model))
    if options.thruster_dynamics is not None:
        d.add(thruster_dynamics_block(options.thruster_dynamics, model))
    if options.compensation is not None:
        d.add(compensation_block(options.compensation))
    for source, destination in connections(config):
        d.connect(source, destination)
    return d


# ----- one factory per block, each taking its group ---------------------------------------------
def plant_block(plant: PlantConfig) -> SnakeModel:
    """``plant``: the snake model (chapter 4) of the robot, in the current, from its initial state."""
    return SnakeModel(
        "plant",
        params_path=plant.params_path,
        variant=plant.variant,
        rigid_inertia_scale=plant.rigid_inertia_scale,
        current_I=plant.current_I,
        p0=plant.p0,
        q0=plant.q0,
        nu0=plant.nu0,
    )


def guidance_block(guidance: GuidanceConfig) -> Guidance:
    """``guidance`` (5.1)-(5.8) along the path."""
    return Guidance("guidance", u_d=guidance.u_d, k_e=guidance.k_e, period=guidance.period, path=guidance.path)


def direction_block(direction: DirectionConfig, model: UsmParams) -> DirectionControl:
    """``direction``: direction control (5.9)-(5.14) of the body shape (5.12) on the robot's joints."""
    return DirectionControl(
        "direction",
        k_P=direction.k_P,
        k_D=direction.k_D,
        shape=direction.shape,
        alpha=direction.alpha,
        period=direction.period,
        slope=direction.slope,
        shape_vector=direction.shape_vector,
        joints_per_axis=model.n_joints // 2,
        joint_axes=model.joint_axis_names,
    )


def fixed_reference_block(fixed: FixedReferenceConfig) -> FixedJointReference:
    """``direction`` of thesis 7.6.1 and 7.6.2: a fixed joint reference in place of direction control."""
    return FixedJointReference("direction", fixed.theta_ref, period=fixed.period)


def joints_block(joints: JointConfig, model: UsmParams) -> JointControl:
    """``joints``: joint control (5.15) in Table 6.4's mode, at the master step."""
    return JointControl.for_mode(
        joints.mode, "joints", k_theta_P=joints.k_theta_P, k_theta_D=joints.k_theta_D, params=model, period=None
    )


def thrusters_block(thrust: ThrustConfig, model: UsmParams) -> Block:
    """``thrusters``: the thrust allocation (5.17)-(5.22) of a Table 6.5 combination, or the surge PI (5.16)."""
    if thrust.allocation:
        return ThrustAllocation.for_combination(
            thrust.combination,
            "thrusters",
            K_lin_P=thrust.K_lin_P,
            k_u_I=thrust.k_u_I_allocation,
            k_ang_P=thrust.k_ang_P,
            k_ang_D=thrust.k_ang_D,
            lam=thrust.lam,
            u_d=thrust.u_d,
            thrusters=thrust.thrusters,
            frame_change=thrust.frame_change,
            params=model,
            period=thrust.period,
            forces_wrt=thrust.forces_wrt,
        )
    return SurgeControl(
        "thrusters",
        k_u_P=thrust.k_u_P,
        k_u_I=thrust.k_u_I,
        u_d=thrust.u_d,
        velocity_of=thrust.velocity_of,
        params=model,
        period=thrust.period,
    )


def thruster_dynamics_block(dynamics: ThrusterDynamicsConfig, model: UsmParams) -> ThrusterDynamics:
    """``thruster_dynamics`` (thesis 8.1): the thrust the plant gets lags the command, at the master step."""
    return ThrusterDynamics(
        "thruster_dynamics",
        n_thrusters=model.n_thrusters,
        time_constant=dynamics.time_constant,
        rate_limit=dynamics.rate_limit,
        u_max=dynamics.u_max,
        period=None,
    )


def compensation_block(compensation: CompensationConfig) -> IntegralLos:
    """``compensation``: integral LOS on the guidance's path-frame error."""
    return IntegralLos(
        "compensation", sigma=compensation.sigma, lookahead=compensation.lookahead, period=compensation.period
    )


def effort_block(model: UsmParams) -> EffortMeter:
    """``effort``: the actuators' effort and energy, at the master step."""
    return EffortMeter("effort", n_thrusters=model.n_thrusters, n_joints=model.n_joints, period=None)


# Defined in the diagram file, so that an SSP export of the fixed-reference scenarios is refused
# (tests/test_ssp_write.py pins that); in components it would become exportable.
class FixedJointReference(Block):
    """A constant joint reference ``theta_ref`` [rad] in place of direction control (thesis 7.6.1,
    7.6.2), which still reports the end-effector's pointing error ``phi`` (3.6) [rad] with respect to
    the guidance direction ``x_ref_I``. Inputs: ``q_e`` (4), ``x_ref_I`` (3)."""

    def __init__(self, name: str, theta_ref: np.ndarray, *, period: float | None):
        super().__init__(name, period=period)
        self.theta_ref = np.asarray(
            self.add_parameter(
                "theta_ref", np.asarray(theta_ref, float), unit="rad", description="the fixed joint references"
            )
        )
        self.add_input("q_e", 4, description="end-effector quaternion [eta, eps]", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("x_ref_I", 3, description="reference direction (5.2)", default=[1.0, 0.0, 0.0])
        self.add_output("theta_ref", self.theta_ref.size, unit="rad", description="joint references", depends_on=())
        self.add_output("phi", 1, unit="rad", description="end-effector pointing error (3.6)")

    def parameters_changed(self) -> None:
        self.theta_ref = as_signal(self.parameter("theta_ref"), self.theta_ref.size, f"block '{self.name}' theta_ref")

    def compute_outputs(self, t, u):
        R_I_e = base_rotation(u["q_e"])
        return {
            "theta_ref": self.theta_ref.copy(),
            "phi": np.array([reduced_attitude_error(matvec_transposed(R_I_e, u["x_ref_I"])).phi]),
        }


# ----- the study ---------------------------------------------------------------------------------
def run_robot(run: dict) -> UsmParams:
    """The robot a run's figures and animation draw: its ``robot``, ``variant`` and inertia scale."""
    return robot_model(run["robot"], run["variant"], run["rigid_inertia_scale"], HERE)[2]


def scene(result, params: dict, samples: np.ndarray) -> dict:
    """What ``cosim view`` plays in 3D (``cosim.runs.study``): every link as a segment from its frame
    origin p_i_I to p_i_I + l_i R_I_i e1 [m] at each sample of ``samples`` (NaN where the body's signals
    are not finite), as the animation draws it (``components.reporting.animation``), the end-effector
    trail ``plant.p_e`` [m] and the path [m] (the x-axis over the run's x range, or the scenario's path)."""
    full = {**{k: v.default for k, v in inspect.signature(build).parameters.items()}, **params}
    usm = run_robot(full)
    body = [result[name] for name in BODY_SIGNALS]
    segments = np.full((len(samples), len(usm.link_lengths), 2, 3), np.nan)
    for row, k in enumerate(samples):
        if all(np.isfinite(signal[k]).all() for signal in body):
            segments[row] = link_segments(usm, *(signal[k] for signal in body))
    trail = result[TRAIL_SIGNAL]
    if full.get("path") is not None:
        path = path_points(make_path(full["path"]), trail)
    else:
        x = np.concatenate([segments[..., 0].reshape(-1), trail[:, 0]])
        x = x[np.isfinite(x)]
        path = np.array([[x.min() if x.size else 0.0, 0.0, 0.0], [x.max() if x.size else 1.0, 0.0, 0.0]])
    return {"segments": segments, "trail": trail, "path": path}


STUDY = Study(
    build=build,
    simulation=SIMULATION,
    scenarios=TomlScenarios(HERE / "scenarios", parameter_schema(build), default="6.2-linear"),
    metrics=metrics,
    report=Report(build, model=run_robot),
    sweep_report=False,  # a sweep's runs draw no figures: compare draws the sweep's (--full-report: each run's)
    compare=compare,
    scene=scene,
    swap_parameters={"plant": ["p0", "q0", "theta0", "nu0", "theta_dot0"]},  # the scenario's initial state
    plant="plant",
    worker_preload=("components.sweep_worker",),  # a sweep's workers start with the kernels loaded
)

SCENARIO_SCHEMA = STUDY.scenarios.schema
"""What scenario files (with their ``description``) and build's arguments are checked against."""

# the names of the older diagram-file contract, for code that reads them off the module
list_scenarios, load_scenario = STUDY.scenarios.names, STUDY.scenarios.parameters
SWAP_PARAMETERS = STUDY.swap_parameters
