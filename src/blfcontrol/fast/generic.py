"""Compiled real-time step of the paper's controller for any arm (Numba).

The robot-specific part -- the desired regressor ``Y_d`` -- is computed by the model (for a URDF
arm, Pinocchio's C++); everything else of :meth:`~blfcontrol.controllers.blf.BLFRealtime.step`
(barrier gain, exact first-order-hold filter of Eq. (wdot), the Stieltjes or derivative update of
Eq. (hattheta), the torque of Eq. (tau)) runs in one compiled call on preallocated state, for
``n`` joints and ``p`` parameters.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import BoundViolationError, ConfigurationError, MeasurementError
from .two_link import DERIVATIVE, EULER, FOH, LOG, NONE, STIELTJES, TAN, TAN_SCALED, ZOH, filter_update, gain, sine_traj  # noqa: F401


@njit(cache=True)
def step_kernel(T, e, Y, Ydot, k, K, Delta, Gamma, th0, kind, adapt, filt, first,  # noqa: ANN001, ANN201
                w, u, e_prev, Y_prev, acc, h_prev, th, ef, Ke, tau):
    """One sample of BLFRealtime.step (first: the reset sample, no update). State arrays are
    updated in place: w, u, e_prev, Y_prev, acc (sigma or rho), h_prev, th, ef, Ke, tau."""
    n, p = Y.shape
    for i in range(n):
        Ke[i] = gain(kind, e[i], Delta[i], K[i])
        ui = (k[i] * k[i] + Ke[i]) * e[i]
        if first:
            w[i] = k[i] * e[i]
        else:
            w[i] = filter_update(filt, k[i], T, w[i], u[i], ui)
        u[i] = ui
        ef[i] = w[i] - k[i] * e[i]
    for c in range(p):
        h = 0.0
        for i in range(n):
            h += Y[i, c] * (ef[i] + e[i])
        if adapt == DERIVATIVE:
            g = h
            for i in range(n):
                g -= Ydot[i, c] * e[i]
            if first:
                s = 0.0
                for i in range(n):
                    s += Y[i, c] * e[i]
                acc[c] = -s
            else:
                acc[c] += 0.5 * T * (h_prev[c] + g)
            h_prev[c] = g
        else:
            if not first:
                inc = 0.0
                for i in range(n):
                    yw = Y_prev[i, c] if adapt == STIELTJES else 0.5 * (Y_prev[i, c] + Y[i, c])
                    inc += yw * (e[i] - e_prev[i])
                acc[c] += 0.5 * T * (h_prev[c] + h) + inc
            else:
                acc[c] = 0.0
            h_prev[c] = h
    for r in range(p):
        s = th0[r]
        for c in range(p):
            z = acc[c]
            if adapt == DERIVATIVE:
                for i in range(n):
                    z += Y[i, c] * e[i]
            s += Gamma[r, c] * z
        th[r] = s
    for i in range(n):
        t_i = Ke[i] * e[i] - k[i] * ef[i]
        for c in range(p):
            t_i += Y[i, c] * th[c]
        tau[i] = t_i
        e_prev[i] = e[i]
    for i in range(n):
        for c in range(p):
            Y_prev[i, c] = Y[i, c]


@njit(cache=True)
def packed_step(t, T, q, Yraw, idx, prm, Gamma, st, YY, Q, first):  # noqa: ANN001, ANN201
    """Measurement to torque in one call: error, bound check, the gather of the base regressor
    from the model's raw regressor (``Y[:, pos] = Yraw[:, cols]``, friction columns
    ``Y[fjoint, fpos] = dq_d[fjoint]``), then :func:`step_kernel`. ``Q`` holds the desired motion
    (filled by the caller); ``idx = [len(cols), len(fjoint), cols, pos, fjoint, fpos]``;
    ``YY[0] = Y``, ``YY[1] = Y_prev``, ``YY[2] = dY_d/dt``.

    prm = [k (n), K (n), Delta (n), th0 (p), amp (n), freq (n), off (n), c, kind, adapt, filt, strict];
    st = [w, u, e_prev, ef, Ke, tau, e (n each), acc, h_prev, th (p each)].
    Returns 0, 1 (measured crossing, recorded), -1 (strict crossing) or -3 (non-finite
    measurement); on -1 and -3 the state is untouched."""
    Y, Y_prev, Ydot = YY[0], YY[1], YY[2]
    n, p = Y.shape
    nc, nf = idx[0], idx[1]
    cols, pos = idx[2:2 + nc], idx[2 + nc:2 + 2 * nc]
    fjoint, fpos = idx[2 + 2 * nc:2 + 2 * nc + nf], idx[2 + 2 * nc + nf:2 + 2 * nc + 2 * nf]
    o = 0
    k = prm[o:o + n]; o += n
    K = prm[o:o + n]; o += n
    Delta = prm[o:o + n]; o += n
    th0 = prm[o:o + p]; o += p
    o += 3 * n + 1  # amplitude, frequency, offset, ramp rate: the caller fills Q
    kind = int(prm[o])
    adapt = int(prm[o + 1])
    filt = int(prm[o + 2])
    strict = prm[o + 3] != 0.0
    for i in range(n):
        if not math.isfinite(q[i]):
            return -3
    crossed = False
    for i in range(n):
        if abs(Q[0, i] - q[i]) >= Delta[i]:
            crossed = True
    if crossed and strict:
        return -1
    e = st[6 * n:7 * n]
    for i in range(n):
        e[i] = Q[0, i] - q[i]
    for i in range(n):
        for j in range(p):
            Y[i, j] = 0.0
    for j in range(cols.size):
        for i in range(n):
            Y[i, pos[j]] = Yraw[i, cols[j]]
    for j in range(fjoint.size):
        Y[fjoint[j], fpos[j]] = Q[1, fjoint[j]]
    b = 7 * n
    step_kernel(T, e, Y, Ydot, k, K, Delta, Gamma, th0, kind, adapt, filt, first,
                st[0:n], st[n:2 * n], st[2 * n:3 * n], Y_prev, st[b:b + p], st[b + p:b + 2 * p],
                st[b + 2 * p:b + 3 * p], st[3 * n:4 * n], st[4 * n:5 * n], st[5 * n:6 * n])
    return 1 if crossed else 0


class CompiledRealtime:
    """Real-time BLF controller for any arm: the model computes the desired regressor (for a URDF
    arm, Pinocchio's C++ directly), one compiled call does the rest. Same API as
    :class:`~blfcontrol.controllers.blf.BLFRealtime`."""

    def __init__(self, spec, *, adaptation: str, filter_method: str, strict: bool) -> None:  # noqa: ANN001
        from ..models.urdf import PinocchioArm
        from ..trajectories import SmoothStartSinusoid

        self.spec = spec
        n, p = spec.n, spec.p
        barrier = type(spec.barrier).__name__
        kind = {"LogBarrier": LOG, "TanBarrier": TAN, "ScaledTanBarrier": TAN_SCALED, "ConstantGain": NONE}[barrier]
        adapt = {"stieltjes": 0, "stieltjes_trapezoid": 1, "derivative": DERIVATIVE}[adaptation]
        filt = {"foh": FOH, "zoh": ZOH, "euler": EULER}[filter_method]
        self.adaptation, self.filter_method, self.strict = adaptation, filter_method, strict
        self._derivative = adapt == DERIVATIVE
        tr = spec.trajectory
        self._sine = type(tr) is SmoothStartSinusoid  # exact: a subclass may change q_d
        amp, freq, c, off = ((np.asarray(tr.amplitude), np.asarray(tr.frequency), tr.ramp_rate, np.asarray(tr.offset))
                             if self._sine else (np.zeros(n), np.zeros(n), 0.0, np.zeros(n)))
        self.Delta = np.asarray(spec.barrier.Delta, float)
        self.prm = np.concatenate([
            np.asarray(spec.k, float), np.asarray(getattr(spec.barrier, "K", np.ones(n)), float), self.Delta,
            np.asarray(spec.theta_hat0, float), amp, freq, off, [c, kind, adapt, filt, 1.0 if strict else 0.0]])
        self.Gamma = np.ascontiguousarray(spec.Gamma, float)
        self.st = np.zeros(7 * n + 3 * p)
        self.YY = np.zeros((3, n, p))  # Y_d, Y_d of the previous sample, dY_d/dt
        self.Q = np.zeros((4, n))
        self._amp, self._freq, self._c, self._off = np.array(amp, float), np.array(freq, float), float(c), np.array(off, float)
        model = spec.model
        if type(model) is PinocchioArm:  # exact: a subclass may change the regressor
            import pinocchio

            self._raw = lambda Q, m=model, f=pinocchio.computeJointTorqueRegressor: f(m.model, m.data, Q[0], Q[1], Q[2])
            cols, pos, fj, fp = model._pin_cols, model._pin_pos, model._fric_joint, model._fric_pos
        else:
            self._raw = lambda Q, m=model: m.regressor(Q[0], Q[1], Q[2])
            cols = pos = np.arange(p)
            fj = fp = np.zeros(0, dtype=np.int64)
        self.idx = np.concatenate([[len(cols), len(fj)], cols, pos, fj, fp]).astype(np.int64)
        self.t_last = math.nan
        self.crossings: list[tuple[float, int, float]] = []
        self._n = n
        self._shape = (n,)
        self._tau_slice = slice(5 * n, 6 * n)

    @property
    def n(self) -> int:
        return self._n

    def _call(self, t: float, T: float, q, first: bool) -> int:  # noqa: ANN001
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, dtype=float)
        if q.shape != self._shape:
            raise MeasurementError(f"measurement q must have shape ({self._n},), got {q.shape}")
        Q = self.Q
        if self._sine:
            sine_traj(t, self._amp, self._freq, self._c, self._off, Q)
        else:
            m = self.spec.trajectory(t)
            Q[0], Q[1], Q[2], Q[3] = m.q, m.dq, m.ddq, m.dddq
        if self._derivative:
            self.YY[2] = self.spec.model.regressor_dot(Q[0], Q[1], Q[2], Q[3])
        code = packed_step(t, T, q, self._raw(Q), self.idx, self.prm, self.Gamma, self.st, self.YY, Q, first)
        if code == -3:
            j = int(np.flatnonzero(~np.isfinite(q))[0])
            raise MeasurementError(f"non-finite measurement of joint {j + 1} at t = {t:.6g} s: {q[j]}; "
                                   "the controller state is unchanged")
        if code != 0:
            e = Q[0] - q
            over = np.abs(e) - self.Delta
            if code == -1:
                i = int(np.argmax(over))
                raise BoundViolationError(
                    f"measured error of joint {i + 1} is {np.rad2deg(e[i]):.4g} deg at t = {t:.6g} s, "
                    f"on or past the bound Delta = {np.rad2deg(self.Delta[i]):.4g} deg")
            for i in np.flatnonzero(over >= 0):
                self.crossings.append((t, int(i) + 1, float(over[i])))
        return code

    def reset(self, t0: float, q0) -> None:  # noqa: ANN001
        e0 = self.spec.trajectory(float(t0)).q - np.asarray(q0, dtype=float)
        self.spec.barrier.check_start(e0)
        self.crossings = []
        self._call(float(t0), 0.0, q0, True)
        self.t_last = float(t0)

    def step(self, t: float, q) -> np.ndarray:  # noqa: ANN001
        T = t - self.t_last
        if not T >= 0.0:
            if self.t_last != self.t_last:  # NaN: never reset
                raise ConfigurationError("call reset(t0, q0) before step(t, q)")
            raise ConfigurationError(f"step time t = {t:.9g} s is before the previous step's "
                                     f"{self.t_last:.9g} s; time must not decrease")
        t = float(t)
        self._call(t, float(T), q, False)
        self.t_last = t
        return self.st[self._tau_slice].copy()

    def signals(self) -> dict[str, np.ndarray]:
        n, st = self._n, self.st
        b = 7 * n
        p = self.spec.p
        return {"e": st[6 * n:7 * n].copy(), "e_f": st[3 * n:4 * n].copy(), "K_e": st[4 * n:5 * n].copy(),
                "theta_hat": st[b + 2 * p:b + 3 * p].copy(), "tau_cmd": st[5 * n:6 * n].copy()}
