"""Speed of the USM plant: microseconds per evaluation of M and of the state derivative for
n = 5, 9, 17, 33 links, their growth with n, and the real-time factor of a 20 s open-loop run of
the SnakeModel block at 1 kHz with the framework's RK4 (with the cost split into its parts).

Run: .venv/bin/python benchmarks/bench_plant.py   (numbers for docs/plant.md; COSIM_BENCH_BUDGET=tiny:
1 x 50 calls and 0.2 s of open loop, benchmarks/budget.py)
"""

from __future__ import annotations

import time

import numpy as np

from components.snake_model import SnakeModel
from components.usm.dynamics import mass_matrix, mass_matrix_kernel, state_derivative, state_derivative_kernel
from components.usm.kinematics import joint_rotations_kernel
from components.usm.params import UsmParams

from budget import pick  # benchmarks/budget.py

LINKS = (5, 9, 17, 33)
CALLS, REPEATS = pick(full=(5000, 5), tiny=(50, 1))
"""Each cost is the best of REPEATS means of CALLS calls."""
OPEN_LOOP = pick(full=20.0, tiny=0.2)
"""[s] simulated in the open-loop run."""


def microseconds(fn, calls: int = CALLS, repeats: int = REPEATS) -> float:
    """Best of ``repeats`` of the mean time of ``calls`` calls of ``fn()`` [us]."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def random_state(P: UsmParams, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return np.concatenate(
        [rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-1, 1, P.n_joints), rng.normal(size=P.n_dof)]
    )


def evaluation_costs(n: int) -> dict[str, float]:
    P = UsmParams.chain(n)
    A = P.arrays
    x = random_state(P)
    theta = x[7 : 7 + P.n_joints].copy()
    u, tau = np.ones(P.n_thrusters), np.ones(P.n_joints)
    x_dot = np.empty(P.n_state)
    M = np.empty((P.n_dof, P.n_dof))
    R_joint = np.empty((P.n_joints, 3, 3))

    def mass_kernel():
        joint_rotations_kernel(A.axes, theta, R_joint)
        mass_matrix_kernel(A.lengths, R_joint, A.axes, A.M_links, M)

    def derivative_kernel():
        state_derivative_kernel(x, u, tau, A, x_dot)

    return {
        "M": microseconds(lambda: mass_matrix(P, theta)),
        "M kernel": microseconds(mass_kernel),
        "x_dot": microseconds(lambda: state_derivative(P, x, u, tau)),
        "x_dot kernel": microseconds(derivative_kernel),
    }


def open_loop_run(duration: float = OPEN_LOOP, h: float = 1e-3, compiled: bool = True) -> dict[str, float]:
    """The block stepped as a master steps it: outputs, then one RK4 step, at every millisecond;
    with the block's compiled RK4 step or (``compiled=False``) the framework's Python RK4."""
    block = SnakeModel("usm", nu0=[0.5, 0, 0, 0, 0, 0], theta0=np.full(8, 0.1))
    block.initialize(0.0)
    if not compiled:
        block._compiled_rk4 = None
    inputs = {"u": np.array([0.0, 0.0, 3.25, 3.25, 0.0, 0.0, 0.0]), "tau": np.zeros(8)}
    steps = int(round(duration / h))
    block.compute_outputs(0.0, inputs)
    block.do_step(0.0, h, inputs)
    t0 = time.perf_counter()
    for k in range(steps):
        block.compute_outputs(k * h, inputs)
        block.do_step(k * h, h, inputs)
    wall = time.perf_counter() - t0
    step_us = wall / steps * 1e6
    derivative_us = microseconds(lambda: block.derivatives(0.0, block.x, inputs))
    outputs_us = microseconds(lambda: block.compute_outputs(0.0, inputs))
    return {
        "real-time factor": duration / wall,
        "us per step": step_us,
        "derivatives() us": derivative_us,
        "compute_outputs() us": outputs_us,
        "step beyond 4 x_dot and outputs, us": step_us - outputs_us - 4 * derivative_us,
    }


def main() -> None:
    print(f"USM plant, microseconds per call (best of {REPEATS} x {CALLS} calls)")
    print(f"{'n':>4} {'M':>9} {'M kernel':>9} {'x_dot':>9} {'x_dot kernel':>13}")
    costs = {n: evaluation_costs(n) for n in LINKS}
    for n, c in costs.items():
        print(f"{n:>4} {c['M']:9.2f} {c['M kernel']:9.2f} {c['x_dot']:9.2f} {c['x_dot kernel']:13.2f}")
    ns = np.array(LINKS, dtype=float)
    for key in ("M kernel", "x_dot kernel"):
        slope = np.polyfit(np.log(ns[1:]), np.log([costs[n][key] for n in LINKS[1:]]), 1)[0]
        print(f"growth of {key} from n = 9 to 33: ~ n^{slope:.2f}")
    for compiled, label in ((True, "compiled RK4 step (default)"), (False, "framework's Python RK4")):
        print(f"\nSnakeModel (n = 9), {OPEN_LOOP:g} s open loop at 1 kHz, RK4 with one substep: {label}")
        for key, value in open_loop_run(compiled=compiled).items():
            print(f"  {key:>36}: {value:8.2f}")


if __name__ == "__main__":
    main()
