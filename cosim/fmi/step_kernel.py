"""The compiled stepping of a group of co-simulation FMUs: one call per phase of a communication step.

The group's tables (``cosim.fmi.step_group`` builds them) hold addresses, so one compiled kernel
(cached on disk) serves every group:

* ``fmus[i]``: FMI version (1, 2, 3), doStep's address, the component, the address of FMI 3.0's
  three flags and of its last successful time (else 0), the range of member i's set calls in
  ``calls`` and of its get calls;
* ``calls[c]``: the signature (1: FMI 1.0/2.0, 3: FMI 3.0), the get or set function, the
  component, the value references' address and number, the values' address and number, and (set
  calls) the range of its copies in ``copies``;
* ``copies[r]``: source address, destination address (in the set call's value buffer), bytes:
  an input's value from another member's get buffer (the routing inside the group) or from its
  staging buffer (an input from outside the group, written there by Python).

``step_members`` does, member after member, what ``FmuBlock.do_step`` does: copy each set call's
inputs, call it when any byte changed (or when ``first`` says the FMU has had no inputs yet), then
doStep. ``get_members`` does ``compute_outputs`` of FMUs without direct feedthrough: each get
call; ``set_members`` then ``get_members`` that of an FMU with direct feedthrough (its compiled
group member's, ``cosim.fmi.native_member``). All three stop at the first status above Warning
(and at an FMI 3.0 terminate request), write (member, call or -1 for doStep, status) into
``outcome`` and return True, so that Python handles it exactly as the Python path does
(``cosim.fmi.adapter``'s ``step_outcome`` and ``failure``).
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from cosim.fmi.native_call import do_step1, do_step2, do_step3, values_call, values_call3

WARNING = 1
VERSION, STEP, COMPONENT, FLAGS, REACHED, SET_BEGIN, SET_END, GET_BEGIN, GET_END = range(9)
"""Columns of ``fmus``."""
SIGNATURE, FUNCTION, CALL_COMPONENT, VRS, N_VRS, VALUES, N_VALUES, COPY_BEGIN, COPY_END = range(9)
"""Columns of ``calls``."""


@intrinsic
def _bytes_at(typingctx, address):
    """The pointer to the bytes at ``address`` (an int64), for ``numba.carray``."""
    signature = types.CPointer(types.uint8)(types.int64)

    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], context.get_value_type(sig.return_type))

    return signature, codegen


@njit(cache=True)
def _values(calls, c):
    if calls[c, SIGNATURE] == 3:
        return values_call3(
            calls[c, FUNCTION],
            calls[c, CALL_COMPONENT],
            calls[c, VRS],
            calls[c, N_VRS],
            calls[c, VALUES],
            calls[c, N_VALUES],
        )
    return values_call(calls[c, FUNCTION], calls[c, CALL_COMPONENT], calls[c, VRS], calls[c, N_VRS], calls[c, VALUES])


@njit(cache=True)
def _copy_changed(copies, begin, end):
    """Copy ``copies[begin:end]``; True when any destination byte changed."""
    changed = False
    for r in range(begin, end):
        n = copies[r, 2]
        source = carray(_bytes_at(copies[r, 0]), n)
        destination = carray(_bytes_at(copies[r, 1]), n)
        for j in range(n):
            if destination[j] != source[j]:
                destination[j] = source[j]
                changed = True
    return changed


HEADER = 8
"""``plan[:HEADER]``: the numbers of members, calls, copies and gathers, then (member, call or -1
for doStep, status) of the last outcome, and one spare."""
N_FMUS, N_CALLS, N_COPIES, N_GATHERS, OUTCOME = 0, 1, 2, 3, 4


@intrinsic
def _int64s_at(typingctx, address):
    """The pointer to the int64 values at ``address``, for ``numba.carray``."""
    signature = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], context.get_value_type(sig.return_type))

    return signature, codegen


@njit(cache=True)
def _table(address, at, rows, columns):
    """The int64 table of ``rows`` x ``columns`` at ``at`` values from ``address``."""
    return carray(_int64s_at(address + 8 * at), (rows, columns))


@njit(cache=True)
def _tables(address):
    """The header and the tables of the plan at ``address`` (see ``plan``)."""
    header = carray(_int64s_at(address), HEADER)
    n, m, r, g = header[N_FMUS], header[N_CALLS], header[N_COPIES], header[N_GATHERS]
    at = HEADER
    fmus = _table(address, at, n, 9)
    at += 9 * n
    calls = _table(address, at, m, 9)
    at += 9 * m
    copies = _table(address, at, r, 3)
    at += 3 * r
    gathers = _table(address, at, g, 3)
    at += 3 * g
    return header, fmus, calls, copies, gathers, carray(_int64s_at(address + 8 * at), n)


@njit(cache=True)
def _set_changed(header, fmus, calls, copies, first, i):
    """Member i's set calls whose inputs changed (all of them while ``first[i]``); True (with the
    outcome in the header) at the first status above Warning."""
    for c in range(fmus[i, SET_BEGIN], fmus[i, SET_END]):
        changed = _copy_changed(copies, calls[c, COPY_BEGIN], calls[c, COPY_END])
        if changed or first[i]:
            status = _values(calls, c)
            if status > WARNING:
                header[OUTCOME], header[OUTCOME + 1], header[OUTCOME + 2] = i, c, status
                return True
    first[i] = 0
    return False


@njit(cache=True)
def step_members(address, start, t, h):
    """Set the changed inputs of members ``start``, ``start + 1``, ... and step each from ``t`` over
    ``h`` [s]; True (with the outcome in the header) at the first status above Warning or
    termination request. ``address``: the plan's (``plan``)."""
    header, fmus, calls, copies, _, first = _tables(address)
    for i in range(start, fmus.shape[0]):
        if _set_changed(header, fmus, calls, copies, first, i):
            return True
        version = fmus[i, VERSION]
        if version == 2:
            status = do_step2(fmus[i, STEP], fmus[i, COMPONENT], t, h)
        elif version == 3:
            status = do_step3(fmus[i, STEP], fmus[i, COMPONENT], t, h, fmus[i, FLAGS], fmus[i, REACHED])
        else:
            status = do_step1(fmus[i, STEP], fmus[i, COMPONENT], t, h)
        if status > WARNING or (version == 3 and carray(_bytes_at(fmus[i, FLAGS]), 3)[1] != 0):
            header[OUTCOME], header[OUTCOME + 1], header[OUTCOME + 2] = i, -1, status
            return True
    return False


