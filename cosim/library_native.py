"""The library's sources, static maps, routing and delays as compiled members (``cosim.core.native``).

``Constant``, ``Step``, ``Gain`` (a scalar or per-element gain), ``Sum``, ``Mux``, ``Demux`` and
``UnitDelay`` of ``cosim.library`` offer a ``NativeMember`` whose functions do the arithmetic of the
block's calls, operation for operation, so both give the same bits: a diagram of FMUs or native
blocks fed by such sources, or joined through gains, sums, multiplexers and delays, is stepped by
the compiled group (and, with every block a member, by the compiled run loop:
``cosim.master.compiled_run``) instead of calling these blocks from Python at every point. A
matrix gain keeps its Python call (its kernel is ``cosim.portable.matvec``).

``cosim.library`` imports this module only in ``native_member()``: an exported FMU of a library
block runs in a Python without numba. Each member's context holds its parameters; the master binds
it again after ``set_parameter`` (``NativeMember``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim.core.clock import TIME_TOLERANCE
from cosim.core.native import MemberContext, MemberKind, NativeMember, double_at, struct_at


# ----- Constant: y = value --------------------------------------------------------------------------
@njit(cache=True)
def constant_context(value, y):
    return MemberContext((value, y))


CONSTANT_CONTEXT = None


def constant_outputs(address, t, h):
    value, y = struct_at(address, CONSTANT_CONTEXT).data
    for i in range(y.size):
        y[i] = value[i]
    return 0


CONSTANT_MEMBER = MemberKind(None, constant_outputs, "CONSTANT_CONTEXT")


def constant_member(block) -> NativeMember:
    """``Constant.compute_outputs``: a copy of the block's current ``value``."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        return constant_context(np.array(block.value, dtype=np.float64), y)

    return NativeMember({"y": y}, context, CONSTANT_MEMBER)


# ----- Step: y = after from t_step on (cosim.core.clock.time_reached), else before --------------------
@njit(cache=True)
def step_context(t_step, before, after, y):
    return MemberContext((t_step, before, after, y))


STEP_CONTEXT = None


def step_outputs(address, t, h):
    t_step, before, after, y = struct_at(address, STEP_CONTEXT).data
    reached = t >= t_step - TIME_TOLERANCE * max(1.0, abs(t), abs(t_step))  # time_reached(t, t_step)
    for i in range(y.size):
        y[i] = after[i] if reached else before[i]
    return 0


STEP_MEMBER = MemberKind(None, step_outputs, "STEP_CONTEXT")


def step_member(block) -> NativeMember:
    """``Step.compute_outputs`` with the block's current ``t_step``, ``before`` and ``after``."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        before, after = (np.array(v, dtype=np.float64) for v in (block.before, block.after))
        return step_context(float(block.t_step), before, after, y)

    return NativeMember({"y": y}, context, STEP_MEMBER)


# ----- Gain: y = K u, K a scalar or one gain per element ---------------------------------------------
@njit(cache=True)
def gain_context(K, u_address, y):
    return MemberContext((K, u_address, y))


GAIN_CONTEXT = None


def gain_outputs(address, t, h):
    K, u_address, y = struct_at(address, GAIN_CONTEXT).data
    for i in range(y.size):
        y[i] = K[0 if K.size == 1 else i] * double_at(u_address, i)
    return 0


GAIN_MEMBER = MemberKind(None, gain_outputs, "GAIN_CONTEXT")


def gain_member(block) -> NativeMember:
    """``Gain.compute_outputs`` of a scalar or per-element gain: ``K * u``, element by element (the
    input buffer read by address, so that one compiled function serves any buffer)."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        return gain_context(np.array(block._K, dtype=np.float64).reshape(-1), inputs["u"].ctypes.data, y)

    return NativeMember({"y": y}, context, GAIN_MEMBER)


# ----- Sum: y = 0 + s1 u1 + s2 u2 + ..., term after term ---------------------------------------------
@njit(cache=True)
def sum_context(addresses, signs, y):
    return MemberContext((addresses, signs, y))


SUM_CONTEXT = None


def sum_outputs(address, t, h):
    addresses, signs, y = struct_at(address, SUM_CONTEXT).data
    for i in range(y.size):
        y[i] = 0.0
    for term in range(addresses.size):
        for i in range(y.size):
            if signs[term] > 0.0:
                y[i] = y[i] + double_at(addresses[term], i)
            else:
                y[i] = y[i] - double_at(addresses[term], i)
    return 0


SUM_MEMBER = MemberKind(None, sum_outputs, "SUM_CONTEXT")


def sum_member(block, terms: list[tuple[str, float]]) -> NativeMember:
    """``Sum.compute_outputs``: from zeros, each term added or subtracted in the order of the
    signs; the input buffers are read by address (any number of terms, one compiled function)."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        addresses = np.array([inputs[port].ctypes.data for port, _ in terms], dtype=np.int64)
        signs = np.array([sign for _, sign in terms], dtype=np.float64)
        return sum_context(addresses, signs, y)

    return NativeMember({"y": y}, context, SUM_MEMBER)


# ----- Mux: y = the inputs, concatenated; Demux: the outputs, parts of the input ---------------------
@njit(cache=True)
def copy_context(addresses, sizes, y):
    return MemberContext((addresses, sizes, y))


COPY_CONTEXT = None


def copy_outputs(address, t, h):
    addresses, sizes, y = struct_at(address, COPY_CONTEXT).data
    at = 0
    for part in range(addresses.size):
        for i in range(sizes[part]):
            y[at + i] = double_at(addresses[part], i)
        at += sizes[part]
    return 0


COPY_MEMBER = MemberKind(None, copy_outputs, "COPY_CONTEXT")


def mux_member(block, ports: list[str]) -> NativeMember:
    """``Mux.compute_outputs``: the inputs ``ports`` one after the other into ``y``."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        addresses = np.array([inputs[port].ctypes.data for port in ports], dtype=np.int64)
        sizes = np.array([inputs[port].size for port in ports], dtype=np.int64)
        return copy_context(addresses, sizes, y)

    return NativeMember({"y": y}, context, COPY_MEMBER)


def demux_member(block, parts: list[tuple[str, slice]]) -> NativeMember:
    """``Demux.compute_outputs``: the input copied into one array whose ``parts`` are the outputs."""
    whole = np.empty(block.input_ports["u"].size)

    def context(inputs):
        return copy_context(np.array([inputs["u"].ctypes.data], dtype=np.int64), np.array([whole.size]), whole)

    return NativeMember({port: whole[part] for port, part in parts}, context, COPY_MEMBER)


# ----- UnitDelay: y = x, then x = u at each step -----------------------------------------------------
@njit(cache=True)
def delay_context(u_address, x, y):
    return MemberContext((u_address, x, y))


DELAY_CONTEXT = None


def delay_step(address, t, h):
    u_address, x, _ = struct_at(address, DELAY_CONTEXT).data
    for i in range(x.size):
        x[i] = double_at(u_address, i)
    return 0


def delay_outputs(address, t, h):
    _, x, y = struct_at(address, DELAY_CONTEXT).data
    for i in range(x.size):
        y[i] = x[i]
    return 0


DELAY_MEMBER = MemberKind(delay_step, delay_outputs, "DELAY_CONTEXT")


def delay_member(block) -> NativeMember:
    """``UnitDelay``: its state ``x`` (written in place) the input of the last step, its output ``x``."""
    y = np.empty(block.output_ports["y"].size)

    def context(inputs):
        return delay_context(inputs["u"].ctypes.data, block.x, y)

    return NativeMember({"y": y}, context, DELAY_MEMBER)
