"""Actuators: what stands between the commanded torque and the plant.

The simulator keeps both signals: ``tau_cmd`` (the controller's Eq. (tau)) and ``tau`` (what the
actuator applies to the plant, Eq. (model)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import finite_scalar, vector

FloatArray = NDArray[np.float64]

__all__ = ["IdealActuator", "TorqueSaturation"]


@dataclass(frozen=True)
class IdealActuator:
    """Applies the commanded torque unchanged."""

    def apply(self, tau_cmd: FloatArray) -> FloatArray:
        """Applied torque ``tau = tau_cmd``."""
        return tau_cmd

    def limit_for(self, n: int) -> FloatArray:
        """Per-joint torque limit (infinite)."""
        return np.full(n, np.inf)


@dataclass(frozen=True)
class TorqueSaturation:
    """Per-joint torque limit: ``tau_i = clip(tau_cmd,i, -limit_i, limit_i)``.

    Parameters
    ----------
    limit : float or array_like, shape (n,)
        Positive limits in N*m; a scalar applies to every joint. The paper saturates at 10 N*m.
    """

    limit: ArrayLike

    def __post_init__(self) -> None:
        if np.ndim(self.limit) == 0:
            lim: float | FloatArray = finite_scalar("torque limit", self.limit, positive=True)
        else:
            lim = vector("torque limit", self.limit, positive=True)
        object.__setattr__(self, "limit", lim)

    def apply(self, tau_cmd: FloatArray) -> FloatArray:
        """Applied torque, saturated per joint."""
        lim = np.asarray(self.limit)
        return np.minimum(np.maximum(tau_cmd, -lim), lim)

    def limit_for(self, n: int) -> FloatArray:
        """Per-joint torque limit, shape ``(n,)``."""
        return vector("torque limit", self.limit, n)
