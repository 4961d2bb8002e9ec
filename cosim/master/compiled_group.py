"""The compiled fast path: blocks with native members stepped by one compiled call per communication point.

Blocks that offer a ``cosim.core.native.NativeMember`` (machine code for their step and outputs,
called by address) form the run's *group*, sampled blocks included. The members read each other's
outputs from the producers' own output buffers (no copies, no dicts) and are stepped, evaluated and
checked for NaN and Inf by one compiled call that walks a small table of instructions
(``cosim.master.group_call``). Between two group calls of a point run the output calls of the other
blocks that are due (the schedule, ``FastPath``, orders the due calls so that members come as early
as their inputs allow: on the path-following system every point is one call).

Where the group meets Python:

* an output of another block that feeds a member is also copied into the member's input buffer
  (``OutputCall.buffer_routes``);
* a block outside the group that reads a member's output gets a fresh copy of it just before its
  own call (``refresh``), so it may keep its inputs as it may today;
* ``Master.values`` holds the members' outputs only after ``publish`` (recording points, checkpoints,
  failures, the end of ``Simulation.run``; in a compiled run loop, ``cosim.master.compiled_run``, the
  recording points that end its stretches); ``point_values`` is the values at the last completed
  point, held without copying each output.

When it applies (``fast_path``): ``Simulation`` with method "jacobi" (the default), no input
extrapolation, no ``iterate``, not "adaptive"; a member is a block whose ``native_member()`` gives
one, evaluated once per point where it is due (not in an algebraic loop), whose ports are real and
whose connections carry whole ports without conversion (``eligible``). Everything else takes the
Python path as before, bit for bit the same: a member does the arithmetic of its block's Python
calls (tests/test_master_compiled_group.py checks both paths against each other).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Iterable

import numpy as np

from cosim.core.block import Block, has_state
from cosim.core.diagram import split_element
from cosim.core.native import offers_native_member
from cosim.master.group_call import CompiledGroup
from cosim.master.schedule import DueTable, conversion


def eligible(block: Block, evaluations: int, connections: Iterable[tuple]) -> bool:
    """Whether ``block`` may join the group: evaluated once per point where it is due
    (``evaluations``), real ports only, offering a native member; ``connections`` are its
    connections (source, element, ..., destination element, conversion) in or out."""
    if evaluations != 1 or not offers_native_member(block):
        return False
    ports = [*block.input_ports.values(), *block.output_ports.values()]
    if any(p.type != "real" for p in ports):
        return False
    return all(i is None and j is None and dtype is None for _, i, _, _, j, dtype in connections)


class Segment:
    """One compiled call of the group in a point's schedule (the interface of an output call)."""

    __slots__ = ("group", "program", "starts_point")

    def __init__(self, group: CompiledGroup, program: np.ndarray, starts_point: bool):
        self.group, self.program, self.starts_point = group, program, starts_point

    def run(self, t: float, k: int) -> None:
        group = self.group  # CompiledGroup.run inlined: this runs at every point
        if self.starts_point:
            group.point += 1
        row = group.entry(self.program, group.table, group.periods, group.t, group.h, t, group.status)
        if row >= 0:
            group.failed(self.program, row, t, k)


class Refreshed:
    """An output call of a block outside the group whose inputs from members are copied fresh first."""

    __slots__ = ("call", "refresh")

    def __init__(self, call: Any, refresh):
        self.call, self.refresh = call, refresh

    def run(self, t: float, k: int) -> None:
        self.refresh()
        self.call.run(t, k)


class RefreshedStep:
    """``do_step`` of a block outside the group that reads members' outputs: its inputs copied fresh
    first (``name`` for the master's messages, as a block's)."""

    def __init__(self, block: Block, refresh):
        self.name, self._do_step, self._refresh = block.name, block.do_step, refresh

    def do_step(self, t: float, h: float, u: dict) -> None:
        self._refresh()
        self._do_step(t, h, u)


def refresher(reads: list[tuple[dict, str, np.ndarray]]):
    """``refresh()``: ``inputs[key] = buffer.copy()`` for every ``(inputs, key, buffer)`` of ``reads``."""

    def refresh() -> None:
        for inputs, key, buffer in reads:
            inputs[key] = buffer.copy()

    return refresh


