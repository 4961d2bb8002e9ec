"""The exceptions of the framework: one class per kind of failure a user can act on.

Messages quote the values they are about through ``brief`` (at most ``VALUE_LIMIT`` characters,
cut with "..."), so a 50 MB bad value never ends up whole in an error line.
"""

import difflib
import reprlib
import signal as _signal

KEY_LIST_LIMIT = 300
"""[characters] of a list of allowed names in an error message, which stays one line of at most 500."""
VALUE_LIMIT = 80
"""Characters of a value quoted in an error message; longer ones are cut with '...'."""

_REPR = reprlib.Repr()  # Python 3.11's takes no keyword arguments
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = VALUE_LIMIT
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8


def cut(text: str, limit: int = VALUE_LIMIT) -> str:
    """``text`` itself when it has at most ``limit`` characters, else its start and '...'."""
    text = str(text)
    return text if len(text) <= limit else text[: max(limit - 3, 1)] + "..."


def one_line(text, limit: int = 300) -> str:
    """``text`` with its whitespace runs (newlines too) made single spaces, cut to ``limit``."""
    return cut(" ".join(str(text).split()), limit)


def brief(value) -> str:
    """The ``repr`` of ``value`` for an error message: at most ``VALUE_LIMIT`` characters (a long
    string or list is abbreviated without being printed whole first)."""
    try:
        return cut(_REPR.repr(value))
    except Exception:  # e.g. an int too long to print (ValueError past 4300 digits)
        return f"<{type(value).__name__}>"


def did_you_mean(word: str, known) -> str:
    """ "; did you mean 'a', 'b'?" naming the (at most three) names of ``known`` closest to
    ``word`` (``difflib``'s ratio of at least 0.6), or "" when none is close."""
    near = difflib.get_close_matches(word, list(known), n=3)
    return f"; did you mean {', '.join(repr(cut(n)) for n in near)}?" if near else ""


class CosimError(Exception):
    """Base class of every error raised by usm-cosim."""


class BlockError(CosimError):
    """A block was declared or used wrongly (bad port, parameter or state); the message names it."""


class ProblemsError(CosimError):
    """Validation of ``subject`` failed; ``problems`` lists every problem found, not only the first."""

    def __init__(self, subject: str, problems: list[str]):
        self.problems = list(problems)
        if len(self.problems) == 1:  # one problem, one line
            super().__init__(f"{subject}: {self.problems[0]}")
            return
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
                "that has state, or enable the loop solver: Simulation(..., loop_solver=LoopSolver()) "
                "in Python, --loop-solver on the command line"
            ],
        )


class SimulationError(CosimError):
    """A run failed. ``result`` holds everything recorded up to the failure; ``block``, ``port``
    and ``time`` name where it happened when known."""

    def __init__(
        self, message: str, *, result=None, block: str | None = None, port: str | None = None, time: float | None = None
    ):
        self.result = result
        self.block = block
        self.port = port
        self.time = time
        super().__init__(message)


class CosimWarning(UserWarning):
    """Something a run does that is probably not what was meant, but not an error."""


class UndeclaredLoopWarning(CosimWarning):
    """A feedback loop closes through outputs without dependency information (taken as no direct
    feedthrough): if they do depend on their inputs, the algebraic loop runs a step late."""


class StopSimulation(Exception):
    """Raised by a block's ``do_step`` to end the run after the current step (an FMU that asks to
    terminate). Not an error: ``Simulation.run`` completes the step for every block, records the
    outputs at its end and returns the result, with ``result.meta["stopped"]`` naming the block,
    the time [s] and the reason."""

    def __init__(self, reason: str, *, block: str | None = None, time: float | None = None):
        self.reason, self.block, self.time = reason, block, time
        super().__init__(reason)


class Interrupted(CosimError):
    """A run or sweep stopped by a signal (SIGINT, SIGTERM) after writing what it had computed.
    ``signal`` is the signal's number; ``exit_code`` is 128 + it (130 for SIGINT, 143 for SIGTERM),
    as a shell reports a process ended by that signal. ``result`` and ``summary`` are those
    written, when there are any."""

    def __init__(self, message: str, *, signal: int, result=None, summary=None):
        self.signal = int(signal)
        self.result = result
        self.summary = summary
        super().__init__(message)

    @property
    def exit_code(self) -> int:
        return 128 + self.signal

    @property
    def signal_name(self) -> str:
        return signal_name(self.signal)


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2, ``SIGSEGV`` for 11, ...; ``signal N`` for a number without a name."""
    try:
        return _signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
