"""Baselines behind the same interfaces, and the barrier variants."""

from __future__ import annotations

import inspect

import numpy as np

import blfcontrol as bc


def test_full_state_baselines_say_so_in_their_type() -> None:
    for cls in (bc.DCALController, bc.PDController):
        assert issubclass(cls, bc.FullStateController)
        assert "dq" in inspect.signature(cls.evaluate).parameters


def test_no_barrier_gain_equals_log_gain_at_zero() -> None:
    D = np.deg2rad([7.0, 3.0])
    np.testing.assert_allclose(bc.ConstantGain(D, [2.0, 1.0]).gain(np.array([0.1, -0.2])),
                               bc.LogBarrier(D, [2.0, 1.0]).gain_at_zero(), rtol=1e-15)
    np.testing.assert_allclose(bc.ScaledTanBarrier(D, [2.0, 1.0]).gain_at_zero(),
                               bc.LogBarrier(D, [2.0, 1.0]).gain_at_zero(), rtol=1e-15)


def test_baselines_track_the_paper_trajectory(paper: bc.Scenario) -> None:
    """DCAL and PD (full state), continuous and sampled: they run and they track."""
    specs = [bc.DCALSpec(alpha=5.0, K_p=200.0, K_v=20.0), bc.PDSpec(K_p=400.0, K_d=40.0, theta_0=list(paper.robot.theta))]
    for spec in specs:
        for mode in ("continuous", "sampled"):
            r = bc.simulate(paper.replace(controller=spec, duration=10.0, mode=mode))
            assert r.meta["status"] == "completed"
            late = r.t >= 8.0
            assert np.rad2deg(np.abs(r.e[late]).max()) < 1.0, (spec.label, mode)
            assert np.all(np.isnan(r.lyapunov))  # Eq. (Vl) belongs to the BLF controller only


def test_sampled_dcal_converges_to_continuous(paper: bc.Scenario) -> None:
    spec = bc.DCALSpec(alpha=5.0, K_p=200.0, K_v=20.0)
    base = paper.replace(controller=spec, duration=4.0)
    ref = bc.simulate(base)
    gaps = []
    for rate in (500.0, 1000.0):
        r = bc.simulate(base.replace(mode="sampled", rate_hz=rate))
        idx = np.searchsorted(ref.t, r.t)
        gaps.append(np.abs(r.e - ref.e[idx]).max())
    assert 1.7 < gaps[0] / gaps[1] < 2.3


def test_literal_tan_barrier_tracks_worse_than_log(paper: bc.Scenario) -> None:
    """Eq. (Ketr) has gain 1 at e = 0 (vs 134 for the log barrier with the paper's K): far softer."""
    res = {b: bc.simulate(paper.replace(duration=15.0, controller=paper.controller.replace(barrier=b)))
           for b in ("log", "tan", "tan_scaled")}
    late = {b: np.abs(r.e[r.t >= 10.0]).max() for b, r in res.items()}
    assert late["tan"] > 5 * late["log"]
    assert late["tan_scaled"] < 2 * late["log"]  # same small-error gain: similar tracking
    assert all(r.meta["status"] == "completed" for r in res.values())


def test_barrier_vs_nobarrier_scenario_shows_the_difference() -> None:
    """The shipped comparison: the barrier controller holds the bound, the no-barrier one crosses."""
    runs = bc.load_scenarios("barrier_vs_nobarrier")
    assert [s.controller.barrier for s in runs] == ["log", "none"]
    blf, nob = (bc.summarize(bc.simulate(s)) for s in runs)
    assert blf["constraint_held"] and blf["n_crossings"] == 0
    assert not nob["constraint_held"] and nob["n_crossings"] >= 1
    assert max(nob["bound_ratio"]) > 1.0 > max(blf["bound_ratio"])
