"""Faults at run time: encoder dropouts and stuck readings, stop and safe modes, partial results."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc


def sampled(duration: float = 2.0) -> bc.Scenario:
    return bc.load_scenario("paper_sampled").replace(duration=duration)


def test_dropout_stops_the_run_with_the_reason_and_a_partial_result() -> None:
    sc = sampled().replace(sensor=bc.Encoder(faults=(bc.EncoderFault(2, "dropout", 1.0, 1.05),)))
    r = bc.simulate(sc)
    assert r.meta["status"].startswith("stopped at t = 1 s") and "joint 2" in r.meta["status"]
    assert r.t[-1] < 1.0 and r.t.size == 1000  # everything before the fault is kept
    for name in ("q", "e", "e_f", "theta_hat", "tau"):
        assert np.all(np.isfinite(getattr(r, name))), name
    s = bc.summarize(r)
    assert s["constraint_held"] is False and s["faults"][0]["t"] == 1.0


def test_safe_mode_holds_the_torque_and_records_every_event() -> None:
    fault = bc.EncoderFault(2, "dropout", 1.0, 1.05)
    r = bc.simulate(sampled().replace(sensor=bc.Encoder(faults=(fault,)), fault_mode="safe"))
    assert r.meta["status"] == "completed" and len(r.meta["faults"]) == 50  # 50 samples in 50 ms
    during = (r.t >= 1.0) & (r.t < 1.05)
    np.testing.assert_array_equal(r.tau_cmd[during], np.repeat(r.tau_cmd[r.t < 1.0][-1:], during.sum(), axis=0))
    # the controller's state was not corrupted: it resumes and still holds the bound
    assert bc.summarize(r)["constraint_held"]
    clean = bc.simulate(sampled())
    assert np.abs(r.e - clean.e).max() < np.deg2rad(0.5)


def test_stuck_encoder_is_a_silent_fault_that_the_crossing_record_exposes() -> None:
    r = bc.simulate(sampled(3.0).replace(sensor=bc.Encoder(faults=(bc.EncoderFault(1, "stuck", 1.0),))))
    assert r.meta["status"] == "completed"  # nothing non-finite: the controller cannot tell
    # joint 1's reading freezes while q_d moves on: the loop drives both joints off the bound
    assert {c["joint"] for c in r.meta["crossings"]} == {1, 2}
    assert max(c["peak_deg"] for c in r.meta["crossings"] if c["joint"] == 1) > 5.0


def test_cli_writes_the_partial_result_and_exits_4(tmp_path: Path) -> None:
    text = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    text = text.replace("duration_s = 60.0", "duration_s = 2.0")
    text += '\n[sensor]\n[[sensor.faults]]\njoint = 1\nkind = "dropout"\nstart_s = 0.5\nend_s = 0.6\n'
    (tmp_path / "f.toml").write_text(text)
    res = subprocess.run([sys.executable, "-m", "blfcontrol.cli", "run", str(tmp_path / "f.toml"), "--out",
                          str(tmp_path / "o"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 4 and "stopped at t = 0.5 s" in res.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"].startswith("stopped at t = 0.5 s") and summary["faults"]
    assert bc.load_result(tmp_path / "o" / "result.npz").t[-1] < 0.5
    again = bc.load_scenario(tmp_path / "o" / "scenario.toml")
    assert again.sensor.faults == (bc.EncoderFault(1, "dropout", 0.5, 0.6),)


# -- continuous time: a solver that stalls or fails, a state that turns non-finite -------------
class _BrokenArm(bc.TwoLinkArm):
    """The paper's arm whose dynamics turn NaN once q_1 > 0.5 rad (a model bug, or a plant that
    blows up): identical to the arm before that."""

    def forward_dynamics(self, q, dq, tau):  # noqa: ANN001, ANN201
        out = super().forward_dynamics(q, dq, tau)
        return out * np.nan if q[0] > 0.5 else out


def _stiff(duration: float = 1.0) -> bc.Scenario:
    # k = 1e9: the filter's pole at -(k + 1) makes an explicit solver crawl at ~3e-9 s a step
    sc = bc.load_scenario("paper").replace(duration=duration)
    return sc.replace(controller=sc.controller.replace(k=[1e9, 1e9]))


def test_a_stalled_solver_stops_with_the_reason_and_a_partial_result() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bc.GainConditionWarning)
        sc = _stiff()
    for fast in (False, None):  # the SciPy reference path and the compiled one
        r = bc.simulate(sc, fast=fast)
        assert not r.completed and "the solver stalled" in r.status, r.status
        # it stopped after stall_steps = 1000 steps averaging < 1e-7 s, so before 1e-4 s
        assert 0.0 < r.t[-1] < 1e-4 and np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.theta_hat))
        assert f"t = {r.t[-1]:.6g} s" in r.status
        assert bc.summarize(r)["status"] == r.status


def test_a_non_finite_plant_stops_the_continuous_run_and_keeps_what_came_before() -> None:
    sc = bc.load_scenario("paper").replace(duration=3.0)
    clean = bc.simulate(sc, fast=False)
    r = bc.simulate(sc.replace(robot=_BrokenArm(sc.robot.theta)))  # a subclass: the reference path
    assert r.meta["solver"]["path"] == "reference"
    # a robot class of the user's has no file form: the result says so instead of writing the
    # base class's scenario, which would repeat a different run
    assert r.meta["scenario_toml"] is None and "_BrokenArm" in r.meta["scenario_toml_error"]
    assert not r.completed and "non-finite value" in r.status
    t_cross = clean.t[np.argmax(clean.q[:, 0] > 0.5)]  # where the clean run's q_1 passes 0.5 rad
    assert t_cross - 2e-3 < r.t[-1] <= t_cross  # within two output steps before it
    # before the fault the run is the clean run (same solver, same steps up to the fault)
    m = r.t.size - 1
    np.testing.assert_allclose(r.q[:m], clean.q[:m], rtol=0, atol=1e-9)
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.tau))


@pytest.mark.parametrize(("method", "fast"), [("DOP853", None), ("DOP853", False), ("RK45", None),
                                            ("LSODA", None), ("LSODA", False), ("CVODE", None), ("BDF", False)])
def test_a_finite_but_huge_initial_velocity_stops_at_the_start_with_the_reason(method: str, fast: bool | None) -> None:
    # dq0 = 1e300 is accepted (finite), but the closed loop's derivative at t = 0 overflows: no
    # step can start. Every method stops there with the same status and the initial state as its
    # one row (it was: ZeroDivisionError in the compiled pairs, a math domain error in the
    # reference ones, a flaky ValueError from compiled LSODA and no return at all from reference LSODA)
    sc = bc.paper_scenario().replace(dq0=[1e300, 0.0], duration=1.0, solver=bc.SolverOptions(method=method))
    with np.errstate(over="ignore", invalid="ignore"):
        r = bc.simulate(sc, fast=fast)
    assert r.status == "stopped at t = 0 s: the closed loop produced a non-finite value at t = 0 s"
    assert r.t.tolist() == [0.0] and r.dq[0, 0] == 1e300 and not r.completed
    assert r.meta["path"] == ("reference" if fast is False else "fast")


@pytest.mark.parametrize("fast", [None, False])
def test_a_finite_but_huge_initial_velocity_stops_the_sampled_run_after_its_first_step(fast: bool | None) -> None:
    # the reference plant's RK4 met cos(inf) in a stage (a math domain error); both loops now stop
    # on the non-finite plant state, with the first sample kept
    sc = sampled(1.0).replace(dq0=[1e300, 0.0])
    with np.errstate(over="ignore", invalid="ignore"):
        r = bc.simulate(sc, fast=fast)
    assert r.status == "stopped at t = 0.001 s: the plant state became non-finite"
    assert r.t.tolist() == [0.0] and not r.completed


def test_a_trial_state_on_the_bound_stops_compiled_lsoda_at_the_bound() -> None:
    # dq0 = 1e8 rad/s: one of LSODA's trial states lands exactly on the bound, where the compiled
    # barrier's 1/(Delta^2 - e^2) divided by zero (a ZeroDivisionError out of odeint); now that
    # derivative is NaN, LSODA rejects it and the bound event stops the run, as on the reference path
    sc = bc.paper_scenario().replace(duration=1.0, dq0=[1e8, 1e8], solver=bc.SolverOptions(method="LSODA"))
    with np.errstate(over="ignore", invalid="ignore"):
        r = bc.simulate(sc)
    assert r.meta["path"] == "fast" and "reached the bound" in r.status
    # the stop state is on the bound to the event's margin (1e-6 relative)
    assert abs(abs(r.e[-1, 0]) - np.deg2rad(7.0)) < 1e-5 * np.deg2rad(7.0)


def test_a_sampled_run_of_one_sample_at_a_huge_rate() -> None:
    # duration 1e-300 s at 1e300 Hz: one sample period; its log_every did not fit the compiled
    # loop's integers (OverflowError); both loops give the two rows, the start and the last sample
    sc = sampled().replace(duration=1e-300, rate_hz=1e300)
    for fast in (None, False):
        r = bc.simulate(sc, fast=fast)
        assert r.completed and r.t.tolist() == [0.0, 1e-300], fast


def test_cli_exits_4_and_saves_the_stalled_run(tmp_path: Path) -> None:
    text = (Path(bc.__file__).parent / "scenarios" / "paper.toml").read_text()
    text = text.replace("k = [80.0, 20.0]", "k = [1e9, 1e9]").replace("duration_s = 60.0", "duration_s = 1.0")
    (tmp_path / "stiff.toml").write_text(text)
    res = subprocess.run([sys.executable, "-m", "blfcontrol.cli", "run", str(tmp_path / "stiff.toml"), "--out",
                          str(tmp_path / "o"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 4, res.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert "the solver stalled" in summary["status"]
    assert bc.load_result(tmp_path / "o" / "result.npz").status == summary["status"]


def test_result_file_carries_version_seed_and_the_scenario_that_repeats_it(tmp_path: Path) -> None:
    import tomllib

    from blfcontrol.scenario_file import scenario_from_dict

    sc = bc.load_scenario("paper_encoder16").replace(duration=0.5, seed=11)
    r = bc.simulate(sc)
    back = bc.load_result(r.save(tmp_path / "r.npz"))
    assert back.meta["package_version"] == bc.__version__ and back.meta["seed"] == 11
    (again,) = scenario_from_dict(tomllib.loads(back.meta["scenario_toml"]))
    assert again.seed == 11
    np.testing.assert_array_equal(bc.simulate(again).q, back.q)  # bit for bit, noise included


def test_a_dropout_at_the_first_sample(tmp_path: Path) -> None:
    from blfcontrol.report import write_report

    f = (bc.EncoderFault(1, "dropout", 0.0, 0.05),)
    # stop: the run ends before the controller starts; the result keeps the initial state
    r = bc.simulate(sampled().replace(sensor=bc.Encoder(faults=f)))
    assert r.status.startswith("stopped at t = 0 s") and r.t.size == 1
    np.testing.assert_array_equal(r.q[0], sampled().initial_state()[0])
    assert np.all(r.tau[0] == 0.0) and np.all(np.isfinite(r.K_e))
    assert write_report(r, tmp_path / "o")["status"] == r.status  # and it can be reported
    # safe: zero torque until the first reading the controller accepts, which starts it
    r = bc.simulate(sampled().replace(sensor=bc.Encoder(faults=f), fault_mode="safe"))
    assert r.completed and len(r.meta["faults"]) == 50
    before = r.t < 0.05
    assert np.all(r.tau_cmd[before] == 0.0) and np.any(r.tau_cmd[~before] != 0.0)
    assert bc.summarize(r)["constraint_held"]
    # safe, but the dropout lasts 1 s: the unpowered arm falls behind q_d, the first good
    # reading is outside the bound, where the barrier is undefined: the run stops, saying so
    long = (bc.EncoderFault(1, "dropout", 0.0, 1.0),)
    r = bc.simulate(sampled().replace(sensor=bc.Encoder(faults=long), fault_mode="safe"))
    assert r.status.startswith("stopped at t = 1 s: the controller could not start: initial error of joint")
    assert r.t.size == 1000 and np.all(r.tau == 0.0)


@pytest.mark.parametrize("fast", [None, False])
def test_ctrl_c_keeps_what_was_simulated(fast: bool | None, monkeypatch: pytest.MonkeyPatch) -> None:
    from blfcontrol.fast import sampled as two_link

    monkeypatch.setattr(two_link, "CHUNK", 500)  # several chunks in 2 s, so Ctrl-C can land between

    def progress(frac: float) -> None:
        if frac >= 0.5:
            raise KeyboardInterrupt  # what Ctrl-C raises

    r = bc.simulate(sampled(), progress=progress, fast=fast)
    assert r.status.endswith("interrupted (Ctrl-C)") and not r.completed
    assert 0.9 <= r.t[-1] < 2.0 and f"t = {r.t[-1]:.6g} s" in r.status
    clean = bc.simulate(sampled(1.0), fast=fast)
    m = min(r.t.size, clean.t.size)
    np.testing.assert_array_equal(r.q[:m], clean.q[:m])  # what is kept is the run, unaltered


def test_the_no_barrier_baseline_may_start_outside_the_bound() -> None:
    # its constant gain is defined everywhere: Delta only scales it, so a start beyond Delta is
    # a legitimate (if unwise) run, not a fault; both paths run it and record the crossing
    sc = sampled(1.0)
    sc = sc.replace(controller=sc.controller.replace(barrier="none"), e0=1.2 * np.asarray(sc.Delta))
    for fast in (None, False):
        r = bc.simulate(sc, fast=fast)
        assert r.completed and r.meta["crossings"][0]["t"] == 0.0


def test_ctrl_c_keeps_what_was_simulated_in_continuous_time() -> None:
    # the compiled continuous path integrates in 200 pieces of simulated time and takes Ctrl-C
    # between them; a pause falls between two accepted steps, so what is kept is the run itself
    sc = bc.paper_scenario().replace(duration=4.0)

    def progress(frac: float) -> None:
        if frac >= 0.5:
            raise KeyboardInterrupt  # what Ctrl-C raises

    r = bc.simulate(sc, progress=progress)
    assert r.meta["path"] == "fast" and r.status.endswith("interrupted (Ctrl-C)") and not r.completed
    assert 1.9 <= r.t[-1] < 4.0 and f"t = {r.t[-1]:.6g} s" in r.status
    clean = bc.simulate(sc)
    np.testing.assert_array_equal(r.q, clean.q[: r.t.size])
    assert clean.meta["solver"]["nfev"] == bc.simulate(sc, progress=lambda f: None).meta["solver"]["nfev"]


@pytest.mark.parametrize("loop", ["sampled", "DOP853"])
def test_a_real_sigint_without_progress_keeps_the_partial_run(loop: str, sigint_run) -> None:
    """A real SIGINT in the middle of a compiled loop, with no progress callback: Python raises it
    after the compiled call returns, at the loop's own test (not inside the call's try, as a
    KeyboardInterrupt raised from a callback is); the partial run is still returned, status
    interrupted, and its rows are those of the uninterrupted run."""
    if loop == "sampled":  # ~4 s of wall time, one row in 100 kept
        sc = bc.load_scenario("paper_sampled").replace(duration=20000.0, output_dt=0.1)
    else:  # ~2 s
        sc = bc.paper_scenario().replace(duration=3000.0, output_dt=0.01)
    bc.simulate(sc.replace(duration=0.1))  # loaded
    r = sigint_run(sc, 1.0)
    assert r.status.endswith("interrupted (Ctrl-C)") and not r.completed, r.status
    assert 0 < r.t[-1] < sc.duration
    whole = bc.simulate(sc)
    # the same samples (sampled) or the same accepted steps (a pause falls between two) as far as
    # the interrupted run went: equal, not close
    np.testing.assert_array_equal(r.q, whole.q[: r.t.size])


def test_ctrl_c_keeps_what_was_simulated_on_the_reference_continuous_path() -> None:
    """solve_ivp returns nothing when interrupted; the steps it accepted are kept (at their own
    times, off the output grid), so the partial result is the run itself."""
    sc = bc.paper_scenario().replace(duration=4.0)

    def progress(frac: float) -> None:
        if frac >= 0.5:
            raise KeyboardInterrupt  # what Ctrl-C raises

    r = bc.simulate(sc, progress=progress, fast=False)
    assert r.meta["path"] == "reference" and r.status.endswith("interrupted (Ctrl-C)") and not r.completed
    assert 1.9 <= r.t[-1] < 4.0 and f"t = {r.t[-1]:.6g} s" in r.status
    assert np.all(np.diff(r.t) > 0)
    from scipy.interpolate import CubicSpline

    clean = bc.simulate(sc, fast=False)
    # the kept states lie on the clean run: a cubic spline through its 1 ms grid is accurate to
    # about h^4/384 max|d4q/dt4| ~ 1e-12 * 1e4 / 384 rad (the start's transient), far below
    # 1e-8 rad; the integrator's own error is the same in both runs (the same steps)
    np.testing.assert_allclose(r.q, CubicSpline(clean.t, clean.q)(r.t), rtol=0, atol=1e-8)


def test_sigterm_keeps_the_partial_run_and_says_so(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "run", "paper", "--duration", "3000",
                             "--out", str(out)], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    # the run's first progress line comes after the start-up (imports, the scenario, the linear
    # test: 1.5 s here, 3 s and more on a loaded machine, where a fixed 3.5 s once landed before
    # the run and the command ended "aborted (SIGTERM)" with nothing to write); then ~3 ms of wall
    # time per simulated second, 9 s in all: 2 s after that line lands inside the run (a cold start
    # lands in the compile: the partial result is then the initial state)
    first = proc.stderr.readline()
    assert first.startswith("simulating paper"), first
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, first + err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].endswith("interrupted (SIGTERM)") and summary["duration_s"] > 0


@pytest.mark.parametrize("where", ["sampled", "continuous"])
def test_ctrl_c_before_the_first_compiled_call_keeps_the_initial_state(where: str,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A signal can land before the compiled loop has run at all (while it loads): the result is
    the initial state, with the status saying so, not an error."""
    from blfcontrol.fast import continuous, sampled as sampled_loop

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    if where == "sampled":
        monkeypatch.setattr(sampled_loop, "run_chunk", interrupted)
        sc = bc.load_scenario("paper_sampled")
    else:
        monkeypatch.setattr(continuous, "integrate", interrupted)
        sc = bc.paper_scenario()
    r = bc.simulate(sc)
    assert r.meta["path"] == "fast" and r.status == "stopped at t = 0 s: interrupted (Ctrl-C)"
    assert r.t.size == 1 and np.all(np.isfinite(r.q)) and r.t[0] == 0.0


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_an_interrupt_after_the_integration_keeps_the_finished_run(mode: str, fast: bool,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the result is being assembled (here: sent from inside make_result) is held
    until the result exists, then raised as a KeyboardInterrupt that carries the whole run."""
    import os
    import signal

    import importlib

    from blfcontrol import records
    from blfcontrol.fast import continuous, sampled

    simulate_module = importlib.import_module("blfcontrol.simulate")  # the module (bc.simulate is the function)

    original = records.make_result

    def interrupted(*args: object, **kwargs: object) -> object:
        os.kill(os.getpid(), signal.SIGINT)  # lands while the result is assembled
        return original(*args, **kwargs)

    for module in (continuous, sampled, simulate_module):
        monkeypatch.setattr(module, "make_result", interrupted)
    sc = (bc.paper_scenario() if mode == "continuous" else bc.load_scenario("paper_sampled")).replace(duration=0.3)
    with pytest.raises(KeyboardInterrupt) as info:
        bc.simulate(sc, fast=fast)
    result = info.value.result
    assert result.meta["status"] == "completed" and result.t[-1] == pytest.approx(0.3)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the caller's handler is back
