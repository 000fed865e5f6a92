"""Baseline controllers behind the same interfaces as the paper's controller.

* The paper's controller **without the barrier** is :class:`~blfcontrol.controllers.BLFController`
  with :class:`~blfcontrol.barriers.ConstantGain` (gain ``K_i / Delta_i^2``, the log barrier's gain
  at ``e = 0``); it needs no class of its own.
* :class:`DCALController`: desired-compensation adaptation law (full state).
* :class:`PDController`: PD with fixed desired compensation (full state).

Both full-state baselines receive the joint velocity ``dq`` explicitly: their type is
:class:`~blfcontrol.controllers.FullStateController`, and their real-time forms take ``step(t, q, dq)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_scalar, spd_matrix, state, vector
from ..errors import ConfigurationError, MeasurementError
from ..trajectories import Trajectory
from .base import ControllerOutput, FullStateController, RealtimeFullStateController, RegressorModel

FloatArray = NDArray[np.float64]

__all__ = ["DCALController", "DCALRealtime", "PDController", "PDRealtime"]


def _check_dims(model: RegressorModel, trajectory: Trajectory) -> None:
    if trajectory.n != model.n:
        raise ConfigurationError(
            f"the trajectory has {trajectory.n} joints but the robot has {model.n}"
        )


def _read_full(n: int, t: float, q: ArrayLike, dq: ArrayLike) -> tuple[FloatArray, FloatArray]:
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    if q.shape != (n,) or dq.shape != (n,):
        raise MeasurementError(f"q and dq must have shape ({n},), got {q.shape} and {dq.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise MeasurementError(f"non-finite measurement at t = {t:.6g} s; the controller state is unchanged")
    return q, dq


@dataclass(frozen=True, eq=False)
class DCALController(FullStateController):
    """Desired compensation adaptation law (Sadegh & Horowitz, IJRR 9(3), 1990).

        r   = de/dt + alpha e
        tau = Y_d theta_hat + K_v r + K_p e + k_n ||e||^2 r
        dtheta_hat/dt = Gamma Y_d^T r

    with ``e = q_d - q`` and ``Y_d`` of Eq. (prop5d). It needs the velocity (``de/dt = dq_d - dq``).

    Parameters
    ----------
    model, trajectory
        As for :class:`~blfcontrol.controllers.BLFController` (only the regressor is used).
    alpha : float or array_like, shape (n,)
        Filtered-error weight, 1/s.
    K_p, K_v : float or array_like, shape (n,)
        Proportional (N*m/rad) and velocity (N*m*s/rad) gains.
    k_n : float
        Nonlinear damping gain (N*m*s/rad^3), >= 0.
    Gamma : array_like, shape (p,) or (p, p)
        Adaptation gain.
    theta_hat0 : array_like, shape (p,), optional
        Initial estimate (zeros by default).
    """

    model: RegressorModel
    trajectory: Trajectory
    alpha: ArrayLike
    K_p: ArrayLike
    K_v: ArrayLike
    Gamma: ArrayLike
    k_n: float = 0.0
    theta_hat0: ArrayLike | None = None

    def __post_init__(self) -> None:
        _check_dims(self.model, self.trajectory)
        n, p = self.model.n, self.model.p
        object.__setattr__(self, "alpha", vector("alpha", self.alpha, n, positive=True))
        object.__setattr__(self, "K_p", vector("K_p", self.K_p, n, positive=True))
        object.__setattr__(self, "K_v", vector("K_v", self.K_v, n, positive=True))
        object.__setattr__(self, "k_n", finite_scalar("k_n", self.k_n, nonnegative=True))
        object.__setattr__(self, "Gamma", spd_matrix("Gamma", self.Gamma, p))
        th0 = np.zeros(p) if self.theta_hat0 is None else self.theta_hat0
        object.__setattr__(self, "theta_hat0", vector("theta_hat0", th0, p, broadcast=False))

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def n_states(self) -> int:
        return self.model.p

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.model.parameter_names)

    def initial_state(self, t0: float, q0: FloatArray) -> FloatArray:
        state("q0", q0, self.n)
        return np.array(self.theta_hat0, dtype=float)

    def _terms(self, t: float, q: FloatArray, dq: FloatArray) -> tuple[FloatArray, ...]:
        qd = self.trajectory(t)
        e = qd.q - q
        r = (qd.dq - dq) + self.alpha * e
        Y_d = self.model.regressor(qd.q, qd.dq, qd.ddq)
        return e, r, Y_d

    def _torque(self, e: FloatArray, r: FloatArray, Y_d: FloatArray, theta_hat: FloatArray) -> FloatArray:
        return Y_d @ theta_hat + self.K_v * r + self.K_p * e + self.k_n * float(e @ e) * r

    def evaluate(self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray) -> ControllerOutput:
        e, r, Y_d = self._terms(t, q, dq)
        return ControllerOutput(self._torque(e, r, Y_d, x), self.Gamma @ (Y_d.T @ r))

    def signals(self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray) -> dict[str, FloatArray]:
        e, r, Y_d = self._terms(t, q, dq)
        nan = np.full(self.n, np.nan)
        return {"e": e, "e_f": nan, "K_e": nan, "theta_hat": x.copy(), "tau_cmd": self._torque(e, r, Y_d, x)}

    def realtime(self) -> DCALRealtime:
        """The sampled-data form (trapezoidal rule on the update law)."""
        return DCALRealtime(self)


class DCALRealtime(RealtimeFullStateController):
    """Sampled DCAL: ``theta_hat`` integrated by the trapezoidal rule between samples."""

    def __init__(self, spec: DCALController) -> None:
        self.spec = spec
        self._st: dict[str, Any] | None = None

    @property
    def n(self) -> int:
        return self.spec.n

    def reset(self, t0: float, q0: ArrayLike, dq0: ArrayLike) -> None:
        q0, dq0 = _read_full(self.n, t0, q0, dq0)
        e, r, Y_d = self.spec._terms(float(t0), q0, dq0)
        th = np.array(self.spec.theta_hat0, dtype=float)
        self._st = {"t": float(t0), "g": self.spec.Gamma @ (Y_d.T @ r), "theta_hat": th, "e": e,
                    "tau": self.spec._torque(e, r, Y_d, th)}

    def step(self, t: float, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        st = self._st
        if st is None:
            raise ConfigurationError("call reset(t0, q0, dq0) before step(t, q, dq)")
        T = float(t) - st["t"]
        if not T >= 0:
            raise ConfigurationError("step time must not decrease")
        q, dq = _read_full(self.n, t, q, dq)
        e, r, Y_d = self.spec._terms(float(t), q, dq)
        g = self.spec.Gamma @ (Y_d.T @ r)
        th = st["theta_hat"] + 0.5 * T * (st["g"] + g)
        tau = self.spec._torque(e, r, Y_d, th)
        self._st = {"t": float(t), "g": g, "theta_hat": th, "e": e, "tau": tau}
        return tau.copy()

    def signals(self) -> dict[str, FloatArray]:
        st = self._st
        if st is None:
            raise ConfigurationError("call reset first")
        nan = np.full(self.n, np.nan)
        return {"e": st["e"].copy(), "e_f": nan, "K_e": nan, "theta_hat": st["theta_hat"].copy(),
                "tau_cmd": st["tau"].copy()}


@dataclass(frozen=True, eq=False)
class PDController(FullStateController):
    """PD control with fixed desired compensation (no adaptation).

        tau = Y_d theta_0 + K_p e + K_d de/dt

    ``theta_0`` is a fixed parameter guess (the scenario's initial estimate); with
    ``theta_0 = theta`` the feed-forward is exact along ``q_d``. It needs the velocity.
    """

    model: RegressorModel
    trajectory: Trajectory
    K_p: ArrayLike
    K_d: ArrayLike
    theta_0: ArrayLike | None = None

    def __post_init__(self) -> None:
        _check_dims(self.model, self.trajectory)
        n, p = self.model.n, self.model.p
        object.__setattr__(self, "K_p", vector("K_p", self.K_p, n, positive=True))
        object.__setattr__(self, "K_d", vector("K_d", self.K_d, n, positive=True))
        th0 = np.zeros(p) if self.theta_0 is None else self.theta_0
        object.__setattr__(self, "theta_0", vector("theta_0", th0, p, broadcast=False))

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def n_states(self) -> int:
        return 0

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.model.parameter_names)

    def initial_state(self, t0: float, q0: FloatArray) -> FloatArray:
        state("q0", q0, self.n)
        return np.zeros(0)

    def torque(self, t: float, q: FloatArray, dq: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(tau, e)`` at the full state ``(q, dq)``."""
        qd = self.trajectory(t)
        e = qd.q - q
        Y_d = self.model.regressor(qd.q, qd.dq, qd.ddq)
        return Y_d @ self.theta_0 + self.K_p * e + self.K_d * (qd.dq - dq), e

    def evaluate(self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray) -> ControllerOutput:
        return ControllerOutput(self.torque(t, q, dq)[0], np.zeros(0))

    def signals(self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray) -> dict[str, FloatArray]:
        tau, e = self.torque(t, q, dq)
        nan = np.full(self.n, np.nan)
        return {"e": e, "e_f": nan, "K_e": nan, "theta_hat": np.array(self.theta_0), "tau_cmd": tau}

    def realtime(self) -> PDRealtime:
        """The sampled-data form (memoryless: the same law at every sample)."""
        return PDRealtime(self)


class PDRealtime(RealtimeFullStateController):
    """Sampled PD with fixed desired compensation."""

    def __init__(self, spec: PDController) -> None:
        self.spec = spec
        self._last: dict[str, FloatArray] | None = None

    @property
    def n(self) -> int:
        return self.spec.n

    def reset(self, t0: float, q0: ArrayLike, dq0: ArrayLike) -> None:
        self.step(t0, q0, dq0)

    def step(self, t: float, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        q, dq = _read_full(self.n, t, q, dq)
        self._last = self.spec.signals(float(t), q, dq, np.zeros(0))
        return self._last["tau_cmd"].copy()

    def signals(self) -> dict[str, FloatArray]:
        if self._last is None:
            raise ConfigurationError("call reset first")
        return {k: v.copy() for k, v in self._last.items()}
