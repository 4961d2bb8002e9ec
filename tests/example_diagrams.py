"""Diagrams and blocks shared by the master's, the checkpoint and the compiled FMU tests (a helper, not a test module;
the first-order loop is the ``first_order`` fixture of conftest.py)."""

from __future__ import annotations

import random

import numpy as np

from cosim import Block, Diagram, Simulation, Subsystem
from cosim.fmi import FmuBlock
from cosim.library import Constant, Gain, Integrator, Step, Sum
from cosim.testing import two_mass_oscillator


class Sampler(Block):
    """Samples ``u`` at each do_step; output ``y`` is the last sample. Logs every call."""

    def __init__(self, name: str, period: float | None = None):
        super().__init__(name, period=period)
        self.add_input("u", 1)
        self.add_output("y", 1, depends_on=())
        self.sample = np.zeros(1)
        self.steps: list[tuple[float, float, float]] = []
        self.outputs_at: list[float] = []

    def compute_outputs(self, t, u):
        self.outputs_at.append(t)
        return {"y": self.sample.copy()}

    def do_step(self, t, h, u):
        self.steps.append((t, h, float(u["u"][0])))
        self.sample = u["u"].copy()

    def get_state(self):
        return {"sample": self.sample.copy()}

    def set_state(self, state):
        self.sample = np.array(state["sample"], dtype=float)


def rich_diagram(seed: int | None = None, method_loop: bool = False) -> Diagram:
    """A diagram with feedback, a sampled block, a step source and a subsystem, blocks added and
    connected in an order shuffled by ``seed``."""
    inner = Diagram("inner")
    inner.add(Gain("g", 0.7))
    inner.add(Integrator("i", x0=0.2))
    inner.connect("g.y", "i.u")
    blocks = [
        Step("step", t_step=0.3, after=2.0),
        Sum("err", signs="+-"),
        Gain("k", gain=3.0),
        Integrator("plant", x0=0.5),
        Sampler("s", period=0.04),
        Subsystem("sub", inner, inputs={"u": "g.u"}, outputs={"y": "i.y"}),
        Sum("mix", signs="++"),
    ]
    connections = [
        ("step.y", "err.u1"),
        ("plant.y", "err.u2"),
        ("err.y", "k.u"),
        ("k.y", "mix.u1"),
        ("s.y", "mix.u2"),
        ("mix.y", "plant.u"),
        ("plant.y", "s.u"),
        ("plant.y", "sub.u"),
    ]
    if seed is not None:
        rng = random.Random(seed)
        rng.shuffle(blocks)
        rng.shuffle(connections)
    d = Diagram("rich")
    for b in blocks:
        d.add(b)
    for c in connections:
        d.connect(*c)
    return d


def implicit_sum(loop_gain: float) -> Diagram:
    """s = 3 - loop_gain * s, an algebraic loop with the solution 3 / (1 + loop_gain)."""
    d = Diagram("implicit")
    d.add(Constant("r", 3.0))
    d.add(Sum("s", signs="+-"))
    d.add(Gain("g", gain=loop_gain))
    d.connect("r.y", "s.u1")
    d.connect("s.y", "g.u")
    d.connect("g.y", "s.u2")
    return d


def with_integrators(fmu_path) -> object:
    """The two-mass oscillator with mass1's velocity integrated twice: by the C FMU ``interp``
    (x' = u, its doStep exact for a quadratic input) and by ``cosim.library.Integrator`` (rk4,
    exact for it too), both evaluated before mass1 (the order goes by name), so that in Gauss-Seidel
    both see its outputs at t_k."""
    d = two_mass_oscillator("stiff")
    d.add(FmuBlock("fmu", fmu_path))
    d.add(Integrator("fmu_native"))
    d.connect("mass1.v", "fmu.u")
    d.connect("mass1.v", "fmu_native.u")
    return d


def faulty_chain(c_fmu, version: str, mode: int):
    """A builder of lag -> faulty (``mode``) -> lag, co-simulation FMUs of FMI ``version``."""

    def build() -> Diagram:
        diagram = Diagram("faulty")
        diagram.add(FmuBlock("a", c_fmu("lag", version, "cs")))
        diagram.add(FmuBlock("bad", c_fmu("faulty", version, "cs"), parameters={"mode": mode}))
        diagram.add(FmuBlock("c", c_fmu("lag", version, "cs")))
        diagram.connect("a.y", "bad.u")
        diagram.connect("bad.y", "c.u")
        return diagram

    return build


def resumed_after_a_detour(build, step: float, t_save: float, t_detour: float, t_end: float, check=None):
    """(the run of ``build()`` to ``t_end`` uninterrupted, the same run saved at ``t_save``, taken
    on to ``t_detour``, restored and run to ``t_end``): a checkpoint resumes bit for bit when the two
    results are equal. ``check(simulation)`` asserts what the resumed run's simulation is like."""
    whole = Simulation(build(), step=step)
    try:
        expected = whole.run(t_end)
    finally:
        whole.terminate()
    sim = Simulation(build(), step=step)
    try:
        if check is not None:
            check(sim)
        sim.run(t_save)
        checkpoint = sim.save_checkpoint()
        sim.run(t_detour)
        sim.restore_checkpoint(checkpoint)
        return expected, sim.run(t_end)
    finally:
        sim.terminate()
