"""Thruster control (thesis 5.4): the surge PI (5.16) and the damped least-squares thrust
allocation (5.17)-(5.22), for the velocity of the end-effector or the base, with forces with
respect to the end-effector or the base (Table 6.5) or about the centre of mass (thesis 7.4, 8.1),
over all thrusters, the longitudinal ones only, or the longitudinal and vertical transverse ones
(thesis 8.1).

Frames (every change made here is a rotation of a vector's components, nothing more):

* the controlled velocity ``v`` is the end-effector's ``v_e`` (frame e, from the controller's
  model, (4.28)) or the base's ``v_1`` (frame 1, from the plant state);
* ``a_c,lin`` (5.20) is computed in the frame of that velocity; ``a_c,ang`` (5.21) always from
  the end-effector's orientation and angular velocity, in frame e (thesis 5.4.2);
* ``tau_c = M_11 a_c`` (5.19) is a wrench with respect to the chosen reference frame F (e with
  ``forces_wrt="end"``, M and B from J_end,i (4.31); 1 with ``"base"``), and ``a_c`` is read as
  the acceleration asked of F itself (thesis: "the desired acceleration of the base link, given
  in the base frame"): each part of a_c not already in F is rotated into F with
  ``R_1_e = R_I_1' R_I_e`` (or its transpose), as SPEC 4 asks.

Not transported with the lever arm. The rigid-body transport ``a_c^e = Ad^-1(H_1_e) a_c^1`` would
add ``alpha x p`` (about 0.38 m/s^2 at the start of 6.5, against 0.01 m/s^2 of velocity feedback),
and since ``M_11^e = Ad' M_11^1 Ad`` and ``B_nu^e = Ad' B_nu^1`` it would make the allocation
w.r.t. e equal to that w.r.t. the base up to the damping (combination 2 = 4, 3 = 1), emptying
Table 6.5's second column and the thesis's 7.4 (forces w.r.t. the base "rotate the USM about the
base"). The rotation keeps those meanings. The thesis itself seems to stack the base-frame
``a_c,lin`` into the frame-e ``a_c`` unrotated: that reading reproduces its "combination 2 similar
to 3", the rotation does not (docs/controllers.md, "Thrusters"). ``frame_change="none"`` selects
that reading: a_c,lin and a_c,ang are stacked as computed, each in its own body's frame.

About the centre of mass (``forces_wrt="cm"`` or ``"cm-straight"``, thesis 7.4: "the inertia of
the USM about an endpoint is larger than about its center of mass ... Rotating the USM about its
CM would require less thrust effort"). F is frame c of ``components.usm.centre_of_mass``: its
origin at the CM of the current configuration (or at the straight robot's CM carried by the middle
link, the thesis's "fixed point ... reasonably close to the CM"), its orientation the base's.
``M_11^c = Ad' M_11^1 Ad`` and ``B_nu^c = Ad' B_nu^1`` with ``Ad = Ad(H_1_c)``, the way (4.31)
moves them to e. a_c is treated as for the base (rotated into frame 1, no lever arm), so the
only change from ``"base"`` is the point the moments are taken about, which is what the thesis
proposes; the orientation of c would not change u (see that module). With the joints held the
rigid-body part of M_11^c has no force-moment coupling: a moment asked about the CM is made by
opposed thrusts with little net force ("thus interfering less with control of linear velocity").

Thruster sets (5.22): ``"longitudinal+vertical"`` keeps the longitudinal thrusters (surge and,
differentially, yaw) and the transverse ones along their link's z axis (Table C.2: 1, 5 and 7),
dropping the horizontal transverse ones, thesis 8.1's "only vertical transverse thrusters for
better depth control". The vertical ones alone would leave surge to nothing.

Speed: ``ThrustAllocation.compute_outputs`` is one compiled call, ``allocation_kernel`` (a_c, the
frame changes, M_11 and B_nu moved to F, tau_c and the damped least squares), about 7 us where the
numpy formulas over the model's public functions took about 50 us (docs/performance.md, "Where the
1 ms step goes"). ``damped_allocation`` is (5.18) in numpy, for the tests and figures.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from cosim.core.block import Block
from cosim.core.native import MemberContext, MemberKind, NativeMember, state_element, struct_at
from cosim.errors import BlockError
from components.direction_control import base_angles
from components.joint_control import controller_model
from components.usm.centre_of_mass import POINTS, point_weights, weighted_point_kernel
from components.usm.compiled import CompiledCalls, ModelWork, entry_point
from components.usm.dynamics import cholesky_solve_kernel, mass_matrix_into, mass_matrix_work
from components.usm.kinematics import end_effector_twist_kernel, joint_rotations_kernel, link_poses_kernel
from components.usm.params import UsmParams
from components.usm.so3 import fill_skew, rotation_of_quaternion

FRAMES = ("end", "base")
WRENCH_REFERENCES = FRAMES + POINTS
"""What the forces and moments of (5.19) are taken with respect to: the end-effector, the base,
or frame c at the centre of mass (``components.usm.centre_of_mass``)."""
THRUSTER_SETS = ("all", "longitudinal", "longitudinal+vertical")
LONGITUDINAL, VERTICAL = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
FRAME_CHANGES = ("rotate", "none")
"""How a_c's parts reach the frame of ``forces_wrt``: rotated (SPEC 4, the default), or stacked as
computed, each in its own body's frame (the thesis's literal reading; see the module docstring)."""
GUIDANCE_INPUTS = ("x_ref_I", "omega_ref_e", "alpha_ref_e")
"""The allocation's inputs from the guidance, in ``allocation_kernel``'s order."""
COMBINATIONS = {1: ("end", "end"), 2: ("base", "end"), 3: ("end", "base"), 4: ("base", "base")}
"""Table 6.5: combination -> (velocity of, forces with respect to)."""


def thrusters_along(P: UsmParams, direction: tuple[float, float, float]) -> np.ndarray:
    """True for the thrusters whose thrust direction is ``direction`` in their link's frame."""
    return np.array([tuple(d) == direction for d in P.thruster_directions])


