"""The paper's controller: barrier-Lyapunov, filter-based, adaptive output feedback.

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
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import spd_matrix, state, vector
from ..barriers import Barrier, LogBarrier
from ..errors import ConfigurationError, GainConditionWarning
from ..trajectories import Trajectory
from ..errors import BoundViolationError, MeasurementError
from .base import ControllerOutput, OutputFeedbackController, RealtimeController, RegressorModel
from .discretize import foh_weights, zoh_weights

FloatArray = NDArray[np.float64]

Adaptation = Literal["stieltjes", "stieltjes_trapezoid", "derivative"]
#: Sampled-data forms of Eq. (hattheta) offered by :class:`BLFRealtime`.
ADAPTATION_FORMS: tuple[str, ...] = ("stieltjes", "stieltjes_trapezoid", "derivative")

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


# -- the equations, shared by every implementation (one source of truth) -----------------------
def filter_output(e: FloatArray, w: FloatArray, k: FloatArray) -> FloatArray:
    """Velocity surrogate ``e_f = -k e + w``, Eq. (ef)."""
    return w - k * e


def filter_rate(e: FloatArray, e_f: FloatArray, K_e: FloatArray, k: FloatArray) -> FloatArray:
    """Filter state update ``dw/dt = -(k + 1) e_f - k e + K_e e``, Eq. (wdot)."""
    return (K_e - k) * e - (k + 1.0) * e_f


def filter_input(e: FloatArray, K_e: FloatArray, k: FloatArray) -> FloatArray:
    """Input ``u = (k^2 + K_e) e`` of Eq. (wdot) written as ``dw/dt = -(k + 1) w + u``.

    Substituting Eq. (ef), ``e_f = w - k e``, into Eq. (wdot) gives
    ``dw/dt = -(k + 1)(w - k e) - k e + K_e e = -(k + 1) w + (k^2 + K_e) e``.
    """
    return (k * k + K_e) * e


def control_torque(
    Y_d: FloatArray, theta_hat: FloatArray, K_e: FloatArray, e: FloatArray, e_f: FloatArray, k: FloatArray
) -> FloatArray:
    """Control input ``tau = Y_d theta_hat + K_e e - k e_f``, Eq. (tau)."""
    return Y_d @ theta_hat + K_e * e - k * e_f


def adaptation_integrand(
    Y_d: FloatArray, dY_d: FloatArray, e: FloatArray, e_f: FloatArray
) -> FloatArray:
    """Integrand of Eq. (hattheta): ``d rho/dt = Y_d^T (e_f + e) - (dY_d/dt)^T e``."""
    return Y_d.T @ (e_f + e) - dY_d.T @ e


def parameter_estimate(
    theta_hat0: FloatArray, Gamma: FloatArray, rho: FloatArray, Y_d: FloatArray, e: FloatArray
) -> FloatArray:
    """Velocity-free estimate ``theta_hat = theta_hat(0) + Gamma (rho + Y_d^T e)``, Eq. (hattheta)."""
    return theta_hat0 + Gamma @ (rho + Y_d.T @ e)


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

    def __post_init__(self) -> None:
        n, p = self.model.n, self.model.p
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
        if isinstance(self.barrier, LogBarrier):
            K = np.asarray(self.barrier.K)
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
        return np.concatenate([self.k * e0, -Y_d0.T @ e0])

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

    def realtime(
        self,
        *,
        adaptation: Adaptation = "stieltjes",
        filter_method: Literal["foh", "zoh", "euler"] = "foh",
        strict: bool = False,
        fast: bool | None = None,
    ) -> RealtimeController:
        """The sampled-data (real-time) form of this controller; see :class:`BLFRealtime`.

        By default (``fast=None``) a compiled implementation of the same equations and API is
        returned: :class:`~blfcontrol.fast.two_link.TwoLinkRealtime` for the two-link arm with the
        smooth-start sinusoid (a few microseconds a step), otherwise
        :class:`~blfcontrol.fast.generic.CompiledRealtime` (the model computes ``Y_d``, one
        compiled call does the rest). ``fast=False`` gives the NumPy reference :class:`BLFRealtime`.
        """
        from ..models.two_link import TwoLinkArm
        from ..trajectories import SmoothStartSinusoid

        if adaptation not in ADAPTATION_FORMS:
            raise ConfigurationError(
                f"adaptation must be one of {', '.join(map(repr, ADAPTATION_FORMS))}, got {adaptation!r}"
            )
        if filter_method not in ("foh", "zoh", "euler"):
            raise ConfigurationError(f"filter_method must be 'foh', 'zoh' or 'euler', got {filter_method!r}")
        if fast is False:
            return BLFRealtime(self, adaptation=adaptation, filter_method=filter_method, strict=strict)
        if type(self.model) is TwoLinkArm and type(self.trajectory) is SmoothStartSinusoid:  # exact: see fast.two_link.supports_model
            from ..fast.two_link import TwoLinkRealtime

            return TwoLinkRealtime(self, adaptation=adaptation, filter_method=filter_method, strict=strict)
        from ..fast.generic import CompiledRealtime

        return CompiledRealtime(self, adaptation=adaptation, filter_method=filter_method, strict=strict)


class BLFRealtime(RealtimeController):
    """Sampled-data implementation of :class:`BLFController` for a fixed- or variable-rate loop.

    Use ``reset(t0, q0)`` once, then ``tau = step(t, q)`` at every sample; the velocity is never
    needed. The equations are those of the continuous controller (the same functions of this
    module); only the two integrals are discretized, between samples ``t_j`` and ``t_{j+1}``
    (``T = t_{j+1} - t_j``, which may vary):

    * **Filter**, Eq. (wdot): exact propagation with the input ``u = (k^2 + K_e) e`` linear between
      samples (``filter_method="foh"``, second order; see
      :mod:`blfcontrol.controllers.discretize`). ``"zoh"`` (input held) and ``"euler"`` (forward
      Euler) are first-order alternatives, kept for comparison only.
    * **Adaptation**, Eq. (hattheta), ``adaptation="stieltjes"`` (default; needs no third
      derivative of ``q_d``):
      ``sigma_{j+1} = sigma_j + T/2 [h_j + h_{j+1}] + Y_d^T(t_j) (e_{j+1} - e_j)`` with
      ``h = Y_d^T (e_f + e)``, and ``theta_hat = theta_hat(0) + Gamma sigma``: the integrated-by-parts
      terms ``Y_d^T e - Y_d^T(0) e(0) - int (dY_d^T/ds) e ds = int Y_d^T de`` as a Stieltjes sum.
      This left-point sum is first order in ``T``. ``adaptation="stieltjes_trapezoid"`` weights
      each increment by ``(Y_d(t_j) + Y_d(t_{j+1}))/2`` instead: second order, still without
      ``dY_d/dt``. ``adaptation="derivative"``: ``rho`` of :class:`BLFController` by the
      trapezoidal rule, with ``dY_d/dt`` from the trajectory's third derivative (second order).
      Fed the same positions (``examples/sampled_vs_continuous.py --replay``), the estimate's
      largest error against the continuous law over 10 s of the paper's run is 3.5e-3
      (left-point) and 4.9e-5 (derivative form) at 1 kHz; in closed loop the zero-order hold of
      the torque, first order in ``T``, dominates either way.

    Near the bound the gain is :meth:`~blfcontrol.barriers.Barrier.safe_gain` (never positive
    feedback, never NaN). A measurement with ``|e_i| >= Delta_i`` is recorded in
    :attr:`crossings` as ``(t, joint, |e_i| - Delta_i)``; with ``strict=True`` it raises
    :class:`~blfcontrol.errors.BoundViolationError` instead. A non-finite measurement raises
    :class:`~blfcontrol.errors.MeasurementError` and leaves the state as it was.
    """

    def __init__(
        self,
        spec: BLFController,
        *,
        adaptation: Adaptation = "stieltjes",
        filter_method: Literal["foh", "zoh", "euler"] = "foh",
        strict: bool = False,
    ) -> None:
        if adaptation not in ADAPTATION_FORMS:
            raise ConfigurationError(
                f"adaptation must be one of {', '.join(map(repr, ADAPTATION_FORMS))}, got {adaptation!r}"
            )
        if filter_method not in ("foh", "zoh", "euler"):
            raise ConfigurationError(
                f"filter_method must be 'foh', 'zoh' or 'euler', got {filter_method!r}"
            )
        self.spec = spec
        self.adaptation = adaptation
        self.filter_method = filter_method
        self.strict = bool(strict)
        self.crossings: list[tuple[float, int, float]] = []
        self._k = np.asarray(spec.k)
        self._lam = self._k + 1.0
        self._Delta = np.asarray(spec.barrier.Delta)
        self._T_cached = -1.0
        self._weights: tuple[FloatArray, ...] = ()
        self._state: dict[str, Any] | None = None

    @property
    def n(self) -> int:
        return self.spec.n

    def _read(self, t: float, q: ArrayLike) -> tuple[FloatArray, FloatArray, Any]:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise MeasurementError(f"measurement q must have shape ({self.n},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            bad = int(np.flatnonzero(~np.isfinite(q))[0])
            raise MeasurementError(
                f"non-finite measurement of joint {bad + 1} at t = {t:.6g} s: {q[bad]}; "
                "the controller state is unchanged"
            )
        qd = self.spec.trajectory(float(t))
        return q, qd.q - q, qd

    def _check_bound(self, t: float, e: FloatArray) -> None:
        over = np.abs(e) - self._Delta
        bad = np.flatnonzero(over >= 0)
        if bad.size:
            if self.strict:
                i = int(bad[0])
                raise BoundViolationError(
                    f"measured error of joint {i + 1} is {np.rad2deg(e[i]):.4g} deg at t = {t:.6g} s, "
                    f"on or past the bound Delta = {np.rad2deg(self._Delta[i]):.4g} deg"
                )
            for i in bad:
                self.crossings.append((float(t), int(i) + 1, float(over[i])))

    def reset(self, t0: float, q0: ArrayLike) -> None:
        """Start at ``t0``: ``w = k e(t0)`` (so ``e_f(t0) = 0``), ``theta_hat(t0) = theta_hat(0)``."""
        q0, e0, qd = self._read(t0, q0)
        spec = self.spec
        spec.barrier.check_start(e0)
        self.crossings = []
        Y_d = spec.model.regressor(qd.q, qd.dq, qd.ddq)
        K_e = spec.barrier.safe_gain(e0)
        e_f = np.zeros(self.n)
        theta_hat = np.array(spec.theta_hat0, dtype=float)
        st: dict[str, Any] = {
            "t": float(t0), "e": e0, "w": self._k * e0, "u": filter_input(e0, K_e, self._k),
            "Y_d": Y_d, "theta_hat": theta_hat, "K_e": K_e, "e_f": e_f,
        }
        if self.adaptation != "derivative":
            st["sigma"] = np.zeros(spec.p)
            st["h"] = Y_d.T @ (e_f + e0)
        else:
            dY_d = spec.model.regressor_dot(qd.q, qd.dq, qd.ddq, qd.dddq)
            st["rho"] = -Y_d.T @ e0
            st["g"] = adaptation_integrand(Y_d, dY_d, e0, e_f)
        st["tau"] = control_torque(Y_d, theta_hat, K_e, e0, e_f, self._k)
        self._state = st

    def _filter_step(self, T: float, w: FloatArray, u_prev: FloatArray, u: FloatArray) -> FloatArray:
        if T != self._T_cached:
            if self.filter_method == "foh":
                self._weights = foh_weights(self._lam, T)
            elif self.filter_method == "zoh":
                self._weights = zoh_weights(self._lam, T)
            self._T_cached = T
        if self.filter_method == "foh":
            a, c0, c1 = self._weights
            return a * w + c0 * u_prev + c1 * u
        if self.filter_method == "zoh":
            a, b = self._weights
            return a * w + b * u_prev
        return w + T * (u_prev - self._lam * w)

    def step(self, t: float, q: ArrayLike) -> FloatArray:
        """Torque command for the measurement ``q`` at time ``t`` (>= the previous step's time).

        A step at the previous step's time re-evaluates that sample without advancing the
        integrals.
        """
        st = self._state
        if st is None:
            raise ConfigurationError("call reset(t0, q0) before step(t, q)")
        t = float(t)
        T = t - st["t"]
        if not T >= 0.0:
            raise ConfigurationError(
                f"step time t = {t:.9g} s is before the previous step's {st['t']:.9g} s; "
                "time must not decrease"
            )
        q, e, qd = self._read(t, q)
        self._check_bound(t, e)
        spec, k = self.spec, self._k
        K_e = spec.barrier.safe_gain(e)
        Y_d = spec.model.regressor(qd.q, qd.dq, qd.ddq)
        u = filter_input(e, K_e, k)
        w = self._filter_step(T, st["w"], st["u"], u)
        e_f = filter_output(e, w, k)
        new: dict[str, Any] = {"t": t, "e": e, "w": w, "u": u, "Y_d": Y_d, "K_e": K_e, "e_f": e_f}
        if self.adaptation != "derivative":
            h = Y_d.T @ (e_f + e)
            Y_w = st["Y_d"] if self.adaptation == "stieltjes" else 0.5 * (st["Y_d"] + Y_d)
            sigma = st["sigma"] + 0.5 * T * (st["h"] + h) + Y_w.T @ (e - st["e"])
            theta_hat = spec.theta_hat0 + spec.Gamma @ sigma
            new.update(sigma=sigma, h=h)
        else:
            dY_d = spec.model.regressor_dot(qd.q, qd.dq, qd.ddq, qd.dddq)
            g = adaptation_integrand(Y_d, dY_d, e, e_f)
            rho = st["rho"] + 0.5 * T * (st["g"] + g)
            theta_hat = parameter_estimate(spec.theta_hat0, spec.Gamma, rho, Y_d, e)
            new.update(rho=rho, g=g)
        tau = control_torque(Y_d, theta_hat, K_e, e, e_f, k)
        new.update(theta_hat=theta_hat, tau=tau)
        self._state = new
        return tau.copy()

    def signals(self) -> dict[str, FloatArray]:
        st = self._state
        if st is None:
            raise ConfigurationError("call reset(t0, q0) first")
        return {
            "e": st["e"].copy(), "e_f": st["e_f"].copy(), "K_e": st["K_e"].copy(),
            "theta_hat": st["theta_hat"].copy(), "tau_cmd": st["tau"].copy(),
        }
