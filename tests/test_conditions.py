"""Theorem 1's condition report."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.conditions import gain_conditions, inertia_bounds


def status(report: dict, name_start: str) -> str:
    return next(c["status"] for c in report["conditions"] if c["name"].startswith(name_start))


def test_paper_conditions() -> None:
    rep = gain_conditions(bc.paper_scenario())
    assert status(rep, "min K_i >= max Delta_i^2") == "met"
    assert status(rep, "|e_i(0)| < Delta_i") == "met"
    assert status(rep, "inertia bounds") == "estimate"
    # with zeta_1, zeta_2 computed in closed form, the paper's k = [80, 20] is far below what
    # Eq. (k) asks (the theorem is sufficient, not necessary: its run keeps the bound anyway)
    assert status(rep, "k = (1/m1)") == "not met"
    k_needed = next(c for c in rep["conditions"] if c["name"].startswith("k = (1/m1)"))["value"]["k"]
    assert k_needed > 1e6


def test_eq_k_met_when_k_is_designed_by_it() -> None:
    import warnings

    from blfcontrol.conditions import theorem_gain_two_link
    from blfcontrol.lyapunov import lyapunov_value

    sc = bc.paper_scenario().replace(e0=np.deg2rad([0.5, 0.5]))
    sc = sc.replace(controller=sc.controller.replace(theta_hat0=np.asarray(sc.robot.theta)))
    ctrl = sc.build_controller()
    q0, dq0 = sc.initial_state()
    e0 = np.asarray(sc.e0)
    V0 = lyapunov_value(sc.robot, ctrl, q0, e0 - dq0, e0, np.zeros(2), np.asarray(ctrl.theta_hat0))
    g = theorem_gain_two_link(sc.robot, sc.trajectory, ctrl.barrier, V0, ctrl.Gamma)
    with warnings.catch_warnings():
        warnings.simplefilter("error", bc.GainConditionWarning)
        good = sc.replace(controller=sc.controller.replace(k=g["k"]))
    assert status(gain_conditions(good), "k = (1/m1)") == "met"
    assert status(gain_conditions(sc), "k = (1/m1)") == "not met"


def test_inertia_bounds_match_the_two_link_closed_form() -> None:
    """M's eigenvalues depend on q2 only, and over the paper's reachable region q2 sweeps
    [-1.2 - Delta, 1.2 + Delta]: compare the estimate with a dense scan of that range."""
    sc = bc.paper_scenario()
    ib = inertia_bounds(sc)
    D = float(sc.Delta[1])
    q2 = np.linspace(-1.2 - D, 1.2 + D, 20001)
    lam = np.array([np.linalg.eigvalsh(sc.robot.mass_matrix(np.array([0.0, x]))) for x in q2])
    # the scan's own resolution (~1e-4 rad in q2) limits agreement to ~1e-8 relative
    assert ib["m1"] == pytest.approx(lam[:, 0].min(), rel=1e-6)
    assert ib["m2"] == pytest.approx(lam[:, 1].max(), rel=1e-6)


def test_condition_not_met_is_said() -> None:
    sc = bc.paper_scenario()
    with pytest.warns(bc.GainConditionWarning):
        bad = sc.replace(controller=sc.controller.replace(K=[0.01, 0.01]), Delta=np.deg2rad([7.0, 7.0]))
    with pytest.warns(bc.GainConditionWarning):  # the report builds the controller, which says so too
        rep = gain_conditions(bad)
    assert status(rep, "min K_i >= max Delta_i^2") == "not met"
    assert "min K_i >= max Delta_i^2" in rep["summary"]["not_met"]
