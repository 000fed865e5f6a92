"""The examples a newcomer copies from run, and say what they claim: a real-time loop of one's
own (library plant and MuJoCo), a trajectory of one's own, a robot model of one's own."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _example(name: str):  # noqa: ANN202
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_realtime_loop_example_matches_simulate_and_saturates(capsys: pytest.CaptureFixture) -> None:
    logs = _example("realtime_loop").main(["--duration", "1.0", "--torque-limit", "5"])
    out = capsys.readouterr().out
    assert "own loop, library plant" in out and "own loop, MuJoCo" in out
    model, mj = logs["model"], logs["mujoco"]
    # the user's loop is the simulator's sampled loop: the same floating-point operations up to
    # reordering, so the errors agree to a few ulps of 0.05 rad (1e-12 leaves room for 1e4 ulps)
    assert model["gap_to_simulate"] < 1e-12
    for log in (model, mj):
        assert log["e"].shape == (1000, 2)
        assert np.all(np.abs(log["tau"]) <= 5.0)                  # torque_limit= clipped step()'s output
        assert np.abs(log["tau_cmd"]).max() > 5.0                 # ... while the command exceeds it
        assert np.abs(log["e"]).max() < np.deg2rad(7.0) and not log["crossings"]
    # MuJoCo (RK4 at half the sample period) and the model plant (RK4 at the sample period) are the
    # same arm: their errors differ by the integrators' discretization only (2.2e-12 rad over this
    # second); 1e-9 rad leaves room for other MuJoCo versions, and a wrong joint order or torque
    # sign would show at the size of the error itself (~0.05 rad)
    assert np.abs(model["e"] - mj["e"]).max() < 1e-9


def test_realtime_torque_limit_and_signals() -> None:
    sc = bc.paper_scenario()
    q0, _ = sc.initial_state()
    for fast in (False, None):
        ctrl = bc.realtime(sc.build_controller(), torque_limit=2.0, fast=fast)
        plain = bc.realtime(sc.build_controller(), fast=fast)
        ctrl.reset(0.0, q0)
        plain.reset(0.0, q0)
        tau, raw = ctrl.step(0.001, q0), plain.step(0.001, q0)
        assert np.abs(raw).max() > 2.0 and np.array_equal(tau, np.clip(raw, -2.0, 2.0))
        s = ctrl.signals()
        assert np.array_equal(s["tau_cmd"], raw) and np.array_equal(s["tau"], tau)
        assert np.allclose(s["e"], sc.trajectory(0.001).q - q0)   # e = q_d - q, to rounding
        assert ctrl.crossings == [] and ctrl.path == plain.path
    with pytest.raises(bc.ConfigurationError, match="torque_limit must be > 0"):
        bc.realtime(sc.build_controller(), torque_limit=[1.0, -1.0])


def test_custom_trajectory_example(capsys: pytest.CaptureFixture) -> None:
    mod = _example("custom_trajectory")
    traj = mod.TwoToneSine(A=(0.5, 0.8))
    # central differences with h = 1e-5: truncation ~h^2 |q''''| ~ 1e-9, rounding ~1e-16/h ~ 1e-11
    assert mod.check_derivatives(traj) < 1e-8
    many = traj(np.array([0.5, 1.0]))
    assert many.q.shape == (2, 2) and np.allclose(many.dddq[1], traj(1.0).dddq)
    result = mod.main(["--duration", "2"])
    assert result.meta["path"] == "reference" and "TwoToneSine" in result.meta["path_reason"]
    assert result.completed and np.abs(result.bound_ratio).max() < 1.0
    assert np.allclose(result.q_d[-1], traj(result.t[-1]).q)  # the run followed this trajectory
    assert "peak |e|/Delta" in capsys.readouterr().out


def test_custom_robot_example() -> None:
    mod = _example("custom_robot")
    robot = mod.Pendulum()
    # Property 5 holds exactly in closed form: only rounding (~1e-16 of |tau| ~ 1) is left
    assert mod.property5_gap(robot, np.random.default_rng(1)) < 1e-12
    result = mod.main(["--duration", "2"])
    assert result.completed and result.n == 1 and result.parameter_names == ("I", "mgl", "fd")
    assert np.abs(result.bound_ratio).max() < 1.0
    assert np.abs(result.tau).max() <= 5.0  # the scenario's TorqueSaturation(5)
