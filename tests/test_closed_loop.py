"""Identities of the paper's analysis, checked along simulated runs."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

import blfcontrol as bc
from blfcontrol.lyapunov import eta as eta_of, lyapunov_rate


def central_derivative(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second-order central difference on the inner samples (uniform grid)."""
    h = t[1] - t[0]
    return (y[2:] - y[:-2]) / (2 * h)


def truncation_bound(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """|error| of the central difference <= h^2/6 max|y'''|; y''' estimated from the data,
    taken over a 5-sample neighbourhood and doubled so the estimate's own error is covered."""
    h = t[1] - t[0]
    d3 = np.abs(np.diff(y, n=3, axis=0)) / h**3  # y''' at the half-samples
    d3 = np.concatenate([d3[:1], d3], axis=0)  # align to inner samples 1..N-2
    from scipy.ndimage import maximum_filter1d

    d3 = maximum_filter1d(d3, size=5, axis=0)
    return 2.0 * h**2 / 6.0 * d3


def test_efdot_holds_along_a_run(short_run: bc.SimResult, paper: bc.Scenario) -> None:
    """de_f/dt = -e_f - k eta + K_e e, Eq. (efdot), with eta from the true velocity, Eq. (eta)."""
    r = short_run
    k = np.asarray(paper.controller.k)
    eta = eta_of(r.e, r.dq_d - r.dq, r.e_f)
    rhs = (-r.e_f - k * eta + r.K_e * r.e)[1:-1]
    lhs = central_derivative(r.t, r.e_f)
    bound = truncation_bound(r.t, r.e_f)
    err = np.abs(lhs - rhs)
    # solver error on e_f ~ rtol*|x| ~ 1e-11 divided by h = 1e-3 -> 1e-8 on top of truncation
    assert np.all(err <= bound + 1e-7), float(np.max(err - bound))
    assert float(np.max(np.abs(rhs))) > 0.1  # the check is not vacuous: e_f moves


def test_lyapunov_identity_along_an_unsaturated_run(short_run: bc.SimResult, paper: bc.Scenario) -> None:
    """dV/dt of Eq. (Vl) equals Eq. (dotVlBound3) (chi from Eq. (chi)) along the run."""
    r = short_run
    assert np.all(r.tau == r.tau_cmd)  # unsaturated: the identity holds without a correction
    ctrl = paper.replace(actuator=bc.IdealActuator()).build_controller()
    plant = paper.robot
    qd = paper.trajectory(r.t)
    rate = np.array(
        [
            lyapunov_rate(plant, ctrl, r.q[j], r.dq[j], qd.q[j], qd.dq[j], qd.ddq[j], r.e[j], r.e_f[j],
                          r.K_e[j], r.tau_cmd[j], r.tau[j])
            for j in range(1, r.t.size - 1)
        ]
    )
    numeric = central_derivative(r.t, r.lyapunov)
    bound = truncation_bound(r.t, r.lyapunov)
    err = np.abs(numeric - rate)
    assert np.all(err <= bound + 1e-7), float(np.max(err - bound))
    assert np.max(np.abs(rate)) > 1.0  # V changes a lot in the transient: not vacuous
    # No monotonicity claim here: the paper's gains are not shown to meet Eq. (k), and indeed
    # eta^T chi makes V rise by ~5e-4 during the first 0.06 s of this run.


def test_velocity_free_adaptation_equals_integrating_urule(paper: bc.Scenario) -> None:
    """An independent implementation: the same closed loop written from the paper's equations in
    this test, with theta_hat integrated by Eq. (uRule) (dtheta_hat/dt = Gamma Y_d^T eta, using the
    true velocity). The library's velocity-free Eq. (hattheta) must give the same run."""
    T = 10.0
    sc = paper.replace(duration=T, output_dt=0.01, solver=bc.SolverOptions(rtol=1e-11, atol=1e-13))
    lib = bc.simulate(sc)

    p1, p2, p3, fd1, fd2 = 3.473, 0.196, 0.242, 5.3, 1.1
    k = np.array([80.0, 20.0])
    K = np.array([2.0, 2.0])
    D2 = np.deg2rad(7.0) ** 2
    G = np.array([50.0, 0.5, 1.0, 80.0, 2.5])
    A = np.array([0.7, 1.2])

    def qd(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ex = np.exp(-0.3 * t**3)
        g, g1, g2 = 1 - ex, 0.9 * t**2 * ex, (1.8 * t - 0.81 * t**4) * ex
        s, c = np.sin(t), np.cos(t)
        return A * s * g, A * (c * g + s * g1), A * (-s * g + 2 * c * g1 + s * g2)

    def Y(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        return np.array([
            [a[0], a[1], c2 * (2 * a[0] + a[1]) - s2 * (2 * v[0] * v[1] + v[1] ** 2), v[0], 0],
            [0, a[0] + a[1], c2 * a[0] + s2 * v[0] ** 2, 0, v[1]],
        ])

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, dq, w, th = x[:2], x[2:4], x[4:6], x[6:]
        q_d, dq_d, ddq_d = qd(t)
        e, de = q_d - q, dq_d - dq
        e_f = -k * e + w
        Ke = K / (D2 - e**2)
        Yd = Y(q_d, dq_d, ddq_d)
        tau = np.clip(Yd @ th + Ke * e - k * e_f, -10, 10)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M = np.array([[p1 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])
        Vm = np.array([[-p3 * s2 * dq[1], -p3 * s2 * (dq[0] + dq[1])], [p3 * s2 * dq[0], 0]])
        ddq = np.linalg.solve(M, tau - Vm @ dq - np.array([fd1, fd2]) * dq)
        eta = de + e + e_f
        return np.concatenate([dq, ddq, -(k + 1) * e_f - k * e + Ke * e, G * (Yd.T @ eta)])

    e0 = np.deg2rad([2.9, 2.9])
    x0 = np.concatenate([-e0, [0, 0], k * e0, np.zeros(5)])
    ref = solve_ivp(rhs, (0, T), x0, method="DOP853", t_eval=lib.t, rtol=1e-11, atol=1e-13)
    assert ref.success
    th_ref = ref.y[6:].T
    # both integrations are accurate to ~1e-10; 1e-7 leaves room for their different error paths
    np.testing.assert_allclose(lib.theta_hat, th_ref, atol=1e-7)
    np.testing.assert_allclose(lib.q, ref.y[:2].T, atol=1e-9)
    assert np.ptp(th_ref[:, 0]) > 1.0  # the estimates move: the comparison is not vacuous


def test_forced_crossing_stops_and_says_where() -> None:
    """With a torque limit far too small the bound cannot be kept: the run ends at the crossing."""
    sc = bc.paper_scenario().replace(duration=10.0, actuator=bc.TorqueSaturation(0.5))
    r = bc.simulate(sc)
    assert "reached the bound" in r.meta["status"]
    c = r.meta["crossings"][0]
    assert 0.0 < c["t"] < 10.0
    assert np.all(np.isfinite(r.e))
    assert r.t[-1] == c["t"]
    j = c["joint"] - 1
    # the last sample is the crossing: |e_j| = (1 - margin) Delta_j to the event root-finder's precision
    np.testing.assert_allclose(abs(r.e[-1, j]), r.Delta[j] * (1 - 1e-6), rtol=1e-9)
    summary = bc.summarize(r)
    assert summary["constraint_held"] is False
