"""``FmuStepGroup``: consecutive co-simulation FMUs stepped by compiled code, the routing between them too.

The master (Jacobi) hands over a run of consecutive output calls whose blocks are FMUs that
``FmuBlock.step_group`` accepts (co-simulation, in this process, no output with direct feedthrough)
and that share a sample period (``cosim.core.block.Block.step_group``). The group then makes, per
communication step, the FMI calls the members' ``do_step`` and ``compute_outputs`` would make, in
the same order, from compiled code (``cosim.fmi.step_kernel``) through the FMUs' own function
pointers (``cosim.fmi.native_call``):

* ``do_step(t, h)``: per member, its inputs copied into the FMU's value buffers (from another
  member's get buffer where a whole output feeds a whole input of the same FMI type: the routing
  inside the group; else from a staging buffer that Python fills from the master's inputs when the
  array there is a new one), each set call made when a byte of its values changed (all of them at
  the first step after ``initialize``), then doStep;
* ``run(t, k)``: every get call of every member, then each member's outputs as fresh arrays
  routed by its ``OutputCall`` (to the master's values and the inputs they feed), as before.

Python is entered once per phase for the whole group, and again only where a status is above
Warning or an FMU asks to terminate: that status is handled by the adapter's own code
(``step_outcome``, ``failure``: Discard with fmi2Terminated is a stop request; the logged messages
in the error), and the kernel resumes with the next member after a stop request, as the master
steps every block before it stops. The FMUs' logger callbacks run inside the compiled calls as
they do inside ctypes calls (the GIL is held). After any failure, or when a member was terminated,
the group steps its members through their Python methods, which raise what they raise.

Checkpoints: the FMU state is the member's (``FmuBlock.get_state``/``set_state`` read and write
the same buffers). After ``set_state`` the get buffers, which feed the routing inside the group,
are filled again from the master's restored values at the next step.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from cosim.fmi.step_kernel import OUTCOME, entry_points, plan, sections
from cosim.master.schedule import OutputCall, block_failure

NOT_READY = -1
"""The doStep address of a member not initialised yet (the group steps through Python then)."""


class FmuStepGroup:
    """FMUs stepped together in compiled code (see the module docstring)."""

    def __init__(
        self, members: list[tuple[Any, OutputCall]], connections: list[tuple], values: dict, step_failed: Callable
    ):
        self.blocks = [block for block, _ in members]
        self._natives = [block.native() for block in self.blocks]
        self.output_calls = [call for _, call in members]
        self.name = "+".join(block.name for block in self.blocks)
        self.signal_names = [name for call in self.output_calls for name in call.signal_names]
        self._values, self._step_failed = values, step_failed
        self._index = {id(block): i for i, block in enumerate(self.blocks)}
        self._inputs = [call.inputs for call in self.output_calls]
        self._plan = self._build(connections)
        self._header, self._fmus, self._copies, self._first = sections(self._plan)
        self._address = self._plan.ctypes.data
        self._step_kernel, self._get_kernel = entry_points()
        self._ready = [False] * len(self.blocks)
        self._restored = False
        self._fresh = False
        """True from a member's initialize until the step that sent its inputs."""
        self._python_path = True
        """True until every member is initialised, and for good after a failure or a terminate."""
        self._broken = False
        for block in self.blocks:
            block.group = self

    # ----- the plan ------------------------------------------------------------------------------
    def _build(self, connections: list[tuple]) -> np.ndarray:
        """The kernels' plan (``cosim.fmi.step_kernel.plan``); also the staged inputs, the gathered
        outputs and their publisher."""
        channels = [(native.inputs, native.outputs) for native in self._natives]
        get_buffers = {
            (i, port.name): (_part_address(port), port.view.dtype)
            for i, (_, outs) in enumerate(channels)
            for _, ports in outs
            for port in ports
            if port.exact
        }
        source_of = {
            (id(target), key): source
            for source, i, target, key, j, dtype in connections
            if i is None and j is None and dtype is None
        }
        fmus, calls, copies = [], [], []
        self._call_channels: list[Any] = []
        """The ``Channel`` of each row of the calls table."""
        self._staged: list[list] = []
        """Per input from outside the group: [inputs dict, port, staging buffer, the array staged last]."""
        self._routed: list[list] = []
        """Per input that a member's output feeds: [inputs dict, port, the source "block.port", its
        row in the copies table, its get buffer's address, staging buffer, the array staged last,
        whether the copy reads the staging buffer]."""
        self._out_ports: list[tuple[Any, str]] = []
        """(``_Port``, "block.port") of every member output."""
        for i, block in enumerate(self.blocks):
            ins, outs = channels[i]
            set_begin = len(calls)
            for channel, ports in ins:
                copy_begin = len(copies)
                copies += [
                    self._copy_into(i, port, source_of, get_buffers, len(copies) + n) for n, port in enumerate(ports)
                ]
                calls.append([*channel.native(), copy_begin, len(copies)])
                self._call_channels.append(channel)
            get_begin = len(calls)
            for channel, ports in outs:
                calls.append([*channel.native(), 0, 0])
                self._call_channels.append(channel)
                self._out_ports += [(port, f"{block.name}.{port.name}") for port in ports]
            fmus.append([NOT_READY] * 5 + [set_begin, get_begin, get_begin, len(calls)])
        gathers = self._gather_outputs(channels)
        return plan(fmus, calls, copies, gathers)

    def _copy_into(self, i: int, port: Any, source_of: dict, get_buffers: dict, row: int) -> list[int]:
        """The copy (source, destination, bytes), row ``row`` of the copies table, that fills
        ``port`` of member ``i`` before its set call: from a member's get buffer (a whole output of
        the same type), else from a staging buffer."""
        destination, nbytes = _part_address(port), port.view[port.part].nbytes
        staging = np.zeros(port.view[port.part].shape, dtype=port.view.dtype)
        source = source_of.get((id(self._inputs[i]), port.name))
        if source is not None and port.exact:
            block, output = source.split(".", 1)
            members = [m for m, b in enumerate(self.blocks) if b.name == block]
            found = get_buffers.get((members[0], output)) if members else None
            if found is not None and found[1] == port.view.dtype:
                self._routed.append([self._inputs[i], port.name, source, row, found[0], staging, None, False])
                return [found[0], destination, nbytes]
        self._staged.append([self._inputs[i], port.name, staging, None])
        return [staging.ctypes.data, destination, nbytes]

    def _gather_outputs(self, channels: list) -> list[list[int]]:
        """The copies that gather the outputs of the members whose outputs are all float64 and
        routed whole, without conversion, into one array (``_gathered``), published as its slices
        by code made once (``slice_router``); the other members publish through their output calls."""
        gathers, routes, offset = [], [], 0
        self._published_by_call: list[tuple[Any, OutputCall]] = []
        """(``NativeFmu``, its output call) of the members that publish through their output call."""
        for (_, outs), native, call in zip(channels, self._natives, self.output_calls):
            ports = [port for _, ports in outs for port in ports]
            if (
                call.converting_routes
                or call.element_routes
                or not all(p.exact and p.view.dtype == np.float64 for p in ports)
            ):
                self._published_by_call.append((native, call))
                continue
            targets = dict(call.targets_by_output)
            for port in ports:
                n = port.view[port.part].size
                gathers.append([_part_address(port), 8 * offset, 8 * n])
                routes += [(offset, offset + n, target, key) for target, key, _ in targets[port.name]]
                offset += n
        self._gathered = np.zeros(offset)
        for row in gathers:
            row[1] += self._gathered.ctypes.data
        self._publish = slice_router(routes)
        return gathers

    # ----- what the members tell ---------------------------------------------------------------
    def member_initialized(self, block: Any) -> None:
        """``block`` was (re)initialised: its doStep addresses are new and it has had no inputs yet."""
        i = self._index[id(block)]
        self._fmus[i, :5] = self._natives[i].step()
        self._first[i] = 1
        self._fresh = True
        self._ready[i] = True
        self._python_path = self._broken or not all(self._ready)

    def member_restored(self, block: Any) -> None:
        """``block``'s state was set: it holds its inputs, and the get buffers are refilled before the next step."""
        self._first[self._index[id(block)]] = 0
        self._restored = True

    def member_terminated(self, block: Any) -> None:
        """``block`` is gone: no compiled call may reach it again."""
        self._broken = self._python_path = True

    # ----- stepping ----------------------------------------------------------------------------
    def do_step(self, t: float, h: float, inputs: Any = None) -> None:
        """Step every member from ``t`` over ``h`` [s] (``inputs``: not used; each member's are the master's)."""
        if self._python_path:
            return self._python_steps(t, h)
        if self._restored:
            self._refill_get_buffers()
        for staged in self._staged:
            value = staged[0][staged[1]]
            if value is not staged[3]:
                staged[2][:] = value
                staged[3] = value
        if self._routed:
            self._check_routed()
        start = 0
        try:
            while self._step_kernel(self._address, start, t, h):
                start = self._handle_step_outcome(t, h) + 1
        finally:
            if self._fresh:
                self._fresh = False
                for native, first in zip(self._natives, self._first):
                    if not first:
                        native.inputs_sent()

    def _handle_step_outcome(self, t: float, h: float) -> int:
        """Handle what stopped the kernel as the member's ``do_step`` would; the member's index."""
        i, c, status = (int(v) for v in self._header[OUTCOME : OUTCOME + 3])
        block, native = self.blocks[i], self._natives[i]
        try:
            if c >= 0:
                raise native.call_failure(self._call_channels[c], status)
            stop = native.step_outcome(status)
        except Exception as exc:
            self._broken = self._python_path = True
            self._step_failed(exc, block.do_step, t, h)
            raise  # step_failed raises for every failure but a stop request
        if stop is not None:
            self._step_failed(stop, block.do_step, t, h)  # kept for the end of the step
        return i

    def run(self, t: float, k: int) -> None:
        """The members' outputs at ``t`` [s] (point ``k``), routed as their output calls route them."""
        if self._python_path:
            for call in self.output_calls:
                call.run(t, k)
            return
        self._restored = False
        if self._get_kernel(self._address):
            self._get_failed(t)
        self._publish(self._gathered.copy())
        for native, call in self._published_by_call:
            call.route(native.buffered_outputs())

    def _get_failed(self, t: float) -> None:
        """A get call failed: the members before it publish their outputs, as in the Python path, then the error."""
        i, c, status = (int(v) for v in self._header[OUTCOME : OUTCOME + 3])
        self._broken = self._python_path = True
        for native, call in zip(self._natives[:i], self.output_calls[:i]):
            call.route(native.buffered_outputs())
        exc = self._natives[i].call_failure(self._call_channels[c], status)
        block = self.blocks[i]
        raise block_failure(exc, block.name, "compute_outputs", t) from exc

    def _check_routed(self) -> None:
        """The routing inside the group holds while each routed input is the array its source
        member published; where the master put another there (``cosim.master.iteration`` sets
        iterates), that input is staged from it instead, until the member's output is back."""
        values, copies = self._values, self._copies
        for routed in self._routed:
            value = routed[0][routed[1]]
            if value is values[routed[2]]:
                if routed[7]:
                    copies[routed[3], 0], routed[7] = routed[4], False
            elif value is not routed[6] or not routed[7]:
                routed[5][:] = value
                routed[6] = value
                if not routed[7]:
                    copies[routed[3], 0], routed[7] = routed[5].ctypes.data, True

    def _python_steps(self, t: float, h: float) -> None:
        for block, inputs in zip(self.blocks, self._inputs):
            try:
                block.do_step(t, h, inputs)
            except Exception as exc:
                self._step_failed(exc, block.do_step, t, h)

    def _refill_get_buffers(self) -> None:
        """After a restore: the get buffers hold the restored outputs again (they feed the routing)."""
        for port, name in self._out_ports:
            port.view[port.part] = self._values[name]
        for staged in self._staged:
            staged[3] = None
        for routed in self._routed:
            routed[6] = None
        self._restored = False


def slice_router(routes: list[tuple[int, int, dict, str]]) -> Callable[[np.ndarray], None]:
    """``route(fresh)``: ``target[key] = fresh[start:stop]`` for every ``(start, stop, target, key)``,
    as straight-line code made once, one chained assignment per slice (as
    ``cosim.master.schedule.plain_router`` does for a block's outputs)."""
    namespace: dict[str, Any] = {}
    by_slice: dict[tuple[int, int], list[str]] = {}
    for i, (start, stop, target, key) in enumerate(routes):
        namespace[f"target{i}"] = target
        by_slice.setdefault((start, stop), []).append(f"target{i}[{key!r}]")
    body = [f"    {' = '.join(targets)} = fresh[{start}:{stop}]" for (start, stop), targets in by_slice.items()]
    exec("def route(fresh):\n" + ("\n".join(body) or "    pass"), namespace)  # keys are repr()'d literals
    return namespace["route"]


def _part_address(port: Any) -> int:
    """The address of the first value of ``port``'s part of its channel buffer."""
    return port.view.ctypes.data + port.part.start * port.view.itemsize
