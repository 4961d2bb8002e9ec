"""The schedule: which calls are due at communication point k, and the calls themselves.

A block with ``period = m * step`` is sampled every m steps (``steps_per_sample``); a ``DueTable``
answers "which of these entries are due at k". ``OutputCall`` is one compiled output evaluation of
a block (call ``compute_outputs``, route each output to the inputs it feeds and to the latest
values); ``LoopCall`` iterates the output calls of an algebraic loop to its solution (``cosim.master.loops``). In which
order these run per step, and when blocks are stepped, is the algorithm's job
(``cosim.master.algorithms``).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from cosim.core.block import Block, Port
from cosim.core.clock import whole_steps
from cosim.core.diagram import Diagram
from cosim.errors import CosimError, DiagramError, SimulationError, one_line
from cosim.master.loops import LoopSolver, SingularLoopError, newton


def steps_per_sample(diagram: Diagram, step: float | None) -> dict[str, int]:
    """Block name -> number of master steps per sample (1 for unsampled blocks); one
    ``DiagramError`` lists every period that is not a whole multiple of ``step``."""
    result, problems = {}, []
    for name, block in diagram.blocks.items():
        if block.period is None:
            result[name] = 1
        elif step is None:
            problems.append(
                f"block '{name}' has period {block.period!r} s, which needs a step: give the subsystem a step"
            )
        else:
            try:
                result[name] = whole_steps(block.period, step, f"block '{name}' period")
            except CosimError as exc:
                problems.append(str(exc))
    if problems:
        raise DiagramError(diagram.name, problems)
    return result


MAX_CACHED_PHASES = 4096
"""Phases a ``DueTable`` keeps: adaptive steps (k counts ticks) visit a new phase at nearly every step."""


class DueTable:
    """The entries due at communication point k: those whose steps per sample divide k. The lists
    are cached per k modulo the least common multiple of the steps per sample (the pattern of due
    entries repeats with that period). With ``combine``, ``due(k)`` is ``combine(the list)``,
    made once per phase (e.g. a check compiled for exactly the entries due)."""

    def __init__(self, entries: list[tuple[Any, int]], combine: Callable[[list], Any] | None = None):
        self.entries = entries
        """``(entry, steps per sample)`` pairs, in the order the entries run."""
        self._combine = combine
        self._pattern_period = math.lcm(*(m for _, m in entries)) if entries else 1
        self._due_by_phase: dict[int, Any] = {}
        if self._pattern_period == 1:  # everything is due at every k: skip the lookup
            everything = self._due_at(0)
            self.due = lambda k: everything

    def _due_at(self, k: int) -> Any:
        due = [e for e, m in self.entries if k % m == 0]
        return due if self._combine is None else self._combine(due)

    def due(self, k: int) -> Any:
        phase = k % self._pattern_period
        entries = self._due_by_phase.get(phase)
        if entries is None:
            entries = self._due_at(k)
            if len(self._due_by_phase) < MAX_CACHED_PHASES:
                self._due_by_phase[phase] = entries
        return entries


def block_failure(exc: Exception, block: str, call: str, t: float) -> SimulationError:
    """The error to raise when ``call`` of ``block`` raised ``exc`` at ``t``; an error from inside a
    subsystem gets the subsystem's name in front of the inner block's."""
    if isinstance(exc, SimulationError):
        inner = f"{block}.{exc.block}" if exc.block else block
        return SimulationError(f"in block '{block}': {exc}", block=inner, port=exc.port, time=exc.time)
    return SimulationError(
        f"block '{block}' failed in {call} at t = {t:.12g} s: {type(exc).__name__}: "
        f"{one_line(exc)}",  # one line, however long the block's message
        block=block,
        time=t,
    )


def check_outputs(block: Block, out: Any, t: float) -> None:
    """Raise ``SimulationError`` unless ``out`` holds every declared output as an array of its size and type."""
    if not isinstance(out, dict):
        raise SimulationError(
            f"block '{block.name}': compute_outputs must return a dict, got {type(out).__name__}",
            block=block.name,
            time=t,
        )
    for port in block.output_ports.values():
        value = out.get(port.name)
        if value is None:
            raise SimulationError(
                f"block '{block.name}' returned no output '{port.name}' at t = {t:.12g} s",
                block=block.name,
                port=port.name,
                time=t,
            )
        if not isinstance(value, np.ndarray) or value.dtype != port.dtype or value.shape != (port.size,):
            got = (
                f"{value.dtype} array of shape {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
            )
            raise SimulationError(
                f"block '{block.name}' output '{port.name}' must be a {np.dtype(port.dtype)} array "
                f"of shape ({port.size},), got {got}",
                block=block.name,
                port=port.name,
                time=t,
            )


def conversion(source: Port, destination: Port) -> type | None:
    """The dtype a connection from ``source`` into ``destination`` converts to (None: no conversion)."""
    return None if source.type == destination.type else destination.dtype


def route_elements(element_routes: list, out: dict) -> None:
    """``target[key][j] = out[port][i]`` for each ``(port, i, target, key, j)``, into a new array
    each time (inputs are never changed in place: blocks may keep them)."""
    for port, i, target, key, j in element_routes:
        value = target[key].copy()
        value[slice(None) if j is None else j] = out[port][0 if i is None else i]  # whole ports here have size 1
        target[key] = value


def plain_router(routes: list[tuple[str, dict, str]]) -> Callable[[dict], None]:
    """``route(out)``: ``target[key] = out[port]`` for every ``(port, target, key)`` of ``routes``, as
    straight-line code made once, one chained assignment per port (``t0['x'] = t1['x'] = out['x']``).
    A loop over the routes costs about half as much again per route, and this runs for every output
    of every block at every step (the path-following plant has 17 routes)."""
    namespace: dict[str, Any] = {}
    by_port: dict[str, list[str]] = {}
    for i, (port, target, key) in enumerate(routes):
        namespace[f"target{i}"] = target
        by_port.setdefault(port, []).append(f"target{i}[{key!r}]")
    body = [f"    {' = '.join(targets)} = out[{port!r}]" for port, targets in by_port.items()] or ["    pass"]
    exec("def route(out):\n" + "\n".join(body), namespace)  # names and keys are repr()'d literals
    return namespace["route"]


class OutputCall:
    """One compiled output evaluation (a ``cosim.core.graph.Evaluation``): call the block, route the
    outputs it takes to their inputs and to the latest values. ``targets_by_output`` pairs each
    output with its targets ``(dict, key, dtype)``; dtype is None where the value passes as it is,
    else the type an implicit conversion makes of it (``route_plain`` and ``converting_routes``
    split the two, the second mostly empty)."""

    __slots__ = (
        "block",
        "compute",
        "inputs",
        "targets_by_output",
        "route_plain",
        "converting_routes",
        "element_routes",
        "buffer_routes",
        "signal_names",
        "unchecked",
    )

    def __init__(self, block: Block, outputs: tuple[str, ...], inputs: dict, targets: dict, element_routes: list):
        self.block = block
        self.compute = block.compute_outputs
        self.inputs = inputs
        self.targets_by_output = [(port, targets[port]) for port in outputs]
        plain_routes = [
            (port, target, key)
            for port, port_targets in self.targets_by_output
            for target, key, dtype in port_targets
            if dtype is None
        ]
        self.route_plain = plain_router(plain_routes)
        """Routes the outputs that pass as they are (``plain_router``)."""
        self.converting_routes = [
            (port, target, key, dtype)
            for port, port_targets in self.targets_by_output
            for target, key, dtype in port_targets
            if dtype is not None
        ]
        self.element_routes = element_routes
        """Element connections ``(port, i, target, key, j)`` (see ``route_elements``)."""
        self.buffer_routes: list[tuple[str, np.ndarray]] = []
        """``(port, buffer)``: the output copied into the input buffer of a compiled group's member
        (``cosim.master.compiled_group``) as well."""
        self.signal_names = [f"{block.name}.{port}" for port in outputs]
        self.unchecked = True
        """True until the first result was checked against the declared ports."""

    def _call(self, t: float) -> dict:
        try:
            out = self.compute(t, self.inputs)
        except Exception as exc:
            raise block_failure(exc, self.block.name, "compute_outputs", t) from exc
        if self.unchecked:
            check_outputs(self.block, out, t)
            self.unchecked = False
        return out

    def run(self, t: float, k: int) -> None:
        try:  # _call inlined: this runs at every communication point of every block
            out = self.compute(t, self.inputs)
        except Exception as exc:
            raise block_failure(exc, self.block.name, "compute_outputs", t) from exc
        if self.unchecked:
            check_outputs(self.block, out, t)
            self.unchecked = False
        self.route_plain(out)
        for port, target, key, dtype in self.converting_routes:
            target[key] = out[port].astype(dtype)
        if self.element_routes:
            route_elements(self.element_routes, out)
        for port, buffer in self.buffer_routes:
            buffer[:] = out[port]

    def route(self, out: dict) -> None:
        """Route ``out`` (every output of this call) to the inputs it feeds and the latest values."""
        self.route_plain(out)
        for port, target, key, dtype in self.converting_routes:
            target[key] = out[port].astype(dtype)
        if self.element_routes:
            route_elements(self.element_routes, out)
        for port, buffer in self.buffer_routes:
            buffer[:] = out[port]

    def run_relaxed(self, t: float, values: dict, solver: LoopSolver) -> None:
        """Like ``run``, with each output relaxed against its previous value (loop iterations)."""
        out = self._call(t)
        relaxed = {}
        for (port, targets), name in zip(self.targets_by_output, self.signal_names):
            y = relaxed[port] = solver.relax(values[name], out[port])
            for target, key, dtype in targets:
                target[key] = y if dtype is None else y.astype(dtype)
        if self.element_routes:
            route_elements(self.element_routes, out)
        for port, buffer in self.buffer_routes:
            buffer[:] = relaxed[port]


class LoopCall:
    """One compiled algebraic loop (a ``cosim.core.graph.Loop``): the due output calls of its blocks,
    iterated to the loop's solution by the ``LoopSolver``'s method."""

    __slots__ = ("members", "cycle", "solver", "values")

    def __init__(self, members: list[tuple[OutputCall, int]], cycle: tuple[str, ...], solver: LoopSolver, values: dict):
        self.members = members
        """``(output call, steps per sample)`` of every block in the loop."""
        self.cycle, self.solver, self.values = cycle, solver, values

    def run(self, t: float, k: int) -> None:
        due = [call for call, m in self.members if k % m == 0]
        names = [n for call in due for n in call.signal_names]
        if self.solver.method == "newton":
            try:
                if self._newton(t, k, due):
                    return
            except SingularLoopError as exc:
                raise SimulationError(f"algebraic loop {self._path()} at t = {t:.12g} s: {exc}", time=t) from None
            raise self._not_converged(t, "")
        values, solver = self.values, self.solver
        changes = []
        for _ in range(solver.max_iter):
            old = [values[n] for n in names]
            for call in due:
                call.run_relaxed(t, values, solver)
            if all(solver.converged(y, values[n]) for y, n in zip(old, names)):
                return
            changes.append(max(float(np.max(np.abs(values[n] - y))) for y, n in zip(old, names)))
        diverged = len(changes) > 1 and not changes[-1] < changes[0]
        raise self._not_converged(
            t,
            f"; the fixed-point iteration diverges (its change grew from {changes[0]:.3g} to {changes[-1]:.3g}: "
            "a loop gain of magnitude 1 or more), LoopSolver(method='newton') solves such loops"
            if diverged
            else "",
        )

    def _path(self) -> str:
        return " -> ".join(self.cycle + self.cycle[:1])

    def _not_converged(self, t: float, why: str) -> SimulationError:
        return SimulationError(
            f"algebraic loop {self._path()} did not converge "
            f"in {self.solver.max_iter} iterations at t = {t:.12g} s (tol = {self.solver.tol:g}){why}",
            time=t,
        )

    def _newton(self, t: float, k: int, due: list[OutputCall]) -> bool:
        """Newton over the real outputs of the due calls (``cosim.master.loops.newton``)."""
        values = self.values
        real = [
            (call, port, name)
            for call in due
            for (port, _), name in zip(call.targets_by_output, call.signal_names)
            if values[name].dtype == np.float64
        ]
        bounds = np.cumsum([0, *(values[name].size for _, _, name in real)])

        def current() -> np.ndarray:
            return np.concatenate([values[name] for _, _, name in real]) if real else np.zeros(0)

        def sweep(y: np.ndarray) -> np.ndarray:
            given: dict[OutputCall, dict] = {}
            for (call, port, _), low, high in zip(real, bounds[:-1], bounds[1:]):
                given.setdefault(call, {})[port] = y[low:high].copy()
            for call, out in given.items():
                call.route({**{p: values[n] for (p, _), n in zip(call.targets_by_output, call.signal_names)}, **out})
            for call in due:
                call.run(t, k)
            return current()

        return newton(self.solver, sweep, current())
