"""Calls of an FMU's C functions by address from numba-compiled code.

fmpy loads the FMU's shared library with ctypes; ``ctypes.cast(function, c_void_p).value`` is the
address of one of its functions. The intrinsics here call such an address from nopython code
(``inttoptr`` to the function's C type, then a call), so a compiled loop steps FMUs with no
Python and no ctypes in between. Every address is an argument, never a constant of the compiled
code: one compilation serves every FMU and is cached on disk (``cache=True``) like any kernel.

Why numba and not a C extension: numba is a dependency already and needs no C compiler on the
user's machine; a C extension built at install time would. Why intrinsics and not
``numba.types.ExternalFunctionPointer`` (or ctypes function objects as globals): those bake the
address into the machine code, so each FMU instance would compile its own kernel (about 0.1-0.3 s)
and nothing could be cached.

The C signatures (FMI status is a C ``int`` in every version):

=======================  =================================================================
``values_call``          FMI 1.0/2.0 get/set: (component, const unsigned vr[], size_t nvr, T values[])
``values_call3``         FMI 3.0 get/set: (instance, const unsigned vr[], size_t nvr, T values[], size_t nValues)
``do_step2``             fmi2DoStep(component, double t, double h, int noSetFMUStatePriorToCurrentPoint)
``do_step1``             fmiDoStep(component, double t, double h, char newStep)
``do_step3``             fmi3DoStep(instance, double t, double h, bool noSetFMUStatePrior...,
                         bool *eventHandlingNeeded, bool *terminateSimulation, bool *earlyReturn,
                         double *lastSuccessfulTime)
=======================  =================================================================

The pointer arguments are addresses (int64); the flag argument of the doStep calls is 1 (true), as
the adapter's Python calls pass it.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_I8, _I32, _I64 = ir.IntType(8), ir.IntType(32), ir.IntType(64)
_DOUBLE = ir.DoubleType()
_PTR = ir.IntType(8).as_pointer()


def _call(builder, address, argument_types, arguments):
    """Call the C function at ``address`` (an i64) with ``arguments`` of ``argument_types``; its int result."""
    function_type = ir.FunctionType(_I32, argument_types)
    function = builder.inttoptr(address, function_type.as_pointer())
    return builder.call(function, arguments)


def _pointer(builder, address):
    return builder.inttoptr(address, _PTR)


@intrinsic
def values_call(typingctx, function, component, vr, nvr, values):
    """Status of an FMI 1.0/2.0 ``fmi2GetReal``-like call (get or set, any type) at ``function``."""
    signature = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        fn, c, v, n, buf = args
        return _call(
            builder,
            fn,
            [_PTR, _PTR, _I64, _PTR],
            [_pointer(builder, c), _pointer(builder, v), n, _pointer(builder, buf)],
        )

    return signature, codegen


@intrinsic
def values_call3(typingctx, function, instance, vr, nvr, values, nvalues):
    """Status of an FMI 3.0 ``fmi3GetFloat64``-like call (get or set, any numeric type) at ``function``."""
    signature = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        fn, c, v, n, buf, nv = args
        arguments = [_pointer(builder, c), _pointer(builder, v), n, _pointer(builder, buf), nv]
        return _call(builder, fn, [_PTR, _PTR, _I64, _PTR, _I64], arguments)

    return signature, codegen


@intrinsic
def do_step2(typingctx, function, component, t, h):
    """Status of ``fmi2DoStep(component, t, h, fmi2True)`` at ``function``."""
    signature = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        fn, c, t_, h_ = args
        one = ir.Constant(_I32, 1)
        return _call(builder, fn, [_PTR, _DOUBLE, _DOUBLE, _I32], [_pointer(builder, c), t_, h_, one])

    return signature, codegen


@intrinsic
def do_step1(typingctx, function, component, t, h):
    """Status of ``fmiDoStep(component, t, h, fmiTrue)`` (FMI 1.0: ``fmiBoolean`` is a char) at ``function``."""
    signature = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        fn, c, t_, h_ = args
        one = ir.Constant(_I8, 1)
        return _call(builder, fn, [_PTR, _DOUBLE, _DOUBLE, _I8], [_pointer(builder, c), t_, h_, one])

    return signature, codegen


@intrinsic
def do_step3(typingctx, function, instance, t, h, flags, reached):
    """Status of ``fmi3DoStep(instance, t, h, true, flags, flags + 1, flags + 2, reached)`` at
    ``function``: ``flags`` is the address of three C bools (event handling needed, terminate
    simulation, early return), ``reached`` of a double (the last successful time)."""
    signature = types.int32(types.int64, types.int64, types.float64, types.float64, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        fn, c, t_, h_, f, r = args
        flag = _pointer(builder, f)
        one = ir.Constant(_I8, 1)
        arguments = [
            _pointer(builder, c),
            t_,
            h_,
            one,
            flag,
            cgutils.pointer_add(builder, flag, ir.Constant(_I64, 1)),
            cgutils.pointer_add(builder, flag, ir.Constant(_I64, 2)),
            builder.inttoptr(r, _DOUBLE.as_pointer()),
        ]
        return _call(builder, fn, [_PTR, _DOUBLE, _DOUBLE, _I8, _PTR, _PTR, _PTR, _DOUBLE.as_pointer()], arguments)

    return signature, codegen
