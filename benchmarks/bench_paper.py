"""Speed of the paper's closed loop against the two ways users write it today.

Prints one table, all measured in this run on this machine:

(a) the paper's closed loop as a plain NumPy right-hand side for ``scipy.integrate.solve_ivp``
    (written below the way a researcher would: states q, dq, w, theta_hat; DOP853 with the
    project's tolerances; output on the same 1 ms grid);
(b) the controller in plain Python/NumPy stepping a MuJoCo model of the same arm at 1 kHz.

and blfcontrol's sampled (1 kHz) and continuous-time runs of the same scenario, plus the
real-time ``step(t, q)`` per call. Run: ``python benchmarks/bench_paper.py [--duration 60]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

import blfcontrol as bc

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


def baseline_a(duration: float) -> float:
    """(a): plain NumPy RHS for solve_ivp; returns wall seconds."""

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
    w0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, duration), x0, method="DOP853", t_eval=t_eval, rtol=1e-9, atol=1e-11)
    wall = time.perf_counter() - w0
    assert sol.success
    return wall


def baseline_b(duration: float) -> float:
    """(b): the controller in plain Python stepping MuJoCo at 1 kHz (two 0.5 ms steps)."""
    import mujoco

    from blfcontrol.models.mujoco_plant import mjcf_from_arm
    from blfcontrol.models.urdf import PinocchioArm, two_link_urdf

    model = mujoco.MjModel.from_xml_string(mjcf_from_arm(PinocchioArm(two_link_urdf()), torque_limit=[10, 10],
                                                         timestep=5e-4))
    data = mujoco.MjData(model)
    data.qpos[:] = -E0
    mujoco.mj_forward(model, data)
    T = 1e-3
    lam = K_GAIN + 1
    a = np.exp(-lam * T)
    e_prev = E0.copy()
    w = K_GAIN * E0
    q_d, dq_d, ddq_d = qd(0.0)
    Y_prev = regressor(q_d, dq_d, ddq_d)
    sigma = np.zeros(5)
    h_prev = Y_prev.T @ E0
    w0 = time.perf_counter()
    for j in range(int(round(duration / T)) + 1):
        t = j * T
        q = data.qpos.copy()
        q_d, dq_d, ddq_d = qd(t)
        e = q_d - q
        Ke = KB / (D2 - e**2)
        u = (K_GAIN**2 + Ke) * e
        if j:
            w = a * w + (1 - a) / lam * u  # held-input filter update (what a user would write)
        e_f = w - K_GAIN * e
        Yd = regressor(q_d, dq_d, ddq_d)
        h = Yd.T @ (e_f + e)
        sigma = sigma + 0.5 * T * (h_prev + h) + Y_prev.T @ (e - e_prev)
        theta_hat = GAMMA * sigma
        tau = np.clip(Yd @ theta_hat + Ke * e - K_GAIN * e_f, -10, 10)
        data.ctrl[:] = tau
        mujoco.mj_step(model, data, nstep=2)
        e_prev, Y_prev, h_prev = e, Yd, h
    return time.perf_counter() - w0


def timed(fn, repeat: int = 1) -> float:  # noqa: ANN001
    best = np.inf
    for _ in range(repeat):
        w0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - w0)
    return best


def step_median_us(ctrl, traj, n: int = 20000) -> float:  # noqa: ANN001
    rt = ctrl.realtime()
    ts = np.arange(1, n + 1) * 1e-3
    qs = traj(ts).q - 1e-3
    rt.reset(0.0, traj(0.0).q - 1e-3)
    step = rt.step
    clock = time.perf_counter_ns
    samples = []
    for t, q in zip(ts, qs):
        c0 = clock()
        step(t, q)
        samples.append(clock() - c0)
    return statistics.median(samples[100:]) / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    T = args.duration
    sampled = bc.load_scenario("paper_sampled").replace(duration=T)
    continuous = bc.paper_scenario().replace(duration=T)
    bc.simulate(sampled.replace(duration=0.01))  # load the compiled kernels (compiled once per machine)
    bc.simulate(continuous.replace(duration=0.01))
    rows = []
    t_a = baseline_a(T)
    t_b = baseline_b(T)
    t_s = timed(lambda: bc.simulate(sampled), repeat=3)
    t_c = timed(lambda: bc.simulate(continuous), repeat=3)
    rows.append(("(a) plain NumPy RHS + solve_ivp (continuous)", t_a, "", ""))
    rows.append(("(b) plain Python controller + MuJoCo, 1 kHz", t_b, "", ""))
    rows.append(("blfcontrol sampled, 1 kHz (fast path)", t_s, f"{t_a / t_s:.1f}x vs (a)", f"{t_b / t_s:.1f}x vs (b)"))
    rows.append((f"blfcontrol continuous time ({continuous.solver.method}, compiled)", t_c, f"{t_a / t_c:.2f}x vs (a)", ""))
    print(f"paper's scenario, {T:g} s simulated, on {__import__('os').cpu_count()} cores")
    print(f"{'run':<48}{'wall [s]':>10}  ratios")
    for name, wall, r1, r2 in rows:
        print(f"{name:<48}{wall:>10.3f}  {r1} {r2}")
    two = bc.paper_scenario()
    print(f"step(t, q) median per call, two-link: {step_median_us(two.build_controller(), two.trajectory):.2f} us")
    ref = two.build_controller().realtime(fast=False)
    ref.reset(0.0, two.initial_state()[0])
    w0 = time.perf_counter()
    for j in range(1, 2001):
        ref.step(j * 1e-3, two.trajectory(j * 1e-3).q - 1e-3)
    print(f"step(t, q) mean per call, two-link, reference (NumPy) path: {(time.perf_counter() - w0) / 2000 * 1e6:.1f} us")
    panda = bc.load_scenario("panda")
    print(f"step(t, q) median per call, Panda (Pinocchio regressor + compiled step): "
          f"{step_median_us(panda.build_controller(), panda.trajectory, n=5000):.1f} us")


if __name__ == "__main__":
    main()
