"""Desired joint motions ``q_d(t)`` with their first three time derivatives.

The controller needs ``q_d, dq_d, ddq_d`` for the desired regressor ``Y_d`` of Eq. (prop5d) and
``dddq_d`` for ``dY_d/dt`` in the velocity-free update law, Eq. (hattheta); every trajectory
therefore provides all four. Evaluating at a scalar ``t`` gives ``(n,)`` arrays; at a vector of
times ``t: (N,)`` it gives time-major ``(N, n)`` arrays.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import finite_scalar, vector

FloatArray = NDArray[np.float64]

__all__ = ["DesiredMotion", "SmoothStartSinusoid", "Trajectory", "paper_trajectory"]


class DesiredMotion(NamedTuple):
    """``q_d`` and its first three time derivatives; each ``(n,)`` or ``(N, n)``."""

    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    dddq: FloatArray


class Trajectory(ABC):
    """A desired joint motion, sufficiently smooth for the controller (three derivatives)."""

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @abstractmethod
    def __call__(self, t: float | ArrayLike) -> DesiredMotion:
        """Evaluate ``q_d`` and its derivatives at ``t`` (s)."""


@dataclass(frozen=True)
class SmoothStartSinusoid(Trajectory):
    """Smooth-start sinusoid of Eq. (expdesiredtraj), for any number of joints.

        q_d,i(t) = offset_i + A_i sin(omega_i t) (1 - exp(-c t^3))

    The paper uses ``A = [0.7, 1.2]`` rad, ``omega = 1`` rad/s, ``c = 0.3`` s^-3, ``offset = 0``.
    The factor ``1 - exp(-c t^3)`` and its first two derivatives vanish at ``t = 0``, so the
    motion starts at rest with zero acceleration.

    Parameters
    ----------
    amplitude : array_like, shape (n,)
        ``A_i`` in rad.
    frequency : float or array_like, shape (n,)
        ``omega_i`` in rad/s.
    ramp_rate : float
        ``c`` in s^-3.
    offset : float or array_like, shape (n,)
        Home posture in rad.
    """

    amplitude: ArrayLike
    frequency: ArrayLike = 1.0
    ramp_rate: float = 0.3
    offset: ArrayLike = 0.0
    _uniform_frequency: float | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = vector("trajectory amplitude", self.amplitude, broadcast=False)
        n = a.shape[0]
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "frequency", vector("trajectory frequency", self.frequency, n))
        object.__setattr__(self, "offset", vector("trajectory offset", self.offset, n))
        f = np.asarray(self.frequency)
        uniform = float(f[0]) if np.all(f == f[0]) else None
        object.__setattr__(self, "_uniform_frequency", uniform)
        object.__setattr__(
            self, "ramp_rate", finite_scalar("trajectory ramp_rate", self.ramp_rate, positive=True)
        )

    @property
    def n(self) -> int:
        return int(np.shape(self.amplitude)[0])

    def __call__(self, t: float | ArrayLike) -> DesiredMotion:
        """Eq. (expdesiredtraj) and its derivatives by the product rule, ``f = sin(w t) g(t)``."""
        if isinstance(t, (float, int)):
            return self._at_scalar(float(t))
        t_arr = np.asarray(t, dtype=float)
        tt = t_arr[..., None]  # broadcast time against joints
        c = self.ramp_rate
        w = np.asarray(self.frequency)
        amp = np.asarray(self.amplitude)
        ex = np.exp(-c * tt**3)
        t2 = tt * tt
        # g = 1 - exp(-c t^3) and its derivatives
        g0 = 1.0 - ex
        g1 = 3.0 * c * t2 * ex
        g2 = (6.0 * c * tt - 9.0 * c * c * t2 * t2) * ex
        g3 = (6.0 * c - 54.0 * c * c * t2 * tt + 27.0 * c**3 * t2 * t2 * t2) * ex
        s = np.sin(w * tt)
        co = np.cos(w * tt)
        # derivatives of sin(w t)
        s1, s2, s3 = w * co, -w * w * s, -(w**3) * co
        q = np.asarray(self.offset) + amp * s * g0
        dq = amp * (s1 * g0 + s * g1)
        ddq = amp * (s2 * g0 + 2.0 * s1 * g1 + s * g2)
        dddq = amp * (s3 * g0 + 3.0 * s2 * g1 + 3.0 * s1 * g2 + s * g3)
        return DesiredMotion(q, dq, ddq, dddq)

    def _at_scalar(self, t: float) -> DesiredMotion:
        # Same expressions as __call__ for one time instant: the closed loop calls this hundreds of
        # thousands of times, and scalar math avoids NumPy's per-call overhead on the time factor.
        c = self.ramp_rate
        t2 = t * t
        ex = math.exp(-c * t2 * t)
        g0 = 1.0 - ex
        g1 = 3.0 * c * t2 * ex
        g2 = (6.0 * c * t - 9.0 * c * c * t2 * t2) * ex
        g3 = (6.0 * c - 54.0 * c * c * t2 * t + 27.0 * c**3 * t2 * t2 * t2) * ex
        amp = self.amplitude
        freq = self.frequency
        w = self._uniform_frequency
        if w is not None:
            # common case, one frequency: the per-joint work is four scalings of the amplitude
            sn, co = math.sin(w * t), math.cos(w * t)
            w2 = w * w
            q = self.offset + amp * (sn * g0)  # type: ignore[operator]
            dq = amp * (w * co * g0 + sn * g1)  # type: ignore[operator]
            ddq = amp * (-w2 * sn * g0 + 2.0 * w * co * g1 + sn * g2)  # type: ignore[operator]
            dddq = amp * (-w2 * w * co * g0 - 3.0 * w2 * sn * g1 + 3.0 * w * co * g2 + sn * g3)  # type: ignore[operator]
            return DesiredMotion(q, dq, ddq, dddq)
        wt = freq * t
        sn_a, co_a = amp * np.sin(wt), amp * np.cos(wt)  # type: ignore[operator]
        f2 = freq * freq
        q = self.offset + sn_a * g0  # type: ignore[operator]
        dq = freq * co_a * g0 + sn_a * g1
        ddq = -f2 * sn_a * g0 + 2.0 * freq * co_a * g1 + sn_a * g2
        dddq = -f2 * freq * co_a * g0 - 3.0 * f2 * sn_a * g1 + 3.0 * freq * co_a * g2 + sn_a * g3
        return DesiredMotion(q, dq, ddq, dddq)


def paper_trajectory() -> SmoothStartSinusoid:
    """The desired trajectory of the paper's simulation, Eq. (expdesiredtraj)."""
    return SmoothStartSinusoid(amplitude=[0.7, 1.2], frequency=1.0, ramp_rate=0.3)
