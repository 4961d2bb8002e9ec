"""What a block offers to be stepped from compiled code: its ``NativeMember``.

A block whose work is numba kernels can hand the master a member of a compiled group
(``cosim.master.compiled_group``): machine code the group calls by address, with no Python in
between. The contract, one C ABI for every member (the native blocks' numba functions here; a
member written in C, or one calling an FMU's functions by address, fits it too)::

    int32 step(int64 context, float64 t, float64 h)     advance the state from t over h [s]
    int32 outputs(int64 context, float64 t, float64 h)  the outputs at t [s] from state and inputs (h unused)

Both return 0 on success (any other value stops the run, naming the block and the call, unless the
member's kind has a ``failure`` hook that says what the value means: ``NativeMember.failure``). The
``context`` is an opaque address the functions were made for; the outputs are written into fixed
float64 buffers (``NativeMember.outputs``, one C-contiguous array per output port, the same arrays
for the life of the member), the inputs read from the buffers ``bind`` was given. A member reads
and writes its block's own state arrays in place, so ``get_state``, ``set_state`` and the block's
Python calls see the same state; after ``initialize`` or ``set_state`` (which may replace those
arrays) the master binds the member again.

A block offers a member by implementing ``native_member()`` (returning one, or None when its
current parameters have no compiled form): see ``NativeMember``. A member written with numba keeps
what its functions need in a ``MemberContext`` (a numba struct holding one tuple, ``data``, made by
a ``@njit(cache=True)`` function of the block's module so that nothing compiles at run time);
``struct_address`` gives its address, ``struct_at`` turns the address back into the struct inside the
member functions (``MemberKind`` compiles them as ``numba.cfunc`` of ``MEMBER_SIGNATURE``).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np
from numba import cfunc, njit, typeof, types
from numba.core import cgutils
from numba.experimental import structref
from numba.extending import intrinsic

MEMBER_SIGNATURE = types.int32(types.int64, types.float64, types.float64)
"""The numba signature of a member's ``step`` and ``outputs`` functions (``numba.cfunc``)."""


