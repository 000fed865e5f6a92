"""The controller's equations, its output-feedback contract, and its input validation."""

from __future__ import annotations

import inspect
import warnings

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.controllers import blf


def make(paper: bc.Scenario, **spec_changes: object) -> bc.BLFController:
    return paper.replace(controller=paper.controller.replace(**spec_changes)).build_controller()


def test_evaluate_takes_no_velocity() -> None:
    """Output feedback is a contract: evaluate(t, q, x) has no velocity argument."""
    params = list(inspect.signature(bc.BLFController.evaluate).parameters)
    assert params == ["self", "t", "q", "x"]
    assert issubclass(bc.BLFController, bc.OutputFeedbackController)
    assert not issubclass(bc.BLFController, bc.FullStateController)


def test_initial_state_gives_zero_filter_output(paper: bc.Scenario) -> None:
    """w(0) = k e(0) makes e_f(0) = 0 (Eqs. (ef), (wdot)); theta_hat(0) is the given estimate."""
    th0 = np.array([1.0, 0.1, 0.1, 2.0, 0.5])
    ctrl = make(paper, theta_hat0=th0)
    q0, _ = paper.initial_state()
    x0 = ctrl.initial_state(0.0, q0)
    s = ctrl.compute(0.0, q0, x0)
    np.testing.assert_allclose(s.e, np.deg2rad([2.9, 2.9]), rtol=1e-15)
    np.testing.assert_allclose(s.e_f, 0.0, atol=1e-15)
    np.testing.assert_allclose(s.theta_hat, th0, rtol=1e-14, atol=1e-14)


def test_initial_state_at_a_moving_start(paper: bc.Scenario) -> None:
    """Started at t0 = 2 s, where Y_d(t0) != 0: the general form of Eq. (hattheta) still starts at theta_hat(0)."""
    th0 = np.array([1.0, 0.1, 0.1, 2.0, 0.5])
    ctrl = make(paper, theta_hat0=th0)
    q0 = paper.trajectory(2.0).q - np.array([0.03, -0.02])
    s = ctrl.compute(2.0, q0, ctrl.initial_state(2.0, q0))
    assert np.abs(ctrl.model.regressor(*paper.trajectory(2.0)[:3]).T @ s.e).max() > 1e-3
    np.testing.assert_allclose(s.theta_hat, th0, rtol=1e-13, atol=1e-13)


def test_torque_is_eq_tau(paper: bc.Scenario) -> None:
    ctrl = make(paper)
    rng = np.random.default_rng(3)
    t = 4.2
    q = paper.trajectory(t).q + rng.uniform(-0.05, 0.05, 2)
    x = rng.normal(size=ctrl.n_states)
    s = ctrl.compute(t, q, x)
    qd = paper.trajectory(t)
    e = qd.q - q
    K_e = 2.0 / (np.deg2rad(7.0) ** 2 - e**2)
    e_f = x[:2] - np.array([80.0, 20.0]) * e
    Y_d = bc.TwoLinkArm().regressor(qd.q, qd.dq, qd.ddq)
    theta_hat = np.diag([50.0, 0.5, 1.0, 80.0, 2.5]) @ (x[2:] + Y_d.T @ e)
    np.testing.assert_allclose(s.tau, Y_d @ theta_hat + K_e * e - np.array([80.0, 20.0]) * e_f, rtol=1e-13)
    np.testing.assert_allclose(s.dw, -(np.array([81.0, 21.0])) * e_f - np.array([80.0, 20.0]) * e + K_e * e, rtol=1e-13)


def test_filter_dynamics_give_efdot() -> None:
    """Substituting Eq. (wdot) into d/dt of Eq. (ef) gives Eq. (efdot): de_f/dt = -e_f - k eta + K_e e."""
    rng = np.random.default_rng(4)
    for _ in range(50):
        e, de, w, K_e = rng.normal(size=(4, 3))
        k = rng.uniform(0.5, 100, 3)
        e_f = blf.filter_output(e, w, k)
        de_f = -k * de + blf.filter_rate(e, e_f, K_e, k)
        eta = de + e + e_f
        np.testing.assert_allclose(de_f, -e_f - k * eta + K_e * e, rtol=1e-12, atol=1e-12)


