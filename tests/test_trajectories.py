"""Trajectories: Eq. (expdesiredtraj) and its three derivatives."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc

TRAJS = [
    bc.paper_trajectory(),
    bc.SmoothStartSinusoid(amplitude=[0.3, -0.5, 0.8], frequency=[1.0, 2.0, 0.5], ramp_rate=1.1, offset=[0.1, 0.0, -1.0]),
]


def test_paper_trajectory_values() -> None:
    tr = bc.paper_trajectory()
    t = 1.7
    g = 1 - np.exp(-0.3 * t**3)
    np.testing.assert_allclose(tr(t).q, [0.7 * np.sin(t) * g, 1.2 * np.sin(t) * g], rtol=1e-15)


@pytest.mark.parametrize("tr", TRAJS)
def test_derivatives_against_finite_differences(tr: bc.SmoothStartSinusoid) -> None:
    h = 1e-5
    t = np.linspace(0.0, 12.0, 97)
    now, up, down = tr(t), tr(t + h), tr(t - h)
    for k in range(3):
        fd = (up[k] - down[k]) / (2 * h)
        # central difference: error ~ h^2/6 |f'''| with |f'''| <= ~50 here -> < 1e-8
        np.testing.assert_allclose(now[k + 1], fd, atol=1e-7, err_msg=f"derivative {k + 1}")


@pytest.mark.parametrize("tr", TRAJS)
def test_scalar_and_vector_evaluation_agree(tr: bc.SmoothStartSinusoid) -> None:
    ts = np.linspace(0.0, 20.0, 41)
    many = tr(ts)
    for j, t in enumerate(ts):
        one = tr(float(t))
        for k in range(4):
            np.testing.assert_allclose(one[k], many[k][j], rtol=1e-14, atol=1e-14)
    assert many.q.shape == (41, tr.n)


def test_starts_at_rest() -> None:
    m = bc.paper_trajectory()(0.0)
    np.testing.assert_array_equal(m.q, 0.0)
    np.testing.assert_array_equal(m.dq, 0.0)
    np.testing.assert_array_equal(m.ddq, 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"amplitude": [[0.7, 1.2]]}, "shape"),
        ({"amplitude": [0.7, np.inf]}, "finite"),
        ({"amplitude": [0.7, 1.2], "frequency": [1, 2, 3]}, "2 entries"),
        ({"amplitude": [0.7, 1.2], "ramp_rate": 0.0}, "> 0"),
        ({"amplitude": "big"}, "numeric"),
    ],
)
def test_bad_trajectory_input(kwargs: dict, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.SmoothStartSinusoid(**kwargs)


def test_compiled_rows_equal_the_numpy_form() -> None:
    """The compiled paths' q_d rows (desired_motion_rows) are the NumPy form's, for both kinds
    (rounding of the same formulas in another order: a few ulps, relative to the value, which
    before t = 0 grows with exp(c |t|^3))."""
    import numpy as np

    import blfcontrol as bc
    from blfcontrol.trajectories import desired_motion_rows

    t = np.linspace(-1.0, 12.0, 3001)
    for traj in (bc.paper_trajectory(), bc.SmoothStartSinusoid(amplitude=[0.3, -1.0, 2.0], frequency=[0.5, 2.0, 1.0],
                                                               ramp_rate=1.5, offset=[0.1, 0.0, -0.2]),
                 bc.SepticWaypoints(waypoints=[[0.0, 0.0], [1.0, 1.0], [0.5, -1.0]], times=[0.0, 2.0, 5.0])):
        for a, b in zip(traj(t), desired_motion_rows(traj, t)):
            np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13)
