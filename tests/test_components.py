"""Sensors, actuators and disturbances."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.disturbances import breakpoints, external_torque, plant_at


def test_encoder_quantizes_to_its_resolution() -> None:
    enc = bc.Encoder(counts_per_rev=4096)
    st = enc.start(np.zeros(2), seed=0)
    q = np.array([0.123456, -1.0])
    y = st.measure(q)
    res = 2 * np.pi / 4096
    np.testing.assert_allclose(y / res, np.round(y / res), atol=1e-9)
    assert np.all(np.abs(y - q) <= res / 2 + 1e-15)


def test_encoder_delay_line() -> None:
    st = bc.Encoder(delay_samples=2).start(np.array([0.0]), seed=0)
    out = [float(st.measure(np.array([float(k)]))[0]) for k in range(1, 6)]
    assert out == [0.0, 0.0, 1.0, 2.0, 3.0]


def test_noise_is_seeded() -> None:
    sc = bc.load_scenario("paper_encoder16").replace(duration=0.5)
    a, b = bc.simulate(sc), bc.simulate(sc)
    np.testing.assert_array_equal(a.tau, b.tau)
    c = bc.simulate(sc.replace(seed=2))
    assert not np.array_equal(a.tau, c.tau)
    assert a.meta["seed"] == 1 and c.meta["seed"] == 2


def test_noise_statistics() -> None:
    st = bc.Encoder(noise_std=[1e-3, 2e-3]).start(np.zeros(2), seed=5)
    y = np.array([st.measure(np.zeros(2)) for _ in range(20000)])
    # standard error of a sample std from 20000 draws is std/sqrt(2*20000) ~ 0.5 %
    np.testing.assert_allclose(y.std(axis=0), [1e-3, 2e-3], rtol=0.03)


def test_rate_limit_bounds_torque_steps(paper: bc.Scenario) -> None:
    sc = paper.replace(mode="sampled", duration=1.0, actuator=bc.TorqueSaturation(10.0, rate_limit=200.0))
    r = bc.simulate(sc)
    steps = np.abs(np.diff(r.tau, axis=0))
    assert steps.max() <= 200.0 * 1e-3 + 1e-12
    assert np.any(np.abs(r.tau_cmd - r.tau) > 0.1)  # the limit was active
    with pytest.raises(bc.ConfigurationError, match="rate_limit needs mode = 'sampled'"):
        paper.replace(actuator=bc.TorqueSaturation(10.0, rate_limit=200.0))


def test_torque_pulse_acts_exactly_on_its_interval(paper: bc.Scenario) -> None:
    d = bc.TorqueDisturbance(joints=(2,), torque=[1.5], start=0.2, end=0.3)
    np.testing.assert_array_equal(external_torque([d], 0.25, 2), [0.0, 1.5])
    np.testing.assert_array_equal(external_torque([d], 0.3, 2), [0.0, 0.0])
    assert breakpoints([d], 0.0, 1.0) == [0.2, 0.3]
    for mode in ("continuous", "sampled"):
        base = paper.replace(duration=0.6, mode=mode)
        a = bc.simulate(base)
        b = bc.simulate(base.replace(disturbances=(d,)))
        before = a.t <= 0.2
        # sampled: the same arithmetic up to the pulse; continuous: the integration is split at
        # t = 0.2, so the adaptive steps differ slightly: agreement to the solver tolerance
        atol = 0.0 if mode == "sampled" else 1e-9
        np.testing.assert_allclose(a.q[before], b.q[before], rtol=0, atol=atol)
        assert np.abs(a.q[a.t > 0.25] - b.q[b.t > 0.25]).max() > 1e-6


def test_payload_change_switches_the_plant(paper: bc.Scenario) -> None:
    new = [4.0, 0.3, 0.3, 5.3, 1.1]
    pc = bc.PayloadChange(time=0.5, theta=new)
    np.testing.assert_array_equal(plant_at(paper.robot, [pc], 0.49).theta, paper.robot.theta)
    np.testing.assert_array_equal(plant_at(paper.robot, [pc], 0.5).theta, new)
    base = paper.replace(duration=1.0, mode="sampled")
    a, b = bc.simulate(base), bc.simulate(base.replace(disturbances=(pc,)))
    np.testing.assert_array_equal(a.q[a.t <= 0.5], b.q[b.t <= 0.5])
    assert np.abs(a.q[-1] - b.q[-1]).max() > 1e-6
    assert np.all(np.isnan(b.lyapunov[b.t >= 0.5])) and np.all(np.isfinite(b.lyapunov[b.t < 0.5]))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: bc.TorqueDisturbance(joints=(), torque=[], start=0.0), "at least one joint"),
        (lambda: bc.TorqueDisturbance(joints=(1, 1), torque=[1.0, 1.0], start=0.0), "repeat"),
        (lambda: bc.TorqueDisturbance(joints=(1,), torque=[1.0, 2.0], start=0.0), "1 entries"),
        (lambda: bc.TorqueDisturbance(joints=(1,), torque=[1.0], start=2.0, end=1.0), "after its start"),
        (lambda: bc.Encoder(counts_per_rev=1), "counts_per_rev"),
        (lambda: bc.Encoder(delay_samples=-1), "delay_samples"),
        (lambda: bc.Encoder(noise_std=-1e-3), ">= 0"),
        (lambda: bc.TorqueSaturation(-1.0), "> 0"),
    ],
)
def test_bad_component_input(make, match: str) -> None:  # noqa: ANN001
    with pytest.raises(bc.ConfigurationError, match=match):
        make()


def test_components_checked_against_the_robot(paper: bc.Scenario) -> None:
    with pytest.raises(bc.ConfigurationError, match="joint 3 does not exist"):
        paper.replace(disturbances=(bc.TorqueDisturbance(joints=(3,), torque=[1.0], start=0.0),))
    with pytest.raises(bc.ConfigurationError, match="payload theta must have 5"):
        paper.replace(disturbances=(bc.PayloadChange(time=1.0, theta=[1.0, 2.0]),))
    with pytest.raises(bc.ConfigurationError, match="need mode = 'sampled'"):
        paper.replace(sensor=bc.Encoder(counts_per_rev=4096))
    with pytest.raises(bc.ConfigurationError, match="not a multiple"):
        paper.replace(mode="sampled", output_dt=1.5e-3)