def longitudinal_thrusters(P: UsmParams) -> np.ndarray:
    """The diagonal of T (5.22): True for the thrusters whose direction is e1 of their link."""
    return thrusters_along(P, LONGITUDINAL)


def thruster_set(P: UsmParams, name: str) -> np.ndarray:
    """The diagonal of T (5.22) of the thruster set ``name`` (``THRUSTER_SETS``)."""
    if name == "all":
        return np.ones(P.n_thrusters, dtype=bool)
    mask = longitudinal_thrusters(P)
    if name == "longitudinal+vertical":
        mask = mask | thrusters_along(P, VERTICAL)
    return mask


def damped_allocation(B_nu: np.ndarray, tau_c: np.ndarray, lam: float) -> np.ndarray:
    """(5.18) ``u = B_nu' (B_nu B_nu' + lambda^2 I)^-1 tau_c`` [N]: the minimiser of
    ``lambda^2 |u|^2 + |B_nu u - tau_c|^2`` (5.17)."""
    G = B_nu @ B_nu.T + lam**2 * np.eye(B_nu.shape[0])
    return B_nu.T @ np.linalg.solve(G, tau_c)


@njit(cache=True)
def controlled_velocity_kernel(x, lengths, axes, theta_start, zeta_start, of_base):
    """v_e (frame e, (4.28)) or, with ``of_base``, v_1 (frame 1, the linear part of nu_1) [m/s] of
    the plant state x of the chain ``lengths``, ``axes``: its joint angles from index ``theta_start``,
    zeta = [nu_1; theta_dot] from ``zeta_start`` (``StateLayout``). ``ValueError`` naming x if it
    has the wrong size."""
    n_joints = lengths.shape[0] - 1
    if x.shape[0] != zeta_start + 6 + n_joints:
        raise ValueError("x: the plant state does not have the size of the controller's model")
    zeta = x[zeta_start:].copy()
    if of_base:
        return zeta[:3].copy()
    return end_effector_twist_kernel(lengths, axes, x[theta_start : theta_start + n_joints].copy(), zeta)[:3].copy()


@njit(cache=True)
def surge_speed(x, lengths, axes, theta_start, zeta_start, of_base):
    """u [m/s], the surge of the controlled velocity (``controlled_velocity_kernel``)."""
    return controlled_velocity_kernel(x, lengths, axes, theta_start, zeta_start, of_base)[0]


@njit(cache=True)
def surge_control_kernel(x, lengths, axes, theta_start, zeta_start, of_base, mask, k_u_P, k_u_I, u_d, integral, out):
    """The surge PI (5.16) into ``out`` = [u (one per thruster) [N], surge u [m/s]]:
    ``-k_u,P (u - u_d) - k_u,I integral`` on the thrusters where ``mask`` is True, 0 on the others;
    the other arguments as ``controlled_velocity_kernel``'s."""
    surge = surge_speed(x, lengths, axes, theta_start, zeta_start, of_base)
    force = -k_u_P * (surge - u_d) - k_u_I * integral
    for i in range(mask.shape[0]):
        out[i] = force if mask[i] else 0.0
    out[mask.shape[0]] = surge


