"""A small closed loop for the reliability tests: runs as long as they need (``delay`` seconds of
sleep per step, which changes no value) and can crash, exit or hang on purpose (``crash``) at
``crash_at`` seconds, as a buggy block or a misbehaving native library would. ``trace`` names a file
into which it writes the time of every call, so that a test can tell how far a run has got
without timing it.

    ref --> (+) --> [ k ] --> [ 1/s ] --+--> plant.y
             ^ -                        |
             +------- [ wobble ] <------+
"""

import ctypes
import os
import time

import numpy as np

from cosim import Block, Diagram
from cosim.library import Constant, Gain, Integrator, Sum

SIMULATION = {"step": 0.01, "t_end": 5.0, "record_interval": 0.05}
SCENARIOS = {
    "ok-fast": {"k": 3.0},
    "ok-slow": {"k": 1.0},
    "segfault": {"crash": "segfault"},
    "exit": {"crash": "exit"},
    "hang": {"crash": "hang"},
    "long": {"delay": 0.02},
}
CRASHES = ("none", "segfault", "exit", "hang")


def list_scenarios():
    return list(SCENARIOS)


def load_scenario(name):
    return dict(SCENARIOS[name])


class Wobble(Block):
    """``y = u + 0.1 sin(3 u)``; sleeps ``delay`` s per call and crashes as told once ``t >= crash_at``;
    writes ``t`` [s] into the file ``trace`` at every call (atomically: a reader sees a whole number)."""

    def __init__(self, name, delay=0.0, crash="none", crash_at=0.05, trace=""):
        super().__init__(name)
        if crash not in CRASHES:
            raise ValueError(f"crash must be one of {CRASHES}, got {crash!r}")
        self.delay, self.crash, self.crash_at, self.trace = delay, crash, crash_at, trace
        self.add_input("u")
        self.add_output("y")

    def compute_outputs(self, t, u):
        if self.trace:
            partial = f"{self.trace}.partial"
            with open(partial, "w") as f:
                f.write(repr(float(t)))
            os.replace(partial, self.trace)
        if self.delay:
            time.sleep(self.delay)
        if self.crash != "none" and t >= self.crash_at:
            if self.crash == "segfault":
                ctypes.string_at(0)  # reads address 0: SIGSEGV
            elif self.crash == "exit":
                os._exit(3)
            else:
                while True:  # a hung native call would look the same from outside
                    time.sleep(0.05)
        return {"y": u["u"] + 0.1 * np.sin(3.0 * u["u"])}


def build(k: float = 2.0, delay: float = 0.0, crash: str = "none", crash_at: float = 0.05, trace: str = ""):
    d = Diagram("slow_loop")
    d.add(Constant("ref", value=1.0))
    d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=k))
    d.add(Integrator("plant", x0=0.0))
    d.add(Wobble("wobble", delay=delay, crash=crash, crash_at=crash_at, trace=trace))
    d.connect("ref.y", "err.u1")
    d.connect("wobble.y", "err.u2")
    d.connect("plant.y", "wobble.u")
    d.connect("err.y", "k.u")
    d.connect("k.y", "plant.u")
    return d
