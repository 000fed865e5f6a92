"""Sampled-data loop and real-time controller: discretizations, convergence, crossings, sensors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import quad

import blfcontrol as bc
from blfcontrol.controllers import blf
from blfcontrol.controllers.discretize import foh_weights
from blfcontrol.models.base import RobotModel


@dataclass(frozen=True)
class DoubleIntegrator(RobotModel):
    """M = diag(m), nothing else: ddq = tau / m. theta = m, Y = diag(ddq)."""

    m: tuple[float, ...] = (2.0, 0.5)

    @property
    def n(self) -> int:
        return len(self.m)

    @property
    def p(self) -> int:
        return len(self.m)

    @property
    def theta(self) -> np.ndarray:
        return np.array(self.m)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(f"m{i + 1}" for i in range(self.n))

    def with_theta(self, theta):  # noqa: ANN001, ANN201
        return DoubleIntegrator(tuple(float(v) for v in theta))

    def mass_matrix(self, q):  # noqa: ANN001, ANN201
        return np.diag(self.m)

    def coriolis(self, q, dq):  # noqa: ANN001, ANN201
        return np.zeros((self.n, self.n))

    def gravity(self, q):  # noqa: ANN001, ANN201
        return np.zeros(self.n)

    def friction(self, dq):  # noqa: ANN001, ANN201
        return np.zeros(self.n)

    def regressor(self, q, dq, ddq):  # noqa: ANN001, ANN201
        return np.diag(ddq)


def test_zoh_double_integrator_matches_exact_discretization() -> None:
    """ZOH torque on ddq = tau/m: q_{j+1} = q_j + T v_j + T^2/(2m) tau_j, v_{j+1} = v_j + T/m tau_j.
    RK4 integrates a constant acceleration exactly, so only rounding separates the two."""
    plant = DoubleIntegrator()
    traj = bc.SmoothStartSinusoid(amplitude=[0.3, -0.2], frequency=[2.0, 3.0])
    for substeps in (1, 3):
        sc = bc.Scenario(
            robot=plant, trajectory=traj, Delta=[1.0, 1.0], controller=bc.PDSpec(K_p=[40.0, 10.0], K_d=[8.0, 3.0]),
            e0=[0.05, -0.02], dq0=[0.1, 0.0], mode="sampled", rate_hz=200.0, substeps=substeps, duration=3.0,
        )
        r = bc.simulate(sc)
        T = 1 / 200.0
        m = np.array(plant.m)
        q, v = r.q[0].copy(), r.dq[0].copy()
        for j in range(r.t.size - 1):
            u = r.tau[j]
            q, v = q + T * v + T * T / (2 * m) * u, v + T / m * u
            # rounding only: a few ulps of |q| ~ 0.3 per step, accumulated over 600 steps
            np.testing.assert_allclose(r.q[j + 1], q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(r.dq[j + 1], v, rtol=0, atol=1e-12)
        assert np.ptp(r.tau) > 1.0  # the torque moves: a real test of the hold


def test_foh_weights_are_the_exact_integrals() -> None:
    for lam, T in [(81.0, 1e-3), (21.0, 2.5e-4), (1e-4, 1e-3), (5.0, 0.3)]:
        a, c0, c1 = foh_weights(np.array([lam]), T)
        e1 = quad(lambda s: np.exp(-lam * (T - s)) * s / T, 0, T, epsabs=0, epsrel=1e-13)[0]
        e0 = quad(lambda s: np.exp(-lam * (T - s)) * (1 - s / T), 0, T, epsabs=0, epsrel=1e-13)[0]
        # quadrature accurate to ~1e-13 relative; the closed form / series to ~1e-15
        np.testing.assert_allclose([a[0], c0[0], c1[0]], [np.exp(-lam * T), e0, e1], rtol=1e-11)


def test_filter_input_form_is_eq_wdot() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        e, w, K_e = rng.normal(size=(3, 2))
        k = rng.uniform(1, 90, 2)
        e_f = blf.filter_output(e, w, k)
        np.testing.assert_allclose(-(k + 1) * w + blf.filter_input(e, K_e, k), blf.filter_rate(e, e_f, K_e, k),
                                   rtol=1e-12, atol=1e-9)


@pytest.fixture(scope="module")
def replay_reference() -> tuple[bc.SimResult, bc.BLFController]:
    base = bc.paper_scenario().replace(duration=5.0, output_dt=2.5e-4)
    return bc.simulate(base.replace(solver=bc.SolverOptions(rtol=1e-11, atol=1e-13))), base.build_controller()


def _replay(ctrl: bc.BLFController, ref: bc.SimResult, every: int, **opts: str) -> tuple[float, float]:
    rt = ctrl.realtime(**opts)
    rt.reset(float(ref.t[0]), ref.q[0])
    ef = th = 0.0
    for j in range(0, ref.t.size, every):
        rt.step(float(ref.t[j]), ref.q[j])
        s = rt.signals()
        ef = max(ef, float(np.abs(s["e_f"] - ref.e_f[j]).max()))
        th = max(th, float(np.abs(s["theta_hat"] - ref.theta_hat[j]).max()))
    return ef, th


def test_discretizations_have_their_orders(replay_reference: tuple) -> None:
    """Fed the continuous run's positions, the FOH filter and the trapezoidal adaptation forms
    are second order in T (error / 4 when T / 2), the left-point Stieltjes sum first order."""
    ref, ctrl = replay_reference
    ef2, th2 = _replay(ctrl, ref, 8, adaptation="stieltjes_trapezoid")  # 500 Hz
    ef1, th1 = _replay(ctrl, ref, 4, adaptation="stieltjes_trapezoid")  # 1 kHz
    assert 3.5 < ef2 / ef1 < 4.5 and 3.5 < th2 / th1 < 4.5
    _, d2 = _replay(ctrl, ref, 8, adaptation="derivative")
    _, d1 = _replay(ctrl, ref, 4, adaptation="derivative")
    assert 3.5 < d2 / d1 < 4.5
    _, l2 = _replay(ctrl, ref, 8, adaptation="stieltjes")
    _, l1 = _replay(ctrl, ref, 4, adaptation="stieltjes")
    assert 1.8 < l2 / l1 < 2.2
    zo2, _ = _replay(ctrl, ref, 8, filter_method="zoh")
    assert zo2 > 50 * ef2  # the careless discretization is far worse at the same rate


def test_step_at_same_time_does_not_advance(paper: bc.Scenario) -> None:
    rt = paper.build_controller().realtime()
    q0, _ = paper.initial_state()
    rt.reset(0.0, q0)
    tau0 = rt.step(0.0, q0)
    s0 = rt.signals()
    np.testing.assert_allclose(s0["e_f"], 0.0, atol=1e-15)
    np.testing.assert_allclose(tau0, rt.step(0.0, q0), rtol=0, atol=0)
    q1 = paper.trajectory(1e-3).q - np.deg2rad([2.8, 2.85])
    tau1 = rt.step(1e-3, q1)
    assert np.all(np.isfinite(tau1)) and not np.allclose(tau1, tau0)
    with pytest.raises(bc.ConfigurationError, match="must not decrease"):
        rt.step(0.5e-3, q1)


def test_realtime_rejects_bad_measurements_without_corrupting_state(paper: bc.Scenario) -> None:
    rt = paper.build_controller().realtime()
    q0, _ = paper.initial_state()
    rt.reset(0.0, q0)
    rt.step(1e-3, q0)
    before = rt.signals()
    with pytest.raises(bc.MeasurementError, match="joint 2"):
        rt.step(2e-3, [q0[0], np.nan])
    with pytest.raises(bc.MeasurementError, match="shape"):
        rt.step(2e-3, [0.0, 0.0, 0.0])
    after = rt.signals()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])
    with pytest.raises(bc.ConfigurationError, match="reset"):
        paper.build_controller().realtime().step(0.0, q0)


@pytest.mark.parametrize("barrier", ["log", "tan", "tan_scaled"])
def test_safe_gain_never_positive_feedback(barrier: str) -> None:
    spec = bc.BLFSpec(barrier=barrier, K=2.0)
    b = spec.make_barrier(np.deg2rad([7.0, 7.0]))
    D = np.asarray(b.Delta)
    inside = np.array([0.3, -0.998]) * D
    np.testing.assert_array_equal(b.safe_gain(inside), b.gain(inside))
    for f in (0.9995, 1.0, 1.0001, 1.5, 3.0, 100.0):
        g = b.safe_gain(np.array([f, -f]) * D)
        assert np.all(np.isfinite(g)) and np.all(g > 0)
        np.testing.assert_allclose(g, b.gain(0.999 * D), rtol=1e-12)


def test_measured_crossing_is_recorded_or_raises(paper: bc.Scenario) -> None:
    ctrl = paper.build_controller()
    q0, _ = paper.initial_state()
    for strict in (False, True):
        rt = ctrl.realtime(strict=strict)
        rt.reset(0.0, q0)
        far = paper.trajectory(1e-3).q - np.deg2rad([9.0, 1.0])  # joint 1 measured 2 deg past the bound
        if strict:
            with pytest.raises(bc.BoundViolationError, match="joint 1"):
                rt.step(1e-3, far)
        else:
            tau = rt.step(1e-3, far)
            assert np.all(np.isfinite(tau))
            # e_1 = q_d,1 - q_1 = +9 deg: q_1 lags, and a restoring torque pushes it up (> 0);
            # a log gain evaluated past the bound would be negative and push it further away
            assert tau[0] > 0 and rt.signals()["K_e"][0] > 0
            t, joint, size = rt.crossings[0]
            assert (t, joint) == (1e-3, 1) and size == pytest.approx(np.deg2rad(2.0), rel=1e-9)


def test_forced_crossing_in_sampled_mode(paper: bc.Scenario) -> None:
    sc = paper.replace(mode="sampled", duration=4.0, actuator=bc.TorqueSaturation(0.5))
    r = bc.simulate(sc)
    cr = r.meta["crossings"]
    assert cr and all(c["peak_rad"] >= 0 for c in cr)
    assert {"joint", "t", "t_end", "peak_rad", "peak_deg"} <= set(cr[0])
    for name in ("q", "dq", "e", "e_f", "theta_hat", "tau_cmd", "tau", "K_e"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert np.all(r.K_e > 0)
    outside = np.any(np.abs(r.e) >= r.Delta, axis=1)
    assert outside.any() and np.all(np.isnan(r.lyapunov[outside]))
    assert bc.summarize(r)["constraint_held"] is False
    with pytest.raises(bc.BoundViolationError, match="strict"):
        bc.simulate(sc.replace(strict=True))


def test_a_slew_limit_alone_is_an_actuator() -> None:
    """A rate limit without a torque limit (a slew-limited but unsaturated drive) is accepted,
    honoured on both paths and written back to a file that reads it again."""
    sc = bc.load_scenario("paper_sampled").replace(duration=0.5, actuator=bc.TorqueSaturation(np.inf, rate_limit=100.0))
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    # the applied torque moves by at most rate_limit * T = 0.1 N m a sample (to rounding)
    assert np.abs(np.diff(fast.tau, axis=0)).max() <= 0.1 + 1e-12
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-9)
    again = bc.scenario_file.scenario_from_dict(__import__("tomllib").loads(bc.dump_scenario(sc)))[0]
    assert np.all(np.isinf(again.torque_limit())) and np.all(np.asarray(again.actuator.rate_limit) == 100.0)


def test_a_duration_between_samples_is_said() -> None:
    """A 2.5 s run at 1 Hz ends at its last sample, t = 2 s, and the summary says so."""
    from blfcontrol.analysis import summarize

    sc = bc.load_scenario("paper_sampled").replace(duration=2.5, rate_hz=1.0)
    for fast in (None, False):
        r = bc.simulate(sc, fast=fast)
        assert r.t[-1] == 2.0
        assert summarize(r)["note"].startswith("the last sample is at t = 2 s: duration 2.5 s is not a whole")
    assert "note" not in summarize(bc.simulate(sc.replace(duration=3.0)))


def test_a_run_ends_at_its_last_sample_when_that_is_no_logged_one() -> None:
    """1.0005 s at 10 kHz, logged every 1 ms: the rows are every tenth sample and the last one
    (t = 1.0005 s), as the continuous grid ends at the duration; both paths alike, and the
    figures a sweep computes without a log are those of these rows. A run on the logging grid
    keeps its rows."""
    from blfcontrol.analysis import summarize
    from blfcontrol.simulate import run_figures

    sc = bc.load_scenario("paper_sampled").replace(duration=1.0005, rate_hz=1e4, output_dt=1e-3)
    assert sc.log_rows == 1002
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    for r in (fast, ref):
        assert r.t.size == 1002 and r.t[-2] == 1.0 and r.t[-1] == 1.0005
    # the two paths' loops do the same arithmetic in a different order: they agree to rounding
    # (~1e-15 rad measured over these 10^4 samples; the bounds leave a factor of 1000)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.theta_hat[-1], ref.theta_hat[-1], rtol=1e-10)
    figures, whole = run_figures(sc, late_after=0.5), summarize(fast, late_after=0.5)
    assert figures["max_abs_error_deg"] == whole["max_abs_error_deg"]
    assert bc.simulate(sc.replace(duration=1.0)).t.size == 1001
