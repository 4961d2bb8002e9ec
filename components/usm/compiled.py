"""Calling a numba kernel without numba's per-call type dispatch.

A call of a numba dispatcher first types every argument and looks up the machine code for those types:
about 0.1 us per array argument, 1-3 us for a kernel of a dozen arrays or a ``LinkModel`` (a named tuple
is typed field by field, in Python). A block that calls the same kernel with the same argument types
at every step resolves the machine code once (``entry_point``) and calls it directly, passing its model
and work arrays as one ``ModelWork``. Neither pickles: such a block makes them again when unpickled.
"""

from __future__ import annotations

from typing import Any, Callable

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
    Not picklable: a block drops it when pickled and makes a new one when unpickled."""


structref.define_proxy(ModelWork, ModelWorkType, ["model", "work"])
