"""Compile the numba kernels once, into their cache, so that the first run does not (``make`` runs this).

numba compiles a kernel at its first call for the argument types of that call and, with
``cache=True``, stores the machine code in the ``__pycache__`` folder beside the source (the source
tree, for the editable install ``make`` makes; numba falls back to a user-wide folder when that is
not writable). This module calls every kernel the blocks call, through the blocks themselves and the
public functions, with the argument types the master passes (fresh float64 arrays): on a fresh
clone that takes about 35 s of compiling, after which a run starts in about 1-2 s
(``benchmarks/bench_system.py`` measures both).

Run: ``python -m components.warmup``. ``tests/test_warmup.py`` checks that a run of the default
scenario and of the allocation scenarios compiles nothing after it.
"""

from __future__ import annotations

import time

import numpy as np

from components.attitude.error_geometry import pd_command, reduced_attitude_error
from components.direction_control import DirectionControl
from components.effort import EffortMeter
from components.guidance import Guidance
from components.joint_control import JointControl
from components.path_following import heading_quaternion
from components.snake_model import SnakeModel
from components.thruster_allocation import COMBINATIONS, SurgeControl, ThrustAllocation
from components.thruster_dynamics import ThrusterDynamics
from components.usm import dynamics, kinematics, so3
from components.usm.params import UsmParams
from cosim.fmi.native_member import FMU_MEMBER
from cosim.library import Constant, Demux, Gain, Mux, Step, Sum, UnitDelay
from cosim.fmi.step_kernel import entry_points as step_kernels
from cosim.master.finite import FiniteCheck
from cosim.master.group_call import compile_program


def _plant_state(plant: SnakeModel) -> dict[str, np.ndarray]:
    """The plant's outputs after one step with non-zero inputs (as in a run)."""
    inputs = {"u": np.full(plant.P.n_thrusters, 1.0), "tau": np.full(plant.P.n_joints, 0.1)}
    plant.initialize(0.0)
    plant.compute_outputs(0.0, inputs)
    plant.do_step(0.0, 0.001, inputs)
    plant.derivatives(0.0, plant.x, inputs)  # the Python path of the non-rk4 integrators
    return plant.compute_outputs(0.001, inputs)


def _controllers(y: dict[str, np.ndarray]) -> None:
    """One output call (and step) of each controller block, fed with the plant outputs ``y``."""
    x = y["x"]
    R_I_e = kinematics.base_rotation(y["q_e"])
    guidance = Guidance("guidance")
    guidance.initialize(0.0)
    g = guidance.compute_outputs(0.0, {k: y[k] for k in ("p_e", "q_e", "nu_e")})
    references = {k: g[k] for k in ("x_ref_I", "omega_ref_e", "alpha_ref_e")}
    theta_ref = DirectionControl("direction").compute_outputs(0.0, {"q_e": y["q_e"], "nu_e": y["nu_e"], **references})[
        "theta_ref"
    ]
    for mode in (1, 2):
        JointControl.for_mode(mode, "joints").compute_outputs(0.0, {"x": x, "theta_ref": theta_ref})
    for velocity_of in ("end", "base"):
        surge = SurgeControl("thrusters", velocity_of=velocity_of)
        surge.compute_outputs(0.0, {"x": x})
        surge.do_step(0.0, 0.01, {"x": x})
    for combination in COMBINATIONS:
        ThrustAllocation.for_combination(combination, "thrusters").compute_outputs(0.0, {"x": x, **references})
    error = reduced_attitude_error(R_I_e.T @ references["x_ref_I"])  # the fixed joint reference's phi (7.6)
    pd_command(error, np.ones(3), np.ones(3), 1.0, 1.0)  # the chapter 3 law (3.9)
    helix = Guidance(
        "guidance",
        path={"type": "helix", "radius": 20.0, "pitch": -10.0, "centre": [0.0, 30.0, -7.5], "axis": [0.0, 0.0, 1.0]},
    )
    helix.initialize(0.0)
    helix.compute_outputs(0.0, {k: y[k] for k in ("p_e", "q_e", "nu_e")})  # a path's kernels
    helix.do_step(0.0, 0.01, {k: y[k] for k in ("p_e", "q_e", "nu_e")})
    effort = EffortMeter("effort")
    effort.initialize(0.0)
    effort.do_step(0.0, 0.001, {"u": np.full(7, 1.0), "tau": np.full(8, 0.1), "theta_dot": y["theta_dot"]})


def _native_members() -> None:
    """Every block's native member made and bound (``cosim.core.native``: its compiled calls and its
    context's constructor), the compiled group's ``run_program`` and the master's finite check."""
    blocks = [
        SnakeModel("plant"),
        Guidance("guidance"),
        DirectionControl("direction"),
        JointControl("joints"),
        SurgeControl("thrusters"),
        ThrusterDynamics("thruster_dynamics"),
        EffortMeter("effort"),
    ]
    blocks += [Constant("c"), Step("s"), Gain("g"), Sum("sum"), Mux("m"), Demux("d"), UnitDelay("z")]  # library_native
    for block in blocks:
        block.initialize(0.0)
        block.native_member().bind({name: np.zeros(port.size) for name, port in block.input_ports.items()})
    compile_program()
    FiniteCheck(["y"], {"y": np.zeros(1)})()  # the master's check of the outputs outside the group


def _public_functions(P: UsmParams, x: np.ndarray) -> None:
    """The public model functions (metrics, figures, tests), with their checked argument types."""
    layout = P.state_layout
    p, q, theta, zeta = x[layout.p], x[layout.q], x[layout.theta], x[layout.zeta]
    u, tau = np.ones(P.n_thrusters), np.ones(P.n_joints)
    for reference in dynamics.REFERENCES:
        dynamics.mass_matrix(P, theta, reference)
        dynamics.actuation_matrix(P, theta, reference)
    dynamics.coriolis_vector(P, theta, zeta)
    dynamics.damping_vector(P, theta, zeta)
    dynamics.gravity_vector(P, q, theta)
    dynamics.joint_hydrostatics(P, x)
    dynamics.state_derivative(P, x, u, tau)
    kinematics.link_poses(P, p, q, theta)
    kinematics.end_effector_pose(P, p, q, theta)
    kinematics.link_jacobians(P, theta)
    kinematics.link_twists(P, theta, zeta)
    kinematics.end_effector_jacobians(P, theta)
    kinematics.end_effector_twist(P, theta, zeta)
    so3.quat_rate(heading_quaternion(30.0), np.ones(3))  # the initial state; the attitude diagrams' body


def warm_up() -> None:
    """Call every kernel once (compiling it, or loading it from the cache)."""
    y = _plant_state(SnakeModel("plant", nu0=[0.45, 0, 0, 0, 0, 0], theta0=np.full(8, 0.1)))
    _controllers(y)
    _native_members()
    _public_functions(UsmParams(), y["x"].copy())
    step_kernels()  # the compiled stepping of FMUs (cosim.fmi.step_group): about 2 s cold
    FMU_MEMBER.compile()  # an FMU's member functions in the compiled group (cosim.fmi.native_member)


def main() -> None:
    start = time.perf_counter()
    warm_up()
    print(f"numba kernels compiled or loaded from their cache in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