def call_blocks(call: Any) -> list[str]:
    """The blocks an output call (or a loop of them) evaluates."""
    members = getattr(call, "members", None)
    return [c.block.name for c, _ in members] if members is not None else [call.block.name]


def call_makes(call: Any) -> set[str]:
    """The outputs "block.port" that ``call`` (or a loop of calls) computes: a block evaluated in
    two calls (a false loop through it) makes some of its outputs in each."""
    members = getattr(call, "members", None)
    calls = [c for c, _ in members] if members is not None else [call]
    return {f"{c.block.name}.{port}" for c in calls for port, _ in c.targets_by_output}


def call_reads(call: Any) -> set[str]:
    """The inputs "block.port" the outputs of ``call`` depend on directly."""
    members = getattr(call, "members", None)
    calls = [c for c, _ in members] if members is not None else [call]
    return {
        f"{c.block.name}.{dep}"
        for c in calls
        for port, _ in c.targets_by_output
        for dep in c.block.direct_dependencies(port)
    }


class FastPath:
    """A Jacobi master's group and the schedule around it (module docstring); None from ``fast_path``
    when no block joins."""

    def __init__(self, group: CompiledGroup, master: Any, sources: Mapping[str, str]):
        self.group, self.master = group, master
        self.sources = sources
        """Every connected input "block.port" -> its source output "block.port" (whole ports)."""
        members = set(group.members)
        self.reads: dict[str, list] = {}
        """Block outside the group -> its (inputs, key, member output buffer) to refresh."""
        for destination, source in sorted(sources.items()):
            block, port = destination.split(".", 1)
            if source in group.outputs and block not in members:
                self.reads.setdefault(block, []).append((master.inputs[block], port, group.outputs[source]))
        self.refreshers = {block: refresher(reads) for block, reads in self.reads.items()}
        self.fed = [
            (master.inputs[destination.split(".", 1)[0]], destination.split(".", 1)[1], source)
            for destination, source in sorted(sources.items())
            if source in group.outputs
        ]
        """(inputs, port, member output) of every input a member's output feeds (``publish``)."""
        self.steps_per_sample = {name: master.steps_per_sample[name] for name in group.members}
        self.pattern = math.lcm(*(m for _, m in master.output_calls), *self.steps_per_sample.values())
        """The schedule repeats with this many points (every rate divides it)."""
        self._by_phase: dict[int, tuple[list, list]] = {}
        self.checks_outside = any(
            port.type == "real" and name not in members
            for name, block in master.diagram.blocks.items()
            for port in block.output_ports.values()
        )
        """Whether any real output is checked outside the group (by the master's ``FiniteCheck``)."""

    def advance(self, k: int, t: float, t_next: float, h: float, k_next: int | None = None) -> None:
        """``Jacobi.advance`` with the group: the blocks outside it that are due step, then the
        point's calls run, the first of them stepping the members that are due."""
        if k_next is None:
            k_next = k + 1
        master = self.master
        self.group.t, self.group.h = t, h
        if master.steps_due.entries:
            master.run_sampled_steps(master.steps_due.due(k), t, h)
        for call in self.due(k_next)[0]:
            call.run(t_next, k_next)
        self._end_advance()

    def finish_failed(self, row: int, k: int, t: float, t_next: float, h: float) -> None:
        """The rest of the advance from point ``k`` (time ``t``, by ``h`` [s]) whose program failed
        at ``row`` in a compiled run of points (``cosim.master.compiled_run``): what its ``Segment``
        and ``advance`` do after such a failure."""
        group = self.group
        group.point += 1
        group.t, group.h = t, h
        (segment,) = self.due(k + 1)[0]
        group.failed(segment.program, row, t_next, k + 1)
        self._end_advance()

    def _end_advance(self) -> None:
        """A stop request of a member (an FMU's, kept as a block's) or of a block: raised now."""
        master = self.master
        if self.group.stop is not None:
            master.stop, self.group.stop = master.stop or self.group.stop, None
        if master.stop is not None:
            master.raise_stop()

    def all_finite(self, k: int | None) -> bool:
        """``Master.all_finite``: the group's ``CHECK`` of point k and the master's check of the
        other outputs; every output (published) when ``k`` is None."""
        master = self.master
        if k is None:
            master.publish()
            finite = all(np.isfinite(master.values[name]).all() for name in self.group.outputs)
            return finite and master.finite_check_due.due(0)()
        return self.group.nonfinite_point != k and (not self.checks_outside or master.finite_check_due.due(k)())

    def due(self, k: int) -> tuple[list, list]:
        """The calls at point k: (those of the advance to k, stepping the members due at k - 1; those
        of an evaluation at k), made once per phase of the pattern."""
        phase = k % self.pattern
        calls = self._by_phase.get(phase)
        if calls is None:
            due = [call for call, m in self.master.output_calls if k % m == 0]
            order = self._order(due)
            stepping = [
                name
                for name, m in self.steps_per_sample.items()
                if (k - 1) % m == 0 and has_state(self.group.blocks[name])
            ]
            calls = self._by_phase[phase] = (self._calls(order, stepping), self._calls(order, None))
        return calls

    def steps_outside(self) -> DueTable:
        """The Jacobi master's ``(do_step, inputs, period)`` of the blocks with state outside the group."""
        master = self.master
        return DueTable(
            [
                (self.with_fresh_inputs(n, master.step_call(n)), master.steps_per_sample[n])
                for n in master.stepped_blocks
                if n not in self.group.members
            ]
        )

    def with_fresh_inputs(self, name: str, step: tuple) -> tuple:
        """A ``(do_step, inputs, period)`` of a block outside the group, refreshing its inputs first
        when it reads a member's output that none of its own outputs depends on (those its output
        calls depend on were refreshed just before them, after the member's call, at its sampling
        point), or when it has no outputs."""
        block = self.master.diagram.blocks[name]
        if name not in self.refreshers:
            return step
        used = {dep for port in block.output_ports for dep in block.direct_dependencies(port)}
        if block.output_ports and all(port in used for _, port, _ in self.reads[name]):
            return step
        return (RefreshedStep(block, self.refreshers[name]).do_step, *step[1:])

    def _order(self, due: list) -> list:
        """``due`` in an order its dependencies allow, members as early as they can (results do not
        depend on it: each call gets the same inputs in any order the dependencies allow)."""
        members = set(self.group.members)
        needs = [{self.sources[r] for r in call_reads(call) if r in self.sources} for call in due]
        makes = [call_makes(call) for call in due]
        evaluates = [set(call_blocks(call)) for call in due]
        before = [  # the calls whose outputs call i needs, and the earlier evaluations of its blocks
            {j for j in range(len(due)) if j != i and (makes[j] & needs[i] or (j < i and evaluates[j] & evaluates[i]))}
            for i in range(len(due))
        ]
        done: list[int] = []
        while len(done) < len(due):
            ready = [i for i in range(len(due)) if i not in done and before[i] <= set(done)]
            in_group = [i for i in ready if set(call_blocks(due[i])) <= members]
            done.append((in_group or ready)[0])
        return [due[i] for i in done]

    def _calls(self, order: list, stepping: list[str] | None) -> list:
        """The order as runnable calls: runs of members merged into one ``Segment``, the others with
        their inputs refreshed. With ``stepping`` (an advance) the first call is a ``Segment`` that
        saves the last point and steps those members, before any call can write their inputs."""
        group, members = self.group, set(self.group.members)
        calls: list = []
        run: list[str] = []
        steps = stepping

        def close() -> None:
            nonlocal steps
            if run or steps is not None:
                calls.append(Segment(group, group.program(steps, list(run)), steps is not None))
            steps = None
            run.clear()

        for call in order:
            blocks = call_blocks(call)
            if set(blocks) <= members:
                run.extend(blocks)
                continue
            close()
            refreshes = [self.refreshers[b] for b in dict.fromkeys(blocks) if b in self.refreshers]
            calls.append(Refreshed(call, _chained(refreshes)) if refreshes else call)
        close()
        return calls

    def bind(self) -> None:
        """After the blocks' ``initialize`` or ``set_state``: the members' contexts made again."""
        self.group.bind()

    def reload(self) -> None:
        """After a restore: the members' states bound, their outputs and inputs from ``values`` and
        the master's inputs."""
        self.group.bind()
        for name, buffer in self.group.outputs.items():
            buffer[:] = self.master.values[name]
        for name, buffers in self.group.input_buffers.items():
            for port, buffer in buffers.items():
                if f"{name}.{port}" not in self.sources or self.sources[f"{name}.{port}"] not in self.group.outputs:
                    buffer[:] = self.master.inputs[name][port]

    def publish(self) -> None:
        """The members' outputs, fresh copies, into ``values`` and every input they feed."""
        fresh = self.group.values_at(self.group.point)
        self.master.values.update(fresh)
        for inputs, port, source in self.fed:
            inputs[port] = fresh[source]

    def publisher(self, names: Iterable[str]):
        """``publish()`` of the members' outputs among ``names`` only, into ``values`` (a recording
        point needs no more): each parent they lie in copied once, then sliced."""
        group = self.group
        parts = [(name, i, part) for name, i, part in group.parts if name in set(names)]
        parents = sorted({i for _, i, _ in parts})
        values = self.master.values

        parts = [(name, parents.index(i), part) for name, i, part in parts]
        sources = [group.parents[i] for i in parents]

        def publish() -> None:
            copies = [parent.copy() for parent in sources]
            for name, i, part in parts:
                values[name] = copies[i][part]

        return publish if parts else (lambda: None)

    def point_values(self) -> "PointValues":
        """The values at the current point, the members' read only if asked (``PointValues``)."""
        return PointValues(self.master.values.copy(), self.group, self.group.point)


