"""The master: steps a diagram from communication point to communication point.

Communication points are ``t_k = t0 + k * step`` (k an integer; times are never accumulated). A
block with ``period = m * step`` is sampled: it computes its outputs and is stepped only at the k
that are multiples of m, and its outputs are held in between. Every other block (``period=None``) is
handled at every communication point.

What each block sees
--------------------
*Outputs.* At every t_k the master computes the outputs of the due blocks in the order fixed by the
port graph (``cosim.graph``): ``compute_outputs(t_k, u)`` always gets ``u = u(t_k)``, the outputs of
its sources at t_k (for a sampled source, its held sample). Direct feedthrough is resolved by the
order; a block whose outputs become computable at different points (a stateful output feeding back
into its own feedthrough path) is evaluated more than once, each call taking only the outputs it
can. An algebraic loop is solved by ``cosim.loops.LoopSolver`` when one is given, else it is an
error naming its ports.

*Steps*, from t_k to t_{k+1}; the inputs are held constant over the step (zero-order hold):

* ``method="jacobi"``: every block is stepped with ``do_step(t_k, step, u(t_k))``, the inputs of the
  output phase at t_k. The blocks are independent of each other within a step.
* ``method="gauss-seidel"``: the blocks are stepped one after another in the evaluation order; right
  after a block is stepped its outputs at t_{k+1} are computed and passed on. A block therefore sees,
  from sources earlier in the order, their outputs at t_{k+1}, and from the others, their outputs
  at t_k. Evaluating in that order also yields every output at t_{k+1}, so no second pass is needed.
* Sampled blocks, in both methods, are stepped first with ``do_step(t_k, period, u(t_k))``: they see
  the inputs at their sampling time.
* Blocks without outputs are stepped last (with the newest inputs, in Gauss-Seidel).

Stateless blocks (those that do not override ``Block.do_step``) are not stepped at all.

Order
-----
Because inputs are held over each step, the master is **first order**: for a closed loop through
continuous blocks, the error over a fixed horizon falls as O(step) for both methods, whatever the
integrator inside the blocks (``tests/test_master.py`` measures an error ratio of 2.0 per halving of
the step). The block integrators (e.g. rk4) only decide the error of the open-loop step.

Determinism
-----------
The order depends only on block and port names, never on insertion or connection order; the same
diagram and inputs give the same bits. A NaN or Inf in any output stops the run with
``SimulationError`` naming the block and port that produced it (the first non-finite output in
evaluation order, not a consumer downstream) and the time; ``error.result`` holds everything
recorded until the last completed communication point, which is appended when it is off the
recording grid (as is an end time off the grid). ``Simulation.request_stop()`` (e.g. from a signal
handler) ends a run at the next communication point.
"""

from __future__ import annotations

import fnmatch
import math
from typing import Any, Callable, Iterable, Mapping

import networkx as nx
import numpy as np

from cosim.block import Block, Port, Signals, check_name, snapshot
from cosim.clock import whole_steps
from cosim.diagram import Diagram, split_element
from cosim.errors import CosimError, DiagramError, SimulationError, StopSimulation, cut, one_line
from cosim.graph import Evaluation, Loop, evaluation_order, port_graph
from cosim.loops import LoopSolver
from cosim.result import Recorder, Result

METHODS = ("jacobi", "gauss-seidel")


def _failure(exc: Exception, block: str, call: str, t: float) -> SimulationError:
    """The error to raise when ``call`` of ``block`` raised ``exc`` at ``t``; an error from inside a
    subsystem gets the subsystem's name in front of the inner block's."""
    if isinstance(exc, SimulationError):
        inner = f"{block}.{exc.block}" if exc.block else block
        return SimulationError(f"in block '{block}': {exc}", block=inner, port=exc.port, time=exc.time)
    return SimulationError(f"block '{block}' failed in {call} at t = {t:.12g} s: {type(exc).__name__}: "
                           f"{one_line(exc)}",  # one line, however long the block's message
                           block=block, time=t)