WRT_END, WRT_BASE, WRT_POINT = 0, 1, 2
"""``allocation_kernel``'s codes of ``forces_wrt``: the end-effector, the base, a point near the CM."""


@njit(cache=True)
def allocation_model_work(model):
    """The ``ModelWork`` of a thrust allocation: its controller's ``LinkModel`` and the work arrays of
    ``allocation_kernel``: theta (n-1), zeta (n+5), R_joint (n-1, 3, 3), M (n+5, n+5) and its
    ``mass_matrix_work``, p_F_1 (3), two 3x3 (R_I_e, S(p_F_1)), four 6x6 (Ad, M Ad, M_11^F, G), two
    6 x m (B_nu^1, B_nu^F) and y (6)."""
    n, m = model.lengths.shape[0], model.thruster_link.shape[0]
    return ModelWork(
        model,
        (
            np.empty(n - 1),
            np.empty(n + 5),
            np.empty((n - 1, 3, 3)),
            np.empty((n + 5, n + 5)),
            mass_matrix_work(n),
            np.empty(3),
            np.empty((2, 3, 3)),
            np.empty((4, 6, 6)),
            np.empty((2, 6, m)),
            np.empty(6),
        ),
    )


@njit(cache=True)
def base_actuation_kernel(R_1, p_1, thruster_link, thruster_wrench, B_1):
    """B_nu^1 (4.24)-(4.25) into B_1 (6, m) [1, m]: column k is J_i[:, :6]' [beta_k; r_k x beta_k] with
    J_i[:, :6] = Ad^-1(H_1_i) (4.8) of the thruster's link i, i.e. the thrust wrench moved to the base
    origin: [R_1_i beta; p_i_1 x (R_1_i beta) + R_1_i (r_k x beta_k)], from the link poses (R_1_i, p_i_1)."""
    for k in range(thruster_link.shape[0]):
        R, p, w = R_1[thruster_link[k]], p_1[thruster_link[k]], thruster_wrench[k]
        for a in range(3):
            B_1[a, k] = R[a, 0] * w[0] + R[a, 1] * w[1] + R[a, 2] * w[2]
        for a in range(3):
            b, c = (a + 1) % 3, (a + 2) % 3
            lever = p[b] * B_1[c, k] - p[c] * B_1[b, k]
            B_1[3 + a, k] = lever + (R[a, 0] * w[3] + R[a, 1] * w[4] + R[a, 2] * w[5])


@njit(cache=True)
def moved_matrices_kernel(R_1_F, p_F_1, M_1, B_1, S, Ad, M_Ad, M_F, B_F):
    """M_11^F = Ad' M_11^1 Ad and B_nu^F = Ad' B_nu^1 into M_F (6, 6), B_F (6, m), Ad = Ad(H_1_F) =
    [R, S(p) R; 0, R] (4.4) of the pose (R_1_F, p_F_1 [m]) of frame F in the base frame: with the
    joints held nu_1 = Ad nu_F, the way (4.31) moves M and B to e. M_1 is M (n+5, n+5) (its 6x6
    block is read), B_1 is B_nu^1; S (3, 3), Ad and M_Ad (6, 6) are work arrays."""
    fill_skew(p_F_1, S)
    for a in range(6):
        for b in range(6):
            Ad[a, b] = 0.0
    for a in range(3):
        for b in range(3):
            Ad[a, b] = R_1_F[a, b]
            Ad[3 + a, 3 + b] = R_1_F[a, b]
            Ad[a, 3 + b] = S[a, 0] * R_1_F[0, b] + S[a, 1] * R_1_F[1, b] + S[a, 2] * R_1_F[2, b]
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for c in range(6):
                acc += M_1[a, c] * Ad[c, b]
            M_Ad[a, b] = acc
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for c in range(6):
                acc += Ad[c, a] * M_Ad[c, b]
            M_F[a, b] = acc
    for a in range(6):
        for k in range(B_1.shape[1]):
            acc = 0.0
            for c in range(6):
                acc += Ad[c, a] * B_1[c, k]
            B_F[a, k] = acc


@njit(cache=True)
def rotate_into(R, v, transpose, out):
    """out = R v, or R' v with ``transpose`` (3-vectors)."""
    for a in range(3):
        if transpose:
            out[a] = R[0, a] * v[0] + R[1, a] * v[1] + R[2, a] * v[2]
        else:
            out[a] = R[a, 0] * v[0] + R[a, 1] * v[1] + R[a, 2] * v[2]


