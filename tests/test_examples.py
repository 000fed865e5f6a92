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


def test_watch_in_mujoco_plays_the_run_back_on_the_arm(tmp_path: Path) -> None:
    """The playback example: frames at the run's logged positions, on a MuJoCo model whose links
    are where Pinocchio puts them for those positions; and a GIF where MuJoCo can render off-screen."""
    import os
    import subprocess

    import mujoco
    import pinocchio as pin

    from blfcontrol.plants import mujoco_source

    ex = _example("watch_in_mujoco")
    sc = bc.paper_scenario().replace(duration=0.2)
    r = bc.simulate(sc)
    times, qs = ex.frames(r, 50.0)
    assert times.size == 11 and np.allclose(np.diff(times), 0.02) and times[-1] <= r.t[-1]
    rows = np.searchsorted(r.t, times)  # the frames fall on logged samples (1 kHz log, 50 fps)
    np.testing.assert_allclose(qs, r.q[rows], rtol=0, atol=1e-15)  # interpolation at a sample: the sample
    model, arm = ex.playback_model(sc), mujoco_source(sc.robot)
    data, pdata = mujoco.MjData(model), arm.model.createData()
    for q in qs[[0, -1]]:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pin.forwardKinematics(arm.model, pdata, q)
        for j in range(1, arm.model.njoints):  # each joint's body, as placed by the URDF's kinematics
            body = model.jnt_bodyid[j - 1]
            # 1e-12 m: the MJCF writes the placements with repr (exact), the products differ in rounding only
            np.testing.assert_allclose(data.xpos[body], pdata.oMi[j].translation, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="fps = 0"):
        ex.frames(r, 0.0)
    gif = tmp_path / "arm.gif"
    code = (f"import sys; sys.argv = ['x']; import runpy; m = runpy.run_path({str(EXAMPLES / 'watch_in_mujoco.py')!r}); "
            f"m['main'](['paper', '--duration', '0.2', '--fps', '20', '--gif', {str(gif)!r}])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "MUJOCO_GL": "egl"})
    if res.returncode != 0 and any(w in res.stderr for w in ("OpenGL", "EGL", "mjr_makeContext", "gladLoad")):
        pytest.skip(f"no off-screen OpenGL here: {res.stderr.strip().splitlines()[-1]}")
    assert res.returncode == 0, res.stderr
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 5 and im.info["duration"] == 50  # 20 fps: 50 ms a frame
        im.seek(4)
        assert np.asarray(im.convert("L")).max() > 100  # the lit arm, not a black frame
