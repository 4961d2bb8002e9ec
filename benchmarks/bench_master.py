"""Master overhead per block per macro step, for chains of 1, 10 and 100 trivial blocks.

Each trivial block passes its input on (``y = u``, no copy) and has an empty ``do_step``, so the
master calls both ``compute_outputs`` and ``do_step`` of every block at every step. The overhead is
the wall time per block-step minus the cost of calling the blocks' own methods directly in a bare
loop (measured alongside). Printed recording one signal and recording every output, at every step.
Target on the 2-core machine: under 5 us per block-step.

Then the same chains of blocks that offer a native member (``cosim.core.native``: ``y = u`` and an
empty step, compiled), stepped by the compiled group (``cosim.master.compiled_group``) and, with
``compiled_group=False``, by the Python path: the master's cost per step with the group against
without it, recording one signal (target: at most half for 10 blocks and more; a chain of one
block costs what the run loop and the recorder cost, about the same on both paths).

Run: ``.venv/bin/python benchmarks/bench_master.py`` (``COSIM_BENCH_BUDGET=tiny``: a hundredth of the steps,
one repetition; benchmarks/budget.py)
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from cosim import Block, Diagram, Simulation
from cosim.core.native import MemberContext, MemberKind, NativeMember, struct_at

from budget import pick, verdict  # benchmarks/budget.py

CHAINS = pick(full=((1, 20000), (10, 5000), (100, 1000)), tiny=((1, 200), (10, 50), (100, 10)))
"""(blocks in the chain, macro steps timed)."""
REPEATS = pick(full=3, tiny=1)


class Pass(Block):
    """``y = u`` (the source of the chain has no input and outputs a fixed array)."""

    def __init__(self, name: str, source: bool = False):
        super().__init__(name)
        self.value = np.ones(1)
        if not source:
            self.add_input("u", 1)
        self.add_output("y", 1, depends_on=None if not source else ())

    def compute_outputs(self, t, u):
        return {"y": u["u"] if u else self.value}

    def do_step(self, t, h, u):
        pass


@njit(cache=True)
def pass_context(u, y):
    return MemberContext((u, y))


PASS_CONTEXT = None


def pass_step(address, t, h):
    return 0


def pass_outputs(address, t, h):
    u, y = struct_at(address, PASS_CONTEXT).data
    y[0] = u[0]
    return 0


PASS_MEMBER = MemberKind(pass_step, pass_outputs, "PASS_CONTEXT")


class NativePass(Pass):
    """``Pass`` with a native member doing the same (the source's input stays at its default 1)."""

    def __init__(self, name: str, source: bool = False):
        super().__init__(name, source)
        if source:
            self.add_input("u", 1, default=1.0)

    def native_member(self):
        y = np.empty(1)
        return NativeMember({"y": y}, lambda inputs: pass_context(inputs["u"], y), PASS_MEMBER)


def chain(n: int, kind: type = Pass) -> Diagram:
    d = Diagram(f"chain{n}")
    d.add(kind("b0", source=True))
    for i in range(1, n):
        d.add(kind(f"b{i}"))
        d.connect(f"b{i - 1}.y", f"b{i}.u")
    return d


def bare_cost(diagram: Diagram, steps: int) -> float:
    """Seconds per step of calling every block's compute_outputs and do_step directly."""
    calls = [(b.compute_outputs, b.do_step, {p: np.ones(1) for p in b.input_ports}) for b in diagram.blocks.values()]
    start = time.perf_counter()
    for k in range(steps):
        t = k * 1e-3
        for compute, step, u in calls:
            compute(t, u)
            step(t, 1e-3, u)
    return (time.perf_counter() - start) / steps


def master_cost(n: int, steps: int, record, kind: type = Pass, compiled: bool = True) -> float:
    """Seconds per macro step of Simulation.run on a chain of n blocks (best of ``REPEATS``)."""
    best = np.inf
    for _ in range(REPEATS):
        sim = Simulation(chain(n, kind), step=1e-3, record=record, compiled_group=compiled)
        start = time.perf_counter()
        sim.run(steps * 1e-3)
        best = min(best, time.perf_counter() - start)
        sim.terminate()
    return best / steps


def main() -> None:
    print("master overhead per block per macro step [us] (target < 5)")
    print(f"{'blocks':>6} {'steps':>6} {'bare call':>10} {'record last':>12} {'record all':>11}")
    worst = 0.0
    for n, steps in CHAINS:
        bare = bare_cost(chain(n), steps)
        quiet = master_cost(n, steps, record=[f"b{n - 1}.y"])
        loud = master_cost(n, steps, record=None)
        quiet_us, loud_us = (1e6 * (seconds - bare) / n for seconds in (quiet, loud))
        worst = max(worst, quiet_us, loud_us)
        print(f"{n:>6} {steps:>6} {1e6 * bare / n:>10.2f} {quiet_us:>12.2f} {loud_us:>11.2f}")
    print(f"largest overhead {worst:.2f} us per block-step (target < 5: {verdict(worst < 5)})")
    print("blocks with native members: us per macro step (block-steps in brackets), recording the last")
    print(f"{'blocks':>6} {'steps':>6} {'compiled group':>20} {'Python path':>20} {'ratio':>6}")
    largest = 0.0
    for n, steps in CHAINS:
        grouped = master_cost(n, steps, [f"b{n - 1}.y"], NativePass, compiled=True)
        python = master_cost(n, steps, [f"b{n - 1}.y"], NativePass, compiled=False)
        if n > 1:  # one block: the step is the run loop's and the recorder's, the same on both paths
            largest = max(largest, grouped / python)
        print(
            f"{n:>6} {steps:>6} {1e6 * grouped:>10.2f} ({1e6 * grouped / n:>6.2f}) "
            f"{1e6 * python:>10.2f} ({1e6 * python / n:>6.2f}) {grouped / python:>6.2f}"
        )
    print(
        f"compiled group / Python path, chains of 10 and more: at most {largest:.2f} "
        f"(target <= 0.5: {verdict(largest <= 0.5)})"
    )


if __name__ == "__main__":
    main()
