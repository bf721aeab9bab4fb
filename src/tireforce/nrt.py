"""Borrowed array views for the compiled ``run`` loops: no reference-count traffic per row.

numba counts the references of every array a kernel touches (a slice, a row ``Z[i]``, an
argument of a function that calls another function), and each count is an atomic add on
the array's ``meminfo``: with a few hundred per sample they were about half of the batch
path's time (``perf`` on ``predict``: 56 % in ``NRT_incref``/``NRT_decref``). An array
whose ``meminfo`` is null is not counted (numba skips the atomic for null), and neither is
any view taken from it.

:func:`borrowed` gives such a view of an array argument. The contract: the view (and
every view taken from it) must not outlive the call it was made in, i.e. a ``run`` kernel
borrows its arguments, which its caller holds for the whole call, and never returns or
stores a view of them. It never borrows an array it allocates itself (numba frees that
at its last use). The arithmetic is unchanged: the view has the same data, shape and
strides.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def borrowed(typingctx, arr):
    """A view of the array ``arr`` without a reference count (module docstring).

    Parameters
    ----------
    arr : ndarray
        An array the caller holds for as long as the view is used.

    Returns
    -------
    ndarray
        The same data, shape and strides, ``meminfo`` and ``parent`` null.
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(arr)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return arr(arr), codegen


__all__ = ["borrowed"]
