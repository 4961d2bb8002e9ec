"""The exceptions of the framework: one class per kind of failure a user can act on."""


class CosimError(Exception):
    """Base class of every error raised by usm-cosim."""


class BlockError(CosimError):
    """A block was declared or used wrongly (bad port, parameter or state); the message names it."""


class ProblemsError(CosimError):
    """Validation of ``subject`` failed; ``problems`` lists every problem found, not only the first."""

    def __init__(self, subject: str, problems: list[str]):
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{subject} has {len(self.problems)} problem(s):\n{lines}")


class DiagramError(ProblemsError):
    """A diagram failed validation. ``problems`` lists every problem found, not only the first."""

    def __init__(self, diagram: str, problems: list[str]):
        self.diagram = diagram
        super().__init__(f"diagram '{diagram}'", problems)


class AlgebraicLoopError(DiagramError):
    """A cycle of direct feedthrough. ``cycle`` lists the ports in order, e.g. a.y -> b.u -> b.z -> a.u."""

    def __init__(self, diagram: str, cycle: list[str]):
        self.cycle = list(cycle)
        path = " -> ".join(self.cycle + self.cycle[:1])
        super().__init__(
            diagram,
            [
                f"algebraic loop (a cycle of direct feedthrough): {path}; break it with a block "
                "that has state, or enable the loop solver with Simulation(..., loop_solver=LoopSolver())"
            ],
        )


class SimulationError(CosimError):
    """A run failed. ``result`` holds everything recorded up to the failure; ``block``, ``port``
    and ``time`` name where it happened when known."""

    def __init__(self, message: str, *, result=None, block: str | None = None,
                 port: str | None = None, time: float | None = None):
        self.result = result
        self.block = block
        self.port = port
        self.time = time
        super().__init__(message)


class StopSimulation(Exception):
    """Raised by a block's ``do_step`` to end the run after the current step (an FMU that asks to
    terminate). Not an error: ``Simulation.run`` completes the step for every block, records the
    outputs at its end and returns the result, with ``result.meta["stopped"]`` naming the block,
    the time [s] and the reason."""

    def __init__(self, reason: str, *, block: str | None = None, time: float | None = None):
        self.reason, self.block, self.time = reason, block, time
        super().__init__(reason)
