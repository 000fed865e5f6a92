"""Numba kernels of the two-link arm's sampled-data closed loop and of the real-time step.

Same equations as the reference path, written out for one arm so that the compiler sees plain
loops over scalars (which is why they are hand-written: no library compiles a closed loop made of
user equations). The references in comments are to the reference implementation:

* trajectory  -- :meth:`blfcontrol.trajectories.SmoothStartSinusoid._at_scalar`
* regressor   -- :meth:`blfcontrol.models.two_link.TwoLinkArm.regressor` / ``regressor_dot``
* dynamics    -- :meth:`blfcontrol.models.two_link.TwoLinkArm.forward_dynamics`
* controller  -- :class:`blfcontrol.controllers.blf.BLFRealtime` (Eqs. (ef), (wdot), (tau), (hattheta))
* plant step  -- :func:`blfcontrol.simulate._rk4`

Compiled functions are cached on disk (``cache=True``), so the compilation cost is paid once per
machine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..barriers import SAFE_GAIN_FRACTION, check_inside_bound
from ..errors import BoundViolationError, ConfigurationError, MeasurementError

# barrier kinds
LOG, TAN, TAN_SCALED, NONE = 0, 1, 2, 3
# adaptation forms
STIELTJES, STIELTJES_TRAPEZOID, DERIVATIVE = 0, 1, 2
# filter rules
FOH, ZOH, EULER = 0, 1, 2

# Parameter vector layout (float64): see pack_params
P_K = 0  # k (2)
P_KB = 2  # K (2)
P_DELTA = 4  # Delta (2)
P_GAMMA = 6  # Gamma (25, row-major)
P_TH0 = 31  # theta_hat0 (5)
P_AMP = 36  # amplitude (2)
P_FREQ = 38  # frequency (2)
P_RAMP = 40  # ramp rate c
P_OFF = 41  # offset (2)
P_BARRIER = 43
P_ADAPT = 44
P_FILTER = 45
P_STRICT = 46
P_LEN = 47

# State vector layout (float64)
S_T = 0  # time of the last step
S_E = 1  # e (2)
S_W = 3  # w (2)
S_U = 5  # u (2)
S_Y = 7  # Y_d (10, row-major 2x5)
S_ACC = 17  # sigma or rho (5)
S_H = 22  # h or g (5)
S_TH = 27  # theta_hat (5)
S_TAU = 32  # tau (2)
S_EF = 34  # e_f (2)
S_KE = 36  # K_e (2)
S_CROSS = 38  # number of measured crossings
S_READY = 39  # 1 after reset
S_LEN = 40


@njit(cache=True)
def sine_traj(t, amp, freq, c, off, out):  # noqa: ANN001, ANN201
    """SmoothStartSinusoid at t, n joints, into out (4, n)."""
    t2 = t * t
    ex = math.exp(-c * t2 * t)
    g0 = 1.0 - ex
    g1 = 3.0 * c * t2 * ex
    g2 = (6.0 * c * t - 9.0 * c * c * t2 * t2) * ex
    g3 = (6.0 * c - 54.0 * c * c * t2 * t + 27.0 * c * c * c * t2 * t2 * t2) * ex
    for i in range(amp.size):
        w = freq[i]
        a = amp[i]
        sn = math.sin(w * t)
        co = math.cos(w * t)
        w2 = w * w
        out[0, i] = off[i] + a * (sn * g0)
        out[1, i] = a * (w * co * g0 + sn * g1)
        out[2, i] = a * (-w2 * sn * g0 + 2.0 * w * co * g1 + sn * g2)
        out[3, i] = a * (-w2 * w * co * g0 - 3.0 * w2 * sn * g1 + 3.0 * w * co * g2 + sn * g3)


@njit(cache=True)
def traj(t, P, out):  # noqa: ANN001, ANN201
    """q_d and three derivatives at t into out (4, 2); Eq. (expdesiredtraj)."""
    sine_traj(t, P[P_AMP:P_AMP + 2], P[P_FREQ:P_FREQ + 2], P[P_RAMP], P[P_OFF:P_OFF + 2], out)


@njit(cache=True)
def regressor(q2, v1, v2, a1, a2, Y):  # noqa: ANN001, ANN201
    """Y(q, dq, ddq) of Eq. (prop5) into Y (2, 5)."""
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    Y[0, 0] = a1
    Y[0, 1] = a2
    Y[0, 2] = c2 * (2.0 * a1 + a2) - s2 * (2.0 * v1 * v2 + v2 * v2)
    Y[0, 3] = v1
    Y[0, 4] = 0.0
    Y[1, 0] = 0.0
    Y[1, 1] = a1 + a2
    Y[1, 2] = c2 * a1 + s2 * v1 * v1
    Y[1, 3] = 0.0
    Y[1, 4] = v2


@njit(cache=True)
def regressor_dot(q2, v1, v2, a1, a2, j1, j2, D):  # noqa: ANN001, ANN201
    """dY/dt along a motion with jerk (j1, j2) into D (2, 5)."""
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    D[0, 0] = j1
    D[0, 1] = j2
    D[0, 2] = (-s2 * v2 * (2.0 * a1 + a2) + c2 * (2.0 * j1 + j2) - c2 * v2 * (2.0 * v1 * v2 + v2 * v2)
               - s2 * (2.0 * a1 * v2 + 2.0 * v1 * a2 + 2.0 * v2 * a2))
    D[0, 3] = a1
    D[0, 4] = 0.0
    D[1, 0] = 0.0
    D[1, 1] = j1 + j2
    D[1, 2] = -s2 * v2 * a1 + c2 * j1 + c2 * v2 * v1 * v1 + 2.0 * s2 * v1 * a1
    D[1, 3] = 0.0
    D[1, 4] = a2


@njit(cache=True)
def forward(th, q2, v1, v2, t1, t2):  # noqa: ANN001, ANN201
    """Joint accelerations of Eq. (model) for torques (t1, t2); closed-form 2x2 solve."""
    p1, p2, p3, fd1, fd2 = th[0], th[1], th[2], th[3], th[4]
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    h1 = -p3 * s2 * (2.0 * v1 * v2 + v2 * v2) + fd1 * v1
    h2 = p3 * s2 * v1 * v1 + fd2 * v2
    m11 = p1 + 2.0 * p3 * c2
    m12 = p2 + p3 * c2
    r1 = t1 - h1
    r2 = t2 - h2
    det = m11 * p2 - m12 * m12
    return (p2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@njit(cache=True)
def gain(kind, e, D, K):  # noqa: ANN001, ANN201
    """Safe barrier gain (Barrier.safe_gain): the gain, held at |e| = 0.999 Delta beyond it."""
    a = abs(e)
    lim = D * SAFE_GAIN_FRACTION
    if a > lim and kind != NONE:
        a = lim
    d2 = D * D
    if kind == LOG:
        return K / (d2 - a * a)
    if kind == NONE:
        return K / d2
    tn = math.tan(0.5 * math.pi * a * a / d2)
    if kind == TAN:
        return 1.0 + tn * tn
    return K / d2 * (1.0 + tn * tn)


@njit(cache=True)
def _f_over_x(x):  # noqa: ANN001, ANN201
    if x < 0.02:
        # (1 - e^{-x}(1 + x))/x by its series (see controllers.discretize)
        s = 0.0
        p = 1.0
        fact = 1.0
        for m in range(2, 10):
            fact *= m
            p = x ** (m - 1)
            sign = 1.0 if m % 2 == 0 else -1.0
            s += sign * (m - 1) / fact * p
        return s
    return (-math.expm1(-x) - x * math.exp(-x)) / x


@njit(cache=True)
def potential(kind, e, D, K):  # noqa: ANN001, ANN201
    """Barrier term of Eq. (Vl) for one joint (Barrier.potential); NaN on or past the bound."""
    d2 = D * D
    if kind == NONE:
        return 0.5 * K / d2 * e * e
    if abs(e) >= D:
        return np.nan
    if kind == LOG:
        return -0.5 * K * math.log1p(-(e * e) / d2)
    tn = math.tan(0.5 * math.pi * e * e / d2)
    if kind == TAN:
        return d2 / math.pi * tn
    return K / math.pi * tn


@njit(cache=True)
def lyapunov(P, Gi, th, x, Q, ef, th_hat):  # noqa: ANN001, ANN201
    """V of Eq. (Vl) at the plant state x = [q, dq] with the true theta th (lyapunov.lyapunov_value)."""
    kind = int(P[P_BARRIER])
    c2 = math.cos(x[1])
    m11 = th[0] + 2.0 * th[2] * c2
    m12 = th[1] + th[2] * c2
    m22 = th[1]
    V = 0.0
    eta = np.empty(2)
    for i in range(2):
        e = Q[0, i] - x[i]
        eta[i] = (Q[1, i] - x[2 + i]) + e + ef[i]
        V += 0.5 * ef[i] * ef[i] + potential(kind, e, P[P_DELTA + i], P[P_KB + i])
    V += 0.5 * (m11 * eta[0] * eta[0] + 2.0 * m12 * eta[0] * eta[1] + m22 * eta[1] * eta[1])
    for r in range(5):
        acc = 0.0
        for c in range(5):
            acc += Gi[r, c] * (th[c] - th_hat[c])
        V += 0.5 * (th[r] - th_hat[r]) * acc
    return V


@njit(cache=True)
def filter_update(filt, k, T, w, u_prev, u):  # noqa: ANN001, ANN201
    """w one sample of T later for dw/dt = -(k+1) w + u (controllers.discretize): exact for u
    linear between samples (FOH), exact for u held (ZOH), or forward Euler."""
    lam = k + 1.0
    x = lam * T
    a = math.exp(-x)
    if filt == FOH:
        one_m_a = -math.expm1(-x)
        c1 = (one_m_a - _f_over_x(x)) / lam
        c0 = one_m_a / lam - c1
        return a * w + c0 * u_prev + c1 * u
    if filt == ZOH:
        return a * w + (-math.expm1(-x) / lam) * u_prev
    return w + T * (u_prev - lam * w)


@njit(cache=True)
def ctrl_reset(t0, q1, q2, P, S, Q):  # noqa: ANN001, ANN201
    """BLFRealtime.reset: w = k e, e_f = 0, theta_hat = theta_hat(0). Q is (4, 2) scratch."""
    traj(t0, P, Q)
    Y = np.empty((2, 5))
    regressor(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Y)
    S[S_T] = t0
    kind = int(P[P_BARRIER])
    for i in range(2):
        e = Q[0, i] - (q1 if i == 0 else q2)
        Ke = gain(kind, e, P[P_DELTA + i], P[P_KB + i])
        k = P[P_K + i]
        S[S_E + i] = e
        S[S_W + i] = k * e
        S[S_U + i] = (k * k + Ke) * e
        S[S_EF + i] = 0.0
        S[S_KE + i] = Ke
    for r in range(2):
        for c in range(5):
            S[S_Y + 5 * r + c] = Y[r, c]
    adapt = int(P[P_ADAPT])
    e1, e2 = S[S_E], S[S_E + 1]
    if adapt == DERIVATIVE:
        Dy = np.empty((2, 5))
        regressor_dot(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Q[3, 0], Q[3, 1], Dy)
        for c in range(5):
            S[S_ACC + c] = -(Y[0, c] * e1 + Y[1, c] * e2)
            S[S_H + c] = Y[0, c] * e1 + Y[1, c] * e2 - (Dy[0, c] * e1 + Dy[1, c] * e2)
    else:
        for c in range(5):
            S[S_ACC + c] = 0.0
            S[S_H + c] = Y[0, c] * e1 + Y[1, c] * e2
    for c in range(5):
        S[S_TH + c] = P[P_TH0 + c]
    for i in range(2):
        tau = 0.0
        for c in range(5):
            tau += Y[i, c] * S[S_TH + c]
        S[S_TAU + i] = tau + S[S_KE + i] * S[S_E + i]
    S[S_CROSS] = 0.0
    S[S_READY] = 1.0


@njit(cache=True)
def ctrl_step(t, q1, q2, P, S, Q):  # noqa: ANN001, ANN201
    """BLFRealtime.step at time t with measurement (q1, q2). Returns 0; 1 if a measured error is
    on or past its bound (recorded, state advanced); -1 for that in strict mode and -2 if t
    precedes the last step (both: state untouched). Torque in S[S_TAU:S_TAU+2]."""
    T = t - S[S_T]
    if not T >= 0.0:
        return -2
    traj(t, P, Q)
    kind = int(P[P_BARRIER])
    e = np.empty(2)
    e[0] = Q[0, 0] - q1
    e[1] = Q[0, 1] - q2
    crossed = False
    for i in range(2):
        if abs(e[i]) >= P[P_DELTA + i]:
            crossed = True
    if crossed:
        if P[P_STRICT] != 0.0:
            return -1
        S[S_CROSS] += 1.0
    Y = np.empty((2, 5))
    regressor(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Y)
    filt = int(P[P_FILTER])
    Ke = np.empty(2)
    u = np.empty(2)
    w = np.empty(2)
    ef = np.empty(2)
    for i in range(2):
        k = P[P_K + i]
        Ke[i] = gain(kind, e[i], P[P_DELTA + i], P[P_KB + i])
        u[i] = (k * k + Ke[i]) * e[i]
        w[i] = filter_update(filt, k, T, S[S_W + i], S[S_U + i], u[i])
        ef[i] = w[i] - k * e[i]
    adapt = int(P[P_ADAPT])
    th = np.empty(5)
    if adapt == DERIVATIVE:
        Dy = np.empty((2, 5))
        regressor_dot(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Q[3, 0], Q[3, 1], Dy)
        for c in range(5):
            g = Y[0, c] * (ef[0] + e[0]) + Y[1, c] * (ef[1] + e[1]) - (Dy[0, c] * e[0] + Dy[1, c] * e[1])
            S[S_ACC + c] += 0.5 * T * (S[S_H + c] + g)
            S[S_H + c] = g
        for r in range(5):
            acc = P[P_TH0 + r]
            for c in range(5):
                acc += P[P_GAMMA + 5 * r + c] * (S[S_ACC + c] + Y[0, c] * e[0] + Y[1, c] * e[1])
            th[r] = acc
    else:
        for c in range(5):
            h = Y[0, c] * (ef[0] + e[0]) + Y[1, c] * (ef[1] + e[1])
            if adapt == STIELTJES:
                yw0, yw1 = S[S_Y + c], S[S_Y + 5 + c]
            else:
                yw0 = 0.5 * (S[S_Y + c] + Y[0, c])
                yw1 = 0.5 * (S[S_Y + 5 + c] + Y[1, c])
            S[S_ACC + c] += 0.5 * T * (S[S_H + c] + h) + yw0 * (e[0] - S[S_E]) + yw1 * (e[1] - S[S_E + 1])
            S[S_H + c] = h
        for r in range(5):
            acc = P[P_TH0 + r]
            for c in range(5):
                acc += P[P_GAMMA + 5 * r + c] * S[S_ACC + c]
            th[r] = acc
    for i in range(2):
        tau = Ke[i] * e[i] - P[P_K + i] * ef[i]
        for c in range(5):
            tau += Y[i, c] * th[c]
        S[S_TAU + i] = tau
        S[S_E + i] = e[i]
        S[S_W + i] = w[i]
        S[S_U + i] = u[i]
        S[S_EF + i] = ef[i]
        S[S_KE + i] = Ke[i]
    for c in range(5):
        S[S_TH + c] = th[c]
        S[S_Y + c] = Y[0, c]
        S[S_Y + 5 + c] = Y[1, c]
    S[S_T] = t
    return 1 if crossed else 0


@njit(cache=True)
def rk4(th, x, t1, t2, h, steps):  # noqa: ANN001, ANN201
    """x = [q1, q2, v1, v2] advanced by `steps` RK4 steps with torques held (simulate._rk4)."""
    q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
    for _ in range(steps):
        a11, a12 = forward(th, q2, v1, v2, t1, t2)
        w21 = v1 + 0.5 * h * a11
        w22 = v2 + 0.5 * h * a12
        a21, a22 = forward(th, q2 + 0.5 * h * v2, w21, w22, t1, t2)
        w31 = v1 + 0.5 * h * a21
        w32 = v2 + 0.5 * h * a22
        a31, a32 = forward(th, q2 + 0.5 * h * w22, w31, w32, t1, t2)
        w41 = v1 + h * a31
        w42 = v2 + h * a32
        a41, a42 = forward(th, q2 + h * w32, w41, w42, t1, t2)
        q1 = q1 + (h / 6.0) * (v1 + 2.0 * w21 + 2.0 * w31 + w41)
        q2 = q2 + (h / 6.0) * (v2 + 2.0 * w22 + 2.0 * w32 + w42)
        v1 = v1 + (h / 6.0) * (a11 + 2.0 * a21 + 2.0 * a31 + a41)
        v2 = v2 + (h / 6.0) * (a12 + 2.0 * a22 + 2.0 * a32 + a42)
    x[0], x[1], x[2], x[3] = q1, q2, v1, v2


@njit(cache=True)
def run_sampled(P, theta0, x, Ts, j0, j1, n_samples, substeps, log_every, limit, rate_limit, res, noise,  # noqa: ANN001, ANN201
                noise_base, delay, dist, payload, Delta, strict, L_t, L_x, L_ctrl, cross, Gi, lyap, S, hist, carry,
                faults, frozen, last_y, safe, events):
    """Samples j0 <= j < j1 (of 0..n_samples) of the sampled-data loop of
    simulate._simulate_sampled for the two-link arm; called chunk after chunk, so that the working
    memory does not grow with the duration (only the decimated log does).

    State carried between chunks (mutated): x (4,) plant state, S controller state, hist
    (delay + 1, 2) ring of encoder readings, carry [tau_prev (2), open_rec (2), n_cross, li,
    n_events, started, measured e at a failed start (2)], frozen (F, 2) [set, value] of the stuck
    faults, last_y (2,) the last reading (faults applied).
    Encoder faults (sensors.EncoderState.measure): faults (F, 4) rows [joint (0-based), kind
    (0 dropout: NaN, 1 stuck: frozen at the last reading), start, end]. A non-finite reading is
    rejected by the controller (its state unchanged) and recorded in events (E, 2) [t, joint];
    with safe the last command is held (zero before the controller has started: it starts at the
    first reading it accepts), otherwise the run stops (status 3). A first accepted reading outside
    the bound (barrier other than "none") cannot start the controller (status 4).
    Reading r (r = 0: the reading of q0 that fills the delay line; r = j + 1: the reading at
    sample j) adds noise[r - noise_base] (standard normals times std, the encoder's draws in order)
    and goes to hist[r % (delay + 1)]; sample j sees reading max(j + 1 - delay, 0).
    dist: (m, 5) rows [joint (0-based), torque, start, end, 0]; payload: (r, 6) rows [time, theta(5)];
    L_x: (n_log, 4) [q, dq]; L_ctrl: (n_log, 14) [e_f, K_e, theta_hat, tau_cmd, tau, V];
    Gi: Gamma^-1 (5, 5) for V of Eq. (Vl), logged when lyap (NaN after a payload change);
    cross: (max, 4) [joint, t_start, t_end, peak] excursion records of the true error.
    Returns (last sample done, status): status 0 ok, 1 strict crossing, 2 non-finite state,
    3 rejected reading (stop mode), 4 the controller could not start.
    """
    Q = np.empty((4, 2))
    ring = delay + 1
    if j0 == 0:
        for i in range(2):
            y = x[i]
            if res > 0.0:
                y = np.rint(y / res) * res
            hist[0, i] = y + noise[0 - noise_base, i]
            last_y[i] = hist[0, i]
    tau_prev = carry[0:2]
    n_ev = int(carry[6])
    started = carry[7] != 0.0
    kind = int(P[P_BARRIER])
    open_rec = np.empty(2, np.int64)
    open_rec[0], open_rec[1] = int(carry[2]), int(carry[3])
    n_cross = int(carry[4])
    li = int(carry[5])
    status = 0
    j_done = j0
    th_cur = theta0
    for j in range(j0, j1):
        t = j * Ts
        j_done = j
        # true-error crossings
        traj(t, P, Q)
        for i in range(2):
            over = abs(Q[0, i] - x[i]) - Delta[i]
            if over >= 0.0:
                if open_rec[i] < 0:
                    if strict:
                        return j, 1
                    if n_cross < cross.shape[0]:
                        cross[n_cross, 0] = i
                        cross[n_cross, 1] = t
                        cross[n_cross, 2] = t
                        cross[n_cross, 3] = over
                        open_rec[i] = n_cross
                        n_cross += 1
                else:
                    rr = open_rec[i]
                    if over > cross[rr, 3]:
                        cross[rr, 3] = over
                    cross[rr, 2] = t
            elif open_rec[i] >= 0:
                cross[open_rec[i], 2] = t
                open_rec[i] = -1
        # measurement through the delay line
        for i in range(2):
            y = x[i]
            if res > 0.0:
                y = np.rint(y / res) * res
            hist[(j + 1) % ring, i] = y + noise[j + 1 - noise_base, i]
        for f in range(faults.shape[0]):
            if faults[f, 2] <= t < faults[f, 3]:
                i = int(faults[f, 0])
                if faults[f, 1] == 0.0:
                    hist[(j + 1) % ring, i] = np.nan
                else:
                    if frozen[f, 0] == 0.0:
                        frozen[f, 0] = 1.0
                        frozen[f, 1] = last_y[i]
                    hist[(j + 1) % ring, i] = frozen[f, 1]
        last_y[0], last_y[1] = hist[(j + 1) % ring, 0], hist[(j + 1) % ring, 1]
        r = max(j + 1 - delay, 0) % ring
        m1, m2 = hist[r, 0], hist[r, 1]
        if m1 - m1 != 0.0 or m2 - m2 != 0.0:  # NaN: the controller rejects it, state unchanged
            if n_ev < events.shape[0]:
                events[n_ev, 0] = t
                events[n_ev, 1] = 0.0 if m1 - m1 != 0.0 else 1.0
            n_ev += 1
            if not safe:
                status = 3
                break
        else:
            if not started:
                if kind != NONE and (abs(Q[0, 0] - m1) >= P[P_DELTA] or abs(Q[0, 1] - m2) >= P[P_DELTA + 1]):
                    status = 4
                    carry[8], carry[9] = Q[0, 0] - m1, Q[0, 1] - m2
                    break
                ctrl_reset(t, m1, m2, P, S, Q)
                started = True
            ctrl_step(t, m1, m2, P, S, Q)
        tc1, tc2 = S[S_TAU], S[S_TAU + 1]
        # actuator: rate limit from the previous applied torque, then saturation
        a1, a2 = tc1, tc2
        if j > 0 and rate_limit[0] < np.inf:
            step = rate_limit[0] * Ts
            a1 = tau_prev[0] + min(max(a1 - tau_prev[0], -step), step)
        if j > 0 and rate_limit[1] < np.inf:
            step = rate_limit[1] * Ts
            a2 = tau_prev[1] + min(max(a2 - tau_prev[1], -step), step)
        a1 = min(max(a1, -limit[0]), limit[0])
        a2 = min(max(a2, -limit[1]), limit[1])
        tau_prev[0], tau_prev[1] = a1, a2
        if j % log_every == 0:
            traj(t, P, Q)
            if not started:
                idle_fill(P, S, Q, x)
            _log(li, t, x, S, a1, a2, P, Gi, theta0, Q, lyap, payload, L_t, L_x, L_ctrl)
            li += 1
        if j == n_samples:
            break
        # plant over [t, t + Ts], split at disturbance switches and payload times
        t_end = t + Ts
        a = t
        while a < t_end:
            b = t_end
            for r in range(dist.shape[0]):
                for edge in (dist[r, 2], dist[r, 3]):
                    if a < edge < b:
                        b = edge
            for r in range(payload.shape[0]):
                if a < payload[r, 0] < b:
                    b = payload[r, 0]
            mid = 0.5 * (a + b)
            d1 = 0.0
            d2 = 0.0
            for r in range(dist.shape[0]):
                if dist[r, 2] <= mid < dist[r, 3]:
                    if int(dist[r, 0]) == 0:
                        d1 += dist[r, 1]
                    else:
                        d2 += dist[r, 1]
            th_cur = theta0
            best = -np.inf
            for r in range(payload.shape[0]):
                if best < payload[r, 0] <= mid:
                    best = payload[r, 0]
                    th_cur = payload[r, 1:6]
            h_max = Ts / substeps
            steps = max(1, int(math.ceil((b - a) / h_max - 1e-9)))
            rk4(th_cur, x, a1 + d1, a2 + d2, (b - a) / steps, steps)
            a = b
        if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2]) and math.isfinite(x[3])):
            status = 2
            break
    if li == 0:  # stopped before the first row (at j = 0): keep the initial state, never an empty result
        traj(0.0, P, Q)
        idle_fill(P, S, Q, x)
        _log(li, 0.0, x, S, 0.0, 0.0, P, Gi, theta0, Q, lyap, payload, L_t, L_x, L_ctrl)
        li = 1
    carry[2], carry[3] = open_rec[0], open_rec[1]
    carry[4], carry[5] = n_cross, li
    carry[6], carry[7] = n_ev, 1.0 if started else 0.0
    return j_done, status


@njit(cache=True)
def idle_fill(P, S, Q, x):  # noqa: ANN001, ANN201
    """The logged signals of a controller that has not started (no reading accepted yet): no
    filter output, its initial estimate, no command, the barrier gain of the true error (Q: q_d)."""
    kind = int(P[P_BARRIER])
    for i in range(2):
        S[S_EF + i] = 0.0
        S[S_KE + i] = gain(kind, Q[0, i] - x[i], P[P_DELTA + i], P[P_KB + i])
        S[S_TAU + i] = 0.0
    for c in range(5):
        S[S_TH + c] = P[P_TH0 + c]


@njit(cache=True)
def _log(li, t, x, S, a1, a2, P, Gi, theta0, Q, lyap, payload, L_t, L_x, L_ctrl):  # noqa: ANN001, ANN201
    """Log row li: the plant state x, the controller's signals in S, the applied torque (a1, a2),
    V of Eq. (Vl) (Q holds q_d(t); NaN after a payload change)."""
    changed = False
    for r in range(payload.shape[0]):
        if payload[r, 0] <= t:
            changed = True
    L_ctrl[li, 13] = np.nan
    if lyap and not changed:
        L_ctrl[li, 13] = lyapunov(P, Gi, theta0, x, Q, S[S_EF:S_EF + 2], S[S_TH:S_TH + 5])
    L_t[li] = t
    for c in range(4):
        L_x[li, c] = x[c]
    L_ctrl[li, 0], L_ctrl[li, 1] = S[S_EF], S[S_EF + 1]
    L_ctrl[li, 2], L_ctrl[li, 3] = S[S_KE], S[S_KE + 1]
    for c in range(5):
        L_ctrl[li, 4 + c] = S[S_TH + c]
    L_ctrl[li, 9], L_ctrl[li, 10] = S[S_TAU], S[S_TAU + 1]
    L_ctrl[li, 11], L_ctrl[li, 12] = a1, a2


def pack_params(spec_barrier: str, K, k, Gamma, theta_hat0, Delta, traj_, adaptation: str, filter_method: str,  # noqa: ANN001
                strict: bool) -> np.ndarray:
    """The parameter vector the kernels read (layout at the top of this module)."""
    P = np.zeros(P_LEN)
    P[P_K:P_K + 2] = np.broadcast_to(np.asarray(k, float), (2,))
    P[P_KB:P_KB + 2] = np.broadcast_to(np.asarray(K, float), (2,))
    P[P_DELTA:P_DELTA + 2] = Delta
    P[P_GAMMA:P_GAMMA + 25] = np.asarray(Gamma, float).reshape(25)
    P[P_TH0:P_TH0 + 5] = theta_hat0
    P[P_AMP:P_AMP + 2] = traj_.amplitude
    P[P_FREQ:P_FREQ + 2] = traj_.frequency
    P[P_RAMP] = traj_.ramp_rate
    P[P_OFF:P_OFF + 2] = traj_.offset
    P[P_BARRIER] = {"log": LOG, "tan": TAN, "tan_scaled": TAN_SCALED, "none": NONE}[spec_barrier]
    P[P_ADAPT] = {"stieltjes": STIELTJES, "stieltjes_trapezoid": STIELTJES_TRAPEZOID, "derivative": DERIVATIVE}[adaptation]
    P[P_FILTER] = {"foh": FOH, "zoh": ZOH, "euler": EULER}[filter_method]
    P[P_STRICT] = 1.0 if strict else 0.0
    return P


def supports(scenario) -> str | None:  # noqa: ANN001
    """``None`` if the fast sampled path runs ``scenario``; otherwise the reason it does not."""
    if scenario.mode != "sampled":
        return "continuous-time mode"
    if scenario.plant != "model":
        return f"plant = {scenario.plant!r}"
    return supports_model(scenario)


def supports_model(scenario) -> str | None:  # noqa: ANN001
    """``None`` if the kernels cover the scenario's robot, trajectory and controller."""
    from ..models.two_link import TwoLinkArm
    from ..scenario import BLFSpec
    from ..trajectories import SmoothStartSinusoid

    # exact types: a subclass may override the dynamics or q_d, which the kernels hard-code
    if type(scenario.robot) is not TwoLinkArm:
        return f"robot {type(scenario.robot).__name__}"
    if type(scenario.trajectory) is not SmoothStartSinusoid:
        return f"trajectory {type(scenario.trajectory).__name__}"
    if not isinstance(scenario.controller, BLFSpec):
        return f"controller {scenario.controller.label}"
    return None


#: Samples per call of the compiled sampled loop: the working memory is a few chunks' noise.
CHUNK = 1 << 16


def simulate_sampled(scenario, progress=None):  # noqa: ANN001, ANN201
    """Fast equivalent of the reference sampled loop for a :func:`supports`-ed scenario.

    Returns the same :class:`~blfcontrol.results.SimResult` (up to rounding: the tests hold the
    two to 1e-9 rad).
    """
    from ..actuators import TorqueSaturation
    from ..disturbances import PayloadChange, TorqueDisturbance
    from ..errors import BoundViolationError

    sc = scenario
    spec = sc.controller
    ctrl = sc.build_controller()  # validates, and gives the checked gains
    n_samples = int(math.floor(sc.duration * sc.rate_hz + 1e-9))
    log_every = sc.log_every
    n_log = n_samples // log_every + 1
    P = pack_params(spec.barrier, ctrl.barrier.K if hasattr(ctrl.barrier, "K") else np.ones(2), ctrl.k,
                    ctrl.Gamma, ctrl.theta_hat0, np.asarray(sc.Delta), sc.trajectory, spec.adaptation,
                    spec.filter_method, False)
    q0, dq0 = sc.initial_state()
    x0 = np.concatenate([q0, dq0])
    lim = sc.torque_limit()
    rate = np.full(2, np.inf)
    if isinstance(sc.actuator, TorqueSaturation) and sc.actuator.rate_limit is not None:
        rate = np.broadcast_to(np.asarray(sc.actuator.rate_limit, float), (2,)).copy()
    std = np.broadcast_to(np.asarray(sc.sensor.noise_std, float), (2,))
    # the same draws, in the same order, as sensors.EncoderState's one (n,) call per reading:
    # NumPy's Generator fills blocks in the order of successive calls (checked by the tests), so
    # drawing them a chunk at a time gives the same stream
    rng = np.random.default_rng(sc.seed) if np.any(std > 0) else None
    zeros = np.zeros((CHUNK + 1, 2))
    dist = np.array([[j - 1, tq, d.start, d.end, 0.0] for d in sc.disturbances if isinstance(d, TorqueDisturbance)
                     for j, tq in zip(d.joints, d.torque)], dtype=float).reshape(-1, 5)
    payload = np.array([[d.time, *d.theta] for d in sc.disturbances if isinstance(d, PayloadChange)],
                       dtype=float).reshape(-1, 6)
    L_t = np.empty(n_log)
    L_x = np.empty((n_log, 4))
    L_c = np.empty((n_log, 14))
    cross = np.zeros((10000, 4))
    Gi = np.linalg.inv(np.asarray(ctrl.Gamma, float))
    x, S = x0.copy(), np.zeros(S_LEN)
    delay = int(sc.sensor.delay_samples)
    hist, carry = np.zeros((delay + 1, 2)), np.array([0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    faults = np.array([[f.joint - 1, 0.0 if f.kind == "dropout" else 1.0, f.start, f.end] for f in sc.sensor.faults],
                      dtype=float).reshape(-1, 4)
    frozen, last_y = np.zeros((faults.shape[0], 2)), np.zeros(2)
    # every rejected reading falls inside a fault's window: that many samples bound the events
    n_events = sum(int(math.ceil((min(f.end, sc.duration + 1.0 / sc.rate_hz) - f.start) * sc.rate_hz)) + 2
                   for f in sc.sensor.faults if f.start <= sc.duration)
    events = np.zeros((max(n_events, 1), 2))
    safe = sc.fault_mode == "safe"
    theta, Ts, res = np.asarray(sc.robot.theta, float), 1.0 / sc.rate_hz, float(sc.sensor.resolution)
    lim, Delta = lim.astype(float), np.asarray(sc.Delta, float)
    j0, r_next, status, j_done = 0, 0, 0, 0
    interrupted = False
    while j0 <= n_samples and status == 0:
        j1 = min(j0 + CHUNK, n_samples + 1)
        n_read = j1 + 1 - r_next  # readings r_next .. j1
        noise = std * rng.standard_normal((n_read, 2)) if rng is not None else zeros[:n_read]
        try:
            j_done, status = run_sampled(
                P, theta, x, Ts, j0, j1, n_samples, int(sc.substeps), log_every, lim, rate, res,
                noise, r_next, delay, dist, payload, Delta, bool(sc.strict), L_t, L_x, L_c,
                cross, Gi, True, S, hist, carry, faults, frozen, last_y, safe, events)
            r_next, j0 = j1 + 1, j1
            if progress is not None and status == 0:
                progress(min(j1 / (n_samples + 1), 1.0))
        except KeyboardInterrupt:  # Ctrl-C between chunks: keep the chunks done
            interrupted = True
            break
    if status == 1:
        raise BoundViolationError(
            f"|e| reached the bound Delta at t = {j_done / sc.rate_hz:.6g} s (strict mode)")
    li, nc = int(carry[5]), int(carry[4])
    if progress is not None and not interrupted:
        progress(1.0)
    from ..simulate import _make_result, _meta

    result = _make_result(sc, ctrl, L_t[:li], L_x[:li, :2].copy(), L_x[:li, 2:].copy(), L_c[:li, 0:2].copy(),
                          L_c[:li, 2:4].copy(), L_c[:li, 4:9].copy(), L_c[:li, 9:11].copy(), L_c[:li, 11:13].copy(),
                          lyapunov=L_c[:li, 13].copy())
    crossings = [{"joint": int(c[0]) + 1, "t": float(c[1]), "t_end": float(c[2]), "peak_rad": float(c[3]),
                  "peak_deg": float(np.rad2deg(c[3]))} for c in cross[:nc]]
    fault_log = [{"t": float(t_ev), "message": f"non-finite measurement of joint {int(j_ev) + 1} at t = {t_ev:.6g} s: "
                  "nan; the controller state is unchanged"} for t_ev, j_ev in events[:int(carry[6])]]
    t_stop = j_done / sc.rate_hz
    if status == 0:
        st = "completed"
    elif status == 3:
        st = f"stopped at t = {t_stop:.6g} s: {fault_log[-1]['message']}"
    elif status == 4:
        try:  # the reference's message for the same measured error
            check_inside_bound(carry[8:10].copy(), Delta)
        except ConfigurationError as exc:
            why = str(exc)
        fault_log.append({"t": t_stop, "message": why})
        st = f"stopped at t = {t_stop:.6g} s: the controller could not start: {why}"
    else:
        st = f"stopped at t = {(j_done + 1) / sc.rate_hz:.6g} s: the plant state became non-finite"
    if interrupted:
        st = f"stopped at t = {L_t[li - 1] if li else 0.0:.6g} s: interrupted (Ctrl-C)"
    result.meta.update(_meta(sc, st, crossings))
    result.meta["faults"] = fault_log
    result.meta["sampling"] = {"plant": "model", "rate_hz": sc.rate_hz, "substeps": sc.substeps,
                               "samples": j_done + 1, "adaptation": spec.adaptation,
                               "filter_method": spec.filter_method, "path": "fast"}
    return result


class TwoLinkRealtime:
    """Compiled real-time form of the two-link BLF controller: same API as
    :class:`~blfcontrol.controllers.blf.BLFRealtime` (``reset``, ``step``, ``signals``,
    ``crossings``), with the state in preallocated arrays and one compiled call per step."""

    def __init__(self, spec, *, adaptation: str, filter_method: str, strict: bool) -> None:  # noqa: ANN001
        self.spec = spec
        K = getattr(spec.barrier, "K", np.ones(2))
        kind = type(spec.barrier).__name__
        barrier = {"LogBarrier": "log", "TanBarrier": "tan", "ScaledTanBarrier": "tan_scaled",
                   "ConstantGain": "none"}[kind]
        self.P = pack_params(barrier, K, spec.k, spec.Gamma, spec.theta_hat0, np.asarray(spec.barrier.Delta),
                             spec.trajectory, adaptation, filter_method, strict)
        self.S = np.zeros(S_LEN)
        self.Q = np.empty((4, 2))
        self.Delta = np.asarray(spec.barrier.Delta)
        self.strict = strict
        self.adaptation = adaptation
        self.filter_method = filter_method
        self.crossings: list[tuple[float, int, float]] = []

    @property
    def n(self) -> int:
        return 2

    def _check(self, t: float, q) -> tuple[float, float]:  # noqa: ANN001
        if len(q) != 2:
            raise MeasurementError(f"measurement q must have shape (2,), got {np.shape(q)}")
        q1 = float(q[0])
        q2 = float(q[1])
        if q1 - q1 != 0.0 or q2 - q2 != 0.0:  # NaN or inf (cheaper than two isfinite calls)
            j = 1 if math.isfinite(q1) else 0
            raise MeasurementError(f"non-finite measurement of joint {j + 1} at t = {t:.6g} s: {q[j]}; "
                                   "the controller state is unchanged")
        return q1, q2

    def reset(self, t0: float, q0) -> None:  # noqa: ANN001
        q1, q2 = self._check(t0, q0)
        self.spec.barrier.check_start(self.spec.trajectory(float(t0)).q - np.array([q1, q2]))
        self.crossings = []
        ctrl_reset(float(t0), q1, q2, self.P, self.S, self.Q)

    def step(self, t: float, q) -> np.ndarray:  # noqa: ANN001
        if self.S[S_READY] == 0.0:
            raise ConfigurationError("call reset(t0, q0) before step(t, q)")
        q1, q2 = self._check(t, q)
        code = ctrl_step(float(t), q1, q2, self.P, self.S, self.Q)
        if code != 0:
            e = self.spec.trajectory(float(t)).q - np.array([q1, q2])
            over = np.abs(e) - self.Delta
            if code == -2:
                raise ConfigurationError(f"step time t = {t:.9g} s is before the previous step's "
                                         f"{self.S[S_T]:.9g} s; time must not decrease")
            i = int(np.argmax(over))
            if code == -1:
                raise BoundViolationError(
                    f"measured error of joint {i + 1} is {np.rad2deg(e[i]):.4g} deg at t = {t:.6g} s, "
                    f"on or past the bound Delta = {np.rad2deg(self.Delta[i]):.4g} deg")
            for i in np.flatnonzero(over >= 0):
                self.crossings.append((float(t), int(i) + 1, float(over[i])))
        return self.S[S_TAU:S_TAU + 2].copy()

    def signals(self) -> dict[str, np.ndarray]:
        S = self.S
        return {"e": S[S_E:S_E + 2].copy(), "e_f": S[S_EF:S_EF + 2].copy(), "K_e": S[S_KE:S_KE + 2].copy(),
                "theta_hat": S[S_TH:S_TH + 5].copy(), "tau_cmd": S[S_TAU:S_TAU + 2].copy()}
