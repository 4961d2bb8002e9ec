"""The co-simulation algorithms: Jacobi and Gauss-Seidel, one class each, over one ``Master``.

``Master`` is a validated diagram compiled for stepping (inputs, latest outputs, routing, the output
schedule, state); ``Jacobi`` and ``GaussSeidel`` add how the blocks are stepped from t_k to t_{k+1}.
``create_master`` picks the class for ``method``.

Communication points are ``t_k = t0 + k * step`` (k an integer; times are never accumulated). A
block with ``period = m * step`` is sampled: it computes its outputs and is stepped only at the k
that are multiples of m, and its outputs are held in between. Every other block (``period=None``) is
handled at every communication point.

What each block sees
--------------------
*Outputs.* At every t_k the master computes the outputs of the due blocks in the order fixed by the
port graph (``cosim.core.graph``): ``compute_outputs(t_k, u)`` always gets ``u = u(t_k)``, the outputs of
its sources at t_k (for a sampled source, its held sample). Direct feedthrough is resolved by the
order; a block whose outputs become computable at different points (a stateful output feeding back
into its own feedthrough path) is evaluated more than once, each call taking only the outputs it
can. An algebraic loop is solved by ``cosim.master.loops.LoopSolver`` when one is given, else it is an
error naming its ports.

*Steps*, from t_k to t_{k+1}; the inputs are held constant over the step (zero-order hold), or,
with ``extrapolation`` (see below), follow a polynomial through their last values:

* ``method="jacobi"``: every block is stepped with ``do_step(t_k, step, u(t_k))``, the inputs of the
  output phase at t_k. The blocks are independent of each other within a step.
* ``method="gauss-seidel"``: the blocks are stepped one after another in the evaluation order; right
  after a block is stepped its outputs at t_{k+1} are computed and passed on. A block therefore sees,
  from sources earlier in the order, their outputs at t_{k+1}, and from the others, their outputs
  at t_k. Evaluating in that order also yields every output at t_{k+1}, so no second pass is needed.
* Sampled blocks, in both methods, are stepped first with ``do_step(t_k, period, u(t_k))``: they see
  the inputs at their sampling time.
* Blocks without outputs are stepped last (with the newest inputs, in Gauss-Seidel).

Blocks without state (``Block.has_state`` false, see ``cosim.core.block.has_state``) are not stepped at
all.

Order
-----
When inputs are held over each step, the master is **first order**: for a closed loop through
continuous blocks, the error over a fixed horizon falls as O(step) for both methods, whatever the
integrator inside the blocks (``tests/test_master.py`` measures an error ratio of 2.0 per halving of
the step). The block integrators (e.g. rk4) only decide the error of the open-loop step.

``extrapolation`` p = 1 or 2 (``cosim.master.extrapolation``) raises that to order p + 1: before a
block steps from t_k it gets, per extrapolated input, the derivatives at t_k of the polynomial
through the input's values at t_k, ..., t_{k-p} (``Block.set_input_derivatives``; fewer points at
the start of a run), and integrates with u(t) along it. In Gauss-Seidel an input whose source has
already been stepped to t_{k+1} follows the polynomial through u(t_{k+1}), u(t_k), ...
(interpolation; the block steps from u(t_k)). The first step of a run has only u(t0): with order 2,
its inputs that are not interpolated would be held over it, a local error that alone would keep
the run at order 2; so the first step is taken twice, as a predictor with held inputs, and again
from the saved state (``get_state``/``set_state`` of every block) with the inputs along the line
through u(t0) and the predicted u(t1). p = 0 leaves every step as described above, bit for bit.

Determinism
-----------
The order depends only on block and port names, never on insertion or connection order; the same
diagram and inputs give the same bits. A NaN or Inf in any output stops the run with
``SimulationError`` naming the block and port that produced it (the first non-finite output in
evaluation order, not a consumer downstream) and the time, also when a consumer raised on the
value before the outputs were checked (``Simulation.run`` names the producer, then the consumer's
error); ``error.result`` holds everything
recorded until the last completed communication point, which is appended when it is off the
recording grid (as is an end time off the grid). ``Simulation.request_stop()`` (e.g. from a signal
handler) ends a run at the next communication point.
"""

from __future__ import annotations

import warnings
import weakref
from collections import Counter
from typing import Any, Iterable, Mapping

import numpy as np

