"""Borrowed array views for numba's hot loops (no reference counting).

numba counts references to every array a compiled function binds: each view, each argument
of an inlined function, each array taken from a tuple is an atomic increment and decrement
of the array's memory record. In a loop that runs millions of times (the runout's visits)
these atomics cost more than the arithmetic, and numba's reference-count pruning cannot
remove them once the loop body has branches and inner loops. :func:`borrowed` gives a view
of an array without a memory record: numba skips its reference counting (a null check).
The view is only valid while the array it borrows from is alive, so borrow only arrays that
a caller keeps (arguments) for the duration of the call, never a local that may be freed.
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar, cast

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_A = TypeVar("_A")


class _Borrow(Protocol):
    def __call__(self, arr: _A, /) -> _A: ...


def _borrowed(typingctx: Any, arr: types.Array) -> Any:
    """``arr`` itself (same data, shape and strides) without its memory record (NRT meminfo):
    a view whose binding costs no atomic reference counting. Valid while ``arr`` lives."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        src = context.make_array(arr)(context, builder, args[0])
        dst = context.make_array(arr)(context, builder)
        for name in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = ir.Constant(dst.meminfo.type, None)
        return dst._getvalue()

    return arr(arr), codegen


#: ``borrowed(a)`` in numba-compiled code: ``a`` without reference counting (see above).
borrowed = cast(_Borrow, intrinsic(_borrowed))


__all__ = ["borrowed"]