def _check_outputs(block: Block, out: Any, t: float) -> None:
    """Raise ``SimulationError`` unless ``out`` holds every declared output as an array of its size and type."""
    if not isinstance(out, dict):
        raise SimulationError(f"block '{block.name}': compute_outputs must return a dict, got "
                              f"{type(out).__name__}", block=block.name, time=t)
    for port in block.output_ports.values():
        value = out.get(port.name)
        if value is None:
            raise SimulationError(f"block '{block.name}' returned no output '{port.name}' at t = {t:.12g} s",
                                  block=block.name, port=port.name, time=t)
        if not isinstance(value, np.ndarray) or value.dtype != port.dtype or value.shape != (port.size,):
            got = (f"{value.dtype} array of shape {value.shape}" if isinstance(value, np.ndarray)
                   else type(value).__name__)
            raise SimulationError(f"block '{block.name}' output '{port.name}' must be a {np.dtype(port.dtype)} array "
                                  f"of shape ({port.size},), got {got}", block=block.name, port=port.name, time=t)


class _Evaluation:
    """One compiled ``Evaluation``: call the block, route the outputs it takes to their inputs and
    to ``values`` (signal name -> latest array). ``fanout`` maps each output to its targets
    ``(dict, key, dtype)``; dtype is None where the value passes as it is, else the type an implicit
    conversion makes of it (``routes`` and ``conversions`` split the two, the second mostly empty)."""

    __slots__ = ("block", "compute", "inputs", "fanout", "routes", "conversions", "elements", "names", "unchecked")

    def __init__(self, block: Block, outputs: tuple[str, ...], inputs: dict, fanout: dict, elements: list):
        self.block = block
        self.compute = block.compute_outputs
        self.inputs = inputs
        self.fanout = [(port, fanout[port]) for port in outputs]
        self.routes = [(port, target, key) for port, targets in self.fanout for target, key, dtype in targets
                       if dtype is None]
        self.conversions = [(port, target, key, dtype) for port, targets in self.fanout
                            for target, key, dtype in targets if dtype is not None]
        self.elements = elements
        """Element connections ``(port, i, target, key, j)``: ``target[key][j] = out[port][i]``, into
        a new array each time (inputs are never changed in place: blocks may keep them)."""
        self.names = [f"{block.name}.{port}" for port in outputs]
        self.unchecked = True

    def _call(self, t: float) -> dict:
        try:
            out = self.compute(t, self.inputs)
        except Exception as exc:
            raise _failure(exc, self.block.name, "compute_outputs", t) from exc
        if self.unchecked:
            _check_outputs(self.block, out, t)
            self.unchecked = False
        return out

    def run(self, t: float, k: int) -> None:
        try:  # _call inlined: this runs at every communication point of every block
            out = self.compute(t, self.inputs)
        except Exception as exc:
            raise _failure(exc, self.block.name, "compute_outputs", t) from exc
        if self.unchecked:
            _check_outputs(self.block, out, t)
            self.unchecked = False
        for port, target, key in self.routes:
            target[key] = out[port]
        for port, target, key, dtype in self.conversions:
            target[key] = out[port].astype(dtype)
        if self.elements:
            _route_elements(self.elements, out)

    def run_relaxed(self, t: float, values: dict, solver: LoopSolver) -> None:
        """Like ``run``, with each output relaxed against its previous value (loop iterations)."""
        out = self._call(t)
        for (port, targets), name in zip(self.fanout, self.names):
            y = solver.relax(values[name], out[port])
            for target, key, dtype in targets:
                target[key] = y if dtype is None else y.astype(dtype)
        if self.elements:
            _route_elements(self.elements, out)


class _Loop:
    """One compiled ``Loop``: fixed-point iteration over the due evaluations of its blocks."""

    __slots__ = ("members", "cycle", "solver", "values")

    def __init__(self, members: list[tuple[_Evaluation, int]], cycle: tuple[str, ...],
                 solver: LoopSolver, values: dict):
        self.members, self.cycle, self.solver, self.values = members, cycle, solver, values

    def run(self, t: float, k: int) -> None:
        due = [e for e, m in self.members if k % m == 0]
        names = [n for e in due for n in e.names]
        values, solver = self.values, self.solver
        for _ in range(solver.max_iter):
            old = [values[n] for n in names]
            for evaluation in due:
                evaluation.run_relaxed(t, values, solver)
            if all(solver.converged(y, values[n]) for y, n in zip(old, names)):
                return
        raise SimulationError(f"algebraic loop {' -> '.join(self.cycle + self.cycle[:1])} did not converge "
                              f"in {solver.max_iter} iterations at t = {t:.12g} s (tol = {solver.tol:g})", time=t)


