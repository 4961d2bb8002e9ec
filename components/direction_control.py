"""Direction control with the joints (thesis 5.3, (5.9)-(5.14)): base angles from the reduced
attitude error of the end-effector, and joint references shaping the body into a curve.

* (5.9) ``[theta_y0, theta_z0] = H'(-k_P phi/sin(phi) (x_ref_e x e1) - k_D (omega_e - R~ omega_ref_e)
  + R~ R_I_e' (x_ref_I x x_ref_ddot_I))`` in the end-effector frame e, with the error geometry
  (3.6)-(3.8) of ``components.attitude.error_geometry`` (Remarks 2-3: no NaN at phi = 0, pi);
* (5.12) shapes ``g(k)``, k = 1..m tail to head: uniform 1, linear (m+1-k)/m, exponential
  exp(-alpha (k-1)); and those of the thesis's further work (8.1): linear with another ``slope``
  s, (m - s (k-1))/m (s = 1 is (5.12b), s = 0 uniform), "front-straight" (the two rearmost joint
  pairs at 1, the others 0: on the 9-link robot the front three long links 5, 7, 9 stay straight)
  and "vector", any g(k) given as ``shape_vector``;
* (5.13)-(5.14) ``theta_0,max = min(pi / sum_k g(k), theta_max)``;
* (5.10)-(5.11) ``theta*_a,k = g(k) sat(theta_a0)``, sat clipping to +-theta_0,max (the text
  prints the positive branch only). z-joints are the odd joints 1, 3, .., y-joints the even ones
  (SPEC 1), unless ``joint_axes`` names them (a robot file's ``joint_axis_names``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim.core.block import Block
from cosim.core.native import MemberContext, MemberKind, NativeMember, struct_at
from cosim.errors import BlockError
from cosim.portable import exp
from components.attitude.error_geometry import pd_command_kernel, reduced_attitude_error_kernel
from components.usm.so3 import rotation_of_quaternion

SHAPES = ("uniform", "linear", "exponential", "front-straight", "vector")

FRONT_STRAIGHT_ACTIVE = 2
"""Joint pairs k = 1, 2 (tail end) bend in the "front-straight" shape; the front ones stay at 0."""


def shape_factors(
    shape: str, m: int, alpha: float = 1.0, slope: float = 1.0, vector: np.ndarray | None = None
) -> np.ndarray:
    """g(k), k = 1..m tail to head (5.12) and 8.1: uniform; linear (m - slope (k-1))/m with
    0 <= ``slope`` <= m/(m-1) (so g >= 0; slope 1 is (5.12b)); exponential with ``alpha`` >= 0;
    front-straight (1 for k <= 2, else 0); vector: ``vector`` itself (m finite numbers >= 0, not
    all 0). A bad value raises ``ValueError`` starting with the parameter's name."""
    k = np.arange(1, m + 1, dtype=float)
    if shape == "uniform":
        return np.ones(m)
    if shape == "linear":
        steepest = m / (m - 1) if m > 1 else np.inf
        if not (np.isfinite(slope) and 0.0 <= slope <= steepest):
            raise ValueError(f"slope: the linear shape needs 0 <= slope <= m/(m-1) = {steepest:g}, got {slope!r}")
        return (m - slope * (k - 1)) / m  # slope 1: (m + 1 - k)/m exactly (small integers)
    if shape == "exponential":
        if not (np.isfinite(alpha) and alpha >= 0.0):
            raise ValueError(f"alpha: the exponential shape needs a finite alpha >= 0, got {alpha!r}")
        return np.array([exp(-alpha * (k_i - 1.0)) for k_i in k])  # not numpy's per-CPU loops nor libm's variants
    if shape == "front-straight":
        if m < FRONT_STRAIGHT_ACTIVE:
            raise ValueError(f"shape: front-straight needs m >= {FRONT_STRAIGHT_ACTIVE} joints of each kind, m = {m}")
        return (k <= FRONT_STRAIGHT_ACTIVE).astype(float)
    if shape == "vector":
        return checked_shape_vector(vector, m)
    raise ValueError(f"shape: expected one of {', '.join(SHAPES)}, got {shape!r}")


