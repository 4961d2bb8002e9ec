"""``NativeFmu``: what compiled code needs of one in-process co-simulation ``FmuBlock``, and what it
hands back to the block's own code (``FmuBlock.native()`` makes it; ``cosim.fmi.step_group`` and
``cosim.fmi.native_member`` use it).

The block passes its adapter, its channels and the few of its methods the compiled path must run as
the Python path runs them (its outputs from the buffers, a stop request, "the FMU holds the inputs
now"), so that nothing here reads the block's attributes.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from cosim.errors import StopSimulation
from cosim.fmi.adapter import Adapter, Channel
from cosim.fmi.errors import FmuCallError


class NativeFmu:
    """One FMU's channels, doStep and status handling for compiled stepping.

    ``inputs`` and ``outputs``: the set and the get channels that move values, each with its ports
    (name, ``view`` of the channel's buffer, ``part`` of it, ``exact``: the buffer holds the port's own
    type); ``buffered_outputs()`` the outputs the last get calls left in the buffers, as fresh arrays;
    ``stop_request(time)`` the block's ``StopSimulation``; ``inputs_sent()`` tells the block that the
    FMU holds the inputs of its buffers.
    """

    def __init__(
        self,
        adapter: Adapter,
        inputs: list[tuple[Channel, list]],
        outputs: list[tuple[Channel, list]],
        buffered_outputs: Callable[[], dict[str, np.ndarray]],
        stop_request: Callable[[float], StopSimulation],
        inputs_sent: Callable[[], None],
    ):
        self.adapter, self.inputs, self.outputs = adapter, inputs, outputs
        self.buffered_outputs, self.stop_request, self.inputs_sent = buffered_outputs, stop_request, inputs_sent

    def step(self) -> tuple[int, ...]:
        """doStep as addresses (``Adapter.native_step``): valid from ``initialize`` to the next
        ``initialize`` or ``terminate``."""
        return self.adapter.native_step()

    def step_outcome(self, status: int) -> StopSimulation | None:
        """What a doStep that returned ``status`` means: None (go on), the stop request to pass on, or
        ``FmuCallError`` raised (``Adapter.step_outcome``: Discard with fmi2Terminated, FMI 3.0's
        terminateSimulation)."""
        time = self.adapter.step_outcome(status)
        return None if time is None else self.stop_request(time)

    def call_failure(self, channel: Channel, status: int) -> FmuCallError:
        """The error of ``channel``'s get or set call that returned ``status``, with what the FMU logged."""
        return self.adapter.failure(channel.call, f"status {status}", status)