from cosim.core.block import has_state, snapshot
from cosim.core.diagram import Diagram, split_element
from cosim.errors import CosimError, SimulationError, StopSimulation, UndeclaredLoopWarning
from cosim.master.compiled_group import fast_path
from cosim.master.extrapolation import InputExtrapolation, extrapolated_inputs, input_sources
from cosim.master.finite import FiniteCheck
from cosim.core.graph import Evaluation, Loop, evaluation_order, port_graph, undeclared_loops
from cosim.master.loops import LoopSolver
from cosim.master.schedule import (
    DueTable,
    LoopCall,
    OutputCall,
    block_failure,
    conversion,
    route_elements,
    steps_per_sample,
)


_live_masters: weakref.WeakKeyDictionary[Diagram, weakref.ref] = weakref.WeakKeyDictionary()
"""Diagram -> (a weak reference to) the one live ``Master`` that steps its blocks."""


def evaluations(call: OutputCall | LoopCall) -> list[OutputCall]:
    """The output calls of ``call``: its members for a loop, else itself."""
    return [c for c, _ in call.members] if isinstance(call, LoopCall) else [call]


class Master:
    """A validated diagram compiled for stepping: inputs, latest outputs, routing, output schedule.

    The blocks are the diagram's own objects and hold their state, so a diagram object has at most
    one live master: compiling a second one raises ``CosimError`` naming the diagram and the
    ``owner`` of the first (e.g. "Simulation", "subsystem 'ctrl'") until ``release()`` (which
    ``Simulation.terminate`` calls) or garbage collection frees it.

    ``values`` maps every output "block.port" to its latest array. The caller owns the time grid:
    ``evaluate(k, t_k)`` computes the outputs due at k, ``advance(k, t_k, t_k+1, h)`` steps from k to
    k + 1 and computes the outputs at k + 1 (``Jacobi`` and ``GaussSeidel`` define it). ``step=None``
    (allowed only without sampled blocks) leaves the step size to each ``advance``. With adaptive
    steps (``cosim.master.adaptive``) ``step`` is the base tick, k counts ticks, and each
    ``advance(k, t_k, t_next, h, k_next)`` goes to the point ``k_next`` (no sample time in between).
    """

    method = ""
    """The name ``create_master`` knows the algorithm by."""

    groups_apply = False
    """Whether the algorithm hands blocks to groups stepped by one compiled call each: the native
    members' compiled group (``cosim.master.compiled_group``) when asked, else runs of FMUs
    (``Block.step_group``)."""

    step_groups: list = []
    """The groups that step runs of blocks in one call each (``Block.step_group``)."""

    def __init__(
        self,
        diagram: Diagram,
        step: float | None,
        loop_solver: LoopSolver | None = None,
        exposed_inputs: Iterable[str] = (),
        owner: str = "Simulation",
        extrapolation: int | Mapping[str, int] = 0,
        compiled_group: bool = False,
    ):
        if loop_solver is not None and not isinstance(loop_solver, LoopSolver):
            raise CosimError(f"loop_solver must be a cosim.LoopSolver or None, got {type(loop_solver).__name__}")
        holder = _live_masters.get(diagram)
        holder = holder() if holder is not None else None
        if holder is not None:
            raise CosimError(
                f"diagram '{diagram.name}' is already in use by a live {holder.owner}, and its blocks "
                f"hold the state: terminate() that one first, or build a fresh diagram for each"
            )
        diagram.validate(exposed_inputs)
        self.diagram, self.owner = diagram, owner
        self.extrapolated = extrapolated_inputs(diagram, extrapolation)
        """Block name -> {input port -> extrapolation order} (empty: every input held)."""
        self.stop: StopSimulation | None = None
        """A block's request to end the run, raised again at the end of the step that made it."""
        self.steps_per_sample = steps_per_sample(diagram, step)
        """Block name -> master steps per sample (1: handled at every communication point)."""
        self.unsampled = all(m == 1 for m in self.steps_per_sample.values())
        self.graph = port_graph(diagram)
        order = evaluation_order(self.graph, diagram.name, allow_loops=loop_solver is not None)
        for cycle, outputs in undeclared_loops(diagram, self.graph):
            warnings.warn(
                UndeclaredLoopWarning(
                    f"diagram '{diagram.name}': the loop {' -> '.join(cycle + cycle[:1])} closes through "
                    f"{', '.join(outputs)}, which declare no dependencies and are taken as no direct "
                    "feedthrough: if they do depend on their inputs, this algebraic loop runs a step late "
                    "(declare the dependencies, or FmuBlock(feedthrough='all') with a loop_solver)"
                ),
                stacklevel=4,  # Master, create_master, Simulation or Subsystem: the caller of those
            )
        blocks = diagram.blocks
        self.inputs = {
            name: {
                p.name: (np.zeros(p.size, p.dtype) if p.default is None else p.default.copy())
                for p in b.input_ports.values()
            }
            for name, b in blocks.items()
        }
        """Block name -> its inputs (port name -> latest array), the dict its calls get."""
        self.ports = {f"{name}.{p.name}": p for name, b in blocks.items() for p in b.output_ports.values()}
        """Every output, "block.port" -> its ``Port``."""
        self.sizes = {name: port.size for name, port in self.ports.items()}
        self.values = {name: np.zeros(port.size, port.dtype) for name, port in sorted(self.ports.items())}
        self.connections = [self._compile_connection(src, dst) for src, dst in sorted(diagram.connections)]
        """Per connection: (source "block.port", source element or None, the inputs dict, input
        name, destination element or None, dtype of a conversion or None)."""
        self._compile_output_calls(order, loop_solver)
        self.fast = fast_path(self) if compiled_group and self.groups_apply and not self.extrapolated else None
        """The compiled group and its schedule (``cosim.master.compiled_group``), or None."""
        self.grouped = self._hand_over_step_groups() if self.groups_apply and self.fast is None else {}
        """Block name -> the step group (``Block.step_group``) that steps and evaluates it: runs of
        FMUs, when no compiled group is built (where one is, the FMUs that offer a native member are
        in it, ``cosim.fmi.native_member``, and the others take the Python path)."""
        self.finite_check_due = self._finite_check_due()
        """The check for NaN and Inf of the real outputs computed at k (the group checks its own)."""
        self.stepped_blocks = sorted(
            (n for n, b in blocks.items() if has_state(b)),
            key=lambda n: (self.first_call_of.get(n, len(self.output_calls)), n),
        )
        """The blocks with state, in the order of their first output call (those without outputs last)."""
        extrapolated = {name: self._extrapolated_ports(name) for name in self.stepped_blocks}
        self.extrapolations = {
            name: InputExtrapolation(blocks[name], self.inputs[name], ports, fresh)
            for name, (ports, fresh) in extrapolated.items()
            if ports
        }
        """Block name -> its ``InputExtrapolation``, for the stepped blocks with extrapolated inputs."""
        if any(
            order == 2 and port not in e.fresh for e in self.extrapolations.values() for port, order in e.orders.items()
        ):
            self.advance = self._advance_with_predicted_start
        self._compile_steps()
        _live_masters[diagram] = weakref.ref(self)

    def release(self) -> None:
        """Free the diagram for another master (a no-op when it is already free or claimed anew)."""
        holder = _live_masters.get(self.diagram)
        if holder is not None and holder() in (self, None):
            del _live_masters[self.diagram]

    def _compile_connection(self, src: str, dst: str) -> tuple:
        source, i = split_element(src)
        destination, j = split_element(dst)
        block, port = destination.split(".", 1)
        return (
            source,
            i,
            self.inputs[block],
            port,
            j,
            conversion(self.ports[source], self.diagram.port(destination, "input")),
        )

    def _compile_output_calls(self, order: list[Evaluation | Loop], loop_solver: LoopSolver | None) -> None:
        """The output calls with their routing: each output goes to ``values`` and to every input it feeds."""
        blocks = self.diagram.blocks
        targets = {
            name: {port: [(self.values, f"{name}.{port}", None)] for port in b.output_ports}
            for name, b in blocks.items()
        }
        element_routes: dict[str, list] = {name: [] for name in blocks}
        for src, i, target, key, j, dtype in self.connections:
            block, port = src.split(".", 1)
            if i is None and j is None:
                targets[block][port].append((target, key, dtype))
            else:
                element_routes[block].append((port, i, target, key, j))

        def compiled(ev: Evaluation) -> OutputCall:
            elements = [e for e in element_routes[ev.block] if e[0] in ev.outputs]
            return OutputCall(blocks[ev.block], ev.outputs, self.inputs[ev.block], targets[ev.block], elements)

        self.output_calls: list[tuple[OutputCall | LoopCall, int]] = []
        """Every output call (or loop of them) in evaluation order, with its steps per sample."""
        self.first_call_of: dict[str, int] = {}
        """Block name -> index in ``output_calls`` of the first call that evaluates it."""
        for item in order:
            members = item.evaluations if isinstance(item, Loop) else (item,)
            for ev in members:
                self.first_call_of.setdefault(ev.block, len(self.output_calls))
            if isinstance(item, Loop):
                loop = LoopCall(
                    [(compiled(ev), self.steps_per_sample[ev.block]) for ev in members],
                    item.cycle,
                    loop_solver,
                    self.values,
                )
                self.output_calls.append((loop, 1))
            else:
                self.output_calls.append((compiled(item), self.steps_per_sample[item.block]))
        self.output_calls_due = DueTable(self.output_calls)

    def _finite_check_due(self) -> DueTable:
        """Per point k, the check for NaN and Inf of the real outputs computed there, but the group's."""
        grouped = set() if self.fast is None else set(self.fast.group.outputs)
        return DueTable(
            [
                (f"{name}.{port.name}", self.steps_per_sample[name])
                for name, block in sorted(self.diagram.blocks.items())
                for port in block.output_ports.values()
                if port.type == "real" and f"{name}.{port.name}" not in grouped
            ],
            combine=lambda names: FiniteCheck(names, self.values),
        )

    def _hand_over_step_groups(self) -> dict[str, Any]:
        """Replace each run of consecutive output calls whose blocks return the same
        ``Block.step_group()`` factory (one call per point, the same period, state, no extrapolated
        input) by the call of the group the factory makes of them; block name -> its group."""
        evaluated = Counter(call.block.name for call, _ in self.output_calls if isinstance(call, OutputCall))

        def factory(call: Any) -> Any:
            if not isinstance(call, OutputCall) or evaluated[call.block.name] != 1:
                return None
            if self.extrapolated.get(call.block.name) or not has_state(call.block):
                return None
            return call.block.step_group()

        calls, run, grouped = [], [], {}

        def hand_over() -> None:
            if run:
                make, m = run[0][2], run[0][1]
                group = make([(c.block, c) for c, _, _ in run], self.connections, self.values, self._step_failed)
                grouped.update((c.block.name, group) for c, _, _ in run)
                calls.append((group, m))
                run.clear()

        for call, m in self.output_calls:
            make = factory(call)
            if run and (make is not run[0][2] or m != run[0][1]):
                hand_over()
            if make is None:
                calls.append((call, m))
            else:
                run.append((call, m, make))
        hand_over()
        if grouped:
            self.output_calls, self.output_calls_due = calls, DueTable(calls)
            self.step_groups = list({id(group): group for group in grouped.values()}.values())
        return grouped

    def _compile_steps(self) -> None:
        """Build the lists of ``do_step`` calls the algorithm's ``advance`` runs."""
        raise NotImplementedError

    def _extrapolated_ports(self, name: str) -> tuple[dict[str, int], set[str]]:
        """Input port -> order of the inputs of block ``name`` that follow a polynomial, and those
        of them that are fresh (at t_{k+1} when it steps; Jacobi: none)."""
        return self.extrapolated.get(name, {}), set()

    def _advance_with_predicted_start(
        self, k: int, t: float, t_next: float, h: float, k_next: int | None = None
    ) -> None:
        """``advance``, the first step taken twice (see the module docstring, Order)."""
        advance = type(self).advance.__get__(self)
        if k:
            return advance(k, t, t_next, h, k_next)
        saved = self.get_state()
        try:
            advance(k, t, t_next, h, k_next)
        except StopSimulation:
            pass  # the corrector steps again and stops again if it must
        predicted = {
            name: {port: np.array(e.inputs[port], dtype=float) for port in e.orders if port not in e.fresh}
            for name, e in self.extrapolations.items()
        }
        self.set_state(saved)
        for name, extrapolation in self.extrapolations.items():
            extrapolation.predicted = predicted[name]
        advance(k, t, t_next, h, k_next)

    def step_call(self, name: str) -> tuple:
        """``(do_step, inputs, period)`` of block ``name``."""
        block = self.diagram.blocks[name]
        return block.do_step, self.inputs[name], block.period

    def initialize(self, t0: float) -> None:
        """Initialise every block at ``t0`` [s] and compute (and check) all outputs at t0."""
        for name, block in self.diagram.blocks.items():
            try:
                block.initialize(t0)
            except Exception as exc:
                raise block_failure(exc, name, "initialize", t0) from exc
        if self.fast is not None:
            self.fast.bind()
        self.evaluate(0, t0)
        for extrapolation in self.extrapolations.values():
            extrapolation.start()

    def evaluate(self, k: int, t: float) -> None:
        """Compute the outputs due at communication point ``k`` (time ``t`` [s])."""
        calls = self.output_calls_due.due(k) if self.fast is None else self.fast.due(k)[1]
        for call in calls:
            call.run(t, k)

    def advance(self, k: int, t: float, t_next: float, h: float, k_next: int | None = None) -> None:
        """Step every block from ``t`` (point k) to ``t_next`` (point ``k_next``, by default k + 1),
        ``h`` [s] apart, and compute the outputs at ``t_next`` (see the module docstring for what
        each block sees).

        A block that raises ``StopSimulation`` ends the run after this step: every other block is
        still stepped and the outputs at ``t_next`` computed, then the request is raised again."""
        raise NotImplementedError

    def raise_stop(self) -> None:
        """Raise the ``StopSimulation`` a block asked for during this step, and forget it."""
        stop, self.stop = self.stop, None
        raise stop

    def run_sampled_steps(self, steps: list, t: float, h: float) -> None:
        """Run ``(do_step, inputs, period)`` calls: a sampled block steps over its period."""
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
        owner = do_step.__self__
        if any(owner is group for group in self.step_groups):
            raise exc  # a step group reports its member's failure through this method itself
        name = owner.name
        if not isinstance(exc, StopSimulation):
            raise block_failure(exc, name, "do_step", t) from exc
        exc.block = name if exc.block is None else f"{name}.{exc.block}"  # inside a subsystem
        exc.time = t + h if exc.time is None else exc.time
        self.stop = self.stop or exc

    def all_finite(self, k: int | None = None) -> bool:
        """True when no real output computed at communication point ``k`` holds a NaN or Inf (held
        outputs were checked when they were computed); every real output when ``k`` is None
        (``cosim.master.finite.FiniteCheck``; the group's outputs checked by the group)."""
        return self.finite_check_due.due(k or 0)() if self.fast is None else self.fast.all_finite(k)

    def bind_changed_members(self) -> None:
        """Before a run continues: the compiled group's members whose blocks' parameters changed
        since the last run bound again (``CompiledGroup.bind_changed``; a no-op without a group)."""
        if self.fast is not None:
            self.fast.group.bind_changed()

    def publish(self) -> None:
        """Bring ``values`` (and the inputs they feed) up to date with the compiled group's outputs,
        which it holds in its own buffers between the points that need them (a no-op without one)."""
        if self.fast is not None:
            self.fast.publish()

    def publisher(self, names: Iterable[str]):
        """``publish`` for the outputs ``names`` only (what a recording point needs), as a function."""
        return (lambda: None) if self.fast is None else self.fast.publisher(names)

    def point_values(self) -> Mapping[str, np.ndarray]:
        """The outputs at the current point, kept through the next ``advance`` (a copy of ``values``;
        with a compiled group, its outputs read from the group when asked)."""
        return self.values.copy() if self.fast is None else self.fast.point_values()

    def first_nonfinite(self) -> str | None:
        """The output that made a NaN or Inf, or None when all are finite: the first non-finite
        one in evaluation order, whose direct-feedthrough inputs come from outputs evaluated before
        it (finite), so the block that produced the value is named, not one that consumed it."""
        self.publish()
        order = [
            signal for call, _ in self.output_calls for member in evaluations(call) for signal in member.signal_names
        ]
        return next(
            (n for n in dict.fromkeys(order + sorted(self.values)) if not np.isfinite(self.values[n]).all()), None
        )

    def terminate(self) -> None:
        for block in self.diagram.blocks.values():
            block.terminate()

    def get_state(self) -> dict[str, Any]:
        """The states of all blocks and the latest outputs (the inputs follow from them); with
        extrapolation also the inputs' histories."""
        self.publish()
        state = {"blocks": {n: b.get_state() for n, b in self.diagram.blocks.items()}, "outputs": self.values}
        if self.extrapolations:
            state["input_history"] = {n: e.get_state() for n, e in self.extrapolations.items()}
        return snapshot(state)

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a snapshot of ``get_state``; routes the restored outputs to their inputs."""
        state = snapshot(state)
        if set(state["blocks"]) != set(self.diagram.blocks) or set(state["outputs"]) != set(self.sizes):
            raise SimulationError(
                f"state does not fit diagram '{self.diagram.name}': blocks "
                f"{sorted(state['blocks'])} against {sorted(self.diagram.blocks)}, outputs "
                f"{sorted(set(state['outputs']) ^ set(self.sizes))} in only one of them"
            )
        if set(state.get("input_history", {})) != set(self.extrapolations):
            raise SimulationError(
                f"state does not fit diagram '{self.diagram.name}': input histories of "
                f"{sorted(state.get('input_history', {}))} against the extrapolated blocks "
                f"{sorted(self.extrapolations)}"
            )
        self._restore(state)

    def save_point(self) -> dict[str, Any]:
        """A point to roll back to (``restore_point``): the states of the blocks with state (a
        block's ``get_state`` is a copy by contract, so nothing is copied twice) and the outputs."""
        blocks = self.diagram.blocks
        self.publish()
        point = {"blocks": {n: blocks[n].get_state() for n in self.stepped_blocks}, "outputs": dict(self.values)}
        if self.extrapolations:
            point["input_history"] = {n: e.get_state() for n, e in self.extrapolations.items()}
        return point

    def restore_point(self, point: Mapping[str, Any]) -> None:
        """Go back to a ``save_point`` (copied first: a point may be restored more than once)."""
        self._restore(snapshot(point))

    def _restore(self, state: Mapping[str, Any]) -> None:
        """Put the blocks of ``state`` back, and its outputs, routed to their inputs."""
        blocks = self.diagram.blocks
        for name, block_state in state["blocks"].items():
            blocks[name].set_state(block_state)
        for name, history in state.get("input_history", {}).items():
            self.extrapolations[name].set_state(history)
        self.values.update((n, np.asarray(v, dtype=self.ports[n].dtype)) for n, v in state["outputs"].items())
        for src, i, target, key, j, dtype in self.connections:
            if i is None and j is None:
                target[key] = self.values[src] if dtype is None else self.values[src].astype(dtype)
            else:
                route_elements([(src, i, target, key, j)], self.values)
        if self.fast is not None:
            self.fast.reload()


class Jacobi(Master):
    """Every block with state steps from t_k with the inputs at t_k; then every output at t_{k+1}
    is computed in evaluation order. Runs of consecutive blocks that step as one group
    (``Block.step_group``, e.g. co-simulation FMUs in compiled code) are handed to their group."""

    method = "jacobi"
    groups_apply = True

    def _compile_steps(self) -> None:
        if self.fast is not None:  # the steps outside the group, and the advance with it
            self.steps_due, self.calls_every_step, self.advance = self.fast.steps_outside(), None, self.fast.advance
            return
        steps, handed = [], set()
        for n in self.stepped_blocks:
            group = self.grouped.get(n)
            if group is None:
                steps.append((self.step_call(n), self.steps_per_sample[n]))
            elif id(group) not in handed:  # the members are consecutive here: stepped in one call
                handed.add(id(group))
                steps.append(((group.do_step, None, self.diagram.blocks[n].period), self.steps_per_sample[n]))
        self.steps_due = DueTable(steps)
        """``(do_step, inputs, period)`` of the blocks to step from point k (runs of FMUs in their
        step group's one call; with a compiled group, ``fast.steps_outside()`` instead)."""
        self.calls_every_step = (self.steps_due.due(0), self.output_calls_due.due(0)) if self.unsampled else None
        """Without sampled blocks (the common case): the fixed lists of step calls and output calls
        that run at every step, so that the hot path makes no rate lookups."""

    def advance(self, k: int, t: float, t_next: float, h: float, k_next: int | None = None) -> None:
        for extrapolation in self.extrapolations.values():  # unsampled blocks only: due at every k
            extrapolation.before_step(t, h)
        if k_next is None:
            k_next = k + 1
        if self.calls_every_step is not None:
            steps, output_calls = self.calls_every_step
            for do_step, inputs, _ in steps:
                try:  # _step inlined: this runs at every step of every block
                    do_step(t, h, inputs)
                except Exception as exc:
                    self._step_failed(exc, do_step, t, h)
            for call in output_calls:
                call.run(t_next, k_next)
        else:
            self.run_sampled_steps(self.steps_due.due(k), t, h)
            for call in self.output_calls_due.due(k_next):
                call.run(t_next, k_next)
        if self.stop is not None:
            self.raise_stop()


class GaussSeidel(Master):
    """Sampled blocks step first (inputs at their sampling time); then, in evaluation order, each
    unsampled block with state steps just before its first output call at t_{k+1}, so it sees
    the outputs at t_{k+1} of the sources evaluated before it; blocks without outputs step last."""

    method = "gauss-seidel"

    def _extrapolated_ports(self, name: str) -> tuple[dict[str, int], set[str]]:
        """The fresh inputs of block ``name`` are those whose sources are computed before its own
        first output call (a block without outputs steps last: all of them)."""
        ports = self.extrapolated.get(name, {})
        first = self.first_call_of.get(name, len(self.output_calls))
        call_of = {
            signal: i
            for i, (call, _) in enumerate(self.output_calls)
            for member in evaluations(call)
            for signal in member.signal_names
        }
        sources = input_sources(self.diagram)
        return ports, {port for port in ports if call_of[sources[f"{name}.{port}"]] < first}

    def _compile_steps(self) -> None:
        blocks = self.diagram.blocks
        self.sampled_steps_due = DueTable(
            [(self.step_call(n), self.steps_per_sample[n]) for n in self.stepped_blocks if blocks[n].period is not None]
        )
        """``(do_step, inputs, period)`` of the sampled blocks due to step from point k."""
        unsampled = [n for n in self.stepped_blocks if blocks[n].period is None]
        steps_before: list[list] = [[] for _ in self.output_calls]
        for n in unsampled:
            if n in self.first_call_of:
                steps_before[self.first_call_of[n]].append(
                    (blocks[n].do_step, self.inputs[n], self.extrapolations.get(n))
                )
        self.sweep_due = DueTable(
            [((tuple(before), call), m) for before, (call, m) in zip(steps_before, self.output_calls)]
        )
        """Per output call due at k + 1: the ``(do_step, inputs, extrapolation or None)`` to run just
        before it, and the call."""
        self.steps_without_outputs = [
            (blocks[n].do_step, self.inputs[n], self.extrapolations.get(n))
            for n in unsampled
            if n not in self.first_call_of
        ]
        """``(do_step, inputs, extrapolation or None)`` of the unsampled blocks no output call
        evaluates: stepped last."""

    def advance(self, k: int, t: float, t_next: float, h: float, k_next: int | None = None) -> None:
        if k_next is None:
            k_next = k + 1
        self.run_sampled_steps(self.sampled_steps_due.due(k), t, h)
        for steps, call in self.sweep_due.due(k_next):
            self._run_steps(steps, t, h)
            call.run(t_next, k_next)
        self._run_steps(self.steps_without_outputs, t, h)
        if self.stop is not None:
            self.raise_stop()

    def _run_steps(self, steps: list, t: float, h: float) -> None:
        """Run ``(do_step, inputs, extrapolation or None)`` calls from ``t`` [s] over ``h`` [s]."""
        for do_step, inputs, extrapolation in steps:
            if extrapolation is None:
                self._step(do_step, t, h, inputs)
            else:
                extrapolation.before_step(t, h)
                self._step(do_step, t, h, inputs)
                extrapolation.after_step()


ALGORITHMS: dict[str, type[Master]] = {"jacobi": Jacobi, "gauss-seidel": GaussSeidel}
"""Method name -> its algorithm."""

METHODS = tuple(ALGORITHMS)


def create_master(
    diagram: Diagram,
    step: float | None,
    method: str = "jacobi",
    loop_solver: LoopSolver | None = None,
    exposed_inputs: Iterable[str] = (),
    owner: str = "Simulation",
    extrapolation: int | Mapping[str, int] = 0,
    compiled_group: bool = False,
) -> Master:
    """``diagram`` compiled for stepping with the algorithm ``method`` ("jacobi" or "gauss-seidel")
    on behalf of ``owner`` (named in the error when the diagram is already in use), its inputs
    extrapolated with ``extrapolation`` (``cosim.master.extrapolation``); ``compiled_group``: the
    blocks that can be stepped by one compiled call per point are, where the algorithm allows it
    (``cosim.master.compiled_group``)."""
    algorithm = ALGORITHMS.get(method) if isinstance(method, str) else None
    if algorithm is None:
        raise CosimError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    return algorithm(diagram, step, loop_solver, exposed_inputs, owner, extrapolation, compiled_group)
