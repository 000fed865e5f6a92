"""The paper's controller: barrier-Lyapunov, filter-based, adaptive output feedback.

The equations themselves (NumPy and compiled) are in :mod:`blfcontrol.controllers.equations`;
the sampled-data form is :class:`~blfcontrol.controllers.blf_realtime.BLFRealtime`.

Equations (labels of the paper's source):

    e     = q_d - q                                                        Eq. (e)
    e_f   = -k e + w                                                       Eq. (ef)
    dw/dt = -(k + 1) e_f - k e + K_e e,          w(0) = k e(0)             Eq. (wdot)
    tau   = Y_d theta_hat + K_e e - k e_f                                  Eq. (tau)
    theta_hat(t) = theta_hat(0) + Gamma [ int_0^t Y_d^T (e_f + e) ds
                   + Y_d^T(t) e(t) - Y_d^T(0) e(0) - int_0^t (dY_d^T/ds) e ds ]   Eq. (hattheta)

with ``K_e = K_e(e)`` of a :mod:`~blfcontrol.barriers` barrier, Eq. (Keln) or (Ketr), and
``Y_d = Y(q_d, dq_d, ddq_d)`` of Eq. (prop5d). ``k`` is a positive gain per joint (the paper's
simulation uses ``k = diag(80, 20)``); diagonal ``k`` commutes with the identity, so every step of
the paper's derivation holds with ``k`` a diagonal matrix.

The paper writes Eq. (hattheta) for ``theta_hat(0) = 0`` and ``Y_d(0)^T e(0) = 0``; the general form
above holds for any start and still differentiates to Eq. (uRule), ``dtheta_hat/dt = Gamma Y_d^T eta``,
with ``eta = de/dt + e + e_f`` of Eq. (eta) -- without the velocity ever being used.

State vector ``x = [w (n), rho (p)]`` where

    rho(t) = -Y_d^T(0) e(0) + int_0^t [ Y_d^T (e_f + e) - (dY_d^T/ds) e ] ds,

so that ``theta_hat = theta_hat(0) + Gamma (rho + Y_d^T e)``: the constant ``-Y_d^T(0) e(0)`` of the
general form is folded into ``rho(0)``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import spd_matrix, state, vector
from ..barriers import AsymmetricLogBarrier, Barrier, LogBarrier, check_barrier
from ..errors import ConfigurationError, GainConditionWarning
from ..trajectories import Trajectory
from .guarantees import ConstantBound
from .base import ControllerOutput, OutputFeedbackController, RealtimeController, RegressorModel
from .equations import (
    ADAPTATION_FORMS,
    adaptation_integrand,
    control_torque,
    filter_input,
    filter_output,
    filter_rate,
    initial_rho,
    parameter_estimate,
)

from .blf_realtime import BLFRealtime  # noqa: E402,F401 -- re-exported: its home before it had a module

FloatArray = NDArray[np.float64]

Adaptation = Literal["stieltjes", "stieltjes_trapezoid", "derivative"]

__all__ = [
    "ADAPTATION_FORMS",
    "BLFController",
    "BLFRealtime",
    "BLFSignals",
    "adaptation_integrand",
    "control_torque",
    "filter_input",
    "normalized_gamma",
    "filter_output",
    "filter_rate",
    "parameter_estimate",
]


def normalized_gamma(
    model: RegressorModel, trajectory: Trajectory, gamma: float, *, horizon: float, samples: int = 2001
) -> FloatArray:
    """Diagonal adaptation gain ``Gamma_j = gamma / <||Y_d,j||^2>``, shape ``(p,)``.

    ``<||Y_d,j||^2>`` is the mean squared norm of column ``j`` of the desired regressor along the
    trajectory over ``[0, horizon]``. With many base parameters of very different scales (a URDF
    arm), one scalar ``Gamma`` adapts the large ones too slowly or the small ones unstably; this
    scaling gives every parameter the same adaptation rate per unit of excitation. Columns with
    no excitation along the trajectory get the gain of the weakest excited column.
    """
    ts = np.linspace(0.0, horizon, samples)
    m = trajectory(ts)
    power = np.zeros(model.p)
    for i in range(samples):
        Y = model.regressor(m.q[i], m.dq[i], m.ddq[i])
        power += np.sum(Y * Y, axis=0)
    power /= samples
    floor = 1e-6 * float(power.max()) if power.max() > 0 else 1.0
    return gamma / np.maximum(power, floor)


class BLFSignals(NamedTuple):
    """Every signal of one controller evaluation (each ``(n,)`` unless noted)."""

    e: FloatArray
    e_f: FloatArray
    K_e: FloatArray
    theta_hat: FloatArray  #: (p,)
    tau: FloatArray
    dw: FloatArray
    drho: FloatArray  #: (p,)


@dataclass(frozen=True, eq=False)
class BLFController(OutputFeedbackController):
    """Position-constrained adaptive output-feedback controller of the paper.

    Parameters
    ----------
    model : RegressorModel
        The robot's structure: only ``regressor`` and ``regressor_dot`` are used, never ``theta``.
    trajectory : Trajectory
        Desired motion ``q_d`` with three derivatives.
    barrier : Barrier
        ``K_e(e)`` and the bound ``Delta``; :class:`~blfcontrol.barriers.LogBarrier` is the paper's.
    k : float or array_like, shape (n,)
        Filter/damping gain ``k > 0`` per joint, Eqs. (ef), (wdot), (tau).
    Gamma : array_like, shape (p,) or (p, p)
        Adaptation gain, diagonal (a vector) or full symmetric positive definite.
    theta_hat0 : array_like, shape (p,), optional
        Initial estimate ``theta_hat(0)``; zeros by default (as in the paper).

    Warns
    -----
    GainConditionWarning
        When a log barrier has ``min K_i < max Delta_i^2``, Theorem 1's condition.
    """

    model: RegressorModel
    trajectory: Trajectory
    barrier: Barrier
    k: ArrayLike
    Gamma: ArrayLike
    theta_hat0: ArrayLike | None = None
    #: This class's equations have a compiled form (:mod:`blfcontrol.controllers.blf_core`); a
    #: subclass that changes them must not inherit it (see :func:`~blfcontrol._kernel_records.own_kernel`).
    kernel: ClassVar[int | None] = 0
    #: Eq. (Vl) is computed along its runs.
    has_lyapunov: ClassVar[bool] = True

    @property
    def guarantee(self) -> ConstantBound | None:
        """The barrier's bound, ``-Delta_lower < e < Delta_upper`` (Eq. (obj)), or ``None`` for the
        no-barrier gain (it promises nothing)."""
        b = self.barrier
        return ConstantBound(b.lower, b.upper) if b.bounded else None

    def idle_signals(self, e: FloatArray) -> dict[str, FloatArray]:
        """Before it starts: as the base class, with the barrier gain of the true error."""
        return super().idle_signals(e) | {"K_e": np.asarray(self.barrier.safe_gain(e), float)}

    def __post_init__(self) -> None:
        n, p = self.model.n, self.model.p
        check_barrier(self.barrier)
        if self.trajectory.n != n:
            raise ConfigurationError(
                f"the trajectory has {self.trajectory.n} joints but the robot has {n}; "
                "give one trajectory entry per joint"
            )
        if self.barrier.n != n:
            raise ConfigurationError(
                f"the barrier has {self.barrier.n} bounds Delta but the robot has {n} joints; "
                "give one Delta per joint"
            )
        object.__setattr__(self, "k", vector("k", self.k, n, positive=True))
        object.__setattr__(self, "Gamma", spd_matrix("Gamma", self.Gamma, p))
        th0 = np.zeros(p) if self.theta_hat0 is None else self.theta_hat0
        object.__setattr__(self, "theta_hat0", vector("theta_hat0", th0, p, broadcast=False))
        if isinstance(self.barrier, (LogBarrier, AsymmetricLogBarrier)):
            K = np.asarray(self.barrier.K)
            # Delta of an asymmetric barrier is the larger side: the condition with it is Theorem 1's
            d2max = float(np.max(np.asarray(self.barrier.Delta) ** 2))
            if float(np.min(K)) < d2max:
                warnings.warn(
                    f"min K_i = {float(np.min(K)):.4g} < max Delta_i^2 = {d2max:.4g}: Theorem 1's "
                    "condition min K_i >= max Delta_i^2 is not met, so its guarantee does not apply; "
                    "raise K or tighten Delta",
                    GainConditionWarning,
                    stacklevel=3,
                )

    # -- protocol ----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.model.n

    @property
    def p(self) -> int:
        return self.model.p

    @property
    def n_states(self) -> int:
        return self.model.n + self.model.p

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.model.parameter_names)

    def check_initial_error(self, t0: float, q0: FloatArray) -> None:
        """Raise when ``|e_i(t0)| >= Delta_i``: the barrier is undefined there."""
        self.barrier.check_start(self.trajectory(t0).q - q0)

    def initial_state(self, t0: float, q0: ArrayLike) -> FloatArray:
        """``x(t0) = [w(t0), rho(t0)] = [k e(t0), -Y_d^T(t0) e(t0)]``, Eqs. (wdot), (hattheta)."""
        q0 = state("q0", q0, self.n)
        self.check_initial_error(t0, q0)
        qd = self.trajectory(t0)
        e0 = qd.q - q0
        Y_d0 = self.model.regressor(qd.q, qd.dq, qd.ddq)
        return np.concatenate([self.k * e0, initial_rho(Y_d0, e0)])

    def compute(self, t: float, q: FloatArray, x: FloatArray) -> BLFSignals:
        """Evaluate every equation once at ``(t, q, x)``; see the module text."""
        n = self.model.n
        qd = self.trajectory(t)
        e = qd.q - q  # Eq. (e)
        w, rho = x[:n], x[n:]
        K_e = self.barrier.gain(e)  # Eq. (Keln) / (Ketr)
        e_f = filter_output(e, w, self.k)  # Eq. (ef)
        Y_d = self.model.regressor(qd.q, qd.dq, qd.ddq)  # Eq. (prop5d)
        dY_d = self.model.regressor_dot(qd.q, qd.dq, qd.ddq, qd.dddq)
        theta_hat = parameter_estimate(self.theta_hat0, self.Gamma, rho, Y_d, e)  # Eq. (hattheta)
        tau = control_torque(Y_d, theta_hat, K_e, e, e_f, self.k)  # Eq. (tau)
        dw = filter_rate(e, e_f, K_e, self.k)  # Eq. (wdot)
        drho = adaptation_integrand(Y_d, dY_d, e, e_f)
        return BLFSignals(e, e_f, K_e, theta_hat, tau, dw, drho)

    def evaluate(self, t: float, q: FloatArray, x: FloatArray) -> ControllerOutput:
        s = self.compute(t, q, x)
        return ControllerOutput(s.tau, np.concatenate([s.dw, s.drho]))

    def signals(self, t: float, q: FloatArray, x: FloatArray) -> dict[str, FloatArray]:
        s = self.compute(t, q, x)
        return {"e": s.e, "e_f": s.e_f, "K_e": s.K_e, "theta_hat": s.theta_hat, "tau_cmd": s.tau}

    def signals_rows(self, t: FloatArray, q: FloatArray, x: FloatArray) -> dict[str, FloatArray]:
        """:meth:`signals` at every row of a run (``t (N,)``, ``q (N, n)``, ``x (N, n + p)``), in
        one evaluation of the same equations over the rows (they broadcast; the model's
        regressor through :meth:`~blfcontrol.models.base.RobotModel.regressor_rows` where it has
        one, else row by row)."""
        n = self.model.n
        qd = self.trajectory(t)
        e = qd.q - q  # Eq. (e)
        w, rho = x[:, :n], x[:, n:]
        K_e = self.barrier.gain(e)  # Eq. (Keln) / (Ketr)
        e_f = filter_output(e, w, self.k)  # Eq. (ef)
        rows = getattr(self.model, "regressor_rows", None)
        if rows is not None:
            Y_d = rows(qd.q, qd.dq, qd.ddq)  # Eq. (prop5d)
        else:  # a model of the protocol alone: one row at a time
            Y_d = np.array([self.model.regressor(a, b, c) for a, b, c in zip(qd.q, qd.dq, qd.ddq)])
        Y_d = Y_d.reshape(t.shape[0], n, self.model.p)
        theta_hat = parameter_estimate(self.theta_hat0, self.Gamma, rho, Y_d, e)  # Eq. (hattheta)
        tau = control_torque(Y_d, theta_hat, K_e, e, e_f, self.k)  # Eq. (tau)
        return {"e": e, "e_f": e_f, "K_e": K_e, "theta_hat": theta_hat, "tau_cmd": tau}

    def realtime(
        self,
        *,
        adaptation: Adaptation = "stieltjes",
        filter_method: Literal["foh", "zoh", "euler"] = "foh",
        strict: bool = False,
        fast: bool | None = None,
    ) -> RealtimeController:
        """The sampled-data (real-time) form of this controller: :func:`blfcontrol.paths.realtime`
        (the compiled :class:`~blfcontrol.fast.realtime.CompiledRealtime` where it applies, else
        the NumPy :class:`~blfcontrol.controllers.blf_realtime.BLFRealtime`; ``fast=False``: the
        NumPy form; ``fast=True``: compiled or an error saying why not)."""
        from ..paths import realtime

        return realtime(self, adaptation=adaptation, filter_method=filter_method, strict=strict, fast=fast)
