"""Compiled continuous-time closed loop of the two-link arm (Numba).

The right-hand side is that of :func:`blfcontrol.simulate._simulate_continuous` for the two-link
arm and the paper's controller (:meth:`~blfcontrol.controllers.blf.BLFController.compute`:
Eqs. (ef), (wdot), (tau), (hattheta) with ``rho``'s integrand), integrated by the Dormand-Prince
5(4) pair with the usual error control and its fourth-order dense output -- the method of
SciPy's ``RK45``, written here so that the whole integration runs compiled (SciPy's integrators
call the right-hand side through Python at every stage, which costs more than the right-hand side
itself). Integration restarts at disturbance switching times, and stops at a crossing of the bound
(to ``BOUND_EVENT_MARGIN``), located on the dense output by bisection.

Its tolerances are those of the scenario, tightened to at most ``rtol = 1e-11``, ``atol = 1e-13``:
a fifth-order method needs them to match the reference path's eighth-order DOP853 to 1e-9 rad.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .two_link import (
    NONE,
    P_BARRIER,
    P_DELTA,
    P_GAMMA,
    P_K,
    P_KB,
    P_TH0,
    forward,
    gain,
    lyapunov,
    regressor,
    regressor_dot,
    supports_model,
    traj,
)

NX = 11  # q (2), dq (2), w (2), rho (5)

_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@njit(cache=True)
def signals(t, x, P, Q, Y, D, out):  # noqa: ANN001, ANN201
    """BLFController.compute at (t, q, [w, rho]): out = [tau (2), dw (2), drho (5), e_f (2),
    K_e (2), theta_hat (5)]."""
    traj(t, P, Q)
    regressor(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Y)
    regressor_dot(Q[0, 1], Q[1, 0], Q[1, 1], Q[2, 0], Q[2, 1], Q[3, 0], Q[3, 1], D)
    kind = int(P[P_BARRIER])
    e0 = Q[0, 0] - x[0]
    e1 = Q[0, 1] - x[1]
    k0, k1 = P[P_K], P[P_K + 1]
    if kind == NONE:
        g0 = gain(kind, e0, P[P_DELTA], P[P_KB])
        g1 = gain(kind, e1, P[P_DELTA + 1], P[P_KB + 1])
    else:  # the exact gain of Eq. (Keln)/(Ketr) (no safe clip: the run stops before the bound)
        d0, d1 = P[P_DELTA] ** 2, P[P_DELTA + 1] ** 2
        if kind == 0:
            g0, g1 = P[P_KB] / (d0 - e0 * e0), P[P_KB + 1] / (d1 - e1 * e1)
        else:
            t0 = math.tan(0.5 * math.pi * e0 * e0 / d0)
            t1 = math.tan(0.5 * math.pi * e1 * e1 / d1)
            s0, s1 = (1.0, 1.0) if kind == 1 else (P[P_KB] / d0, P[P_KB + 1] / d1)
            g0, g1 = s0 * (1.0 + t0 * t0), s1 * (1.0 + t1 * t1)
    ef0 = x[4] - k0 * e0
    ef1 = x[5] - k1 * e1
    for r in range(5):
        acc = P[P_TH0 + r]
        for c in range(5):
            acc += P[P_GAMMA + 5 * r + c] * (x[6 + c] + Y[0, c] * e0 + Y[1, c] * e1)
        out[13 + r] = acc
    for i in range(2):
        tau = (g0 * e0 - k0 * ef0) if i == 0 else (g1 * e1 - k1 * ef1)
        for c in range(5):
            tau += Y[i, c] * out[13 + c]
        out[i] = tau
    out[2] = (g0 - k0) * e0 - (k0 + 1.0) * ef0
    out[3] = (g1 - k1) * e1 - (k1 + 1.0) * ef1
    for c in range(5):
        out[4 + c] = Y[0, c] * (ef0 + e0) + Y[1, c] * (ef1 + e1) - (D[0, c] * e0 + D[1, c] * e1)
    out[9], out[10], out[11], out[12] = ef0, ef1, g0, g1


@njit(cache=True)
def rhs(t, x, P, th, limit, d1, d2, Q, Y, D, S, dx):  # noqa: ANN001, ANN201
    signals(t, x, P, Q, Y, D, S)
    t1 = min(max(S[0], -limit[0]), limit[0]) + d1
    t2 = min(max(S[1], -limit[1]), limit[1]) + d2
    a1, a2 = forward(th, x[1], x[2], x[3], t1, t2)
    dx[0], dx[1], dx[2], dx[3] = x[2], x[3], a1, a2
    for c in range(7):
        dx[4 + c] = S[2 + c]


@njit(cache=True)
def _bound_fn(t, x, P, Q, Delta_ev):  # noqa: ANN001, ANN201
    traj(t, P, Q)
    m = np.inf
    for i in range(2):
        v = Delta_ev[i] - abs(Q[0, i] - x[i])
        if v < m:
            m = v
    return m


@njit(cache=True)
def _dense(x_old, K, h, theta, out):  # noqa: ANN001, ANN201
    p0, p1, p2, p3 = theta, theta * theta, theta ** 3, theta ** 4
    for j in range(NX):
        acc = 0.0
        for s in range(7):
            acc += K[s, j] * (_P[s, 0] * p0 + _P[s, 1] * p1 + _P[s, 2] * p2 + _P[s, 3] * p3)
        out[j] = x_old[j] + h * acc


@njit(cache=True)
def integrate(P, x0, cuts, seg_theta, seg_dist, limit, rtol, atol, t_grid, barrier, Delta_ev, X_out,  # noqa: ANN001, ANN201
              stall_step, stall_steps):
    """Integrate over the segments [cuts[s], cuts[s+1]] (plant seg_theta[s], external torque
    seg_dist[s]); fill X_out at t_grid. Returns (rows written, nfev, t_stop or NaN, status):
    status 0 completed, 1 bound reached, 2 step too small, 3 stalled (the last stall_steps
    accepted steps averaged less than stall_step), 4 step too small after non-finite values;
    for status >= 1 the state at t_stop is in X_out[rows - 1]."""
    Q = np.empty((4, 2))
    Y = np.empty((2, 5))
    D = np.empty((2, 5))
    S = np.empty(18)
    K = np.empty((7, NX))
    x = x0.copy()
    xn = np.empty(NX)
    xs = np.empty(NX)
    xd = np.empty(NX)
    gi = 0
    nfev = 0
    n_grid = t_grid.size
    ring = np.empty(stall_steps + 1)  # the last accepted times, for the stall test
    n_acc = 0
    nonfinite = False
    while gi < n_grid and t_grid[gi] <= cuts[0]:
        X_out[gi] = x
        gi += 1
    for sgi in range(cuts.size - 1):
        ta, tb = cuts[sgi], cuts[sgi + 1]
        th = seg_theta[sgi]
        d1, d2 = seg_dist[sgi, 0], seg_dist[sgi, 1]
        t = ta
        rhs(t, x, P, th, limit, d1, d2, Q, Y, D, S, K[0])
        nfev += 1
        # initial step (Hairer, Norsett & Wanner, as scipy's select_initial_step)
        d0n = 0.0
        d1n = 0.0
        for j in range(NX):
            sc = atol + abs(x[j]) * rtol
            d0n += (x[j] / sc) ** 2
            d1n += (K[0, j] / sc) ** 2
        d0n = math.sqrt(d0n / NX)
        d1n = math.sqrt(d1n / NX)
        h0 = 1e-6 if (d0n < 1e-5 or d1n < 1e-5) else 0.01 * d0n / d1n
        h = min(h0, tb - ta)
        while t < tb:
            if h < 1e-14 * max(1.0, abs(t)):
                X_out[gi] = x
                return gi + 1, nfev, t, 4 if nonfinite else 2
            h = min(h, tb - t)
            for s in range(1, 6):
                for j in range(NX):
                    acc = 0.0
                    for r in range(s):
                        acc += _A[s, r] * K[r, j]
                    xs[j] = x[j] + h * acc
                rhs(t + _C[s] * h, xs, P, th, limit, d1, d2, Q, Y, D, S, K[s])
            for j in range(NX):
                acc = 0.0
                for r in range(6):
                    acc += _B[r] * K[r, j]
                xn[j] = x[j] + h * acc
            rhs(t + h, xn, P, th, limit, d1, d2, Q, Y, D, S, K[6])
            nfev += 6
            err = 0.0
            for j in range(NX):
                acc = 0.0
                for r in range(7):
                    acc += _E[r] * K[r, j]
                sc = atol + max(abs(x[j]), abs(xn[j])) * rtol
                err += (h * acc / sc) ** 2
            err = math.sqrt(err / NX)
            if not math.isfinite(err):
                nonfinite = True
                h *= 0.2
                continue
            nonfinite = False
            if err > 1.0:
                h *= max(0.2, 0.9 * err ** -0.2)
                continue
            t_new = t + h
            if barrier and _bound_fn(t_new, xn, P, Q, Delta_ev) <= 0.0:
                lo, hi = 0.0, 1.0
                for _ in range(80):  # bisection on the dense output
                    mid = 0.5 * (lo + hi)
                    _dense(x, K, h, mid, xd)
                    if _bound_fn(t + mid * h, xd, P, Q, Delta_ev) > 0.0:
                        lo = mid
                    else:
                        hi = mid
                t_stop = t + hi * h
                while gi < n_grid and t_grid[gi] < t_stop:
                    _dense(x, K, h, (t_grid[gi] - t) / h, X_out[gi])
                    gi += 1
                _dense(x, K, h, hi, X_out[gi])
                return gi + 1, nfev, t_stop, 1
            while gi < n_grid and t_grid[gi] <= t_new:
                _dense(x, K, h, (t_grid[gi] - t) / h, X_out[gi])
                gi += 1
            t = t_new
            x[:] = xn
            K[0, :] = K[6, :]
            ring[n_acc % (stall_steps + 1)] = t
            n_acc += 1
            if n_acc > stall_steps and t - ring[n_acc % (stall_steps + 1)] < stall_steps * stall_step:
                X_out[gi] = x
                return gi + 1, nfev, t, 3
            fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            h *= fac
    return gi, nfev, np.nan, 0


@njit(cache=True)
def collect(P, X, t, theta, Gi, limit, out_sig, out_V, payload_changed):  # noqa: ANN001, ANN201
    """Signals and V of Eq. (Vl) at the output samples: out_sig rows [e_f (2), K_e (2),
    theta_hat (5), tau_cmd (2), tau (2)]."""
    Q = np.empty((4, 2))
    Y = np.empty((2, 5))
    D = np.empty((2, 5))
    S = np.empty(18)
    for j in range(t.size):
        signals(t[j], X[j], P, Q, Y, D, S)
        out_sig[j, 0], out_sig[j, 1] = S[9], S[10]
        out_sig[j, 2], out_sig[j, 3] = S[11], S[12]
        for c in range(5):
            out_sig[j, 4 + c] = S[13 + c]
        out_sig[j, 9], out_sig[j, 10] = S[0], S[1]
        out_sig[j, 11] = min(max(S[0], -limit[0]), limit[0])
        out_sig[j, 12] = min(max(S[1], -limit[1]), limit[1])
        if payload_changed[j]:
            out_V[j] = np.nan
        else:
            traj(t[j], P, Q)
            out_V[j] = lyapunov(P, Gi, theta, X[j, :4], Q, S[9:11], S[13:18])


def supports(scenario) -> str | None:  # noqa: ANN001
    """``None`` if the compiled continuous path runs ``scenario``; otherwise why not."""
    if scenario.mode != "continuous":
        return "sampled mode"
    return supports_model(scenario)


def simulate_continuous(scenario, progress=None):  # noqa: ANN001, ANN201
    """Compiled equivalent of the reference continuous-time run (see the module text)."""
    from ..disturbances import PayloadChange, breakpoints, external_torque, plant_at
    from ..errors import BoundViolationError, SimulationError
    from ..results import excursions
    from ..simulate import BOUND_EVENT_MARGIN, _make_result, _meta, _output_grid
    from .two_link import pack_params

    sc = scenario
    spec = sc.controller
    ctrl = sc.build_controller()
    P = pack_params(spec.barrier, getattr(ctrl.barrier, "K", np.ones(2)), ctrl.k, ctrl.Gamma, ctrl.theta_hat0,
                    np.asarray(sc.Delta), sc.trajectory, "derivative", "foh", False)
    q0, dq0 = sc.initial_state()
    x0 = np.concatenate([q0, dq0, ctrl.initial_state(0.0, q0)])
    T = float(sc.duration)
    cuts = np.array([0.0, *breakpoints(sc.disturbances, 0.0, T), T])
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    seg_theta = np.array([plant_at(sc.robot, sc.disturbances, m).theta for m in mids], dtype=float)
    seg_dist = np.array([external_torque(sc.disturbances, m, 2) for m in mids], dtype=float)
    limit = sc.torque_limit().astype(float)
    t_grid = _output_grid(0.0, T, sc.effective_output_dt)
    X = np.empty((t_grid.size + 1, NX))
    barrier = spec.barrier != "none"
    Delta_ev = np.asarray(sc.Delta, float) * (1.0 - BOUND_EVENT_MARGIN)
    rtol = min(sc.solver.rtol, 1e-11)
    atol = min(sc.solver.atol, 1e-13)
    rows, nfev, t_stop, status = integrate(P, x0, cuts, seg_theta, seg_dist, limit, rtol, atol, t_grid,
                                           barrier, Delta_ev, X, float(sc.solver.stall_step),
                                           int(sc.solver.stall_steps))
    t = t_grid[:rows].copy()
    if status >= 1:
        t = np.append(t_grid[: rows - 1], t_stop)
        if rows >= 2 and t[-2] == t_stop:  # stopped exactly on a grid point: keep one row
            t, X = t[:-1], np.delete(X, rows - 1, axis=0)
            rows -= 1
    X = X[:rows]
    if rows == 0 or not np.all(np.isfinite(X)):
        raise SimulationError("the closed loop produced a non-finite value")
    changed = np.zeros(t.size, bool)
    for d in sc.disturbances:
        if isinstance(d, PayloadChange):
            changed |= t >= d.time
    sig = np.empty((t.size, 13))
    V = np.empty(t.size)
    collect(P, X, t, np.asarray(sc.robot.theta, float), np.linalg.inv(np.asarray(ctrl.Gamma, float)), limit, sig, V, changed)
    if progress is not None:
        progress(1.0)
    result = _make_result(sc, ctrl, t, X[:, :2].copy(), X[:, 2:4].copy(), sig[:, 0:2].copy(), sig[:, 2:4].copy(),
                          sig[:, 4:9].copy(), sig[:, 9:11].copy(), sig[:, 11:13].copy(), lyapunov=V)
    Delta = np.asarray(sc.Delta)
    if status == 1:
        j = int(np.argmin(Delta_ev - np.abs(result.e[-1])))
        crossings = [{"joint": j + 1, "t": float(t_stop), "t_end": float(t_stop), "peak_rad": 0.0, "peak_deg": 0.0}]
        st = (f"stopped at t = {t_stop:.6g} s: |e_{j + 1}| reached the bound Delta "
              f"(to {BOUND_EVENT_MARGIN:g} relative; the barrier is undefined beyond it)")
        if sc.strict:
            raise BoundViolationError(st + " (strict mode)")
    else:
        st = "completed"
        if status >= 2:
            why = {2: "the integrator failed: the step size fell below the spacing of floating-point times",
                   3: (f"the solver stalled: its last {sc.solver.stall_steps} steps averaged less than "
                       f"{sc.solver.stall_step:g} s (a stiff closed loop? give the reference path a stiff "
                       "method, solver.method = 'Radau' with simulate(fast=False), or lower solver.stall_step_s)"),
                   4: f"the closed loop produced a non-finite value near t = {t_stop:.6g} s"}[status]
            st = f"stopped at t = {t_stop:.6g} s: {why}"
        crossings = [] if barrier else excursions(result.t, result.e, Delta)
        if crossings and sc.strict:
            raise BoundViolationError(f"|e_{crossings[0]['joint']}| reached the bound Delta at "
                                      f"t = {crossings[0]['t']:.6g} s (strict mode)")
    result.meta.update(_meta(sc, st, crossings))
    result.meta["solver"] = {"method": "RK45 (compiled)", "rtol": rtol, "atol": atol, "nfev": int(nfev),
                             "path": "fast"}
    return result
