"""One hour of simulated time: the paper's sampled scenario with a 16-bit encoder and noise."""

from __future__ import annotations

import numpy as np

import blfcontrol as bc


def test_one_hour_with_noise_keeps_the_bound_and_the_estimates_do_not_drift() -> None:
    # 3.6 million samples at 1 kHz, logged every 100 ms (decimated: 36 001 rows); the compiled
    # loop runs in chunks, so its working memory does not grow with the duration
    # (benchmarks/bench_longrun.py shows the flat peak memory)
    sc = bc.load_scenario("paper_encoder16").replace(duration=3600.0, output_dt=0.1)
    r = bc.simulate(sc)
    assert r.completed and r.t.size == 36001 and r.t[-1] == 3600.0
    for name in ("q", "dq", "e_f", "K_e", "theta_hat", "tau_cmd", "tau"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert np.all(np.abs(r.e) < np.asarray(sc.Delta))
    assert not r.meta["crossings"]
    # bounded estimates, no drift under noise: after the transient, no estimate leaves the range
    # the transient reached, and the estimation error in the last 10 minutes is below that of
    # the first 10 (a drifting estimate would grow with time instead)
    first, last = r.t < 600.0, r.t >= 3000.0
    assert np.all(np.abs(r.theta_hat[last]).max(axis=0) <= np.abs(r.theta_hat[first]).max(axis=0))
    theta = np.asarray(sc.robot.theta)
    assert np.abs(r.theta_hat[last] - theta).max() < np.abs(r.theta_hat[first & (r.t >= 30.0)] - theta).max()
    # and the tracking error stays at the noise level it settled to after the first 30 s
    late = r.t >= 30.0
    assert np.rad2deg(np.abs(r.e[late]).max()) < 0.05