@njit(cache=True)
def allocation_kernel(
    x,
    x_ref_I,
    omega_ref_e,
    alpha_ref_e,
    integral,
    alloc,
    K_lin_P,
    k_u_I,
    k_ang_P,
    k_ang_D,
    lam,
    u_d,
    of_base,
    reference,
    rotate,
    mask,
    weights,
    offsets,
    out,
):
    """The whole of ``ThrustAllocation.compute_outputs`` in one compiled call, into ``out`` = [u (m) [N],
    tau_c (6) [N, N m], a_c (6) [m/s^2, rad/s^2]], from the plant state x and the guidance outputs,
    the surge ``integral`` [m] and the law (``allocation_law``); ``alloc`` is the block's
    ``allocation_model_work``:

    * the poses (R_1_i, p_i_1) of the links in the base frame (4.2), R_I_e = R_I_1 R_1_e, and the twist
      nu_e (4.28); a_c,lin (5.20) of v_e or v_1, a_c,ang (5.21) by direction control's law kernel
      ``base_angles``, each rotated by R_1_e into F unless ``rotate`` is False;
    * M_11^1 (the composite-rigid-body M's 6x6 block) and B_nu^1 (``base_actuation_kernel``) moved to F
      by Ad(H_1_F) (``moved_matrices_kernel``): F = e with ``reference`` WRT_END (equal to the J_end,i
      matrices of (4.31), computed without the (n+5)-square congruence sum), the base with WRT_BASE
      (Ad = I, exact), frame c at ``weighted_point_kernel``'s point (``weights``, ``offsets``) with WRT_POINT;
    * tau_c = M_11^F a_c (5.19) and u = B' (B B' + lambda^2 I)^-1 tau_c (5.18) with B = B_nu^F T (5.22),
      T = diag(``mask``): the 6x6 system is solved by Cholesky (``dynamics.cholesky_solve_kernel``),
      so u differs from ``damped_allocation``'s LU solve (np.linalg.solve) in the last bits.

    ``ValueError`` naming x if it is not finite. The caller checks the sizes (the kernel does not)."""
    model = alloc.model
    theta, zeta, R_joint, M, mass_work, p_F_1, three, six, B, y = alloc.work
    lengths, axes = model.lengths, model.axes
    n, m = lengths.shape[0], mask.shape[0]
    nj = n - 1
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            raise ValueError("x: the plant state contains non-finite values")
    for j in range(nj):
        theta[j] = x[7 + j]
    for a in range(nj + 6):
        zeta[a] = x[7 + nj + a]
    R_I_1 = rotation_of_quaternion(x[3:7])
    R_1, p_1 = link_poses_kernel(lengths, axes, np.zeros(3), np.eye(3), theta)
    R_1_e, R_I_e, S = R_1[n - 1], three[0], three[1]
    for a in range(3):
        for b in range(3):
            R_I_e[a, b] = R_I_1[a, 0] * R_1_e[0, b] + R_I_1[a, 1] * R_1_e[1, b] + R_I_1[a, 2] * R_1_e[2, b]
    nu_e = end_effector_twist_kernel(lengths, axes, theta, zeta)
    # (5.20) in the controlled body's frame
    a_lin = np.empty(3)
    for a in range(3):
        a_lin[a] = -K_lin_P[a] * ((zeta[a] if of_base else nu_e[a]) - (u_d if a == 0 else 0.0))
    a_lin[0] -= k_u_I * integral
    # (5.21) is (5.9)'s law with the allocation's gains, diag(0, 1, 1): no roll acceleration asked
    pitch_yaw, _ = base_angles(R_I_e, nu_e[3:6].copy(), x_ref_I, omega_ref_e, alpha_ref_e, k_ang_P, k_ang_D)
    a_ang_e = np.empty(3)
    a_ang_e[0], a_ang_e[1], a_ang_e[2] = 0.0, pitch_yaw[0], pitch_yaw[1]
    tau_c, a_c = out[m : m + 6], out[m + 6 : m + 12]
    lin_F, ang_F = a_c[0:3], a_c[3:6]
    in_e = reference == WRT_END
    if rotate and (in_e == of_base):  # the controlled body's frame is not F's: 1 -> e or e -> 1
        rotate_into(R_1_e, a_lin, in_e, lin_F)
    else:
        for a in range(3):  # element loops, not lin_F[:] = a_lin: a shape-checked copy costs seconds of compiling
            lin_F[a] = a_lin[a]
    if rotate and not in_e:
        rotate_into(R_1_e, a_ang_e, False, ang_F)
    else:
        for a in range(3):
            ang_F[a] = a_ang_e[a]
    # M_11^F, B_nu^F: the base's moved to F
    joint_rotations_kernel(axes, theta, R_joint)
    mass_matrix_into(lengths, R_joint, axes, model.M_links, M, mass_work)
    base_actuation_kernel(R_1, p_1, model.thruster_link, model.thruster_wrench, B[0])
    if in_e:
        R_1_F = R_1_e
        for a in range(3):
            p_F_1[a] = p_1[n - 1, a] + lengths[n - 1] * R_1_e[a, 0]  # (4.27)
    else:
        R_1_F = np.eye(3)
        if reference == WRT_POINT:
            weighted_point_kernel(R_1, p_1, weights, offsets, p_F_1)
        else:
            for a in range(3):
                p_F_1[a] = 0.0
    Ad, M_Ad, M_F, G = six[0], six[1], six[2], six[3]
    B_F = B[1]
    moved_matrices_kernel(R_1_F, p_F_1, M, B[0], S, Ad, M_Ad, M_F, B_F)
    # (5.19), then (5.18) with B_F T
    for a in range(6):
        acc = 0.0
        for b in range(6):
            acc += M_F[a, b] * a_c[b]
        tau_c[a] = acc
        y[a] = acc
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for k in range(m):
                if mask[k]:
                    acc += B_F[a, k] * B_F[b, k]
            G[a, b] = acc + lam * lam if a == b else acc
    cholesky_solve_kernel(G, y)
    for k in range(m):
        acc = 0.0
        if mask[k]:
            for a in range(6):
                acc += B_F[a, k] * y[a]
        out[k] = acc