def test_gain_condition_warning(paper: bc.Scenario) -> None:
    with pytest.warns(bc.GainConditionWarning, match="min K_i >= max Delta_i"):
        make(paper, K=[0.01, 2.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make(paper)  # the paper's gains meet the condition


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"k": [80.0, -20.0]}, r"k\[2\] must be > 0"),
        ({"k": [80.0, 20.0, 5.0]}, "k must have 2 entries"),
        ({"k": [80.0, np.nan]}, "finite"),
        ({"Gamma": [50.0, 0.5, 1.0, 80.0]}, "Gamma must have 5 entries"),
        ({"Gamma": [50.0, 0.5, -1.0, 80.0, 2.5]}, r"Gamma\[3\] must be > 0"),
        ({"Gamma": np.diag([1.0, 1.0, 1.0, 1.0, -1.0])}, "positive definite"),
        ({"Gamma": np.ones((5, 5)) + np.triu(np.ones((5, 5)))}, "symmetric"),
        ({"Gamma": np.ones((4, 4))}, r"\(5, 5\)"),
        ({"theta_hat0": [1.0, 2.0]}, "theta_hat0 must have 5 entries"),
        ({"K": [2.0, 0.0]}, r"K\[2\] must be > 0"),
    ],
)
def test_bad_gains(paper: bc.Scenario, changes: dict, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        make(paper, **changes)


def test_initial_error_outside_bound_names_joint_and_amount(paper: bc.Scenario) -> None:
    with pytest.raises(bc.ConfigurationError, match=r"joint 2 is 7.4 deg.*Delta = 7 deg.*by 0.4"):
        paper.replace(e0=np.deg2rad([2.9, 7.4]))
    with pytest.raises(bc.ConfigurationError, match="joint 1 .* on or outside"):
        paper.replace(e0=np.deg2rad([-7.0, 0.0]))
    ctrl = paper.build_controller()
    with pytest.raises(bc.ConfigurationError, match="joint 1"):
        ctrl.initial_state(0.0, np.deg2rad([-8.0, 0.0]))


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"Delta": [0.1, 0.0]}, r"Delta\[2\] must be > 0"),
        ({"Delta": [0.1, 0.1, 0.1]}, "Delta must have 2 entries"),
        ({"e0": [0.01]}, "e0 must have 2 entries"),
        ({"e0": [0.01, np.inf]}, r"e0\[2\] must be finite"),
        ({"dq0": [[0.0, 0.0]]}, "dq0 must be a vector"),
        ({"duration": -1.0}, "duration must be > 0"),
        ({"duration": float("nan")}, "duration must be finite"),
        ({"output_dt": 100.0}, "longer than duration"),
        ({"actuator": bc.TorqueSaturation([10.0, 10.0, 10.0])}, "torque limit must have 2 entries"),
        ({"robot": "two-link"}, "robot must be a RobotModel"),
        ({"trajectory": bc.SmoothStartSinusoid([0.1, 0.2, 0.3])}, "trajectory has 3 joints"),
    ],
)
def test_bad_scenario(paper: bc.Scenario, changes: dict, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        paper.replace(**changes)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"method": "Euler"}, "not one of"),
        ({"rtol": 0.0}, "rtol must be > 0"),
        ({"rtol": 1e-16}, "double precision"),
        ({"atol": float("inf")}, "finite"),
    ],
)
def test_bad_solver_options(kwargs: dict, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.SolverOptions(**kwargs)


@pytest.mark.parametrize("model", ["two_link", "protocol_only"])
def test_signals_rows_are_signals_row_by_row(paper: bc.Scenario, rng: np.random.Generator, model: str) -> None:
    """The reference path's one evaluation over a run's rows (signals_rows: the equations
    broadcast, the two-link regressor over the rows, V of Eq. (Vl) over the rows) gives what
    signals() and lyapunov_value give row by row. A model of the protocol alone (no
    regressor_rows) is evaluated a row at a time. Tolerance: the same operations in another
    order of summation (a few ulps of values of order 1e2)."""
    from blfcontrol.lyapunov import lyapunov_series, lyapunov_value

    ctrl = make(paper)
    if model == "protocol_only":
        arm = ctrl.model

        class Plain:  # only what RegressorModel asks for
            n, p, parameter_names = arm.n, arm.p, arm.parameter_names
            regressor, regressor_dot = arm.regressor, arm.regressor_dot

        ctrl = blf.BLFController(Plain(), ctrl.trajectory, ctrl.barrier, ctrl.k, ctrl.Gamma, ctrl.theta_hat0)
    N = 50
    t = rng.uniform(0.0, 20.0, N)
    q = paper.trajectory(t).q + rng.uniform(-0.05, 0.05, (N, 2))
    x = rng.normal(size=(N, ctrl.n_states))
    rows = ctrl.signals_rows(t, q, x)
    for j in range(N):
        one = ctrl.signals(float(t[j]), q[j], x[j])
        for key in ("e", "e_f", "K_e", "theta_hat", "tau_cmd"):
            np.testing.assert_allclose(rows[key][j], one[key], rtol=1e-13, atol=1e-13, err_msg=key)
    dq = rng.normal(size=(N, 2))
    dq_d = paper.trajectory(t).dq
    V = lyapunov_series(paper.robot, make(paper), q, dq, dq_d, rows["e"], rows["e_f"], rows["theta_hat"])
    for j in range(N):
        eta = dq_d[j] - dq[j] + rows["e"][j] + rows["e_f"][j]
        ref = lyapunov_value(paper.robot, make(paper), q[j], eta, rows["e"][j], rows["e_f"][j], rows["theta_hat"][j])
        assert V[j] == pytest.approx(ref, rel=1e-13)