class _RateTable:
    """The entries due at macro step k (those whose modulus divides k), cached per k modulo the
    least common multiple of the moduli (the pattern of due entries repeats with that period)."""

    def __init__(self, entries: list[tuple[Any, int]]):
        self._entries = entries
        self._period = math.lcm(*(m for _, m in entries)) if entries else 1
        self._cache: dict[int, list] = {}
        if self._period == 1:  # everything is due at every k: skip the lookup
            everything = [e for e, _ in entries]
            self.due = lambda k: everything

    def due(self, k: int) -> list:
        phase = k % self._period
        entries = self._cache.get(phase)
        if entries is None:
            entries = self._cache[phase] = [e for e, m in self._entries if k % m == 0]
        return entries


def _route_elements(elements: list, out: dict) -> None:
    for port, i, target, key, j in elements:
        value = target[key].copy()
        value[slice(None) if j is None else j] = out[port][0 if i is None else i]  # whole ports here have size 1
        target[key] = value


def _route(src: str, dst: str, inputs: dict, ports: dict, diagram: Diagram) -> tuple:
    """One connection compiled (see ``Master._connections``)."""
    source, i = split_element(src)
    destination, j = split_element(dst)
    block, port = destination.split(".", 1)
    return (source, i, inputs[block], port, j, _conversion(ports[source], diagram.port(destination, "input")))


def _conversion(source: Port, destination: Port) -> type | None:
    """The dtype a connection from ``source`` into ``destination`` converts to (None: no conversion)."""
    return None if source.type == destination.type else destination.dtype


def _is_stateful(block: Block) -> bool:
    return type(block).do_step is not Block.do_step


