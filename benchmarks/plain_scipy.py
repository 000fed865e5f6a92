"""The paper's closed loop as a plain SciPy user writes it: a NumPy right-hand side (states q, dq,
w, theta_hat; the two-link arm, Eq. (expdesiredtraj), Eqs. (ef), (wdot), (Keln), (tau), (uRule))
integrated by LSODA through ``scipy.integrate.odeint`` on a 1 ms output grid, at the project's
tolerances. It imports NumPy and SciPy only, so that ``python benchmarks/plain_scipy.py`` is the
whole-process anchor of ``bench_startup.py``; ``bench_paper.py`` times the same function inside a
process (its baseline (a)). Written once here, for both.
"""

from __future__ import annotations

import sys
import time
from types import SimpleNamespace

import numpy as np
from scipy.integrate import odeint, solve_ivp

P1, P2, P3, FD1, FD2 = 3.473, 0.196, 0.242, 5.3, 1.1
K_GAIN = np.array([80.0, 20.0])
KB = np.array([2.0, 2.0])
D2 = np.deg2rad(7.0) ** 2
GAMMA = np.array([50.0, 0.5, 1.0, 80.0, 2.5])
AMP = np.array([0.7, 1.2])
E0 = np.deg2rad([2.9, 2.9])


def qd(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ex = np.exp(-0.3 * t**3)
    g, g1, g2 = 1 - ex, 0.9 * t**2 * ex, (1.8 * t - 0.81 * t**4) * ex
    s, c = np.sin(t), np.cos(t)
    return AMP * s * g, AMP * (c * g + s * g1), AMP * (-s * g + 2 * c * g1 + s * g2)


def regressor(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    return np.array([
        [a[0], a[1], c2 * (2 * a[0] + a[1]) - s2 * (2 * v[0] * v[1] + v[1] ** 2), v[0], 0.0],
        [0.0, a[0] + a[1], c2 * a[0] + s2 * v[0] ** 2, 0.0, v[1]],
    ])


def plain_numpy(duration: float, method: str = "LSODA", rtol: float = 1e-9, atol: float = 1e-11):  # noqa: ANN201
    """(a): plain NumPy RHS for solve_ivp; returns (wall seconds, the solution, rhs calls)."""

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, dq, w, th = x[:2], x[2:4], x[4:6], x[6:]
        q_d, dq_d, ddq_d = qd(t)
        e, de = q_d - q, dq_d - dq
        e_f = -K_GAIN * e + w
        Ke = KB / (D2 - e**2)
        Yd = regressor(q_d, dq_d, ddq_d)
        tau = np.clip(Yd @ th + Ke * e - K_GAIN * e_f, -10, 10)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M = np.array([[P1 + 2 * P3 * c2, P2 + P3 * c2], [P2 + P3 * c2, P2]])
        Vm = np.array([[-P3 * s2 * dq[1], -P3 * s2 * (dq[0] + dq[1])], [P3 * s2 * dq[0], 0]])
        ddq = np.linalg.solve(M, tau - Vm @ dq - np.array([FD1, FD2]) * dq)
        eta = de + e + e_f
        return np.concatenate([dq, ddq, -(K_GAIN + 1) * e_f - K_GAIN * e + Ke * e, GAMMA * (Yd.T @ eta)])

    x0 = np.concatenate([-E0, [0, 0], K_GAIN * E0, np.zeros(5)])
    t_eval = np.arange(0.0, duration + 1e-12, 1e-3)
    if method == "odeint":  # the same LSODA through SciPy's older interface: no Python between steps
        w0 = time.perf_counter()
        Y, info = odeint(rhs, x0, t_eval, rtol=rtol, atol=atol, tfirst=True, full_output=True)
        wall = time.perf_counter() - w0
        assert info["message"] == "Integration successful.", info["message"]
        return wall, SimpleNamespace(t=t_eval, y=Y.T), int(info["nfe"][-1])
    w0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, duration), x0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    wall = time.perf_counter() - w0
    assert sol.success, sol.message
    return wall, sol, sol.nfev


if __name__ == "__main__":  # the whole-process anchor: the paper's 60 s (or argv[1] s), its max |e| printed
    wall, sol, nfev = plain_numpy(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0, "odeint")
    e = np.array([qd(t)[0] for t in sol.t]) - sol.y[:2].T
    print(f"plain SciPy: {wall:.3f} s integrating, {nfev} calls, max |e| = {np.degrees(np.abs(e).max(0))} deg")