def allocation_law(
    K_lin_P, k_u_I, k_ang_P, k_ang_D, lam, u_d, of_base, reference, rotate, mask, weights, offsets
) -> tuple:
    """The arguments of ``allocation_kernel`` after the model, in its order, with the types its entry
    point is compiled for (the entry point does not check them): one function for the block's
    arguments and for the sample ones ``allocation_calls`` compiles with."""
    floats = (float(k_u_I), float(k_ang_P), float(k_ang_D), float(lam), float(u_d))
    return (
        np.ascontiguousarray(K_lin_P, dtype=float),
        *floats,
        bool(of_base),
        int(reference),
        bool(rotate),
        np.ascontiguousarray(mask, dtype=np.bool_),
        np.ascontiguousarray(weights, dtype=float),
        np.ascontiguousarray(offsets, dtype=float),
    )


def no_point(n_links: int) -> tuple[np.ndarray, np.ndarray]:
    """The (weights, offsets) of ``point_weights``'s shapes passed for ``forces_wrt`` "end" or "base"
    (not read)."""
    return np.zeros(n_links), np.zeros((n_links, 3))


def allocation_calls(model) -> tuple:
    """A thrust allocation's ``ModelWork`` for ``model`` (``allocation_model_work``) and the entry point
    of ``allocation_kernel`` for the argument types the block passes (``components.usm.compiled``)."""
    n, m = model.lengths.shape[0], model.thruster_link.shape[0]
    x, three, work = np.zeros(2 * n + 11), np.zeros(3), allocation_model_work(model)
    law = allocation_law(three, 0.0, 0.0, 0.0, 1.0, 0.0, False, WRT_BASE, True, np.ones(m, dtype=bool), *no_point(n))
    return work, (entry_point(allocation_kernel, x, three, three, three, 0.0, work, *law, np.zeros(m + 12)),)


class SurgeFeedback(Block):
    """What the surge PI and the allocation share: the controller's model, the chosen velocity
    (end-effector or base) and the integral of the surge error ``int (u - u_d) dt`` [m], advanced
    by forward Euler in ``do_step`` (the block's state)."""

    def __init__(
        self, name: str, *, u_d: float, velocity_of: str, params: UsmParams | None, variant: str, period: float | None
    ):
        super().__init__(name, period=period)
        self.model = controller_model(name, params, variant)
        self.add_parameter("u_d", float(u_d), unit="m/s", description="desired surge speed")
        self.add_parameter("velocity_of", velocity_of, description="controlled velocity: 'end' (effector) or 'base'")
        self.add_parameter(
            "variant",
            "python" if params is not None else variant,
            description="controller model: 'standard', 'heavy' ('python': given as params)",
        )
        self.add_input("x", self.model.n_state, unit="mixed", description="plant state [p, q, theta, nu, theta_dot]")
        self.integrals = np.zeros(1)
        """[int (u - u_d) dt] [m]: the state, written in place (``integral``)."""
        self.declare_state("integral")

    integral = state_element("integrals", 0)

    def check_common_parameters(self) -> None:
        p = self.parameter
        if p("variant") != "python":
            self.model = controller_model(self.name, None, p("variant"))
        if p("velocity_of") not in FRAMES:
            raise BlockError(f"block '{self.name}': velocity_of must be 'end' or 'base', got {p('velocity_of')!r}")
        if not np.isfinite(p("u_d")):
            raise BlockError(f"block '{self.name}': u_d must be finite, got {p('u_d')!r}")
        self.u_d = float(p("u_d"))
        layout = self.model.state_layout
        self.chain = (
            self.model.arrays.lengths,
            self.model.arrays.axes,
            layout.theta.start,
            layout.zeta.start,
            p("velocity_of") == "base",
        )
        """The arguments of ``controlled_velocity_kernel`` after x: the model and the velocity."""

    def initialize(self, t0: float) -> None:
        self.integral = 0.0

    def do_step(self, t, h, u):
        self.integral += (surge_speed(u["x"], *self.chain) - self.u_d) * h


