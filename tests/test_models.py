"""Model properties of Eq. (model): Properties 1, 2, 3 and 5 at random states."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.models.base import RobotModel

ARM = bc.TwoLinkArm()


def random_state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    return tuple(rng.uniform(-3.0, 3.0, n) for _ in range(4))


def test_theta_is_the_documented_assumption() -> None:
    np.testing.assert_array_equal(ARM.theta, [3.473, 0.196, 0.242, 5.3, 1.1])
    assert ARM.n == 2 and ARM.p == 5 and len(ARM.parameter_names) == 5


def test_property1_mass_matrix_symmetric_positive_definite(rng: np.random.Generator) -> None:
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        M = ARM.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0


def test_property2_skew_symmetry(rng: np.random.Generator) -> None:
    """xi^T (dM/dt - 2 V_m) xi = 0, Eq. (prop2); dM/dt by central differences along dq."""
    h = 1e-6
    for _ in range(200):
        q, dq, xi, _ = random_state(rng, 2)
        dM = (ARM.mass_matrix(q + h * dq) - ARM.mass_matrix(q - h * dq)) / (2 * h)
        S = dM - 2.0 * ARM.coriolis(q, dq)
        # central difference error ~ h^2 |M'''| |dq|^3 ~ 1e-11; the skew part is exact
        assert abs(xi @ S @ xi) < 1e-8 * (1 + np.abs(S).max()) * (xi @ xi)
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-8)


def test_property3_coriolis_symmetry(rng: np.random.Generator) -> None:
    """V_m(q, a) b = V_m(q, b) a, Eq. (prop3) (exact algebra: rounding only)."""
    for _ in range(200):
        q, a, b, _ = random_state(rng, 2)
        np.testing.assert_allclose(ARM.coriolis(q, a) @ b, ARM.coriolis(q, b) @ a, rtol=1e-13, atol=1e-13)


def test_property5_regressor_reproduces_dynamics(rng: np.random.Generator) -> None:
    """Y(q, dq, ddq) theta = M ddq + V_m dq + G + F_d dq, Eq. (prop5), to rounding."""
    for _ in range(200):
        q, dq, ddq, _ = random_state(rng, 2)
        lhs = ARM.regressor(q, dq, ddq) @ ARM.theta
        rhs = ARM.mass_matrix(q) @ ddq + ARM.coriolis(q, dq) @ dq + ARM.gravity(q) + ARM.friction(dq)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


def test_regressor_is_linear_in_theta(rng: np.random.Generator) -> None:
    """The regressor does not depend on theta: another theta, same Y, dynamics follow Y theta'."""
    other = ARM.with_theta([2.0, 0.5, 0.3, 1.0, 2.0])
    q, dq, ddq, _ = random_state(rng, 2)
    np.testing.assert_array_equal(other.regressor(q, dq, ddq), ARM.regressor(q, dq, ddq))
    np.testing.assert_allclose(
        other.inverse_dynamics(q, dq, ddq), ARM.regressor(q, dq, ddq) @ other.theta, rtol=1e-12
    )


def test_forward_dynamics_inverts_inverse_dynamics(rng: np.random.Generator) -> None:
    for _ in range(100):
        q, dq, ddq, _ = random_state(rng, 2)
        tau = ARM.inverse_dynamics(q, dq, ddq)
        np.testing.assert_allclose(ARM.forward_dynamics(q, dq, tau), ddq, rtol=1e-10, atol=1e-10)
        # the closed-form 2x2 solve equals the generic protocol's linear solve
        np.testing.assert_allclose(
            RobotModel.forward_dynamics(ARM, q, dq, tau), ARM.forward_dynamics(q, dq, tau), rtol=1e-11, atol=1e-11
        )


def test_regressor_dot_exact_matches_time_derivative(rng: np.random.Generator) -> None:
    """dY/dt along a polynomial motion, against a central difference in time."""
    h = 1e-5
    for _ in range(50):
        c = rng.uniform(-1, 1, (4, 2))  # q(t) = c0 + c1 t + c2 t^2 + c3 t^3

        def motion(t: float) -> tuple[np.ndarray, ...]:
            q = c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3
            dq = c[1] + 2 * c[2] * t + 3 * c[3] * t**2
            ddq = 2 * c[2] + 6 * c[3] * t
            return q, dq, ddq, 6 * c[3] + 0 * t

        t0 = rng.uniform(-1, 1)
        fd = (ARM.regressor(*motion(t0 + h)[:3]) - ARM.regressor(*motion(t0 - h)[:3])) / (2 * h)
        exact = ARM.regressor_dot(*motion(t0))
        # central difference truncation error ~ h^2 |Y'''| ~ 1e-9 for these O(1) motions
        np.testing.assert_allclose(exact, fd, atol=1e-8)
        # the protocol's generic (numerical) default agrees with the closed form
        np.testing.assert_allclose(RobotModel.regressor_dot(ARM, *motion(t0)), exact, atol=1e-9)


@pytest.mark.parametrize(
    "theta, match",
    [
        ([3.473, 0.196, 0.242, 5.3], "5 entries"),
        ([3.473, -0.196, 0.242, 5.3, 1.1], "not positive definite"),
        ([0.2, 0.196, 0.242, 5.3, 1.1], "not positive definite"),
        ([3.473, 0.196, 0.242, -5.3, 1.1], "friction"),
        ([3.473, np.nan, 0.242, 5.3, 1.1], "finite"),
    ],
)
def test_bad_theta_is_rejected(theta: list[float], match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.TwoLinkArm(theta)
