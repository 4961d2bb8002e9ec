"""Input extrapolation for the master: which inputs follow a polynomial over each step, and the
derivatives each block is given before it steps (``cosim.core.extrapolation``).

``Simulation(..., extrapolation=p)`` asks order p (0, 1 or 2) for every input; a mapping
``{"block.port": p}`` asks it per input (the others are held). An input is extrapolated when it is
real, connected, its block and its source are not sampled (``period=None``; a sampled source is a
staircase, a sampled block reads its inputs at its sampling time) and its block can use input
derivatives (``Block.input_derivative_order`` > 0: ``ContinuousBlock``, an FMI 2.0 co-simulation
FMU that declares ``canInterpolateInputs``); the order is at most the block's. Every other input is
held, as with order 0.

Zero-stability: the extrapolated value at the end of a step is 2 u_k - u_{k-1} (order 1) or
3 u_k - 3 u_{k-1} + u_{k-2} (order 2), so a value that comes back through a loop one step late
(an undeclared algebraic loop, or a stiff coupling) with gain -a obeys
u_{k+1} = -a (2 u_k - u_{k-1}), whose roots stay in the unit circle only for a < 1/3 (1/7 for
order 2, 1/15 for order 3; 1 for the hold): each order shrinks the stable loop gain about twice
over. Orders above 2 are refused. On the two-mass oscillator (no algebraic loop) extrapolation is the
more stable: ZOH diverges from h = 20 ms,
orders 1 and 2 stay bounded to 50 ms (``benchmarks/bench_coupling.py``).
"""

from __future__ import annotations

from collections import deque
from typing import Iterable, Mapping

import numpy as np

from cosim.core.block import Block
from cosim.core.diagram import Diagram, split_element
from cosim.core.extrapolation import ORDERS, polynomial_derivatives
from cosim.errors import CosimError


def check_order(order: object, what: str) -> int:
    """``order`` as an extrapolation order, or a ``CosimError`` naming ``what`` it is for."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or int(order) not in ORDERS:
        hint = " (higher orders are not zero-stable: see cosim.master.extrapolation)" if _above(order) else ""
        raise CosimError(f"extrapolation order of {what} must be 0, 1 or 2, got {order!r}{hint}")
    return int(order)


def _above(order: object) -> bool:
    return isinstance(order, (int, np.integer)) and not isinstance(order, bool) and order > max(ORDERS)


def asked_orders(diagram: Diagram, extrapolation: int | Mapping[str, int]) -> dict[str, int]:
    """Every connected input "block.port" -> the order asked for it (0 where none is)."""
    connected = sorted({split_element(dst)[0] for _, dst in diagram.connections})
    if not isinstance(extrapolation, Mapping):
        order = check_order(extrapolation, "the simulation")
        return dict.fromkeys(connected, order)
    unknown = sorted(set(extrapolation) - set(connected))
    if unknown:
        raise CosimError(
            f"extrapolation names {', '.join(map(repr, unknown))}, not connected inputs of diagram "
            f"'{diagram.name}' (inputs are named 'block.port')"
        )
    return {name: check_order(extrapolation.get(name, 0), f"input '{name}'") for name in connected}


def input_sources(diagram: Diagram) -> dict[str, str]:
    """Connected input "block.port" -> the output "block.port" that feeds it (an element connection
    counts for its whole ports)."""
    return {split_element(dst)[0]: split_element(src)[0] for src, dst in diagram.connections}


def extrapolated_inputs(diagram: Diagram, extrapolation: int | Mapping[str, int]) -> dict[str, dict[str, int]]:
    """Block name -> {input port -> order} of the inputs that follow a polynomial (see the module
    docstring for which do); blocks without any are left out."""
    asked = asked_orders(diagram, extrapolation)
    sources = input_sources(diagram)
    blocks = diagram.blocks
    plan: dict[str, dict[str, int]] = {}
    for name, order in asked.items():
        block_name, port = name.split(".", 1)
        block, source = blocks[block_name], blocks[sources[name].split(".", 1)[0]]
        usable = min(order, block.input_derivative_order)
        if usable and block.input_ports[port].type == "real" and block.period is None and source.period is None:
            plan.setdefault(block_name, {})[port] = usable
    return plan


class InputExtrapolation:
    """The extrapolated inputs of one block: before each of its steps from t_k, the newest input
    values join the history and the block gets the derivatives at t_k (``Block.set_input_derivatives``).

    ``fresh`` ports (Gauss-Seidel: their sources were stepped first) already hold u(t_{k+1}) when
    the block steps: they follow the polynomial through u(t_{k+1}), u(t_k), ... (interpolation),
    and the block is handed u(t_k) as their value for the step (``after_step`` puts u(t_{k+1})
    back). ``predicted``, set by the master for one step, is the same look-ahead for the other
    ports: their estimated u(t_{k+1}) (the first step of a run, see ``cosim.master.algorithms``).
    """

    def __init__(self, block: Block, inputs: dict, orders: Mapping[str, int], fresh: Iterable[str] = ()):
        self.block, self.inputs, self.orders = block, inputs, dict(orders)
        self.fresh = frozenset(fresh)
        self.history = {port: deque(maxlen=order + 1) for port, order in self.orders.items()}
        """Port -> its values at the last communication points, newest first."""
        self.predicted: dict[str, np.ndarray] = {}
        self._after_step: dict[str, np.ndarray] = {}

    def start(self) -> None:
        """At t0, once the outputs there are computed: the fresh ports' first values."""
        for port in self.fresh:
            self.history[port].appendleft(np.array(self.inputs[port], dtype=float))

    def before_step(self, t: float, h: float) -> None:
        """Give the block the derivatives at ``t`` [s] of the step of ``h`` [s] it is about to take."""
        derivatives = {}
        for port, order in self.orders.items():
            past = self.history[port]
            past.appendleft(np.array(self.inputs[port], dtype=float))
            if port in self.fresh:
                derivatives[port] = polynomial_derivatives(past, order, h, ahead=True)
                self._after_step[port] = self.inputs[port]
                self.inputs[port] = past[1]
            elif port in self.predicted:
                derivatives[port] = polynomial_derivatives([self.predicted[port], *past], order, h, ahead=True)
            else:
                derivatives[port] = polynomial_derivatives(past, order, h)
        self.predicted = {}
        self.block.set_input_derivatives(t, derivatives)

    def after_step(self) -> None:
        """Give the fresh ports back their values at t_{k+1}."""
        self.inputs.update(self._after_step)
        self._after_step.clear()

    def get_state(self) -> dict[str, list[np.ndarray]]:
        return {port: list(past) for port, past in self.history.items()}

    def set_state(self, state: Mapping[str, list]) -> None:
        for port, past in self.history.items():
            past.clear()
            past.extend(np.array(v, dtype=float) for v in state[port])