@structref.register
class MemberContextType(types.StructRef):
    """The numba type of a ``MemberContext`` (one per type of its ``data`` tuple)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class MemberContext(structref.StructRefProxy):
    """A member's context: a numba struct holding the tuple ``data`` of whatever its calls read
    and write (arrays are shared, not copied), alive while this proxy is."""


structref.define_proxy(MemberContext, MemberContextType, ["data"])


class NativeMember:
    """One block's part in a compiled group.

    ``outputs``: output port -> the float64 array (shape (size,), C-contiguous) the member's
    ``outputs`` function writes that port into; fixed for the member's life (consumers in the
    group read these arrays directly). ``context(inputs)`` (input port -> the float64 array to read
    it from) makes the numba struct of the block's current state that the functions of ``kind`` (a
    ``MemberKind``, already compiled for that struct's type) take. ``bind(inputs)`` makes it and
    returns ``(step address or 0 for a stateless block, outputs address, context address)``,
    keeping the struct alive until the next ``bind`` (after ``initialize`` or ``set_state``, and
    after a ``set_parameter`` of the block between two runs when ``holds_parameters``: the context
    holds parameter values; an FMU's live in the FMU).
    """

    def __init__(
        self,
        outputs: Mapping[str, np.ndarray],
        context: Callable[[Mapping[str, np.ndarray]], Any],
        kind,
        holds_parameters: bool = True,
    ):
        self.outputs = dict(outputs)
        self._context = context
        self._kind = kind
        self._alive = None
        self.holds_parameters = holds_parameters

    def bind(self, inputs: Mapping[str, np.ndarray]) -> tuple[int, int, int]:
        """``(step address or 0, outputs address, context address)`` for the block's current state."""
        self._alive = self._context(inputs)  # the context lives as long as the member (not the block: it pickles)
        return self._kind.addresses(self._alive)

    def failure(self, call: str, status: int) -> BaseException | None:
        """What a nonzero ``status`` of the member's compiled ``call`` ("do_step" or
        "compute_outputs") means, when its kind has a ``failure(context, call, status)`` hook (an
        FMU's: ``cosim.fmi.native_member``): the error to raise as the block's, or a
        ``StopSimulation`` to keep for the end of the step. None (no hook): the group names the status."""
        hook = getattr(self._kind, "failure", None)
        return None if hook is None else hook(self._alive, call, status)


class MemberKind:
    """The compiled ``step`` and ``outputs`` of one kind of member, for the numba type of its context.

    ``step`` (None for a stateless block) and ``outputs`` are module-level Python functions
    ``f(address, t, h) -> 0`` that start with ``context = struct_at(address, GLOBAL)``, ``GLOBAL``
    being the module global named ``context_global``. The first ``addresses(context)`` sets that
    global to ``numba.typeof(context)`` and compiles both with ``numba.cfunc(MEMBER_SIGNATURE,
    cache=True)`` (loaded from numba's cache after the first run); a context of another type later
    gets None (its block takes the Python path), since one cached function serves one type."""

    def __init__(self, step: Callable | None, outputs: Callable, context_global: str):
        self._functions = (step, outputs)
        self._global = context_global
        self._type = None
        self._addresses: tuple[int, int] = (0, 0)

    def addresses(self, context: Any) -> tuple[int, int, int] | None:
        """(step address or 0, outputs address, context address) for ``context``, or None."""
        context_type = typeof(context)
        if self._type is None:
            step, outputs = self._functions
            outputs.__globals__[self._global] = context_type
            compiled = [None if f is None else cfunc(MEMBER_SIGNATURE, cache=True)(f) for f in (step, outputs)]
            self._addresses = tuple(0 if f is None else f.address for f in compiled)
            self._compiled = compiled  # the machine code lives as long as these objects
            self._type = context_type
        elif context_type != self._type:
            return None
        return (*self._addresses, struct_address(context))


def state_element(array: str, index: int, kind: type = float) -> property:
    """A property for a scalar of a block's declared state kept in one of its arrays: reads
    ``kind(self.<array>[index])``, writes into the array in place, so that a member's compiled
    calls and ``get_state`` / ``set_state`` see the same value."""

    def read(block: Any) -> Any:
        return kind(getattr(block, array)[index])

    def write(block: Any, value: Any) -> None:
        getattr(block, array)[index] = value

    return property(read, write)


def offers_native_member(block: Any) -> bool:
    """Whether ``block`` implements ``native_member``."""
    return callable(getattr(block, "native_member", None))


@intrinsic
def _meminfo_address(typingctx, struct):
    def codegen(context, builder, signature, arguments):
        proxy = cgutils.create_struct_proxy(struct)(context, builder, value=arguments[0])
        return builder.ptrtoint(proxy.meminfo, cgutils.intp_t)

    return types.int64(struct), codegen


@njit(cache=True)
def _address(struct):
    return _meminfo_address(struct)


def struct_address(proxy: Any) -> int:
    """The address of the numba ``StructRef`` behind ``proxy`` (a ``StructRefProxy``), for
    ``struct_at``; valid while ``proxy`` is alive."""
    return int(_address(proxy))


@intrinsic
def struct_at(typingctx, address, struct_class):
    """Inside compiled code: the ``StructRef`` at ``address`` (of ``struct_address``), of the type
    ``struct_class`` (the struct's numba type, a global of the calling function)."""
    struct_type = struct_class.instance_type

    def codegen(context, builder, signature, arguments):
        proxy = cgutils.create_struct_proxy(struct_type)(context, builder)
        proxy.meminfo = builder.inttoptr(arguments[0], cgutils.voidptr_t)
        value = proxy._getvalue()
        context.nrt.incref(builder, struct_type, value)  # the caller's reference, released as any other
        return value

    return struct_type(address, struct_class), codegen


@intrinsic
def double_at(typingctx, address, index):
    """Inside compiled code: the float64 at ``address`` + 8 ``index`` (a buffer known by address)."""

    def codegen(cg_context, builder, signature, arguments):
        pointer = builder.inttoptr(arguments[0], cg_context.get_value_type(types.float64).as_pointer())
        return builder.load(builder.gep(pointer, [arguments[1]]))

    return types.float64(types.int64, types.int64), codegen
