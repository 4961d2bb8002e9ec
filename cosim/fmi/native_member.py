"""An in-process co-simulation FMU as a member of the compiled group (``cosim.core.native``).

``FmuBlock.native_member()`` offers one for the co-simulation FMUs in this process that take no input
derivatives and whose ports are all float64 in the FMU's own buffers (FMI Real, Float64), with or
without direct feedthrough. Its ``step`` and ``outputs`` are the kernels of the FMU
step groups (``cosim.fmi.step_kernel``) over a plan of one FMU, compiled as C functions of the
member signature, so that the group makes the FMI calls ``FmuBlock.do_step`` and
``compute_outputs`` make, in the same order:

* ``step(plan, t, h)``: each input copied from the group's input buffer into the set call's value
  buffer, each set call made when a byte of its values changed (all of them at the first step after
  ``initialize``), then doStep;
* ``outputs(plan, t, h)``: every get call; the member's output buffers are the get calls' own value
  buffers (no copy). For an FMU with direct feedthrough the changed inputs are set first, as
  ``compute_outputs`` sets them (the step's set calls then find them unchanged, as there).

Both return 1 at the first status above Warning (or an FMI 3.0 terminate request), with (member,
call or -1 for doStep, status) in the plan's header, and 0 otherwise (a Warning goes on, as its
messages are logged inside the calls). The compiled group then asks the member's ``failure`` hook
(``FmuMemberKind.failure``), which hands the status to the adapter's own code as the Python path
does (``NativeFmu.step_outcome``, ``call_failure``): a stop request to keep, or the error to raise.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numba import cfunc

from cosim.core.native import MEMBER_SIGNATURE, NativeMember
from cosim.fmi.native_fmu import NativeFmu
from cosim.fmi.step_kernel import OUTCOME, get_members, plan, sections, set_members, step_members


def fmu_step(address, t, h):
    """The member's ``step``: set the changed inputs, then doStep from ``t`` over ``h`` [s]."""
    return 1 if step_members(address, 0, t, h) else 0


def fmu_outputs(address, t, h):
    """The member's ``outputs``: every get call into the output buffers (``t``, ``h`` unused)."""
    return 1 if get_members(address) else 0


def fmu_outputs_through(address, t, h):
    """``outputs`` of an FMU with direct feedthrough: its changed inputs set, then every get call."""
    return 1 if set_members(address) or get_members(address) else 0


class FmuContext:
    """What one bind of an FMU member makes: its plan (whose address the functions take) for the
    FMU's current doStep addresses and the group's input buffers, and the channel of each call row."""

    def __init__(self, native: NativeFmu, inputs: dict[str, np.ndarray], holds_inputs: bool, feedthrough: bool):
        calls, copies, self.channels = [], [], []
        for channel, ports in native.inputs:
            begin = len(copies)
            for port in ports:
                source = inputs[port.name]
                destination = port.view[port.part]
                copies.append([source.ctypes.data, destination.ctypes.data, destination.nbytes])
            calls.append([*channel.native(), begin, len(copies)])
            self.channels.append(channel)
        get_begin = len(calls)
        for channel, _ in native.outputs:
            calls.append([*channel.native(), 0, 0])
            self.channels.append(channel)
        fmus = [[*native.step(), 0, get_begin, get_begin, len(calls)]]
        self.plan = plan(fmus, calls, copies, [])
        self._header, _, _, first = sections(self.plan)
        first[0] = 0 if holds_inputs else 1
        self.native, self.feedthrough = native, feedthrough
        self._inputs = inputs  # the buffers whose addresses the plan holds

    def failure(self) -> BaseException | None:
        """What the outcome in the header means: the error of a failed get or set call, the error
        a failed doStep raises, or the stop request of a doStep that asks to end the run."""
        _, c, status = (int(v) for v in self._header[OUTCOME : OUTCOME + 3])
        if c >= 0:
            return self.native.call_failure(self.channels[c], status)
        try:
            return self.native.step_outcome(status)
        except Exception as exc:
            return exc


class FmuMemberKind:
    """The compiled ``step`` and ``outputs`` of every FMU member (one set serves all: the plan's
    address is the context; ``outputs`` sets the inputs first for FMUs with direct feedthrough), and
    the failure hook the compiled group calls."""

    def __init__(self):
        self._addresses: tuple[int, int] | None = None

    def compile(self) -> tuple[int, int, int]:
        """The addresses of ``fmu_step``, ``fmu_outputs`` and ``fmu_outputs_through``, compiled (or
        loaded from numba's cache) at the first call."""
        if self._addresses is None:
            functions = (fmu_step, fmu_outputs, fmu_outputs_through)
            self._compiled = [cfunc(MEMBER_SIGNATURE, cache=True)(f) for f in functions]
            self._addresses = tuple(f.address for f in self._compiled)
        return self._addresses

    def addresses(self, context: FmuContext) -> tuple[int, int, int]:
        step, outputs, outputs_through = self.compile()
        return step, outputs_through if context.feedthrough else outputs, context.plan.ctypes.data

    @staticmethod
    def failure(context: FmuContext, call: str, status: int) -> BaseException | None:
        """The cause of a nonzero ``status`` of ``call`` ("do_step" or "compute_outputs")."""
        return context.failure()


FMU_MEMBER = FmuMemberKind()


def fmu_member(native: NativeFmu, holds_inputs: Callable[[], bool], feedthrough: bool) -> NativeMember:
    """The ``NativeMember`` of the FMU ``native``; ``holds_inputs()`` says whether the FMU holds the
    inputs of its set buffers (after ``set_state``; not after ``initialize``), read at each bind;
    ``feedthrough``: whether an output depends directly on an input."""
    outputs = {port.name: port.view[port.part] for _, ports in native.outputs for port in ports}

    def context(inputs: dict[str, np.ndarray]) -> Any:
        return FmuContext(native, inputs, holds_inputs(), feedthrough)

    return NativeMember(outputs, context, FMU_MEMBER, holds_parameters=False)  # set in the FMU itself
