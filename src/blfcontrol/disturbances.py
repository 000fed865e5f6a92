"""Disturbances: what the world does to the plant, unknown to the controller.

* :class:`TorqueDisturbance` adds a constant torque on chosen joints over ``[start, end)``: a
  pulse, or a step when ``end`` is infinite.
* :class:`PayloadChange` switches the plant's true parameters ``theta`` at ``time`` (a picked-up
  load); the controller keeps adapting with the structure it had.

Both are piecewise constant in time; the simulators split integration at their edges
(:func:`breakpoints`), so no integrator step straddles a jump.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import finite_scalar, vector
from .errors import ConfigurationError
from .models.base import RobotModel

FloatArray = NDArray[np.float64]

__all__ = ["Disturbance", "PayloadChange", "TorqueDisturbance", "breakpoints", "external_torque", "plant_at"]


@dataclass(frozen=True)
class TorqueDisturbance:
    """Torque ``torque`` (N*m, one entry per listed joint) added on ``joints`` during ``[start, end)``.

    ``joints`` are 1-based, as in the paper. ``end = inf`` makes a step.
    """

    joints: tuple[int, ...]
    torque: ArrayLike
    start: float
    end: float = float("inf")

    def __post_init__(self) -> None:
        joints = tuple(int(j) for j in np.atleast_1d(self.joints))
        if not joints:
            raise ConfigurationError("disturbance joints must list at least one joint (1-based)")
        if len(set(joints)) != len(joints):
            raise ConfigurationError(f"disturbance joints {list(joints)} repeat a joint")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(
            self, "torque", vector("disturbance torque", self.torque, len(joints))
        )
        start = finite_scalar("disturbance start", self.start, nonnegative=True)
        end = float(self.end)
        if not end > start:
            raise ConfigurationError(
                f"disturbance end = {end:g} s must be after its start = {start:g} s"
            )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    def check_joints(self, n: int) -> None:
        """Raise unless every joint is in ``1..n``."""
        bad = [j for j in self.joints if not 1 <= j <= n]
        if bad:
            raise ConfigurationError(
                f"disturbance joint {bad[0]} does not exist: the robot has joints 1..{n}"
            )

    def torque_at(self, t: float, n: int) -> FloatArray:
        """The disturbance torque on all ``n`` joints at time ``t``."""
        out = np.zeros(n)
        if self.start <= t < self.end:
            out[[j - 1 for j in self.joints]] = self.torque
        return out


@dataclass(frozen=True)
class PayloadChange:
    """From ``time`` on, the plant's true parameters are ``theta`` (shape ``(p,)``)."""

    time: float
    theta: ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", finite_scalar("payload time", self.time, nonnegative=True))
        object.__setattr__(self, "theta", vector("payload theta", self.theta, broadcast=False))


Disturbance = TorqueDisturbance | PayloadChange


def breakpoints(disturbances: Sequence[Disturbance], t0: float, t1: float) -> list[float]:
    """Sorted times in ``(t0, t1)`` where some disturbance switches."""
    times: set[float] = set()
    for d in disturbances:
        edges = (d.start, d.end) if isinstance(d, TorqueDisturbance) else (d.time,)
        times.update(x for x in edges if t0 < x < t1)
    return sorted(times)


def external_torque(disturbances: Sequence[Disturbance], t: float, n: int) -> FloatArray:
    """Sum of the torque disturbances at ``t``."""
    out = np.zeros(n)
    for d in disturbances:
        if isinstance(d, TorqueDisturbance):
            out += d.torque_at(t, n)
    return out


def plant_at(plant: RobotModel, disturbances: Sequence[Disturbance], t: float) -> RobotModel:
    """The plant in force at ``t``: the last payload change at or before ``t``, else ``plant``."""
    current, when = plant, -np.inf
    for d in disturbances:
        if isinstance(d, PayloadChange) and when < d.time <= t:
            current, when = plant.with_theta(d.theta), d.time
    return current