class SurgeControl(SurgeFeedback):
    """The surge PI (5.16): ``u_i = -k_u,P (u - u_d) - k_u,I int (u - u_d)`` on every longitudinal
    thruster (direction e1), 0 on the others; ``u`` is the surge of the end-effector or the base.

    Input: ``x`` (2n+11) the plant state. Outputs: ``u`` (thrusters, N), depends directly on
    ``x``; ``surge`` (1, m/s) the controlled surge speed.
    Parameters: ``k_u_P`` (N s/m, Table 6.2: 100), ``k_u_I`` (N/m, 5), ``u_d`` (m/s, 0.5),
    ``velocity_of`` ("end" or "base"), ``variant`` / ``params`` (the controller's model),
    ``period`` (s).
    """

    def __init__(
        self,
        name: str = "surge_control",
        *,
        k_u_P: float = 100.0,
        k_u_I: float = 5.0,
        u_d: float = 0.5,
        velocity_of: str = "end",
        params: UsmParams | None = None,
        variant: str = "standard",
        period: float | None = 0.01,
    ):
        super().__init__(name, u_d=u_d, velocity_of=velocity_of, params=params, variant=variant, period=period)
        self.add_parameter("k_u_P", float(k_u_P), unit="N s/m", description="surge proportional gain (5.16)")
        self.add_parameter("k_u_I", float(k_u_I), unit="N/m", description="surge integral gain (5.16)")
        self.add_output("u", self.model.n_thrusters, unit="N", description="thruster forces (5.16)")
        self.add_output("surge", 1, unit="m/s", description="the controlled surge speed")
        self.parameters_changed()

    def parameters_changed(self) -> None:
        self.check_common_parameters()
        self.mask = longitudinal_thrusters(self.model)
        if not self.mask.any():
            raise BlockError(f"block '{self.name}': the model has no longitudinal thruster (direction e1)")
        self.gains = (float(self.parameter("k_u_P")), float(self.parameter("k_u_I")))

    def compute_outputs(self, t, u):
        n = self.mask.size
        out = np.empty(n + 1)
        k_u_P, k_u_I = self.gains
        surge_control_kernel(u["x"], *self.chain, self.mask, k_u_P, k_u_I, self.u_d, float(self.integral), out)
        return {"u": out[:n], "surge": out[n:]}

    def native_member(self) -> NativeMember:
        """The surge PI from compiled code (``surge_outputs``, ``surge_step``: ``surge_control_kernel``
        and the integral's forward Euler step as the block's calls)."""
        n = self.mask.size
        out = np.empty(n + 1)

        def context(inputs):  # the gains and model of the block when bound
            law = (self.mask, *self.gains, self.u_d, self.integrals)
            return surge_member_context(inputs["x"], *self.chain, *law, out)

        return NativeMember({"u": out[:n], "surge": out[n:]}, context, SURGE_MEMBER)


@njit(cache=True)
def surge_member_context(x, lengths, axes, theta_start, zeta_start, of_base, mask, k_u_P, k_u_I, u_d, integrals, out):
    """The ``MemberContext`` of a surge PI: the input buffer x, the controlled velocity's model, the
    law, the state array ``integrals`` and the output buffer."""
    return MemberContext((x, lengths, axes, theta_start, zeta_start, of_base, mask, k_u_P, k_u_I, u_d, integrals, out))


SURGE_CONTEXT = None
"""The numba type of the surge PI's context (set by ``SURGE_MEMBER`` before it compiles)."""


