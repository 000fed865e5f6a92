"""Named parameter and state records for the compiled kernels (NumPy structured scalars), and
:func:`borrowed`, how the compiled loops hold the arrays they are given."""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from . import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["borrowed", "copy_into", "new_record", "new_struct", "own_kernel"]


def new_struct(dtype: np.dtype) -> np.ndarray:
    """A zeroed array of one ``dtype`` record: what a kernel called once a sample takes (Numba
    takes an array from Python several times faster than a record scalar)."""
    return np.zeros(1, dtype=dtype)


def new_record(dtype: np.dtype) -> np.record:
    """A zeroed record of ``dtype`` with attribute access (``r.k``, ``r.theta_hat``), which the
    compiled kernels take by reference: what they write lands in it."""
    return np.zeros(1, dtype=dtype).view(np.recarray)[0]


def own_kernel(obj: object) -> int | None:
    """The compiled form's id that ``obj``'s own class declares (``kernel``), or ``None``.

    Only a class's own declaration counts: a subclass that overrides the equations (``gain``,
    ``__call__``, ``regressor``) without declaring a compiled form of its own must not run on its
    parent's kernel.
    """
    return vars(type(obj)).get("kernel")


@njit(cache=True, inline="always")
def copy_into(dst, src):  # noqa: ANN001, ANN201
    """``dst[:] = src`` for 1-D arrays of one length, element by element. Numba compiles an array
    assignment with a shape check that raises with the shapes in its message, and that error's
    string formatting took ~2-3 s of a loop's first compile; the loops' copies have equal shapes
    by construction."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@intrinsic
def borrowed(typingctx, array):  # noqa: ANN001, ANN201, ARG001
    """Inside compiled code: ``array`` without its reference count (the same data, shape and
    strides; no owner), for a loop that only reads and writes it while its caller holds it.

    Numba counts the references of every array it was given with an atomic add and subtract each
    time the array is bound to a new name: each argument of an inlined kernel, each call. In the
    compiled loops those pairs were a quarter to a third of all the time (a profile: two
    instructions, the atomics of ``NRT_incref``/``NRT_decref``). A borrowed array's count is no
    count at all, so each of those is a test of a null pointer. Numba has no such option (its
    reference-count pruning removes pairs only within simple control flow), hence this intrinsic.
    The caller must keep the original alive while the borrowed array is used: never return one,
    nor keep it past the call.
    """
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        src = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        dst = cgutils.create_struct_proxy(signature.return_type)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = ir.Constant(dst.meminfo.type, None)
        dst.parent = ir.Constant(dst.parent.type, None)
        return dst._getvalue()

    return array(array), codegen
