"""The compiled call of a run's group: its members' steps, outputs and checks as one table of instructions.

``CompiledGroup`` holds the members (``cosim.core.native.NativeMember``) of a group, the table of
their functions' and contexts' addresses, and runs programs: rows of (instruction, a, b, c) that
``run_program``, one numba function compiled once for every group and cached, walks with no Python
in between. How the master schedules those calls is ``cosim.master.compiled_group``'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from cosim.core.block import Block, has_state
from cosim.core.native import double_at
from cosim.errors import SimulationError, StopSimulation
from cosim.master.schedule import block_failure

STEP, OUTPUTS, CHECK, SAVE = 0, 1, 2, 3
"""The instructions of a group program (rows of (instruction, a, b, c)): ``STEP`` member a from t
over h; ``OUTPUTS`` of member a at t_out; ``CHECK`` that the n = b float64 values at address a are
finite; ``SAVE`` copies n = b values from address a to address c (the outputs of the last point)."""


@intrinsic
def _call_member(typingctx, function, context, t, h):
    """``function(context, t, h)`` for the address of a C function int32(int64, double, double)."""

    def codegen(cg_context, builder, signature, arguments):
        c_type = ir.FunctionType(ir.IntType(32), [ir.IntType(64), ir.DoubleType(), ir.DoubleType()])
        return builder.call(builder.inttoptr(arguments[0], c_type.as_pointer()), arguments[1:])

    return types.int32(types.int64, types.int64, types.float64, types.float64), codegen


@intrinsic
def _set_double_at(typingctx, address, index, value):
    """Store ``value`` at ``address`` + 8 ``index``."""

    def codegen(cg_context, builder, signature, arguments):
        pointer = builder.inttoptr(arguments[0], ir.DoubleType().as_pointer())
        builder.store(arguments[2], builder.gep(pointer, [arguments[1]]))
        return cg_context.get_dummy_value()

    return types.none(types.int64, types.int64, types.float64), codegen


@njit(cache=True)
def _run_rows(program, first, last, members, periods, t, h, t_out, status):
    """Rows ``first`` to ``last`` - 1 of ``program`` (``run_program``); returns -1 or the row that failed."""
    for row in range(first, last):
        op, a, b = program[row, 0], program[row, 1], program[row, 2]
        if op == STEP:
            code = _call_member(members[a, 0], members[a, 2], t, periods[a] if periods[a] > 0.0 else h)
            if code != 0:
                status[0] = code
                return row
        elif op == OUTPUTS:
            code = _call_member(members[a, 1], members[a, 2], t_out, h)
            if code != 0:
                status[0] = code
                return row
        elif op == CHECK:
            for i in range(b):
                if not np.isfinite(double_at(a, i)):
                    status[0] = 0
                    return row
        else:  # SAVE
            target = program[row, 3]
            for i in range(b):
                _set_double_at(target, i, double_at(a, i))
    return -1


@njit(cache=True)
def run_program(program, members, periods, t, h, t_out, status):
    """Run the instructions ``program`` (rows (instruction, a, b, c)) over the ``members`` (rows
    (step address, outputs address, context address)), a member with a period > 0 [s] stepping
    over it, the others over h [s]; returns -1, or the row that failed: a member call that returned
    ``status[0]`` != 0, or a ``CHECK`` that found a NaN or Inf."""
    return _run_rows(program, 0, program.shape[0], members, periods, t, h, t_out, status)


@njit(cache=True)
def run_points(programs, starts, members, periods, t0, step, k, k_stop, every, spans, times, samples, status):
    """Advance from point ``k`` to point ``k_stop`` on the grid t0 + k step [s], as the master's
    advances do: the advance to point n runs the program of its phase, rows ``starts[p]`` to
    ``starts[p + 1]`` - 1 of ``programs`` for p = n mod (``starts.size`` - 1) (``run_program``),
    stepping from t0 + (n - 1) step over ``step``; at every point n that ``every`` divides, the
    time goes into ``times`` and the ``spans`` (rows (address, n float64 values, first column)) into
    a row of ``samples``, from row 0 on. Returns (points completed, the row of the program that
    failed in the next one, relative to its phase's first row, or -1, rows recorded)."""
    pattern = starts.size - 1
    recorded = 0
    n = k
    while n < k_stop:
        n_next = n + 1
        t_next = t0 + n_next * step
        p = n_next % pattern
        row = _run_rows(programs, starts[p], starts[p + 1], members, periods, t0 + n * step, step, t_next, status)
        if row >= 0:
            return n - k, row - starts[p], recorded
        if n_next % every == 0:
            for s in range(spans.shape[0]):
                address, size, column = spans[s, 0], spans[s, 1], spans[s, 2]
                for i in range(size):
                    samples[recorded, column + i] = double_at(address, i)
            times[recorded] = t_next
            recorded += 1
        n = n_next
    return n - k, -1, recorded


_PROGRAM_TYPES = (
    types.int64[:, ::1],
    types.int64[:, ::1],
    types.float64[::1],
    types.float64,
    types.float64,
    types.float64,
    types.int32[::1],
)


POINTS_TYPES = (
    types.int64[:, ::1],
    types.int64[::1],
    types.int64[:, ::1],
    types.float64[::1],
    types.float64,
    types.float64,
    types.int64,
    types.int64,
    types.int64,
    types.int64[:, ::1],
    types.float64[::1],
    types.float64[:, ::1],
    types.int32[::1],
)
"""The types of ``run_points``' arguments (``cosim.master.compiled_run`` passes these)."""


def compile_program() -> None:
    """Load (or compile) ``run_program`` and ``run_points`` for the types the group passes
    (``components.warmup``)."""
    run_program.compile(_PROGRAM_TYPES)
    run_points.compile(POINTS_TYPES)


class GroupFailure(SimulationError):
    """A member's compiled call returned an error status."""


class CompiledGroup:
    """The members of a run's group, their buffers and their compiled calls (module docstring).

    ``members``: block name -> its ``NativeMember`` (in evaluation order); ``input_buffers``: block
    name -> input port -> the array the member reads it from (a source member's output buffer, or
    a buffer of its own that routes and ``reload`` fill)."""

    def __init__(self, blocks: Mapping[str, Block], members: Mapping[str, Any], input_buffers: Mapping[str, dict]):
        self.blocks = {name: blocks[name] for name in members}
        self.members = dict(members)
        self.input_buffers = {name: dict(buffers) for name, buffers in input_buffers.items()}
        self.index = {name: i for i, name in enumerate(self.members)}
        self.table = np.zeros((len(self.members), 3), np.int64)
        """Per member: (step address or 0, outputs address, context address)."""
        self.periods = np.array([self.blocks[name].period or 0.0 for name in self.members])
        """Per member: its period [s], 0 for a block handled at every point (stepped over h)."""
        self.status = np.zeros(1, np.int32)
        outputs = [(name, port, buf) for name, m in self.members.items() for port, buf in m.outputs.items()]
        self.outputs = {f"{name}.{port}": buf for name, port, buf in outputs}
        """Every member output "block.port" -> its buffer."""
        self.parents = _parent_buffers([buf for _, _, buf in outputs])
        """The distinct arrays the output buffers are views of (what ``SAVE`` keeps)."""
        where = {id(parent): i for i, parent in enumerate(self.parents)}
        self.parts = [
            (name, where[id(_parent(buf))], slice(offset, offset + buf.size))
            for name, buf in self.outputs.items()
            for offset in [(buf.ctypes.data - _parent(buf).ctypes.data) // 8]
        ]
        """Per output: (name, index of its parent, its slice of the parent)."""
        self.saved = [np.empty_like(parent) for parent in self.parents]
        """The parents' values at the previous point, saved at the start of each advance."""
        self.point = 0
        """How many advances the group has started: the buffers hold the outputs of the latest, the
        saved copies those of the one before (``values_at``)."""
        self.nonfinite_point = -1
        """The point at which a ``CHECK`` found a NaN or Inf (-1: none)."""
        self.entry = run_program.compile(_PROGRAM_TYPES)
        """``run_program``'s machine code for the group's argument types (no type dispatch per call)."""
        self.t, self.h = 0.0, 0.0
        """The step of the current advance, for the ``STEP`` instructions."""
        self.stop: StopSimulation | None = None
        """A member's request to end the run (``failed``), for the master at the end of the step."""
        self.bound_changes = {name: -1 for name in self.members}
        """Per member: its block's ``parameter_changes`` when it was last bound."""

    def bind(self) -> None:
        """Make every member's context for its block's current state (after initialize, set_state)."""
        for name, member in self.members.items():
            self._bind(name, member)

    def _bind(self, name: str, member: Any) -> None:
        self.table[self.index[name]] = member.bind(self.input_buffers[name])
        self.bound_changes[name] = self.blocks[name].parameter_changes

    def bind_changed(self) -> None:
        """Bind again the members whose contexts hold parameters that their blocks' ``set_parameter``
        has changed since (between two runs: a parameter event); a block that has no compiled member
        for its new parameters (e.g. guidance on another kind of path) is an error naming it."""
        for name, member in self.members.items():
            block = self.blocks[name]
            if not member.holds_parameters or block.parameter_changes == self.bound_changes[name]:
                continue
            if block.native_member() is None:
                raise SimulationError(
                    f"block '{name}': its parameters changed during the run to values it has no compiled "
                    "member for, and it cannot leave the compiled group now; run with compiled_group=False",
                    block=name,
                )
            self._bind(name, member)

    def program(self, steps: list[str] | None, calls: list[str]) -> np.ndarray:
        """The instructions: with ``steps`` (the start of an advance), the saving of the last point's
        outputs and the ``STEP`` of those members; then the ``OUTPUTS`` of the members ``calls``,
        then the ``CHECK`` of their outputs (each stretch of memory once)."""
        rows = []
        if steps is not None:
            rows += [(SAVE, p.ctypes.data, p.size, s.ctypes.data) for p, s in zip(self.parents, self.saved)]
            rows += [(STEP, self.index[name], 0, 0) for name in steps]
        rows += [(OUTPUTS, self.index[name], 0, 0) for name in calls]
        spans = sorted(
            (b.ctypes.data, b.ctypes.data + 8 * b.size) for n in calls for b in self.members[n].outputs.values()
        )
        merged: list[list[int]] = []
        for start, end in spans:
            if merged and start <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], end)
            else:
                merged.append([start, end])
        rows += [(CHECK, start, (end - start) // 8, 0) for start, end in merged]
        return np.array(rows, np.int64).reshape(-1, 4)

    def member_program(self, name: str) -> np.ndarray:
        """The instructions of member ``name`` alone: its step (if it has state), then its outputs
        (``benchmarks/bench_system.py`` times each member so)."""
        i = self.index[name]
        rows = [(STEP, i, 0, 0)] if has_state(self.blocks[name]) else []
        return np.array([*rows, (OUTPUTS, i, 0, 0)], np.int64)

    def run(self, program: np.ndarray, t_out: float, k_out: int, starts_point: bool) -> None:
        """Run ``program`` at the output time ``t_out`` of point ``k_out``."""
        if starts_point:
            self.point += 1
        row = self.entry(program, self.table, self.periods, self.t, self.h, t_out, self.status)
        if row >= 0:
            self.failed(program, row, t_out, k_out)

    def failed(self, program: np.ndarray, row: int, t_out: float, k_out: int) -> None:
        """What the instruction ``row`` of ``program`` that failed at point ``k_out`` means: a NaN or
        Inf noted for the master's check; a stop request of the member (its ``failure`` hook) kept in
        ``stop`` and the rest of the program run, as the master steps every block before it stops;
        or the member's error raised as the block's (``block_failure``, as on the Python path), else
        its status as ``GroupFailure``."""
        while row >= 0:
            instruction = program[row]
            op = int(instruction[0])
            if op == CHECK:
                self.nonfinite_point = k_out  # named by the master's check after the advance
                return
            name = list(self.members)[int(instruction[1])]
            call, t = ("do_step", self.t) if op == STEP else ("compute_outputs", t_out)
            cause = self.members[name].failure(call, int(self.status[0]))
            if cause is None:
                break
            if not isinstance(cause, StopSimulation):
                raise block_failure(cause, name, call, t) from cause
            cause.block = name if cause.block is None else f"{name}.{cause.block}"
            cause.time = t + (self.periods[int(instruction[1])] or self.h) if cause.time is None else cause.time
            self.stop = self.stop or cause
            program = program[row + 1 :]
            row = self.entry(program, self.table, self.periods, self.t, self.h, t_out, self.status)
        if row < 0:
            return
        raise GroupFailure(
            f"block '{name}' failed in {call} at t = {t:.12g} s: "
            f"its compiled call returned status {int(self.status[0])}",
            block=name,
            time=t,
        )

    def values_at(self, k: int) -> dict[str, np.ndarray]:
        """Fresh copies of the members' outputs after ``k`` advances (``point``): the buffers' (k the
        latest) or the saved ones (the one before, while the next advance runs)."""
        if k == self.point:
            parents = [parent.copy() for parent in self.parents]
        elif k == self.point - 1:
            parents = [saved.copy() for saved in self.saved]
        else:
            raise SimulationError(f"the compiled group holds advances {self.point - 1} and {self.point}, not {k}")
        return {name: parents[i][part] for name, i, part in self.parts}


def _parent(array: np.ndarray) -> np.ndarray:
    """The array that owns ``array``'s memory (itself when it owns it)."""
    while isinstance(array.base, np.ndarray):
        array = array.base
    return array


def _parent_buffers(buffers: list[np.ndarray]) -> list[np.ndarray]:
    parents: dict[int, np.ndarray] = {}
    for buf in buffers:
        parent = _parent(buf)
        if not (parent.dtype == np.float64 and parent.flags.c_contiguous and parent.ndim == 1):
            raise SimulationError("a native member's output buffers must be views of 1-D float64 C arrays")
        parents.setdefault(id(parent), parent)
    return list(parents.values())
