"""Calling a numba kernel without numba's per-call type dispatch.

A call of a numba dispatcher first types every argument and looks up the machine code for those types:
about 0.1 us per array argument, 1-3 us for a kernel of a dozen arrays or a ``LinkModel`` (a named tuple
is typed field by field, in Python). A block that calls the same kernel with the same argument types
at every step resolves the machine code once (``entry_point``) and calls it directly, passing its model
and work arrays as one ``ModelWork``; ``CompiledCalls`` holds both for a block.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numba.core import types
from numba.experimental import structref


def entry_point(kernel, *args: Any) -> Callable:
    """The compiled ``kernel`` (a numba dispatcher) for the types of ``args``, loaded from numba's cache
    or compiled as the first call with such arguments would be. The caller must pass arguments of
    exactly these types (float64 arrays of the same dimensions and layout, the same named-tuple type):
    the entry point does not check them."""
    return kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))


@structref.register
class ModelWorkType(types.StructRef):
    """The numba type of a ``ModelWork``."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class ModelWork(structref.StructRefProxy):
    """A ``LinkModel`` (``model``) and the work arrays of a block's kernels (``work``, a tuple) as one
    argument of a compiled call: unboxed in about 0.1 us, where the model's dozen arrays take about
    1.2 us. Made by a compiled constructor (``rk4.plant_model_work``, ``joint_control.servo_model_work``)
    and held by one block, whose kernels overwrite the work arrays at every call: never share one.
    Not picklable (``CompiledCalls`` makes a new one when unpickled)."""


structref.define_proxy(ModelWork, ModelWorkType, ["model", "work"])


class CompiledCalls:
    """A block's compiled calls for one ``LinkModel``: ``setup(model)`` returns the block's ``ModelWork``
    (``work``) and a tuple of entry points (``calls``). Pickles (and copies) as ``setup`` and ``model``,
    making new ones when unpickled (neither pickles), and equals another made by the same ``setup`` for
    an equal model (the work arrays are scratch), so a block rebuilt from its arguments is the same
    block (the SSP and FMU export check that)."""

    __slots__ = ("setup", "model", "work", "calls")

    def __init__(self, setup: Callable, model) -> None:
        self.setup, self.model = setup, model
        self.work, self.calls = setup(model)

    def __reduce__(self):
        return (CompiledCalls, (self.setup, self.model))

    def __eq__(self, other: object) -> bool:
        return (
            type(other) is CompiledCalls
            and self.setup is other.setup
            and all(np.array_equal(a, b) for a, b in zip(self.model, other.model))
        )

    __hash__ = None
