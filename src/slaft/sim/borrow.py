"""Borrowed views: the loop's arrays without numba's reference counts.

numba counts the references to every array a compiled function holds: an atomic increment
when a variable takes an array (an inlined function's parameter, a field of a tuple it
receives) and an atomic decrement when it dies.  Across the kernel calls of the loop's stage
numba's pruner cannot remove those pairs, and they were half of a small run's compiled time
(docs/performance.md, "Borrowed views").  :func:`borrow` returns the same arrays (same data,
shape and type) with no meminfo, so numba counts nothing for them (a reference count on a
null meminfo is a no-op), of an array or of every array in a (named) tuple, nested; other
values pass through.  It is a numba intrinsic: its code is the copy of the array structs,
the strides of a C-contiguous array made from its shape (as ``numba.carray`` makes them, so
that LLVM sees them as products of the shape rather than values loaded from the caller).

A borrowed view is valid only while its owner is alive: the loop borrows its arguments (the
caller holds them for the whole call) once, and the arrays it allocates at each use, from a
variable that the loop itself keeps using (so numba keeps the owner until the loop ends).
A borrowed array must not leave the compiled code (returned to Python it has no owner).
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

__all__ = ["borrow"]


def _borrowed(context: Any, builder: Any, ty: types.Type, value: Any) -> Any:
    """The LLVM value of ``value`` (numba type ``ty``) with every array's meminfo and
    parent null."""
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value=value)
        shape = cgutils.unpack_tuple(builder, ary.shape, ty.ndim)
        strides = cgutils.unpack_tuple(builder, ary.strides, ty.ndim)
        if ty.layout == "C" and ty.ndim > 0:  # C-contiguous: strides from the shape
            size = context.get_abi_sizeof(context.get_data_type(ty.dtype))
            strides = [context.get_constant(types.intp, size)]
            for k in range(ty.ndim - 1, 0, -1):
                strides.insert(0, builder.mul(strides[0], shape[k]))
        out = context.make_array(ty)(context, builder)
        populate_array(out, data=ary.data, shape=shape, strides=strides,
                       itemsize=ary.itemsize, meminfo=None)  # fmt: skip
        return out._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, t in enumerate(ty):
            item = _borrowed(context, builder, t, builder.extract_value(value, i))
            value = builder.insert_value(value, item, i)
    return value


@intrinsic
def borrow(typingctx: Any, x: types.Type) -> Any:
    """``x`` with every array replaced by a view of the same memory that holds no reference
    to it (compiled code only)."""

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return _borrowed(context, builder, sig.args[0], args[0])

    return x(x), codegen