def checked_shape_vector(vector, m: int) -> np.ndarray:
    """``vector`` as g(k), k = 1..m tail to head; ``ValueError`` naming shape_vector unless it is m
    finite numbers >= 0 with a positive sum (the U-shape angle (5.13) divides by it)."""
    try:
        g = np.array([] if vector is None else vector, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"shape_vector: expected {m} numbers g(1..m), tail to head, got {vector!r}") from None
    if g.size != m:
        raise ValueError(f"shape_vector: expected {m} numbers g(1..m), one per joint pair, tail to head, got {g.size}")
    if not np.all(np.isfinite(g)) or np.any(g < 0.0) or np.sum(g) <= 0.0:
        raise ValueError(f"shape_vector: every g(k) must be a finite number >= 0, not all 0, got {g.tolist()}")
    return g


def base_angle_limit(factors: np.ndarray, theta_max: float) -> float:
    """theta_0,max = min(theta_0,180, theta_max) (5.13)-(5.14) [rad]: the base angle that bends the
    body into a U (head opposite the tail), capped at the joint limit."""
    return float(min(np.pi / np.sum(factors), theta_max))


def alternating_joints(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(z-joint indices, y-joint indices) of SPEC 1 for 2m joints: odd joints (index 0, 2, ..) z,
    even joints (1, 3, ..) y."""
    return np.arange(0, 2 * m, 2), np.arange(1, 2 * m, 2)


@njit(cache=True)
def fill_joint_references(theta_y0, theta_z0, factors, limit, z_joints, y_joints, theta_ref):
    """theta* (5.10)-(5.11) into ``theta_ref`` (2m) [rad]: the k-th z-joint from the tail gets
    g(k) sat(theta_z0), the k-th y-joint g(k) sat(theta_y0), sat clipping to +-``limit``."""
    sat_y = min(max(theta_y0, -limit), limit)
    sat_z = min(max(theta_z0, -limit), limit)
    for k in range(factors.shape[0]):
        theta_ref[z_joints[k]] = factors[k] * sat_z
        theta_ref[y_joints[k]] = factors[k] * sat_y


def joint_references(base_angles: np.ndarray, factors: np.ndarray, limit: float, joints=None) -> np.ndarray:
    """theta* (5.10)-(5.11) for the 2m joints, from ``base_angles = [theta_y0, theta_z0]`` [rad]
    (``fill_joint_references``); ``joints`` = (z-joint indices, y-joint indices), from
    ``joints_of_each_axis`` (None: alternating, SPEC 1)."""
    z_joints, y_joints = alternating_joints(factors.size) if joints is None else joints
    theta_ref = np.empty(2 * factors.size)
    theta_y0, theta_z0 = base_angles
    fill_joint_references(float(theta_y0), float(theta_z0), factors, float(limit), z_joints, y_joints, theta_ref)
    return theta_ref


def joints_of_each_axis(joint_axes: str, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(z-joint indices, y-joint indices), tail to head, of the 2m joints named by ``joint_axes``
    ("" = alternating z, y from joint 1); ``ValueError`` naming joint_axes unless it has 2m letters,
    m of them z and m y (the shapes (5.10) pair the k-th z-joint with the k-th y-joint)."""
    if joint_axes == "":
        return alternating_joints(m)
    axes = np.array(list(str(joint_axes)))
    z_joints, y_joints = np.flatnonzero(axes == "z"), np.flatnonzero(axes == "y")
    if axes.size != 2 * m or z_joints.size != m or y_joints.size != m:
        raise ValueError(f"joint_axes: expected {2 * m} letters, {m} z and {m} y, tail to head, got {joint_axes!r}")
    return z_joints, y_joints


@njit(cache=True)
def base_angles(R_I_e, omega_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D):
    """([theta_y0, theta_z0] (5.9) [rad], phi [rad]) from the end-effector orientation R_I_e and
    angular velocity omega_e [rad/s, frame e] and the guidance outputs (frame e where named _e):
    ``H'(pd_command + R_tilde alpha_ref_e)`` with the error geometry of ``x_ref_e = R_I_e' x_ref_I``."""
    x_ref_e = np.empty(3)
    for a in range(3):
        x_ref_e[a] = R_I_e[0, a] * x_ref_I[0] + R_I_e[1, a] * x_ref_I[1] + R_I_e[2, a] * x_ref_I[2]
    phi, R_tilde, axis_scaled, _ = reduced_attitude_error_kernel(x_ref_e)
    command_e = pd_command_kernel(R_tilde, axis_scaled, omega_e, omega_ref_e, k_P, k_D)
    angles = np.empty(2)
    for a in range(2):
        r = R_tilde[a + 1]
        angles[a] = command_e[a + 1] + (r[0] * alpha_ref_e[0] + r[1] * alpha_ref_e[1] + r[2] * alpha_ref_e[2])
    return angles, phi


@njit(cache=True)
def direction_control_kernel(q_e, nu_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, factors, limit, joints, out):
    """The block's outputs into ``out`` = [theta_ref (2m), base_angles (2), phi] [rad]: (5.9) from the
    end-effector quaternion q_e and twist nu_e (angular part, frame e), then (5.10)-(5.11) with the
    shape ``factors`` g(k), the saturation ``limit`` theta_0,max and ``joints`` (2, m) = (z-joint
    indices, y-joint indices). ``ValueError`` naming the inputs if one has the wrong size."""
    if q_e.size != 4 or nu_e.size != 6 or x_ref_I.size != 3 or omega_ref_e.size != 3 or alpha_ref_e.size != 3:
        raise ValueError("inputs: q_e must have 4 values, nu_e 6, x_ref_I, omega_ref_e and alpha_ref_e 3 each")
    omega_e = np.empty(3)
    for a in range(3):
        omega_e[a] = nu_e[3 + a]
    angles, phi = base_angles(rotation_of_quaternion(q_e), omega_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D)
    n = 2 * factors.shape[0]
    fill_joint_references(angles[0], angles[1], factors, limit, joints[0], joints[1], out)
    out[n] = angles[0]
    out[n + 1] = angles[1]
    out[n + 2] = phi


@njit(cache=True)
def direction_member_context(q_e, nu_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, factors, limit, joints, out):
    """The ``MemberContext`` of direction control: the input buffers, the law and the output buffer."""
    return MemberContext((q_e, nu_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, factors, limit, joints, out))


DIRECTION_CONTEXT = None
"""The numba type of direction control's context (set by ``DIRECTION_MEMBER`` before it compiles)."""


def direction_outputs(address, t, h):
    """out <- ``direction_control_kernel`` of the input buffers; 0."""
    q_e, nu_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, factors, limit, joints, out = struct_at(
        address, DIRECTION_CONTEXT
    ).data
    direction_control_kernel(q_e, nu_e, x_ref_I, omega_ref_e, alpha_ref_e, k_P, k_D, factors, limit, joints, out)
    return 0


DIRECTION_MEMBER = MemberKind(None, direction_outputs, "DIRECTION_CONTEXT")
"""Direction control's native member (stateless: outputs only)."""


class DirectionControl(Block):
    """Joint-angle references that turn the end-effector towards ``x_ref_I`` (thesis 5.3); see the
    module docstring for the equations.

    Inputs: ``q_e`` (4) end-effector quaternion; ``nu_e`` (6, m/s, rad/s) its twist in frame e
    (only the angular part is used); from the guidance ``x_ref_I`` (3), ``omega_ref_e``
    (3, rad/s), ``alpha_ref_e`` (3, rad/s^2).
    Outputs (all depend directly on all inputs): ``theta_ref`` (2m, rad) joint references;
    ``base_angles`` (2, rad) [theta_y0, theta_z0] of (5.9) before saturation; ``phi`` (1, rad).
    Parameters: ``k_P`` (Table 6.1: 2), ``k_D`` (s, Table 6.1: 3), ``shape`` (uniform, linear,
    exponential, front-straight, vector), ``alpha`` (exponential shape), ``slope`` (linear shape,
    1 = (5.12b)), ``shape_vector`` (m numbers g(k), tail to head, for shape "vector"),
    ``theta_max`` (rad, joint limit, 90 deg), ``joints_per_axis`` m (4), ``joint_axes`` (the axis
    of each joint tail to head, e.g. "zyzyzyzy"; "" alternates z, y from joint 1, SPEC 1),
    ``period`` (s; None: every master step; 2 ms by default, as in
    diagrams/path_following.py: at 10 ms the k_D loop of (5.9) through the 1 kHz joint servo flips
    sign every sample, see that file's docstring).
    """

    def __init__(
        self,
        name: str = "direction_control",
        *,
        k_P: float = 2.0,
        k_D: float = 3.0,
        shape: str = "uniform",
        alpha: float = 1.0,
        theta_max: float = np.pi / 2,
        joints_per_axis: int = 4,
        period: float | None = 0.002,
        slope: float = 1.0,
        shape_vector=(),
        joint_axes: str = "",
    ):
        super().__init__(name, period=period)
        self.add_parameter("k_P", float(k_P), unit="rad/rad", description="proportional gain of (5.9)")
        self.add_parameter("k_D", float(k_D), unit="s", description="derivative gain of (5.9)")
        self.add_parameter("shape", shape, description="body shape (5.12), 8.1: " + ", ".join(SHAPES))
        self.add_parameter("alpha", float(alpha), description="decay of the exponential shape (5.12c)")
        self.add_parameter("slope", float(slope), description="slope of the linear shape, 1 = (5.12b) (8.1)")
        try:
            shape_vector = np.array(shape_vector, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise BlockError(f"block '{name}' parameter shape_vector: expected numbers, got {shape_vector!r}") from None
        self.add_parameter(
            "shape_vector",
            shape_vector,
            description="g(k), k = 1..m tail to head, of the shape 'vector' (8.1)",
        )
        self.add_parameter("joint_axes", str(joint_axes), description="axis of each joint, tail to head ('' = zyzy..)")
        self.add_parameter("theta_max", float(theta_max), unit="rad", description="joint angle limit (5.14)")
        self.add_parameter(
            "joints_per_axis", int(joints_per_axis), description="m, joints of each kind", structural=True
        )
        m = int(joints_per_axis)
        if m != joints_per_axis or m < 1:
            raise BlockError(f"block '{name}': joints_per_axis must be a positive integer, got {joints_per_axis!r}")
        self.add_input("q_e", 4, description="end-effector quaternion [eta, eps]", default=[1.0, 0.0, 0.0, 0.0])
        self.add_input("nu_e", 6, unit="m/s, rad/s", description="end-effector twist, frame e")
        self.add_input("x_ref_I", 3, description="reference direction (5.2)", default=[1.0, 0.0, 0.0])
        self.add_input("omega_ref_e", 3, unit="rad/s", description="reference angular velocity (5.5), frame e")
        self.add_input("alpha_ref_e", 3, unit="rad/s2", description="feed-forward R_I_e'(x_ref x x_ref_ddot)")
        self.add_output("theta_ref", 2 * m, unit="rad", description="joint references (5.10)")
        self.add_output("base_angles", 2, unit="rad", description="[theta_y0, theta_z0] (5.9), unsaturated")
        self.add_output("phi", 1, unit="rad", description="end-effector pointing error (3.6)")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        p = self.parameter
        m = self.output_ports["theta_ref"].size // 2
        try:
            if p("shape") != "vector" and np.size(p("shape_vector")) > 0:
                raise ValueError(f"shape_vector: is given, but the shape is {p('shape')!r}, not 'vector'")
            self.factors = shape_factors(p("shape"), m, p("alpha"), p("slope"), p("shape_vector"))
            self.joints = np.array(joints_of_each_axis(p("joint_axes"), m))
        except ValueError as exc:
            raise BlockError(f"block '{self.name}' parameter {exc}") from None
        if not (0.0 < p("theta_max") <= np.pi):
            raise BlockError(f"block '{self.name}': theta_max must be in (0, pi] rad, got {p('theta_max')!r}")
        for gain in ("k_P", "k_D"):
            if not (np.isfinite(p(gain)) and p(gain) >= 0.0):
                raise BlockError(f"block '{self.name}': {gain} must be a finite gain >= 0, got {p(gain)!r}")
        self.limit = base_angle_limit(self.factors, p("theta_max"))
        self.gains = (float(p("k_P")), float(p("k_D")))

    def native_member(self) -> NativeMember:
        """Direction control evaluated from compiled code (``direction_outputs``), as
        ``compute_outputs`` calls ``direction_control_kernel``."""
        n = self.factors.size * 2
        out = np.empty(n + 3)

        def context(inputs):  # the law of the block's parameters when bound
            ports = (inputs[p] for p in ("q_e", "nu_e", "x_ref_I", "omega_ref_e", "alpha_ref_e"))
            return direction_member_context(*ports, *self.gains, self.factors, self.limit, self.joints, out)

        outputs = {"theta_ref": out[:n], "base_angles": out[n : n + 2], "phi": out[n + 2 :]}
        return NativeMember(outputs, context, DIRECTION_MEMBER)

    def compute_outputs(self, t, u):
        n = self.factors.size * 2
        out = np.empty(n + 3)
        k_P, k_D = self.gains
        direction_control_kernel(
            u["q_e"],
            u["nu_e"],
            u["x_ref_I"],
            u["omega_ref_e"],
            u["alpha_ref_e"],
            k_P,
            k_D,
            self.factors,
            self.limit,
            self.joints,
            out,
        )
        return {"theta_ref": out[:n], "base_angles": out[n : n + 2], "phi": out[n + 2 :]}
