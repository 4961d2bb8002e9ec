"""Calling a numba kernel without numba's per-call type dispatch.

A call of a numba dispatcher first types every argument and looks up the machine code for those types:
about 0.1 us per array argument, 1-3 us for a kernel of a dozen arrays or a ``LinkModel`` (a named tuple
is typed field by field, in Python). A block that calls the same kernel with the same argument types
at every step resolves the machine code once (``entry_point``) and calls it directly.
"""

from __future__ import annotations

from typing import Any, Callable


def entry_point(kernel, *args: Any) -> Callable:
    """The compiled ``kernel`` (a numba dispatcher) for the types of ``args``, loaded from numba's cache
    or compiled as the first call with such arguments would be. The caller must pass arguments of
    exactly these types (float64 arrays of the same dimensions and layout, the same named-tuple type):
    the entry point does not check them."""
    return kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))
