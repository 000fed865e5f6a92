"""Exact discretizations used by the sampled-data controllers.

The filter of Eqs. (ef)-(wdot) is, after substituting ``e_f = w - k e``, a stable first-order
linear system per joint driven by the measured error:

    dw/dt = -(k + 1) w + u,     u = (k^2 + K_e(e)) e.                        (from Eq. (wdot))

``e_f = w - k e`` is a small difference of two large terms (``k e`` is ~80 times ``e_f`` in the
paper's run), so ``w`` must be propagated to second order or better: a first-order rule (Euler,
or exact with ``u`` held) leaves an error ~ ``(k^2 + K_e) e T / 2`` in ``w``, which lands at once
in ``e_f`` and in the torque. Between two samples we take ``u`` linear (first-order hold) and
propagate ``w`` exactly for that input:

    w_{j+1} = a w_j + c0 u_j + c1 u_{j+1},          a = exp(-lam T),  lam = k + 1,
    c1 = (1/lam) [ (1 - a) - (1 - a (1 + lam T)) / (lam T) ],   c0 = (1 - a)/lam - c1,

which is causal (``u_{j+1}`` is known once ``q_{j+1}`` is read) and second-order accurate. It
reduces to the trapezoidal rule as ``lam T -> 0``.
"""

from __future__ import annotations

import math

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["FILTER_METHODS", "cached_weights_kernel", "filter_step_kernel", "filter_weights_kernel", "foh_weights",
           "weighted_step_kernel", "zoh_weights"]

#: Sampled-data rules for Eq. (wdot), by kernel id (the index).
FILTER_METHODS: tuple[str, ...] = ("foh", "zoh", "euler")
FOH, ZOH, EULER = 0, 1, 2

# Coefficients of f(x)/x = (1 - e^{-x}(1 + x))/x = sum_{m>=2} (-1)^m (m - 1)/m! x^(m-1), used
# where the closed form cancels catastrophically (x < 0.02: eight terms reach 1e-17 relative).
_SERIES = np.array([(-1) ** m * (m - 1) / float(np.prod(np.arange(1, m + 1))) for m in range(2, 10)])


def _f_over_x(x: FloatArray) -> FloatArray:
    x = np.asarray(x, dtype=float)
    direct = np.empty_like(x)
    small = x < 0.02
    big = ~small
    xb = x[big]
    direct[big] = (-np.expm1(-xb) - xb * np.exp(-xb)) / xb
    xs = x[small]
    powers = np.stack([xs ** (m - 1) for m in range(2, 10)])
    direct[small] = _SERIES @ powers if xs.size else xs
    return direct


def foh_weights(lam: FloatArray, T: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(a, c0, c1)`` of the exact first-order-hold step of ``dw/dt = -lam w + u`` over ``T``."""
    x = lam * T
    a = np.exp(-x)
    one_minus_a = -np.expm1(-x)
    c1 = (one_minus_a - _f_over_x(x)) / lam
    c0 = one_minus_a / lam - c1
    return a, c0, c1


def zoh_weights(lam: FloatArray, T: float) -> tuple[FloatArray, FloatArray]:
    """``(a, b)`` of the exact zero-order-hold step ``w_{j+1} = a w_j + b u_j`` (first order in u)."""
    x = lam * T
    return np.exp(-x), -np.expm1(-x) / lam


# -- compiled twins (tests/test_kernels.py holds them to the NumPy forms above) ------------------
@njit(cache=True)
def _f_over_x_kernel(x):  # noqa: ANN001, ANN201
    """Twin of :func:`_f_over_x` for one value."""
    if x < 0.02:
        s = 0.0
        fact = 1.0
        for m in range(2, 10):
            fact *= m
            sign = 1.0 if m % 2 == 0 else -1.0
            s += sign * (m - 1) / fact * x ** (m - 1)
        return s
    return (-math.expm1(-x) - x * math.exp(-x)) / x


@njit(cache=True, inline="always")
def filter_weights_kernel(method, lam, T):  # noqa: ANN001, ANN201
    """``(a, c0, c1)`` of :func:`foh_weights` (FOH) or ``(a, b, 0)`` of :func:`zoh_weights`
    (ZOH) for one joint; forward Euler has none (``(nan, nan, nan)``)."""
    x = lam * T
    if method == FOH:
        one_m_a = -math.expm1(-x)
        c1 = (one_m_a - _f_over_x_kernel(x)) / lam
        c0 = one_m_a / lam - c1
        return math.exp(-x), c0, c1
    if method == ZOH:
        return math.exp(-x), -math.expm1(-x) / lam, 0.0
    return np.nan, np.nan, np.nan


@njit(cache=True, inline="always")
def weighted_step_kernel(method, a, c0, c1, lam, T, w, u_prev, u):  # noqa: ANN001, ANN201
    """``w`` one sample of ``T`` later for ``dw/dt = -lam w + u`` with the weights of
    :func:`filter_weights_kernel`: exact for ``u`` linear between samples (FOH), exact for ``u``
    held (ZOH), or forward Euler (no weights)."""
    if method == FOH:
        return a * w + c0 * u_prev + c1 * u
    if method == ZOH:
        return a * w + c0 * u_prev
    return w + T * (u_prev - lam * w)


@njit(cache=True)
def filter_step_kernel(method, lam, T, w, u_prev, u):  # noqa: ANN001, ANN201
    """``w`` one sample of ``T`` later for ``dw/dt = -lam w + u`` (:func:`weighted_step_kernel`
    with the weights computed for this ``T``)."""
    a, c0, c1 = filter_weights_kernel(method, lam, T)
    return weighted_step_kernel(method, a, c0, c1, lam, T, w, u_prev, u)


@njit(cache=True, inline="always")
def cached_weights_kernel(method, k, T, keys, W, fill):  # noqa: ANN001, ANN201
    """The row of ``W (2, n, 3)`` that holds :func:`filter_weights_kernel` of every joint
    (``lam_i = k_i + 1``) for the period ``T``: a two-entry cache keyed on ``T`` exactly
    (``keys (2,)``, NaN: empty; ``fill (1,)`` the entry a miss overwrites next), so the values are
    those computed for this ``T``, bit for bit. The periods of a sampled loop, ``t_{j+1} - t_j`` in
    floating point, alternate between two values (a one-entry cache missed 2 samples in 3, this
    one 3 in 10 000), and the weights' four exponentials were a tenth of a sample's time."""
    if keys[0] == T:
        return 0
    if keys[1] == T:
        return 1
    r = fill[0]
    fill[0] = 1 - r
    keys[r] = T
    for i in range(k.shape[0]):
        W[r, i, 0], W[r, i, 1], W[r, i, 2] = filter_weights_kernel(method, k[i] + 1.0, T)
    return r