class Master:
    """A validated diagram compiled for stepping: evaluation schedule, routing and stepping lists.

    ``values`` maps every output "block.port" to its latest array. The caller owns the time grid:
    ``evaluate(k, t_k)`` computes the outputs due at k, ``advance(k, t_k, t_k+1, h)`` steps from k to
    k + 1 and computes the outputs at k + 1. ``step=None`` (allowed only without sampled blocks)
    leaves the step size to each ``advance``.
    """

    def __init__(self, diagram: Diagram, step: float | None, method: str = "jacobi",
                 loop_solver: LoopSolver | None = None, exposed_inputs: Iterable[str] = ()):
        if method not in METHODS:
            raise CosimError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if loop_solver is not None and not isinstance(loop_solver, LoopSolver):
            raise CosimError(f"loop_solver must be a cosim.LoopSolver or None, got {type(loop_solver).__name__}")
        diagram.validate(exposed_inputs)
        self.diagram, self.method = diagram, method
        self.stop: StopSimulation | None = None
        """A block's request to end the run, raised again at the end of the step that made it."""
        self.moduli = self._moduli(diagram, step)
        self.graph = port_graph(diagram)
        order = evaluation_order(self.graph, diagram.name, allow_loops=loop_solver is not None)
        blocks = diagram.blocks
        self.inputs = {name: {p.name: (np.zeros(p.size, p.dtype) if p.default is None else p.default.copy())
                              for p in b.input_ports.values()} for name, b in blocks.items()}
        self.ports = {f"{name}.{p.name}": p for name, b in blocks.items() for p in b.output_ports.values()}
        """Every output, "block.port" -> its ``Port``."""
        self.sizes = {name: port.size for name, port in self.ports.items()}
        self.values = {name: np.zeros(port.size, port.dtype) for name, port in sorted(self.ports.items())}
        self._connections = [_route(src, dst, self.inputs, self.ports, diagram) for src, dst in sorted(diagram.connections)]
        """Per connection: (source "block.port", source element or None, the inputs dict, input
        name, destination element or None, dtype of a conversion or None)."""
        self._compile_items(order, loop_solver)
        self._compile_steps()

    def _compile_items(self, order: list[Evaluation | Loop], loop_solver: LoopSolver | None) -> None:
        """The evaluations with their routing: each output goes to ``values`` and to every input it feeds."""
        blocks = self.diagram.blocks
        fanout = {name: {port: [(self.values, f"{name}.{port}", None)] for port in b.output_ports}
                  for name, b in blocks.items()}
        element_fanout: dict[str, list] = {name: [] for name in blocks}
        for src, i, target, key, j, dtype in self._connections:
            block, port = src.split(".", 1)
            if i is None and j is None:
                fanout[block][port].append((target, key, dtype))
            else:
                element_fanout[block].append((port, i, target, key, j))

        def compiled(ev: Evaluation) -> _Evaluation:
            elements = [e for e in element_fanout[ev.block] if e[0] in ev.outputs]
            return _Evaluation(blocks[ev.block], ev.outputs, self.inputs[ev.block], fanout[ev.block], elements)

        self._item_list: list[tuple[_Evaluation | _Loop, int]] = []
        self._first_item: dict[str, int] = {}  # block -> index of the first item that evaluates it
        for item in order:
            members = item.evaluations if isinstance(item, Loop) else (item,)
            for ev in members:
                self._first_item.setdefault(ev.block, len(self._item_list))
            if isinstance(item, Loop):
                loop = _Loop([(compiled(ev), self.moduli[ev.block]) for ev in members], item.cycle,
                             loop_solver, self.values)
                self._item_list.append((loop, 1))
            else:
                self._item_list.append((compiled(item), self.moduli[item.block]))
        self._items = _RateTable(self._item_list)
        self._fresh = _RateTable([(f"{name}.{port.name}", self.moduli[name])
                                  for name, block in sorted(blocks.items()) for port in block.output_ports.values()
                                  if port.type == "real"])
        self._fresh_always = self._fresh.due(0) if all(m == 1 for m in self.moduli.values()) else None
        """The real outputs, when all are computed at every point (no sampled block)."""

    def _compile_steps(self) -> None:
        """Who is stepped when: all stateful blocks (Jacobi), or sampled ones first, continuous ones
        just before their first evaluation and those without outputs last (Gauss-Seidel)."""
        blocks, first_item, items = self.diagram.blocks, self._first_item, self._item_list
        stepping = sorted((n for n, b in blocks.items() if _is_stateful(b)),
                          key=lambda n: (first_item.get(n, len(items)), n))
        self._steps = _RateTable([((blocks[n].do_step, self.inputs[n], blocks[n].period), self.moduli[n])
                                  for n in stepping])
        self._sampled = _RateTable([((blocks[n].do_step, self.inputs[n], blocks[n].period), self.moduli[n])
                                    for n in stepping if blocks[n].period is not None])
        continuous = [n for n in stepping if blocks[n].period is None]
        steps_before: list[list] = [[] for _ in items]
        for n in continuous:
            if n in first_item:
                steps_before[first_item[n]].append((blocks[n].do_step, self.inputs[n]))
        self._sweep = _RateTable([((tuple(before), item), m) for before, (item, m) in zip(steps_before, items)])
        self._tail = [(blocks[n].do_step, self.inputs[n]) for n in continuous if n not in first_item]
        every_step = self.method == "jacobi" and all(m == 1 for m in self.moduli.values())
        self._every_step = (self._steps.due(0), self._items.due(0)) if every_step else None
        """Jacobi without sampled blocks (the common case): the fixed lists of what runs at each step."""

    @staticmethod
    def _moduli(diagram: Diagram, step: float | None) -> dict[str, int]:
        """Block name -> number of steps per sample (1 for unsampled blocks)."""
        moduli, problems = {}, []
        for name, block in diagram.blocks.items():
            if block.period is None:
                moduli[name] = 1
            elif step is None:
                problems.append(f"block '{name}' has period {block.period!r} s, which needs a step: "
                                "give the subsystem a step")
            else:
                try:
                    moduli[name] = whole_steps(block.period, step, f"block '{name}' period")
                except CosimError as exc:
                    problems.append(str(exc))
        if problems:
            raise DiagramError(diagram.name, problems)
        return moduli

    def initialize(self, t0: float) -> None:
        """Initialise every block at ``t0`` [s] and compute (and check) all outputs at t0."""
        for name, block in self.diagram.blocks.items():
            try:
                block.initialize(t0)
            except Exception as exc:
                raise _failure(exc, name, "initialize", t0) from exc
        self.evaluate(0, t0)

    def evaluate(self, k: int, t: float) -> None:
        """Compute the outputs due at communication point ``k`` (time ``t`` [s])."""
        for item in self._items.due(k):
            item.run(t, k)

    def advance(self, k: int, t: float, t_next: float, h: float) -> None:
        """Step every block from ``t`` (point k) to ``t_next`` (point k + 1), ``h`` [s] apart, and
        compute the outputs at ``t_next`` (see the module docstring for what each block sees).

        A block that raises ``StopSimulation`` ends the run after this step: every other block is
        still stepped and the outputs at ``t_next`` computed, then the request is raised again."""
        if self._every_step is not None:
            steps, items = self._every_step
            for do_step, inputs, _ in steps:
                try:  # _step inlined: this runs at every step of every block
                    do_step(t, h, inputs)
                except Exception as exc:
                    self._step_failed(exc, do_step, t, h)
            k_next = k + 1
            for item in items:
                item.run(t_next, k_next)
        elif self.method == "jacobi":
            self._run_steps(self._steps.due(k), t, h)
            k_next = k + 1
            for item in self._items.due(k_next):
                item.run(t_next, k_next)
        else:
            self._run_steps(self._sampled.due(k), t, h)
            for steps, item in self._sweep.due(k + 1):
                for do_step, inputs in steps:
                    self._step(do_step, t, h, inputs)
                item.run(t_next, k + 1)
            for do_step, inputs in self._tail:
                self._step(do_step, t, h, inputs)
        if self.stop is not None:
            stop, self.stop = self.stop, None
            raise stop

    def _run_steps(self, steps: list, t: float, h: float) -> None:
        for do_step, inputs, period in steps:
            try:  # _step inlined: this runs at every step of every block
                do_step(t, period or h, inputs)
            except Exception as exc:
                self._step_failed(exc, do_step, t, period or h)

    def _step(self, do_step, t: float, h: float, inputs: dict) -> None:
        try:
            do_step(t, h, inputs)
        except Exception as exc:
            self._step_failed(exc, do_step, t, h)

    def _step_failed(self, exc: Exception, do_step, t: float, h: float) -> None:
        """Keep a ``StopSimulation`` for the end of the step; raise any other failure as a
        ``SimulationError`` naming the block."""
        name = do_step.__self__.name
        if not isinstance(exc, StopSimulation):
            raise _failure(exc, name, "do_step", t) from exc
        exc.block = name if exc.block is None else f"{name}.{exc.block}"  # inside a subsystem
        exc.time = t + h if exc.time is None else exc.time
        self.stop = self.stop or exc

    def all_finite(self, k: int | None = None) -> bool:
        """True when no real output computed at communication point ``k`` holds a NaN or Inf (held
        outputs were checked when they were computed); every real output when ``k`` is None. One
        check over the outputs side by side: the dot product of a vector with itself is finite
        unless an element is NaN or Inf (or so large that its square overflows, when the exact
        check decides); a lone scalar is checked as a float."""
        values = self.values
        names = self._fresh_always if self._fresh_always is not None else self._fresh.due(k or 0)
        if not names:
            return True
        if len(names) == 1:
            v = values[names[0]]
            if v.size == 1:
                return math.isfinite(v[0])
        else:
            v = np.concatenate([values[n] for n in names])
        return math.isfinite(np.dot(v, v)) or bool(np.isfinite(v).all())

    def first_nonfinite(self) -> str | None:
        """The output that made a NaN or Inf, or None when all are finite: the first non-finite
        one in evaluation order, whose direct-feedthrough inputs come from outputs evaluated before
        it (finite), so the block that produced the value is named, not one that consumed it."""
        order: list[str] = []
        for item, _ in self._item_list:
            for evaluation in ([e for e, _ in item.members] if isinstance(item, _Loop) else [item]):
                order.extend(evaluation.names)
        return next((n for n in dict.fromkeys(order + sorted(self.values))
                     if not np.isfinite(self.values[n]).all()), None)

    def terminate(self) -> None:
        for block in self.diagram.blocks.values():
            block.terminate()

    def get_state(self) -> dict[str, Any]:
        """The states of all blocks and the latest outputs (the inputs follow from them)."""
        return snapshot({"blocks": {n: b.get_state() for n, b in self.diagram.blocks.items()},
                         "outputs": self.values})

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a snapshot of ``get_state``; routes the restored outputs to their inputs."""
        state = snapshot(state)
        if set(state["blocks"]) != set(self.diagram.blocks) or set(state["outputs"]) != set(self.sizes):
            raise SimulationError(f"state does not fit diagram '{self.diagram.name}': blocks "
                                  f"{sorted(state['blocks'])} against {sorted(self.diagram.blocks)}, outputs "
                                  f"{sorted(set(state['outputs']) ^ set(self.sizes))} in only one of them")
        for name, block in self.diagram.blocks.items():
            block.set_state(state["blocks"][name])
        self.values.update((n, np.asarray(v, dtype=self.ports[n].dtype)) for n, v in state["outputs"].items())
        for src, i, target, key, j, dtype in self._connections:
            if i is None and j is None:
                target[key] = self.values[src] if dtype is None else self.values[src].astype(dtype)
            else:
                _route_elements([(src, i, target, key, j)], self.values)


class Simulation:
    """Simulate ``diagram`` with the master step ``step`` [s] from ``t0`` [s].

    ``method`` is "jacobi" or "gauss-seidel" (see the module docstring). ``record`` is None (every
    output) or a list of "block.port" names or glob patterns ("plant.*"); ``record_interval`` [s],
    a whole multiple of ``step``, thins the recording (default: every step). ``loop_solver`` (a
    ``LoopSolver``) enables solving algebraic loops.

    The constructor initialises every block at t0 and computes and records the outputs at t0;
    ``run(t_end)`` advances to ``t_end`` and may be called again to continue. The blocks are the
    diagram's own objects: two simulations of one diagram object share (and clobber) their states,
    so build a fresh diagram for each.
    """

    def __init__(self, diagram: Diagram, step: float, *, method: str = "jacobi", t0: float = 0.0,
                 record: Iterable[str] | None = None, record_interval: float | None = None,
                 loop_solver: LoopSolver | None = None):
        self.step, self.t0 = self._seconds("step", step), self._seconds("t0", t0)
        if not self.step > 0:
            raise CosimError(f"step must be a positive number of seconds, got {step!r}")
        self.master = Master(diagram, self.step, method, loop_solver)
        self.diagram = diagram
        self.recorded = self._select(record)
        self.record_every = 1 if record_interval is None else whole_steps(record_interval, self.step,
                                                                          "record_interval")
        if self.record_every < 1:
            raise CosimError(f"record_interval must be at least one step, got {record_interval!r}")
        self.recorder = Recorder({name: self.master.sizes[name] for name in self.recorded},
                                 dtypes={name: self.master.ports[name].dtype for name in self.recorded})
        self.k = 0
        self.stopped: dict[str, Any] | None = None
        """Who ended the run early (``StopSimulation``): block, time [s], reason; None while it runs."""
        self._stop_requested = False
        self._last: tuple[int, dict] | None = None  # (k, outputs) of the last point reached off the recording grid
        self.meta = {"diagram": diagram.name, "step": self.step, "t0": self.t0, "method": method}
        try:
            self.master.initialize(self.t0)
            self._check_finite(self.t0)
        except SimulationError as exc:
            exc.result = self.result()
            raise
        self.recorder.record(self.t0, self.master.values)

    @staticmethod
    def _seconds(what: str, value: Any) -> float:
        try:
            seconds = float(value)
        except (TypeError, ValueError):
            seconds = np.nan
        if not np.isfinite(seconds):
            raise CosimError(f"{what} must be a finite number of seconds, got {value!r}")
        return seconds

    def _select(self, record: Iterable[str] | None) -> list[str]:
        names = sorted(self.master.sizes)
        if record is None:
            return names
        if isinstance(record, str):
            record = [record]
        patterns = list(record)
        unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(n, p) for n in names)]
        if unmatched:
            raise DiagramError(self.diagram.name, [f"record pattern '{p}' matches no output" for p in unmatched])
        return [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]

    @property
    def t(self) -> float:
        """The current communication point [s]."""
        return self.t0 + self.k * self.step

    def _check_finite(self, t: float, k: int | None = None) -> None:
        if not self.master.all_finite(k):
            bad = self.master.first_nonfinite()
            block, port = bad.split(".", 1)
            reached = [n for n, v in self.master.values.items() if n != bad and not np.isfinite(v).all()]
            downstream = f"; also non-finite: {cut(', '.join(reached), 160)}" if reached else ""
            raise SimulationError(f"output {bad} is not finite ({cut(self.master.values[bad], 80)}) at t = {t:.12g} s "
                                  f"(block '{block}', port '{port}' produced it{downstream})",
                                  block=block, port=port, time=t)

    def run(self, t_end: float, progress: Callable[[float, float], None] | None = None) -> Result:
        """Advance to ``t_end`` [s] (a communication point); returns everything recorded since t0.

        ``progress(t, t_end)`` is called about every 0.1 % of the run. On failure the
        ``SimulationError`` carries the partial result in ``error.result``, up to the last
        communication point completed. After ``request_stop()`` the run returns at the next
        communication point (``self.t`` tells which).
        """
        k_end = whole_steps(t_end - self.t0, self.step, f"t_end - t0 (t_end = {t_end!r} s)")
        if k_end < self.k:
            raise SimulationError(f"t_end = {t_end!r} s is before the current time {self.t:.12g} s")
        master, recorder, values = self.master, self.recorder, self.master.values
        advance, all_finite, record = master.advance, master.all_finite, recorder.record
        t0, step, every = self.t0, self.step, self.record_every
        k_start = self.k
        report_every = max(1, (k_end - k_start) // 1000)
        if self.stopped is not None:
            return self.result()
        if self.k % every:
            self._last = (self.k, values.copy())
        try:
            for k in range(self.k, k_end):
                if self._stop_requested:
                    self._stop_requested = False
                    break
                k_next = k + 1
                t_next = t0 + k_next * step
                try:
                    advance(k, t0 + k * step, t_next, step)
                except StopSimulation as stop:
                    self._stop(stop, t_next)
                    break
                if not all_finite(k_next):
                    self._check_finite(t_next, k_next)
                self.k = k_next
                if k_next % every == 0:
                    record(t_next, values)
                else:  # the arrays, not copies: the master replaces them, never writes into them
                    self._last = (k_next, values.copy())
                if progress is not None and ((k_next - k_start) % report_every == 0 or k_next == k_end):
                    progress(t_next, t_end)
        except SimulationError as exc:
            exc.result = self.result()
            raise
        return self.result()

    def _stop(self, stop: StopSimulation, t_next: float) -> None:
        """End the run at ``t_next`` as a block asked: the outputs there are recorded (also off the
        recording grid) and later ``run`` calls return the same result."""
        self._check_finite(t_next)
        self.k += 1
        self.recorder.record(t_next, self.master.values)
        self._last = None
        self.stopped = {"block": stop.block, "time": stop.time, "reason": stop.reason}
        self.meta["stopped"] = self.stopped

    def request_stop(self) -> None:
        """Make the running (or next) ``run`` return at its next communication point; safe to call
        from a signal handler."""
        self._stop_requested = True

    def result(self) -> Result:
        """Everything recorded so far, ending at the current communication point: a point off the
        recording grid (an end time or a failure between two recording points) is appended."""
        result = self.recorder.result(meta=self.meta)
        last = self._last
        if last is None or last[0] != self.k or not self.k % self.record_every:
            return result
        return Result(np.append(result.t, self.t),
                      {n: np.vstack([result[n], last[1][n][None, :]]) for n in result.signals}, result.meta)

    def terminate(self) -> None:
        """End the run: let every block release its resources."""
        self.master.terminate()

    # ----- checkpoints -------------------------------------------------------------------
    def save_checkpoint(self) -> dict[str, Any]:
        """A plain, deep-copied snapshot of the whole simulation at the current communication point."""
        return snapshot({"diagram": self.diagram.name, "step": self.step, "t0": self.t0,
                         "method": self.master.method, "record": self.recorded,
                         "record_every": self.record_every, "k": self.k,
                         "master": self.master.get_state(), "recorder": self.recorder.get_state()})

    def restore_checkpoint(self, checkpoint: Mapping[str, Any]) -> None:
        """Continue from ``checkpoint`` (of a simulation of the same diagram and settings)."""
        mine = {"diagram": self.diagram.name, "step": self.step, "t0": self.t0,
                "method": self.master.method, "record": self.recorded, "record_every": self.record_every}
        wrong = [f"{key}: {checkpoint.get(key)!r} against {value!r}" for key, value in mine.items()
                 if checkpoint.get(key) != value]
        if wrong:
            raise SimulationError("checkpoint is of another simulation (" + "; ".join(wrong) + ")")
        self.master.set_state(checkpoint["master"])
        self.recorder.set_state(snapshot(checkpoint["recorder"]))
        self.k = int(checkpoint["k"])
        self._last = None


class Subsystem(Block):
    """A diagram wrapped as one block, as an FMU would wrap it.

    ``inputs`` maps each exposed input name to the inner input(s) it feeds ("block.port" or a list
    of them, all of one size); ``outputs`` maps each exposed output name to an inner output. An
    exposed output depends directly on the exposed inputs that reach it through inner feedthrough,
    so the enclosing diagram sees no false loops.

    Each ``do_step(t, h)`` runs the inner diagram with its own master (``method``, ``loop_solver``)
    in steps of ``step`` [s] (``None``: one inner step of h; a step is needed when inner blocks are
    sampled), with the exposed inputs held. With the Jacobi method inside and outside and the same
    step, a subsystem gives the bits of its flattened diagram.
    """

    def __init__(self, name: str, diagram: Diagram, *, inputs: Mapping[str, str | list[str]] | None = None,
                 outputs: Mapping[str, str] | None = None, step: float | None = None, method: str = "jacobi",
                 loop_solver: LoopSolver | None = None, period: float | None = None):
        super().__init__(name, period=period)
        self.step = step
        feeds = {exposed: [targets] if isinstance(targets, str) else list(targets)
                 for exposed, targets in (inputs or {}).items()}
        outputs = dict(outputs or {})
        problems = self._port_problems(diagram, feeds, outputs)
        if problems:
            raise DiagramError(diagram.name, problems)
        self.master = Master(diagram, step, method, loop_solver,
                             exposed_inputs=[t for targets in feeds.values() for t in targets])
        self.t0 = 0.0
        for exposed, targets in feeds.items():
            ports = [diagram.port(t, "input") for t in targets]
            defaults = [p.default for p in ports]
            same = all(d is not None and np.array_equal(d, defaults[0]) for d in defaults)
            self.add_input(exposed, ports[0].shape, type=ports[0].type, unit=ports[0].unit,
                           description=ports[0].description, default=defaults[0] if same else None)
        for exposed, inner in outputs.items():
            port = diagram.port(inner, "output")
            upstream = nx.ancestors(self.master.graph, inner)
            self.add_output(exposed, port.shape, type=port.type, unit=port.unit, description=port.description,
                            depends_on=[u for u, targets in feeds.items() if upstream.intersection(targets)])
        self._feeds = [(exposed, [(self.master.inputs[t.split(".", 1)[0]], t.split(".", 1)[1]) for t in targets])
                       for exposed, targets in feeds.items()]
        self._outputs = list(outputs.items())

    def _port_problems(self, diagram: Diagram, feeds: dict[str, list[str]], outputs: dict[str, str]) -> list[str]:
        problems = []
        for kind, exposed in (("input", feeds), ("output", outputs)):
            for name in exposed:
                try:
                    check_name(f"exposed {kind} of subsystem '{self.name}'", name)
                except CosimError as exc:
                    problems.append(str(exc))
        for exposed, targets in feeds.items():
            sizes, types = set(), set()
            for target in targets:
                try:
                    port = diagram.port(target, "input")
                except ValueError as exc:
                    problems.append(f"subsystem '{self.name}' input '{exposed}': {exc}")
                    continue
                sizes.add(port.size)
                types.add(port.type)
            if len(sizes) > 1:
                problems.append(f"subsystem '{self.name}' input '{exposed}' feeds inputs of different sizes {sorted(sizes)}")
            if len(types) > 1:
                problems.append(f"subsystem '{self.name}' input '{exposed}' feeds inputs of different types {sorted(types)}")
            if not targets:
                problems.append(f"subsystem '{self.name}' input '{exposed}' feeds no inner input")
        for exposed, inner in outputs.items():
            try:
                diagram.port(inner, "output")
            except ValueError as exc:
                problems.append(f"subsystem '{self.name}' output '{exposed}': {exc}")
        clash = set(feeds) & set(outputs)
        problems.extend(f"subsystem '{self.name}': '{n}' is both an exposed input and output" for n in sorted(clash))
        return problems

    def _feed(self, u: Signals) -> None:
        for exposed, targets in self._feeds:
            value = u[exposed]
            for target, key in targets:
                target[key] = value

    def _index(self, t: float) -> int:
        return 0 if self.step is None else whole_steps(t - self.t0, self.step, f"subsystem '{self.name}' time")

    def initialize(self, t0: float) -> None:
        self.t0 = float(t0)
        self.master.initialize(self.t0)

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        self._feed(u)
        self.master.evaluate(self._index(t), t)
        values = self.master.values
        return {exposed: values[inner] for exposed, inner in self._outputs}

    def do_step(self, t: float, h: float, u: Signals) -> None:
        self._feed(u)
        k = self._index(t)
        self.master.evaluate(k, t)
        if self.step is None:
            self.master.advance(k, t, t + h, h)
            return
        for i in range(whole_steps(h, self.step, f"subsystem '{self.name}' step size h")):
            self.master.advance(k + i, self.t0 + (k + i) * self.step, self.t0 + (k + i + 1) * self.step, self.step)

    def terminate(self) -> None:
        self.master.terminate()

    def get_state(self) -> dict[str, Any]:
        return {"master": self.master.get_state(), "t0": self.t0}

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.master.set_state(state["master"])
        self.t0 = float(state["t0"])
