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
from . import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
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


# -- compiled forms: the disturbances packed as tables, and the twins of the functions above -----
def kernel_tables(disturbances: Sequence[Disturbance], n_params: int) -> tuple[FloatArray, FloatArray]:
    """``(pulses, payloads)``: rows ``[joint (0-based), torque, start, end]`` of the torque
    disturbances and ``[time, theta (p)]`` of the payload changes."""
    pulses = np.array([[j - 1, tq, d.start, d.end] for d in disturbances if isinstance(d, TorqueDisturbance)
                       for j, tq in zip(d.joints, d.torque)], dtype=float).reshape(-1, 4)
    payloads = np.array([[d.time, *d.theta] for d in disturbances if isinstance(d, PayloadChange)],
                        dtype=float).reshape(-1, 1 + n_params)
    return pulses, payloads


@njit(cache=True, inline="always")
def next_switch_kernel(pulses, payloads, a, b):  # noqa: ANN001, ANN201
    """The first switching time in ``(a, b)``, else ``b`` (twin of :func:`breakpoints`)."""
    for r in range(pulses.shape[0]):
        for edge in (pulses[r, 2], pulses[r, 3]):
            if a < edge < b:
                b = edge
    for r in range(payloads.shape[0]):
        if a < payloads[r, 0] < b:
            b = payloads[r, 0]
    return b


@njit(cache=True, inline="always")
def external_torque_kernel(pulses, t, out):  # noqa: ANN001, ANN201
    """Twin of :func:`external_torque` into ``out (n,)``."""
    out[:] = 0.0
    for r in range(pulses.shape[0]):
        if pulses[r, 2] <= t < pulses[r, 3]:
            out[int(pulses[r, 0])] += pulses[r, 1]


@njit(cache=True, inline="always")
def theta_at_kernel(payloads, theta0, t, out):  # noqa: ANN001, ANN201
    """The plant's parameters in force at ``t`` into ``out (p,)`` (twin of :func:`plant_at`)."""
    best = -np.inf
    row = -1
    for r in range(payloads.shape[0]):
        if best < payloads[r, 0] <= t:
            best = payloads[r, 0]
            row = r
    for c in range(out.shape[0]):
        out[c] = theta0[c] if row < 0 else payloads[row, 1 + c]
