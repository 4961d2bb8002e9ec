"""A diagram wrapped as one block (as an FMU would wrap it), stepped by its own master."""

from __future__ import annotations

from typing import Any, Mapping

import networkx as nx
import numpy as np

from cosim.master.algorithms import create_master
from cosim.core.block import Block, Signals, check_name
from cosim.core.clock import whole_steps
from cosim.core.diagram import Diagram
from cosim.errors import CosimError, DiagramError
from cosim.master.loops import LoopSolver


class Subsystem(Block):
    """A diagram wrapped as one block, as an FMU would wrap it.

    ``inputs`` maps each exposed input name to the inner input(s) it feeds ("block.port" or a list
    of them, all of one size); ``outputs`` maps each exposed output name to an inner output. An
    exposed output depends directly on the exposed inputs that reach it through inner feedthrough,
    so the enclosing diagram sees no false loops.

    Each ``do_step(t, h)`` runs the inner diagram with its own master (``method``, ``loop_solver``)
    in steps of ``step`` [s] (``None``: one inner step of h; a step is needed when inner blocks are
    sampled), with the exposed inputs held. With the Jacobi method inside and outside and the same
    step, a subsystem gives the bits of its flattened diagram. It holds the inner diagram's blocks
    for its lifetime: another Subsystem or a Simulation of the same diagram object is refused.
    """

    has_state = True

    def __init__(
        self,
        name: str,
        diagram: Diagram,
        *,
        inputs: Mapping[str, str | list[str]] | None = None,
        outputs: Mapping[str, str] | None = None,
        step: float | None = None,
        method: str = "jacobi",
        loop_solver: LoopSolver | None = None,
        period: float | None = None,
    ):
        super().__init__(name, period=period)
        self.step = step
        feeds = {
            exposed: [targets] if isinstance(targets, str) else list(targets)
            for exposed, targets in (inputs or {}).items()
        }
        outputs = dict(outputs or {})
        problems = self._port_problems(diagram, feeds, outputs)
        if problems:
            raise DiagramError(diagram.name, problems)
        self.master = create_master(
            diagram,
            step,
            method,
            loop_solver,
            exposed_inputs=[t for targets in feeds.values() for t in targets],
            owner=f"subsystem '{name}'",
        )
        self.t0 = 0.0
        for exposed, targets in feeds.items():
            ports = [diagram.port(t, "input") for t in targets]
            defaults = [p.default for p in ports]
            same = all(d is not None and np.array_equal(d, defaults[0]) for d in defaults)
            self.add_input(
                exposed,
                ports[0].shape,
                type=ports[0].type,
                unit=ports[0].unit,
                description=ports[0].description,
                default=defaults[0] if same else None,
            )
        for exposed, inner in outputs.items():
            port = diagram.port(inner, "output")
            upstream = nx.ancestors(self.master.graph, inner)
            self.add_output(
                exposed,
                port.shape,
                type=port.type,
                unit=port.unit,
                description=port.description,
                depends_on=[u for u, targets in feeds.items() if upstream.intersection(targets)],
            )
        self.exposed_input_targets = [
            (exposed, [(self.master.inputs[t.split(".", 1)[0]], t.split(".", 1)[1]) for t in targets])
            for exposed, targets in feeds.items()
        ]
        self.exposed_outputs = list(outputs.items())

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
                problems.append(
                    f"subsystem '{self.name}' input '{exposed}' feeds inputs of different sizes {sorted(sizes)}"
                )
            if len(types) > 1:
                problems.append(
                    f"subsystem '{self.name}' input '{exposed}' feeds inputs of different types {sorted(types)}"
                )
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
        for exposed, targets in self.exposed_input_targets:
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
        return {exposed: values[inner] for exposed, inner in self.exposed_outputs}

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
