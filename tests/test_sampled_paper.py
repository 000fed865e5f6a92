"""The paper's setting as it would run on a computer: 1 kHz, zero-order hold, Stieltjes form."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc


def gap_to(ref_t: np.ndarray, ref_e: np.ndarray, r: bc.SimResult) -> float:
    """Largest |e_sampled - e_continuous| at the times both logged."""
    idx = np.minimum(np.searchsorted(ref_t, r.t), ref_t.size - 1)
    ok = np.abs(ref_t[idx] - r.t) < 1e-9
    assert ok.sum() > 0.9 * r.t.size
    return float(np.abs(r.e[ok] - ref_e[idx[ok]]).max())


@pytest.fixture(scope="module")
def sampled_run() -> bc.SimResult:
    sc = bc.load_scenario("paper_sampled")
    assert sc.mode == "sampled" and sc.rate_hz == 1000.0 and sc.controller.adaptation == "stieltjes"
    return bc.simulate(sc)


def test_sampled_paper_meets_the_claims(sampled_run: bc.SimResult) -> None:
    s = bc.summarize(sampled_run)
    claims = bc.check_claims(s)
    assert all(claims.values()), claims
    assert np.all(np.abs(sampled_run.e) < np.deg2rad(7.0))
    assert np.all(np.rad2deg(np.abs(sampled_run.e[sampled_run.t >= 30])) < 0.05)


def test_sampled_stays_within_005_deg_of_continuous(sampled_run: bc.SimResult, paper_run: tuple) -> None:
    _, a, _ = paper_run
    assert np.rad2deg(gap_to(a["t"], a["e"], sampled_run)) < 0.05


def test_gap_shrinks_in_proportion_to_the_sampling_period() -> None:
    """Zero-order hold is first order: doubling the rate halves the gap to continuous time."""
    base = bc.paper_scenario().replace(duration=8.0)
    ref = bc.simulate(base.replace(solver=bc.SolverOptions(rtol=1e-11, atol=1e-13), output_dt=5e-4))
    gaps = [gap_to(ref.t, ref.e, bc.simulate(base.replace(mode="sampled", rate_hz=rate))) for rate in (500.0, 1000.0, 2000.0)]
    ratios = [gaps[0] / gaps[1], gaps[1] / gaps[2]]
    assert all(1.8 < q < 2.2 for q in ratios), (gaps, ratios)


def test_sixteen_bit_encoder_with_noise_holds_the_bound() -> None:
    sc = bc.load_scenario("paper_encoder16")
    assert sc.sensor.counts_per_rev == 65536 and sc.sensor.noise_std == pytest.approx(1e-4)
    r = bc.simulate(sc)
    s = bc.summarize(r)
    assert s["constraint_held"] and s["n_crossings"] == 0
    # the late error stays of the order of the measurement's own resolution and noise (~0.006 deg)
    assert max(s["late_max_abs_error_deg"]) < 0.05