def surge_outputs(address, t, h):
    """out <- ``surge_control_kernel``; 0."""
    x, lengths, axes, theta_start, zeta_start, of_base, mask, k_u_P, k_u_I, u_d, integrals, out = struct_at(
        address, SURGE_CONTEXT
    ).data
    surge_control_kernel(x, lengths, axes, theta_start, zeta_start, of_base, mask, k_u_P, k_u_I, u_d, integrals[0], out)
    return 0


def surge_step(address, t, h):
    """integral <- integral + (u - u_d) h (``SurgeFeedback.do_step``); 0."""
    x, lengths, axes, theta_start, zeta_start, of_base, _, _, _, u_d, integrals, _ = struct_at(
        address, SURGE_CONTEXT
    ).data
    integrals[0] = integrals[0] + (surge_speed(x, lengths, axes, theta_start, zeta_start, of_base) - u_d) * h
    return 0


SURGE_MEMBER = MemberKind(surge_step, surge_outputs, "SURGE_CONTEXT")
"""The surge PI's native member."""


class ThrustAllocation(SurgeFeedback):
    """Damped least-squares allocation (5.17)-(5.22) of ``tau_c = M_11 a_c`` (5.19); see the
    module docstring for the frames.

    ``a_c,lin = -K_lin,P (v - u_d e1) - k_u,I int (u - u_d) e1`` (5.20);
    ``a_c,ang = diag(0,1,1) (-k_ang,P phi/sin(phi) (x_ref_e x e1) - k_ang,D (omega_e - R~ omega_ref_e)
    + R~ alpha_ref_e)`` (5.21), frame e.

    Inputs: ``x`` (2n+11) plant state; from the guidance ``x_ref_I`` (3), ``omega_ref_e`` (3, rad/s),
    ``alpha_ref_e`` (3, rad/s^2).
    Outputs (all depend directly on all inputs): ``u`` (thrusters, N); ``tau_c`` (6, N, N m) the
    desired wrench w.r.t. F; ``a_c`` (6, m/s^2, rad/s^2) the desired acceleration in F.
    Parameters: ``K_lin_P`` (3, 1/s, Table 6.2: diag(0.2, 0.1, 0.1)), ``k_u_I`` (1/s^2, 0.01),
    ``k_ang_P`` (1/s^2, 0.2), ``k_ang_D`` (1/s, 1), ``lam`` (lambda, 0.02), ``u_d`` (m/s),
    ``velocity_of`` ("end" or "base") / ``forces_wrt`` ("end", "base", "cm" or "cm-straight";
    ``for_combination(k)`` sets both as in Table 6.5), ``thrusters`` ("all", "longitudinal" or
    "longitudinal+vertical", (5.22)), ``frame_change`` ("rotate": the
    parts of a_c are rotated into the frame of ``forces_wrt``, SPEC 4; "none": stacked as computed,
    the thesis's literal reading), ``variant`` / ``params``, ``period`` (s).
    """

    def __init__(
        self,
        name: str = "thrust_allocation",
        *,
        K_lin_P: Any = (0.2, 0.1, 0.1),
        k_u_I: float = 0.01,
        k_ang_P: float = 0.2,
        k_ang_D: float = 1.0,
        lam: float = 0.02,
        u_d: float = 0.5,
        velocity_of: str = "end",
        forces_wrt: str = "end",
        thrusters: str = "all",
        frame_change: str = "rotate",
        params: UsmParams | None = None,
        variant: str = "standard",
        period: float | None = 0.01,
    ):
        super().__init__(name, u_d=u_d, velocity_of=velocity_of, params=params, variant=variant, period=period)
        self.add_parameter(
            "K_lin_P",
            np.asarray(K_lin_P, dtype=float).reshape(-1),
            unit="1/s",
            description="diagonal of K_lin,P (5.20)",
        )
        self.add_parameter("k_u_I", float(k_u_I), unit="1/s2", description="surge integral gain (5.20)")
        self.add_parameter("k_ang_P", float(k_ang_P), unit="1/s2", description="angular proportional gain (5.21)")
        self.add_parameter("k_ang_D", float(k_ang_D), unit="1/s", description="angular derivative gain (5.21)")
        self.add_parameter("lam", float(lam), description="damping factor lambda of (5.17)-(5.18)")
        self.add_parameter(
            "forces_wrt", forces_wrt, description="wrench reference: 'end' (effector), 'base', 'cm' or 'cm-straight'"
        )
        self.add_parameter(
            "thrusters", thrusters, description="thruster set (5.22): all, longitudinal or longitudinal+vertical"
        )
        self.add_parameter(
            "frame_change",
            frame_change,
            description="'rotate' a_c into the frame of forces_wrt (SPEC 4) or 'none' (as the thesis reads)",
        )
        self.add_input("x_ref_I", 3, description="reference direction (5.2)", default=[1.0, 0.0, 0.0])
        self.add_input("omega_ref_e", 3, unit="rad/s", description="reference angular velocity (5.5), frame e")
        self.add_input("alpha_ref_e", 3, unit="rad/s2", description="feed-forward R_I_e'(x_ref x x_ref_ddot)")
        self.add_output("u", self.model.n_thrusters, unit="N", description="thruster forces (5.18)")
        self.add_output("tau_c", 6, unit="N, N m", description="desired wrench (5.19) w.r.t. forces_wrt")
        self.add_output("a_c", 6, unit="m/s2, rad/s2", description="desired acceleration (5.20)-(5.21) in that frame")
        self.parameters_changed()

    @classmethod
    def for_combination(
        cls, combination: int, name: str = "thrust_allocation", *, forces_wrt: str | None = None, **kwargs: Any
    ) -> "ThrustAllocation":
        """The allocation of Table 6.5's combination 1-4; ``forces_wrt`` (e.g. "cm") replaces the
        combination's reference of the forces, keeping its controlled velocity."""
        if combination not in COMBINATIONS:
            raise BlockError(
                f"block '{name}': thrust allocation combination must be 1, 2, 3 or 4 (Table 6.5), got {combination!r}"
            )
        velocity_of, table_forces_wrt = COMBINATIONS[combination]
        return cls(name, velocity_of=velocity_of, forces_wrt=forces_wrt or table_forces_wrt, **kwargs)

    def parameters_changed(self) -> None:
        self.check_common_parameters()
        p = self.parameter
        if p("forces_wrt") not in WRENCH_REFERENCES:
            choices = ", ".join(WRENCH_REFERENCES)
            raise BlockError(f"block '{self.name}': forces_wrt must be one of {choices}, got {p('forces_wrt')!r}")
        if p("frame_change") not in FRAME_CHANGES:
            raise BlockError(f"block '{self.name}': frame_change must be 'rotate' or 'none', got {p('frame_change')!r}")
        if p("thrusters") not in THRUSTER_SETS:
            raise BlockError(
                f"block '{self.name}': thrusters must be one of {', '.join(THRUSTER_SETS)}, got {p('thrusters')!r}"
            )
        if np.asarray(p("K_lin_P")).shape != (3,):
            raise BlockError(f"block '{self.name}': K_lin_P must have 3 values (its diagonal), got {p('K_lin_P')!r}")
        if not (np.isfinite(p("lam")) and p("lam") > 0.0):  # lam = 0: B_nu B_nu' is singular (too few thrusters)
            raise BlockError(f"block '{self.name}': lam must be finite and > 0, got {p('lam')!r}")
        self.mask = thruster_set(self.model, p("thrusters"))
        reference = p("forces_wrt")
        weights, offsets = point_weights(self.model, reference) if reference in POINTS else no_point(self.model.n_links)
        self._law = allocation_law(
            p("K_lin_P"),
            p("k_u_I"),
            p("k_ang_P"),
            p("k_ang_D"),
            p("lam"),
            p("u_d"),
            p("velocity_of") == "base",
            {"end": WRT_END, "base": WRT_BASE}.get(reference, WRT_POINT),
            p("frame_change") == "rotate",
            self.mask,
            weights,
            offsets,
        )
        """The arguments of ``allocation_kernel`` after the model: the law."""
        self._sizes = ((self.model.n_state,), (3,), (3,), (3,))
        self._compiled = CompiledCalls(allocation_calls, self.model.arrays)
        """The block's ``ModelWork`` and ``allocation_kernel`` (``allocation_calls``)."""

    def compute_outputs(self, t, u):
        x = np.ascontiguousarray(u["x"], dtype=float)
        guidance = x_ref_I, omega_ref_e, alpha_ref_e = [
            np.ascontiguousarray(u[k], dtype=float) for k in GUIDANCE_INPUTS
        ]
        if (x.shape, x_ref_I.shape, omega_ref_e.shape, alpha_ref_e.shape) != self._sizes:  # the kernel does not check
            raise BlockError(
                f"block '{self.name}': inputs x, {', '.join(GUIDANCE_INPUTS)} must have {self.model.n_state}, 3, 3 "
                f"and 3 values, got shapes {x.shape}, {', '.join(str(v.shape) for v in guidance)}"
            )
        m = self.mask.size
        out = np.empty(m + 12)
        compiled = self._compiled
        compiled.calls[0](x, *guidance, float(self.integral), compiled.work, *self._law, out)
        return {"u": out[:m], "tau_c": out[m : m + 6], "a_c": out[m + 6 :]}
