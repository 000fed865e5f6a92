"""Named parameter and state records for the compiled kernels (NumPy structured scalars)."""

from __future__ import annotations

import numpy as np

__all__ = ["new_record", "new_struct", "own_kernel"]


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
