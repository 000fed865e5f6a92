"""Barriers: Eq. (Keln), Eq. (Ketr) and their Lyapunov terms (Vl's log term, Eq. (Vt))."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc

DELTA = np.deg2rad([7.0, 3.0])
BARRIERS = [bc.LogBarrier(Delta=DELTA, K=[2.0, 0.5]), bc.TanBarrier(Delta=DELTA)]
ASYMMETRIC = bc.AsymmetricLogBarrier(Delta_lower=DELTA * [0.5, 1.0], Delta_upper=DELTA * [1.0, 0.4], K=[2.0, 0.5])


@pytest.mark.parametrize("barrier", [*BARRIERS, ASYMMETRIC], ids=["log", "tan", "asymmetric_log"])
def test_potential_gradient_is_gain_times_error(barrier: bc.Barrier) -> None:
    """d P / d e_i = k_e,i(e_i) e_i, Eq. (Keln2): what cancels the cross terms of Eq. (dotVlBound2)."""
    rng = np.random.default_rng(1)
    h = 1e-7
    for _ in range(100):
        e = np.where(rng.random(2) < 0.5, -barrier.lower, barrier.upper) * rng.uniform(0.0, 0.95, 2)
        grad = np.empty(2)
        for i in range(2):
            d = np.zeros(2)
            d[i] = h
            grad[i] = (barrier.potential(e + d) - barrier.potential(e - d)) / (2 * h)
        # central difference, relative error ~ h^2 P'''/P' ~ 1e-9 at 0.95 Delta
        np.testing.assert_allclose(grad, barrier.gain(e) * e, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("barrier", BARRIERS, ids=["log", "tan"])
def test_potential_is_zero_at_origin_and_blows_up_at_the_bound(barrier: bc.Barrier) -> None:
    assert barrier.potential(np.zeros(2)) == 0.0
    eps = 10.0 ** -np.arange(1, 10)
    values = np.array([barrier.potential(DELTA * (1 - x)) for x in eps])
    assert np.all(np.diff(values) > 0)
    assert values[-1] > 8 * values[0]  # log: grows like ln(1/eps); tan: like 1/eps
    assert np.all(barrier.gain(DELTA * 0.99) > barrier.gain(np.zeros(2)))


def test_log_gain_formula() -> None:
    b = bc.LogBarrier(Delta=DELTA, K=[2.0, 0.5])
    e = np.array([0.05, -0.01])
    np.testing.assert_allclose(b.gain(e), [2.0 / (DELTA[0] ** 2 - 0.05**2), 0.5 / (DELTA[1] ** 2 - 1e-4)], rtol=1e-15)
    np.testing.assert_allclose(b.gain_at_zero(), [2.0, 0.5] / DELTA**2, rtol=1e-15)
    np.testing.assert_allclose(
        b.potential(e), np.sum(np.array([2.0, 0.5]) / 2 * np.log(DELTA**2 / (DELTA**2 - e**2))), rtol=1e-12
    )


def test_tan_gain_is_one_at_origin() -> None:
    np.testing.assert_array_equal(bc.TanBarrier(Delta=DELTA).gain(np.zeros(2)), 1.0)


def test_vectorised_over_time() -> None:
    b = BARRIERS[0]
    E = np.random.default_rng(2).uniform(-0.5, 0.5, (7, 2)) * DELTA
    np.testing.assert_allclose(b.potential(E), [b.potential(row) for row in E], rtol=1e-15)
    assert b.gain(E).shape == (7, 2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"Delta": [0.1, 0.0], "K": 2.0}, r"Delta\[2\] must be > 0"),
        ({"Delta": [0.1, -0.2], "K": 2.0}, r"Delta\[2\] must be > 0"),
        ({"Delta": [0.1, 0.1], "K": [2.0, -1.0]}, r"K\[2\] must be > 0"),
        ({"Delta": [0.1, 0.1], "K": [2.0, 1.0, 3.0]}, "2 entries"),
        ({"Delta": [0.1, np.nan], "K": 2.0}, "finite"),
    ],
)
def test_bad_barrier_input(kwargs: dict, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.LogBarrier(**kwargs)


def test_asymmetric_barrier_is_the_log_barrier_when_both_bounds_are_equal() -> None:
    log = bc.LogBarrier(Delta=DELTA, K=[2.0, 0.5])
    asym = bc.AsymmetricLogBarrier(Delta_lower=DELTA, Delta_upper=DELTA, K=[2.0, 0.5])
    E = np.random.default_rng(3).uniform(-1.2, 1.2, (50, 2)) * DELTA
    inside = E[np.all(np.abs(E) < DELTA, axis=1)]
    np.testing.assert_array_equal(asym.gain(inside), log.gain(inside))
    np.testing.assert_array_equal(asym.potential(inside), log.potential(inside))
    np.testing.assert_array_equal(asym.safe_gain(E), log.safe_gain(E))  # beyond the bound too
    np.testing.assert_array_equal(asym.kernel_params(), log.kernel_params())


def test_asymmetric_barrier_uses_the_bound_of_each_side() -> None:
    b = ASYMMETRIC
    e = np.array([-0.3, 0.3]) * DELTA
    d = np.array([b.lower[0], b.upper[1]])
    np.testing.assert_allclose(b.gain(e), b.K / (d**2 - e**2), rtol=1e-15)
    # the potential is continuous at e = 0 and blows up at each side's own bound
    assert b.potential(np.array([1e-12, -1e-12])) == pytest.approx(0.0, abs=1e-20)
    for side, sign in ((b.upper, 1.0), (b.lower, -1.0)):
        near, half = b.potential(sign * side * (1 - 1e-9)), b.potential(sign * side * 0.5)
        assert near > 10 * half  # ln(1/eps) growth: ~ 20 K / 2 against ~ 0.29 K / 2 per joint
    # a start outside one side is refused, naming it; inside on the same magnitude of the other side is fine
    with pytest.raises(bc.ConfigurationError, match="-Delta_lower"):
        b.check_start(np.array([-0.6, 0.0]) * DELTA)
    b.check_start(np.array([0.6, 0.0]) * DELTA)
    with pytest.raises(bc.ConfigurationError, match=r"Delta_upper\[2\] must be > 0"):
        bc.AsymmetricLogBarrier(Delta_lower=DELTA, Delta_upper=[0.1, 0.0], K=1.0)
