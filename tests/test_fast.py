"""The compiled fast path against the reference implementation: the same equations, to 1e-9."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc

# Both paths do the same floating-point operations in a slightly different order; over 60 000
# samples the differences stay at the 1e-12 level. 1e-9 rad is the agreement target.
TOL = 1e-9


def assert_same(a: bc.SimResult, b: bc.SimResult) -> None:
    for name in ("t", "q", "dq", "e", "e_f", "theta_hat", "tau_cmd", "tau", "K_e"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=TOL * 1e3 if "tau" in name or name == "K_e" else TOL,
                                   err_msg=name)
    np.testing.assert_allclose(a.lyapunov, b.lyapunov, rtol=1e-9, atol=1e-12)
    ca, cb = a.meta["crossings"], b.meta["crossings"]
    assert len(ca) == len(cb)
    for x, y in zip(ca, cb):
        assert x.keys() == y.keys()
        for key in x:
            assert x[key] == pytest.approx(y[key], rel=1e-9, abs=1e-12), key
    assert a.meta["status"] == b.meta["status"]


def test_paper_sampled_run_agrees_with_the_reference() -> None:
    sc = bc.load_scenario("paper_sampled")
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    assert fast.meta["sampling"]["path"] == "fast" and ref.meta["sampling"]["path"] == "reference"
    assert_same(fast, ref)


FEATURES = {
    "encoder_noise_delay": dict(sensor=bc.Encoder(counts_per_rev=4096, noise_std=[1e-4, 2e-4], delay_samples=2), seed=7),
    "rate_limit": dict(actuator=bc.TorqueSaturation([10.0, 3.0], rate_limit=[300.0, 100.0])),
    "pulse_and_payload": dict(disturbances=(
        bc.TorqueDisturbance(joints=(1, 2), torque=[2.0, -1.0], start=0.3005, end=0.6),
        bc.PayloadChange(time=0.4, theta=[3.8, 0.25, 0.3, 5.3, 1.1]))),
    "crossing": dict(actuator=bc.TorqueSaturation(0.5)),
    "substeps_rate": dict(rate_hz=700.0, substeps=3),
}


@pytest.mark.parametrize("feature", sorted(FEATURES))
def test_features_agree(feature: str) -> None:
    sc = bc.load_scenario("paper_sampled").replace(duration=1.2, **FEATURES[feature])
    assert_same(bc.simulate(sc), bc.simulate(sc, fast=False))


FAULTS = {
    "dropout": (bc.EncoderFault(2, "dropout", 0.3, 0.35),),
    "stuck": (bc.EncoderFault(1, "stuck", 0.2, 0.5),),
    "at_start": (bc.EncoderFault(1, "dropout", 0.0, 0.02),),
    "cannot_start": (bc.EncoderFault(1, "dropout", 0.0, 1.0),),
    "stuck_after_dropout": (bc.EncoderFault(1, "dropout", 0.2, 0.25), bc.EncoderFault(1, "stuck", 0.24, 0.3)),
}


@pytest.mark.parametrize("mode", ["stop", "safe"])
@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_encoder_faults_agree(fault: str, mode: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # with noise and a delay line, in chunks of 97 samples (faults straddle chunk edges)
    from blfcontrol.fast import sampled as two_link

    monkeypatch.setattr(two_link, "CHUNK", 97)
    sensor = bc.Encoder(counts_per_rev=4096, noise_std=1e-4, delay_samples=2, faults=FAULTS[fault])
    sc = bc.load_scenario("paper_sampled").replace(duration=1.2, sensor=sensor, fault_mode=mode, seed=3)
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    assert fast.meta["sampling"]["path"] == "fast" and ref.meta["sampling"]["path"] == "reference"
    assert_same(fast, ref)
    assert fast.meta["faults"] == ref.meta["faults"]


@pytest.mark.parametrize("feature", ["encoder_noise_delay", "pulse_and_payload", "crossing"])
def test_chunked_execution_changes_nothing(feature: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # the compiled loop runs in chunks of CHUNK samples, carrying its state across; chunks of 97
    # samples (not a divisor of anything here) must give bit for bit the one-chunk run, and the
    # reference loop (which has no chunks) to the usual tolerance
    from blfcontrol.fast import sampled as two_link

    sc = bc.load_scenario("paper_sampled").replace(duration=1.2, **FEATURES[feature])
    whole = bc.simulate(sc)
    monkeypatch.setattr(two_link, "CHUNK", 97)
    chunked = bc.simulate(sc)
    for name in ("t", "q", "dq", "e_f", "theta_hat", "tau_cmd", "tau", "K_e"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name), err_msg=name)
    assert chunked.meta["crossings"] == whole.meta["crossings"]
    assert_same(chunked, bc.simulate(sc, fast=False))


@pytest.mark.parametrize("barrier", ["log", "tan", "tan_scaled", "none"])
@pytest.mark.parametrize("adaptation", ["stieltjes", "stieltjes_trapezoid", "derivative"])
def test_controller_variants_agree(barrier: str, adaptation: str) -> None:
    sc = bc.load_scenario("paper_sampled")
    spec = sc.controller.replace(barrier=barrier, adaptation=adaptation)
    sc = sc.replace(duration=0.8, controller=spec)
    assert_same(bc.simulate(sc), bc.simulate(sc, fast=False))


@pytest.mark.parametrize("filter_method", ["foh", "zoh", "euler"])
def test_realtime_steps_agree(filter_method: str) -> None:
    """Step by step, the compiled real-time controller equals the reference one."""
    sc = bc.paper_scenario()
    ctrl = sc.build_controller()
    fast, ref = ctrl.realtime(filter_method=filter_method), ctrl.realtime(filter_method=filter_method, fast=False)
    assert type(fast).__name__ == "CompiledRealtime" and type(ref).__name__ == "BLFRealtime"
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 3000))  # variable sampling intervals
    q = sc.trajectory(t).q - np.deg2rad(1.0) * np.sin(t)[:, None]
    fast.reset(0.0, sc.initial_state()[0])
    ref.reset(0.0, sc.initial_state()[0])
    for tj, qj in zip(t, q):
        np.testing.assert_allclose(fast.step(tj, qj), ref.step(tj, qj), rtol=1e-12, atol=1e-10)
    for k, v in ref.signals().items():
        np.testing.assert_allclose(fast.signals()[k], v, rtol=1e-11, atol=1e-12, err_msg=k)


def test_paper_continuous_run_agrees_with_the_reference(paper_run: tuple) -> None:
    """``blfcontrol run paper`` (compiled DOP853) against the reference path (SciPy's
    DOP853): both are converged far below 1e-9 rad, so they agree to it."""
    summary, a, _ = paper_run
    ref = bc.simulate(bc.paper_scenario(), fast=False)
    for name in ("q", "e", "theta_hat"):
        np.testing.assert_allclose(a[name], getattr(ref, name), rtol=0, atol=TOL, err_msg=name)
    np.testing.assert_allclose(a["e_f"], ref.e_f, rtol=0, atol=1e-8)  # e_f = w - k e: k = 80 times e's error
    np.testing.assert_allclose(a["lyapunov"], ref.lyapunov, rtol=1e-8)


@pytest.mark.parametrize("feature", ["pulse_and_payload", "crossing", "no_barrier"])
def test_continuous_features_agree(feature: str) -> None:
    base = bc.paper_scenario().replace(duration=1.2)
    if feature == "no_barrier":  # a constant gain, weak and saturated: the bound is crossed, not a stop
        changes = dict(controller=base.controller.replace(barrier="none", K=[0.1, 0.1]),
                       actuator=bc.TorqueSaturation(0.5))
    else:
        changes = FEATURES[feature]
    sc = base.replace(**changes)
    a, b = bc.simulate(sc), bc.simulate(sc, fast=False)
    assert a.meta["solver"]["path"] == "fast" and b.meta["solver"]["path"] == "reference"
    assert a.meta["status"][:25] == b.meta["status"][:25]
    n = min(a.t.size, b.t.size)
    np.testing.assert_allclose(a.t[:n], b.t[:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.q[:n], b.q[:n], rtol=0, atol=1e-8)
    assert len(a.meta["crossings"]) == len(b.meta["crossings"])
    for ca, cb in zip(a.meta["crossings"], b.meta["crossings"]):
        assert ca["joint"] == cb["joint"] and ca["t"] == pytest.approx(cb["t"], abs=2e-3)


def test_fast_refuses_what_it_does_not_cover() -> None:
    with pytest.raises(bc.ConfigurationError, match="controller"):
        bc.simulate(bc.paper_scenario().replace(duration=0.1, controller=bc.PDSpec()), fast=True)
    with pytest.raises(bc.ConfigurationError, match="solver.method = 'Radau'"):
        bc.simulate(bc.paper_scenario().replace(duration=0.01, solver=bc.SolverOptions(method="Radau")), fast=True)


def test_mujoco_plant_runs_compiled_as_the_reference() -> None:
    """The generated MJCF of a URDF arm, stepped inside the compiled loop: the same states as the
    reference loop (same MuJoCo steps; the controllers agree to rounding)."""
    sc = bc.load_scenario("ur5_mujoco").replace(duration=0.2)
    fast, ref = bc.simulate(sc, fast=True), bc.simulate(sc, fast=False)
    assert fast.meta["sampling"]["mujoco"]["stepped"] == "compiled"
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-10)


@pytest.mark.parametrize("adaptation", ["stieltjes", "stieltjes_trapezoid", "derivative"])
def test_compiled_realtime_for_urdf_arms_agrees(adaptation: str) -> None:
    """The compiled real-time step of a URDF arm (compiled Y_d) equals the NumPy one (Pinocchio's)."""
    sc = bc.load_scenario("panda")
    ctrl = sc.build_controller()
    fast, ref = ctrl.realtime(adaptation=adaptation), ctrl.realtime(adaptation=adaptation, fast=False)
    assert type(fast).__name__ == "CompiledRealtime"
    t = np.arange(1, 400) * 1e-3
    q = sc.trajectory(t).q - np.deg2rad(0.5) * np.cos(3 * t)[:, None]
    q0 = sc.trajectory(0.0).q - np.deg2rad(0.5)
    fast.reset(0.0, q0)
    ref.reset(0.0, q0)
    for tj, qj in zip(t, q):
        np.testing.assert_allclose(fast.step(tj, qj), ref.step(tj, qj), rtol=1e-11, atol=1e-10)
    for k, v in ref.signals().items():
        np.testing.assert_allclose(fast.signals()[k], v, rtol=1e-11, atol=1e-12, err_msg=k)
    with pytest.raises(bc.MeasurementError, match="joint 3"):
        fast.step(1.0, np.where(np.arange(7) == 2, np.nan, 0.0))


def _argument_types(monkeypatch: pytest.MonkeyPatch, module: object, name: str, run) -> tuple:  # noqa: ANN001
    """The Numba types of the arguments ``module.name`` (a compiled function) gets during ``run()``:
    equal types are one compiled specialization, different ones a compile each."""
    import numba

    seen = []
    compiled = getattr(module, name)

    def spy(*args):  # noqa: ANN002, ANN202
        seen.append(tuple(numba.typeof(a) for a in args))
        return compiled(*args)

    monkeypatch.setattr(module, name, spy)
    run()
    monkeypatch.setattr(module, name, compiled)
    assert seen, f"{name} was not called"
    return seen[0]


def test_one_compiled_loop_for_the_model_and_the_mujoco_plant(monkeypatch: pytest.MonkeyPatch) -> None:
    """The model plant passes the sampled loop MuJoCo's arguments with mj_model = 0: the same
    types as a MuJoCo plant's, so both run one compiled loop (each had its own: ~25 s of
    compiling on a 2-core machine)."""
    import blfcontrol.fast.sampled as fs

    sc = bc.load_scenario("paper_sampled").replace(duration=0.01)
    model = _argument_types(monkeypatch, fs, "run_chunk", lambda: bc.simulate(sc))
    mujoco = _argument_types(monkeypatch, fs, "run_chunk", lambda: bc.simulate(sc.replace(plant="mujoco")))
    assert len(model) == len(mujoco) == 29  # every argument given, none left to its default
    assert model == mujoco


def test_one_compiled_integrator_with_and_without_saturation(monkeypatch: pytest.MonkeyPatch) -> None:
    """A saturation's limits are read-only arrays; the kernels get writable copies, so saturated
    and unsaturated runs share one compiled integrator (a read-only argument is a compile of its own)."""
    import blfcontrol.fast.continuous as fc

    sc = bc.paper_scenario().replace(duration=0.01, solver=bc.SolverOptions(method="DOP853"))  # the compiled pairs' loop
    assert not sc.actuator.limit_for(sc.n).flags.writeable  # what the kernels must not be given
    saturated = _argument_types(monkeypatch, fc, "integrate", lambda: bc.simulate(sc))
    ideal = _argument_types(monkeypatch, fc, "integrate", lambda: bc.simulate(sc.replace(actuator=bc.IdealActuator())))
    assert saturated == ideal


def test_borrowed_arrays_are_the_same_memory_without_a_count() -> None:
    """`borrowed` (how the compiled loops hold their arrays): the same data, shape and strides,
    writes land in the caller's array, and no reference is left behind however often it runs."""
    import sys

    from numba import njit

    from blfcontrol._kernel_records import borrowed

    @njit
    def fill(a, b):  # noqa: ANN001, ANN202
        a, b = borrowed(a), borrowed(b)
        s = 0.0
        for i in range(a.shape[0]):
            for j in range(a.shape[1]):
                a[i, j] += b[j, i]
                s += a[i, j]
        return s, a.shape[0], a.strides[0], b.strides[0]

    a, base = np.zeros((3, 4)), np.arange(24.0).reshape(8, 3)
    b = base[::2]  # a strided view (4, 3)
    refs = sys.getrefcount(a), sys.getrefcount(b)
    for _ in range(1000):
        s, rows, sa, sb = fill(a, b)
    assert (rows, sa, sb) == (3, a.strides[0], b.strides[0])
    np.testing.assert_array_equal(a, 1000 * b.T)  # exact: integers in floating point
    assert s == float((1000 * b).sum())
    assert (sys.getrefcount(a), sys.getrefcount(b)) == refs
