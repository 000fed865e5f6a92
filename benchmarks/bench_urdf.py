"""Speed of a URDF arm's closed loop (the Franka Panda, 7 joints) against the ways users run it.

Prints one table, all measured in this run on this machine: 20 s at 1 kHz (two plant steps a
sample) of the bundled ``panda`` scenario (the Pinocchio model as the plant) and of ``panda_real``
(the hand-written independent MJCF simulated by MuJoCo), each run

- by blfcontrol's compiled loop (URDF dynamics compiled, MuJoCo stepped through its C API), best
  of three;
- by blfcontrol's reference loop (NumPy controller, Pinocchio's and MuJoCo's Python calls), the
  loop every URDF arm ran before it had a compiled form;
- by a plain-Python loop written below the way a user would write it: the controller in NumPy,
  ``Y_d`` from Pinocchio's ``computeJointTorqueRegressor`` gathered to the base parameters, the
  plant by Pinocchio's ``aba`` in classical RK4 or by ``mujoco.mj_step``.

Then the cost of the library calls a sample cannot avoid, and the real-time ``step(t, q)`` median.
Run: ``python benchmarks/bench_urdf.py [--duration 20]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import mujoco
import numpy as np
import pinocchio as pin

os.environ.setdefault("BLFCONTROL_COLD_RUN", "compile")  # this times the compiled paths: a first run compiles

import blfcontrol as bc
from bench_paper import step_median_us, timed  # the same timing as the paper's benchmark
from blfcontrol.integrators import rk4_hold
from blfcontrol.plants import make_plant


def plain_loop(sc: bc.Scenario) -> float:
    """The controller of Eqs. (ef)-(tau) in plain NumPy at 1 kHz with a Stieltjes adaptation sum,
    a held-input filter update and the scenario's gains; returns wall seconds."""
    ctrl = sc.build_controller()
    arm = sc.robot
    k, Kb = np.asarray(ctrl.k, float), np.asarray(sc.controller.K, float)
    D2 = np.asarray(sc.Delta, float) ** 2
    Gamma = np.asarray(ctrl.Gamma, float)
    theta0 = np.asarray(ctrl.theta_hat0, float)
    limit = sc.torque_limit()
    T = sc.sample_period
    lam = k + 1
    a = np.exp(-lam * T)
    q, dq = sc.initial_state()
    if sc.plant == "mujoco":
        stepper = make_plant(sc)  # the same MuJoCo model; stepped below with mj_step directly
        stepper.reset(q, dq)
        model, data = stepper.plant.model, stepper.plant.data
    else:
        pm, pd = arm.model, arm.data
    m = sc.trajectory(0.0)
    e_prev = m.q - q
    w = k * e_prev
    Y_prev = arm.regressor(m.q, m.dq, m.ddq)
    sigma = np.zeros(arm.p)
    h_prev = Y_prev.T @ e_prev
    h = T / sc.substeps
    fd = arm.damping

    def f(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(pm, pd, q, v, tau - fd * v)

    w0 = time.perf_counter()
    for j in range(int(round(sc.duration / T)) + 1):
        t = j * T
        if sc.plant == "mujoco":
            q = data.qpos.copy()
        m = sc.trajectory(t)
        e = m.q - q
        Ke = Kb / (D2 - e**2)
        u = (k**2 + Ke) * e
        if j:
            w = a * w + (1 - a) / lam * u
        e_f = w - k * e
        Yd = arm.regressor(m.q, m.dq, m.ddq)
        hj = Yd.T @ (e_f + e)
        sigma = sigma + 0.5 * T * (h_prev + hj) + Y_prev.T @ (e - e_prev)
        theta_hat = theta0 + Gamma @ sigma
        tau = np.clip(Yd @ theta_hat + Ke * e - k * e_f, -limit, limit)
        if sc.plant == "mujoco":
            data.ctrl[:] = tau
            mujoco.mj_step(model, data, nstep=sc.substeps)
        else:  # classical RK4 in NumPy (the library's reference form) on Pinocchio's aba
            q, dq = rk4_hold(f, q, dq, tau, h, sc.substeps)
        e_prev, Y_prev, h_prev = e, Yd, hj
    return time.perf_counter() - w0


def per_call_us(fn, n: int = 20000) -> float:  # noqa: ANN001
    clock = time.perf_counter_ns
    samples = []
    for _ in range(n):
        c0 = clock()
        fn()
        samples.append(clock() - c0)
    return statistics.median(samples[100:]) / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    print(f"Franka Panda (7 joints), {args.duration:g} s at 1 kHz, 2 plant steps a sample; {os.cpu_count()} cores")
    print(f"{'plant':<34}{'compiled [s]':>13}{'reference [s]':>15}{'plain Python [s]':>18}   ratios (compiled vs)")
    for name, label in (("panda", "Pinocchio model (RK4)"), ("panda_real", "independent MJCF (MuJoCo)")):
        sc = bc.load_scenario(name).replace(duration=args.duration)
        bc.simulate(sc.replace(duration=0.01))  # load the compiled kernels (compiled once per machine)
        t_fast = timed(lambda sc=sc: bc.simulate(sc), repeat=3)
        t_ref = timed(lambda sc=sc: bc.simulate(sc, fast=False))
        t_plain = plain_loop(sc)
        print(f"{label:<34}{t_fast:>13.3f}{t_ref:>15.3f}{t_plain:>18.3f}   "
              f"{t_ref / t_fast:.1f}x reference, {t_plain / t_fast:.1f}x plain")
    # the calls a sample makes that no loop can avoid, for scale
    sc = bc.load_scenario("panda_real")
    arm = sc.robot
    q, dq, a = np.full(7, 0.3), np.full(7, 0.2), np.full(7, 0.1)
    st = make_plant(sc)
    st.reset(q, dq)
    mm, md = st.plant.model, st.plant.data
    print(f"per call (median): Pinocchio aba {per_call_us(lambda: pin.aba(arm.model, arm.data, q, dq, a)):.2f} us, "
          f"computeJointTorqueRegressor "
          f"{per_call_us(lambda: pin.computeJointTorqueRegressor(arm.model, arm.data, q, dq, a)):.2f} us, "
          f"mujoco.mj_step x2 (independent MJCF) {per_call_us(lambda: mujoco.mj_step(mm, md, nstep=2), 5000):.2f} us")
    panda = bc.load_scenario("panda")
    print(f"step(t, q) median per call, Panda (compiled Y_d and step): "
          f"{step_median_us(panda.build_controller(), panda.trajectory):.2f} us "
          f"(goal: <= 10 us)")


if __name__ == "__main__":
    main()
