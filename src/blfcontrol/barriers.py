"""Barrier gains ``K_e(e)`` and their Lyapunov terms.

A barrier keeps joint ``i``'s tracking error inside ``|e_i| < Delta_i``, Eq. (obj): its gain
``K_e = diag(k_e,i(e_i))`` multiplies ``e`` in the filter, Eq. (wdot), and in the torque, Eq. (tau),
and its potential ``P(e) = sum_i P_i(e_i)`` is the barrier term of the Lyapunov function. Every
barrier satisfies ``dP_i/de_i = k_e,i(e_i) e_i``, which is Eq. (Keln2) and what makes the cross
terms of Eq. (dotVlBound2) cancel.

Shapes: ``e: (n,)`` or ``(N, n)``; ``gain`` returns the diagonal of ``K_e`` with the shape of
``e``; ``potential`` sums over joints (the last axis).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import bound_vector, vector
from .errors import ConfigurationError

FloatArray = NDArray[np.float64]

__all__ = [
    "Barrier",
    "ConstantGain",
    "LogBarrier",
    "ScaledTanBarrier",
    "TanBarrier",
    "check_inside_bound",
]

#: Fraction of ``Delta`` at which :meth:`Barrier.safe_gain` holds the gain (see there).
SAFE_GAIN_FRACTION = 0.999


def check_inside_bound(e0: FloatArray, Delta: FloatArray, *, what: str = "initial error") -> None:
    """Raise :class:`ConfigurationError` when some ``|e0_i| >= Delta_i``, naming the joint.

    The barrier of Eq. (Vl) is defined only for ``|e_i| < Delta_i``; Theorem 1 needs the initial
    error inside the bound.
    """
    e0 = np.asarray(e0, dtype=float)
    Delta = np.asarray(Delta, dtype=float)
    bad = np.flatnonzero(np.abs(e0) >= Delta)
    if bad.size:
        i = int(bad[0])
        raise ConfigurationError(
            f"{what} of joint {i + 1} is {np.rad2deg(e0[i]):.4g} deg, on or outside the bound "
            f"Delta = {np.rad2deg(Delta[i]):.4g} deg (by {np.rad2deg(abs(e0[i]) - Delta[i]):.3g} deg): "
            "the barrier is undefined there; enlarge Delta or start closer to q_d(0)"
        )


def _validate_delta_and_K(barrier: Barrier) -> None:
    """Store validated ``Delta`` and ``K`` (one gain per bound) on a frozen barrier."""
    d = bound_vector("Delta", barrier.Delta, broadcast=False)
    object.__setattr__(barrier, "Delta", d)
    object.__setattr__(barrier, "K", vector("K", barrier.K, d.shape[0], positive=True))  # type: ignore[attr-defined]


def _tan_term(e: FloatArray, Delta: FloatArray) -> FloatArray:
    """``tan(pi/2 * e^2 / Delta^2)``, the common factor of Eqs. (Ketr) and (Vt)."""
    return np.tan(0.5 * np.pi * (e * e) / (Delta * Delta))


class Barrier(ABC):
    """Error-dependent gain with its Lyapunov term, defined for ``|e_i| < Delta_i``."""

    Delta: FloatArray

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.Delta.shape[0])

    @property
    def bounded(self) -> bool:
        """True when the gain is defined only inside ``|e_i| < Delta_i`` (so a start outside is
        refused); false for :class:`ConstantGain`."""
        return True

    def check_start(self, e0: FloatArray) -> None:
        """Raise :class:`ConfigurationError` if a controller cannot start at the error ``e0``."""
        if self.bounded:
            check_inside_bound(e0, np.asarray(self.Delta))

    @abstractmethod
    def gain(self, e: FloatArray) -> FloatArray:
        """Diagonal of ``K_e(e)``."""

    @abstractmethod
    def potential(self, e: FloatArray) -> FloatArray:
        """Barrier term of the Lyapunov function, summed over joints."""

    def safe_gain(self, e: FloatArray) -> FloatArray:
        """``K_e`` that stays a finite, positive stiffness for every ``e``, for sampled loops.

        Inside ``|e_i| <= 0.999 Delta_i`` it equals :meth:`gain`. Beyond that, where a sampled
        error can land (sampling, saturation, disturbances) and where the log gain of Eq. (Keln)
        would change sign and the tangent gain of Eq. (Ketr) would wrap around, the gain is held at
        its value at ``|e_i| = 0.999 Delta_i``: never positive feedback, never NaN or inf.
        """
        lim = self.Delta * SAFE_GAIN_FRACTION
        return self.gain(np.minimum(np.abs(e), lim))

    def gain_at_zero(self) -> FloatArray:
        """Diagonal of ``K_e(0)``: the small-error stiffness of the barrier."""
        return self.gain(np.zeros(self.n))


@dataclass(frozen=True)
class LogBarrier(Barrier):
    """Logarithmic barrier of the paper.

        k_e,i = K_i / (Delta_i^2 - e_i^2)                              Eq. (Keln)
        P_i   = K_i / 2 * ln(Delta_i^2 / (Delta_i^2 - e_i^2))          Eq. (Vl), third term

    Parameters
    ----------
    Delta : array_like, shape (n,)
        Bounds ``Delta_i > 0`` in rad.
    K : float or array_like, shape (n,)
        Gains ``K_i > 0``. Theorem 1 asks for ``min K_i >= max Delta_i^2``.
    """

    Delta: ArrayLike
    K: ArrayLike

    def __post_init__(self) -> None:
        _validate_delta_and_K(self)

    def gain(self, e: FloatArray) -> FloatArray:
        """Eq. (Keln)."""
        d2 = self.Delta * self.Delta
        return self.K / (d2 - e * e)

    def potential(self, e: FloatArray) -> FloatArray:
        """Third term of Eq. (Vl)."""
        d2 = self.Delta * self.Delta
        # log1p keeps full relative precision for small e (where ln(d2/(d2-e^2)) ~ e^2/d2).
        return np.sum(-0.5 * self.K * np.log1p(-(e * e) / d2), axis=-1)


@dataclass(frozen=True)
class TanBarrier(Barrier):
    """Tangent barrier of the paper's Remark, literally as written.

        k_e,i = 1 + tan^2(pi/2 * e_i^2 / Delta_i^2)                    Eq. (Ketr)
        P_i   = Delta_i^2 / pi * tan(pi/2 * e_i^2 / Delta_i^2)         Eq. (Vt)

    Its gain is 1 at ``e = 0`` (no ``K_i``), so with the paper's other gains it is far softer
    than the log barrier near the origin.
    """

    Delta: ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "Delta", bound_vector("Delta", self.Delta, broadcast=False))

    def gain(self, e: FloatArray) -> FloatArray:
        """Eq. (Ketr)."""
        tn = _tan_term(e, self.Delta)
        return 1.0 + tn * tn

    def potential(self, e: FloatArray) -> FloatArray:
        """Eq. (Vt)."""
        return np.sum(self.Delta * self.Delta / np.pi * _tan_term(e, self.Delta), axis=-1)


@dataclass(frozen=True)
class ScaledTanBarrier(Barrier):
    """Tangent barrier scaled to the log barrier's small-error gain.

        k_e,i = K_i / Delta_i^2 * sec^2(pi/2 * e_i^2 / Delta_i^2)
        P_i   = K_i / pi * tan(pi/2 * e_i^2 / Delta_i^2)

    ``dP_i/de_i = k_e,i e_i`` as Eq. (Keln2) requires; at ``e = 0`` the gain is ``K_i / Delta_i^2``,
    the same as :class:`LogBarrier`'s, so the two differ only in how they stiffen near the bound.
    """

    Delta: ArrayLike
    K: ArrayLike

    def __post_init__(self) -> None:
        _validate_delta_and_K(self)

    def gain(self, e: FloatArray) -> FloatArray:
        tn = _tan_term(e, self.Delta)
        return self.K / (self.Delta * self.Delta) * (1.0 + tn * tn)

    def potential(self, e: FloatArray) -> FloatArray:
        return np.sum(self.K / np.pi * _tan_term(e, self.Delta), axis=-1)


@dataclass(frozen=True)
class ConstantGain(Barrier):
    """No barrier: the constant gain ``K_i / Delta_i^2``, the log barrier's gain at ``e = 0``.

        k_e,i = K_i / Delta_i^2,     P_i = K_i / (2 Delta_i^2) * e_i^2

    With it, the paper's controller becomes the plain filter-based adaptive output-feedback
    controller (a quadratic Lyapunov term, no bound enforced); ``Delta`` only scales the gain.
    """

    Delta: ArrayLike
    K: ArrayLike

    @property
    def bounded(self) -> bool:
        return False

    def __post_init__(self) -> None:
        _validate_delta_and_K(self)

    def gain(self, e: FloatArray) -> FloatArray:
        return np.broadcast_to(self.K / (self.Delta * self.Delta), np.shape(e)).copy()

    def potential(self, e: FloatArray) -> FloatArray:
        return np.sum(0.5 * self.K / (self.Delta * self.Delta) * e * e, axis=-1)

    def safe_gain(self, e: FloatArray) -> FloatArray:
        return self.gain(e)
