"""The USM plant as a continuous block: thesis chapter 4 with SPEC sections 1-3.

::

        u [n_thr, N] ----->+------------+----> p, q, theta, nu, theta_dot, x
        tau [n-1, N m] --->| SnakeModel |----> p_e, q_e, nu_e
                           +------------+

=========  ======  ======================================================================
port       size    meaning
=========  ======  ======================================================================
u          7       thruster forces [N] (input, default 0)
tau        8       joint torques [N m] (input, default 0)
p          3       base position p_1_I [m], inertial frame
q          4       base orientation quaternion [eta, eps] (unit)
theta      8       joint angles [rad]
nu         6       base twist nu_1 = [v; omega] [m/s, rad/s], base frame
theta_dot  8       joint rates [rad/s]
x          29      the whole state [p, q, theta, nu, theta_dot]
p_e        3       end-effector position p_e_I [m] (4.27)
q_e        4       end-effector orientation quaternion, eta >= 0 (4.27)
nu_e       6       end-effector twist [m/s, rad/s], frame e (4.28)
=========  ======  ======================================================================

Sizes are those of the default 9-link, 7-thruster robot; they follow the model parameters. No output
depends directly on an input. The model parameters come from a ``UsmParams`` (Python) or a TOML file
``params_path`` (a robot file, docs/robots.md) with ``variant`` ("standard" or "heavy"), and the scalar
overrides ``rigid_inertia_scale``, ``damping``, ``hydrostatics`` and ``current_I`` (the constant ocean
current [m/s] in the inertial frame, docs/plant.md "Ocean current"; all FMI-exportable). The integrator defaults
to RK4 with one substep per communication step: see docs/plant.md for the convergence check.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cosim.core.block import Signals, as_signal
from cosim.core.continuous import ContinuousBlock
from cosim.core.native import NativeMember
from cosim.errors import BlockError
from cosim.portable import norm
from components.usm.compiled import CompiledCalls, entry_point
from components.usm.dynamics import state_derivative_kernel
from components.usm.kinematics import plant_outputs_kernel
from components.usm.params import UsmParams, UsmParamsError, load_params
from components.plant_member import PLANT_MEMBER, plant_member_context
from components.usm.rk4 import normalize_quaternion, plant_model_work, plant_step_kernel

MODEL_OVERRIDES = ("rigid_inertia_scale", "damping", "hydrostatics", "current_I")


class SnakeModel(ContinuousBlock):
    """The underwater swimming manipulator (4.13)-(4.14b): state x = [p_1_I, q, theta, nu_1, theta_dot].

    Parameters: ``params`` (a ``UsmParams``, Python only) or ``params_path`` (TOML) and/or ``variant``
    ("standard", "heavy", or "" for the file's own ``variant`` key, else standard);
    ``rigid_inertia_scale``, ``damping``, ``hydrostatics``, ``current_I`` [m/s] (None: keep the model's
    value); the initial
    state ``p0`` [m], ``q0``, ``theta0`` [rad], ``nu0`` [m/s, rad/s], ``theta_dot0`` [rad/s] (defaults:
    origin, level, straight, at rest); integrator options as for every ``ContinuousBlock``.
    """

    def __init__(
        self,
        name: str,
        *,
        params: UsmParams | None = None,
        params_path: str = "",
        variant: str = "",
        rigid_inertia_scale: float | None = None,
        damping: bool | None = None,
        hydrostatics: bool | None = None,
        current_I: Any = None,
        p0: Any = (0.0, 0.0, 0.0),
        q0: Any = (1.0, 0.0, 0.0, 0.0),
        theta0: Any = None,
        nu0: Any = None,
        theta_dot0: Any = None,
        integrator: str = "rk4",
        substeps: int = 1,
        rtol: float = 1e-8,
        atol: float = 1e-10,
    ):
        if params is not None and (params_path or variant):
            raise BlockError(f"block '{name}': give either params or params_path/variant, not both")
        self._python_params = params
        base = self._base_params(name, params_path, variant)
        super().__init__(name, integrator=integrator, substeps=substeps, rtol=rtol, atol=atol)
        n_j = base.n_joints
        self.add_parameter("params_path", str(params_path), description="TOML file of UsmParams fields ('' = defaults)")
        self.add_parameter(
            "variant",
            variant,
            description="'standard' (Appendix C), 'heavy' (Appendix E) or '' (the file's variant, else standard)",
        )
        self.add_parameter(
            "rigid_inertia_scale",
            float(base.rigid_inertia_scale if rigid_inertia_scale is None else rigid_inertia_scale),
            description="s in M_i = s M_R,i + M_A,i (SPEC 7)",
        )
        self.add_parameter(
            "damping", bool(base.damping if damping is None else damping), description="hydrodynamic damping on/off"
        )
        self.add_parameter(
            "hydrostatics",
            bool(base.hydrostatics if hydrostatics is None else hydrostatics),
            description="gravity and buoyancy on/off",
        )
        self.add_parameter(
            "current_I",
            np.asarray(base.current_I if current_I is None else current_I, float),
            unit="m/s",
            description="constant ocean current v_c, inertial frame (Fossen 2011 sec. 10.3)",
        )
        self.add_parameter("p0", np.asarray(p0, float), unit="m", description="initial base position, inertial")
        self.add_parameter("q0", np.asarray(q0, float), description="initial base quaternion [eta, eps]")
        self.add_parameter(
            "theta0",
            np.zeros(n_j) if theta0 is None else np.asarray(theta0, float),
            unit="rad",
            description="initial joint angles",
        )
        self.add_parameter(
            "nu0",
            np.zeros(6) if nu0 is None else np.asarray(nu0, float),
            unit="m/s, rad/s",
            description="initial base twist [v; omega], base frame",
        )
        self.add_parameter(
            "theta_dot0",
            np.zeros(n_j) if theta_dot0 is None else np.asarray(theta_dot0, float),
            unit="rad/s",
            description="initial joint rates",
        )
        self.P = self._model_params()
        m = self.P.n_thrusters
        self.add_input("u", m, unit="N", description="thruster forces", default=0.0)
        self.add_input("tau", n_j, unit="N m", description="joint torques", default=0.0)
        for port, size, unit, text in (
            ("p", 3, "m", "base position p_1_I, inertial frame"),
            ("q", 4, "1", "base quaternion [eta, eps]"),
            ("theta", n_j, "rad", "joint angles"),
            ("nu", 6, "m/s, rad/s", "base twist [v; omega], base frame"),
            ("theta_dot", n_j, "rad/s", "joint rates"),
            ("x", self.P.n_state, "mixed", "state [p, q, theta, nu, theta_dot]"),
            ("p_e", 3, "m", "end-effector position, inertial frame (4.27)"),
            ("q_e", 4, "1", "end-effector quaternion [eta, eps], eta >= 0 (4.27)"),
            ("nu_e", 6, "m/s, rad/s", "end-effector twist, frame e (4.28)"),
        ):
            self.add_output(port, size, unit=unit, description=text, depends_on=())
        n = self.P.n_state
        self._output_parts = (
            *((part, getattr(self.P.state_layout, part)) for part in self.P.state_layout.PARTS),
            ("x", slice(0, n)),
            ("p_e", slice(n, n + 3)),
            ("q_e", slice(n + 3, n + 7)),
            ("nu_e", slice(n + 7, n + 13)),
        )
        """(output, slice) of the buffer ``plant_outputs_kernel`` fills: [x, p_e, q_e, nu_e]."""
        self._compile()
        self.initial_state()  # reject a bad initial state now, naming the parameter

    # ----- parameters ----------------------------------------------------------------------
    def _base_params(self, name: str, params_path: str, variant: str) -> UsmParams:
        """The Python ``params`` if given, else the TOML file (or the defaults) and the variant."""
        if self._python_params is not None:
            return self._python_params
        try:
            return load_params(params_path or None, variant=variant or None)
        except UsmParamsError as exc:
            raise BlockError(f"block '{name}': {exc}") from None

    def _model_params(self) -> UsmParams:
        p = self.parameter
        base = self._base_params(self.name, p("params_path"), p("variant"))
        try:
            return dataclasses.replace(base, **{k: p(k) for k in MODEL_OVERRIDES})
        except UsmParamsError as exc:
            raise BlockError(f"block '{self.name}': {exc}") from None

    def parameters_changed(self) -> None:
        super().parameters_changed()
        P = self._model_params()
        if (P.n_links, P.n_thrusters) != (self.P.n_links, self.P.n_thrusters):
            raise BlockError(
                f"block '{self.name}': the model has {P.n_links} links and {P.n_thrusters} thrusters, "
                f"but the ports were declared for {self.P.n_links} and {self.P.n_thrusters}; "
                "create a new block instead"
            )
        self.P = P
        self._compile()

    def _compile(self) -> None:
        self._compiled = CompiledCalls(plant_calls, self.P.arrays)
        """The block's ``ModelWork`` and kernels (``plant_calls``)."""
        self._stepped: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        """(x, output buffer of x) of the last compiled step (``rk4_step``), for ``outputs``."""

    # ----- the model -------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        p, n_j = self.parameter, self.P.n_joints
        q0 = as_signal(p("q0"), 4, f"block '{self.name}' parameter q0")
        q0_norm = norm(q0)
        if not np.isfinite(q0_norm) or q0_norm < 1e-12:
            raise BlockError(f"block '{self.name}' parameter q0: {q0} is not a quaternion (zero or non-finite norm)")
        parts = [
            as_signal(p("p0"), 3, f"block '{self.name}' parameter p0"),
            q0 / q0_norm,
            as_signal(p("theta0"), n_j, f"block '{self.name}' parameter theta0"),
            as_signal(p("nu0"), 6, f"block '{self.name}' parameter nu0"),
            as_signal(p("theta_dot0"), n_j, f"block '{self.name}' parameter theta_dot0"),
        ]
        x0 = np.concatenate(parts)
        if not np.all(np.isfinite(x0)):
            raise BlockError(f"block '{self.name}': the initial state has non-finite values {x0}")
        return x0

    def _actuation(self, u: Signals) -> tuple[np.ndarray, np.ndarray]:
        """The inputs u and tau as the contiguous float arrays the kernels take."""
        return np.ascontiguousarray(u["u"], dtype=float), np.ascontiguousarray(u["tau"], dtype=float)

    def derivatives(self, t: float, x: np.ndarray, u: Signals) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        x_dot = np.empty_like(x)
        self._compiled.calls[1](x, *self._actuation(u), self.P.arrays, x_dot)
        return x_dot

    def project_state(self, x: np.ndarray) -> np.ndarray:
        """Renormalise the base quaternion after each step (SPEC 1)."""
        normalize_quaternion(x)
        return x

    def rk4_step(self, t: float, x: np.ndarray, h: float, u: Signals, substeps: int) -> np.ndarray:
        """The framework's RK4 in one compiled call (``components.usm.rk4``), bit for bit. The same call
        evaluates the outputs of the new state, for ``outputs``."""
        out = np.empty(x.shape[0] + 13)
        compiled = self._compiled
        x_next = compiled.calls[0](
            np.ascontiguousarray(x, dtype=float), *self._actuation(u), float(h), int(substeps), compiled.work, out
        )
        self._stepped = (x_next, out)
        return x_next

    def outputs(self, t: float, x: np.ndarray, u: Signals) -> dict[str, np.ndarray]:
        """Views of one fresh buffer, never written after this call (the master passes them on): the
        buffer the last compiled step filled when ``x`` is the state it made, else one computed here."""
        stepped_x, out = self._stepped
        if x is not stepped_x:
            A = self.P.arrays
            out = np.empty(x.shape[0] + 13)
            self._compiled.calls[2](A.lengths, A.axes, np.ascontiguousarray(x, dtype=float), out)
        return {name: out[part] for name, part in self._output_parts}

    def native_member(self) -> NativeMember | None:
        """The plant stepped from compiled code (``components.plant_member``): the compiled RK4
        of ``rk4_step``, so only with the integrator "rk4"; its outputs are views of one buffer."""
        if self._compiled_rk4 is None:
            return None
        out = np.empty(self.P.n_state + 13)

        def context(x, u, tau):  # the model and substeps of the block's parameters when bound
            return plant_member_context(self._compiled.work, x, u, tau, out, int(self.integrator.substeps))

        probe = context(np.zeros(self.P.n_state), np.zeros(self.P.n_thrusters), np.zeros(self.P.n_joints))
        if PLANT_MEMBER.addresses(probe) is None:  # a model of other array types than the compiled member's
            return None
        return NativeMember(
            {name: out[part] for name, part in self._output_parts},
            lambda inputs: context(self.x, inputs["u"], inputs["tau"]),
            PLANT_MEMBER,
        )


def plant_calls(model) -> tuple:
    """A plant block's ``ModelWork`` for ``model`` (``rk4.plant_model_work``) and its kernels' entry points
    for the argument types the block passes (``components.usm.compiled``): (step with outputs,
    derivative, outputs)."""
    n, m = model.lengths.shape[0], model.thruster_link.shape[0]
    x, u, tau, out = np.zeros(2 * n + 11), np.zeros(m), np.zeros(n - 1), np.empty(2 * n + 24)
    work = plant_model_work(model)
    return work, (
        entry_point(plant_step_kernel, x, u, tau, 0.001, 1, work, out),
        entry_point(state_derivative_kernel, x, u, tau, model, x),
        entry_point(plant_outputs_kernel, model.lengths, model.axes, x, out),
    )