class PointValues(Mapping):
    """The outputs at a point: those of the blocks outside the group as they were, the members'
    from the group's buffers (or their saved copies, while the next advance runs) when read;
    ``k`` counts the group's advances (``CompiledGroup.point``), not the points of a run, so that a
    restored checkpoint needs no renumbering."""

    def __init__(self, values: dict, group: CompiledGroup, k: int):
        self._values, self._group, self._k = values, group, k
        self._members: dict | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._group.outputs:
            if self._members is None:
                self._members = self._group.values_at(self._k)
            return self._members[name]
        return self._values[name]

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


def _chained(refreshes: list):
    if len(refreshes) == 1:
        return refreshes[0]
    return lambda: [refresh() for refresh in refreshes]


def fast_path(master: Any) -> FastPath | None:
    """The group of ``master``'s blocks that may join it (``eligible``) with its schedule, or None
    when none does; routes the outputs of the other blocks into the members' input buffers."""
    diagram = master.diagram
    evaluations: dict[str, int] = {}
    for call, _ in master.output_calls:
        looped = getattr(call, "members", None) is not None
        for name in call_blocks(call):
            evaluations[name] = evaluations.get(name, 0) + (2 if looped else 1)  # a loop's blocks stay out
    touching: dict[str, list] = {name: [] for name in diagram.blocks}
    sources: dict[str, str] = {}
    for src, dst in diagram.connections:
        (source, i), (destination, j) = split_element(src), split_element(dst)
        dtype = conversion(master.ports[source], diagram.port(destination, "input"))
        row = (source, i, None, None, j, dtype)
        touching[source.split(".", 1)[0]].append(row)
        touching[destination.split(".", 1)[0]].append(row)
        if i is None and j is None:
            sources[destination] = source
    members = {}
    for name, block in diagram.blocks.items():
        if eligible(block, evaluations.get(name, 0), touching[name]):
            member = block.native_member()
            if member is not None:
                members[name] = member
    if not members:
        return None
    outputs = {f"{name}.{port}": buf for name, m in members.items() for port, buf in m.outputs.items()}
    input_buffers = {
        name: {
            port: outputs.get(sources.get(f"{name}.{port}"))
            if sources.get(f"{name}.{port}") in outputs
            else np.array(master.inputs[name][port], dtype=np.float64)
            for port in diagram.blocks[name].input_ports
        }
        for name in members
    }
    order = sorted(members, key=lambda n: master.first_call_of.get(n, len(master.output_calls)))
    group = CompiledGroup(diagram.blocks, {n: members[n] for n in order}, input_buffers)
    for call, _ in master.output_calls:
        for c in [c for c, _ in call.members] if getattr(call, "members", None) is not None else [call]:
            for port, _ in c.targets_by_output:
                source = f"{c.block.name}.{port}"
                c.buffer_routes.extend(
                    (port, input_buffers[d.split(".", 1)[0]][d.split(".", 1)[1]])
                    for d, s in sorted(sources.items())
                    if s == source and d.split(".", 1)[0] in members and source not in outputs
                )
    return FastPath(group, master, sources)