@njit(cache=True)
def set_members(address):
    """Set the changed inputs of every member (``compute_outputs`` of an FMU with direct
    feedthrough, before its get calls); True (with the outcome in the header) at the first status
    above Warning."""
    header, fmus, calls, copies, _, first = _tables(address)
    for i in range(fmus.shape[0]):
        if _set_changed(header, fmus, calls, copies, first, i):
            return True
    return False


@njit(cache=True)
def get_members(address):
    """Every get call of every member, in order, then the gathers (the outputs published as one
    array); True (with the outcome in the header) at the first status above Warning."""
    header, fmus, calls, _, gathers, _ = _tables(address)
    for i in range(fmus.shape[0]):
        for c in range(fmus[i, GET_BEGIN], fmus[i, GET_END]):
            status = _values(calls, c)
            if status > WARNING:
                header[OUTCOME], header[OUTCOME + 1], header[OUTCOME + 2] = i, c, status
                return True
    for r in range(gathers.shape[0]):
        n = gathers[r, 2]
        source = carray(_bytes_at(gathers[r, 0]), n)
        destination = carray(_bytes_at(gathers[r, 1]), n)
        for j in range(n):
            destination[j] = source[j]
    return False


def plan(fmus: list, calls: list, copies: list, gathers: list) -> np.ndarray:
    """The tables as one int64 array (header, fmus, calls, copies, gathers, first), whose address
    the kernels take: a compiled call with a few scalars costs a fraction of one with arrays."""
    n, m, r, g = len(fmus), len(calls), len(copies), len(gathers)
    parts = [[n, m, r, g, 0, 0, 0, 0], *fmus, *calls, *copies, *gathers, [1] * n]
    return np.ascontiguousarray(np.concatenate([np.asarray(p, dtype=np.int64).reshape(-1) for p in parts]))


def sections(whole: np.ndarray) -> tuple[np.ndarray, ...]:
    """Views of ``plan``'s header, fmus and copies tables and first flags (what Python writes between steps)."""
    n, m, r, _ = (int(v) for v in whole[:4])
    fmus = whole[HEADER : HEADER + 9 * n].reshape(n, 9)
    at = HEADER + 9 * n + 9 * m
    return whole[:HEADER], fmus, whole[at : at + 3 * r].reshape(r, 3), whole[whole.size - n :]


STEP_SIGNATURE = types.boolean(types.int64, types.int64, types.float64, types.float64)
GET_SIGNATURE = types.boolean(types.int64)


def entry_points() -> tuple:
    """The compiled ``step_members`` and ``get_members`` (from numba's cache after the first time),
    called without the dispatcher's type resolution."""
    return step_members.compile(STEP_SIGNATURE.args), get_members.compile(GET_SIGNATURE.args)
