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
    assert status(rep, "k = (1/m1)") == "not checked"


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
    rep = gain_conditions(bad)
    assert status(rep, "min K_i >= max Delta_i^2") == "not met"
    assert "min K_i >= max Delta_i^2" in rep["summary"]["not_met"]
