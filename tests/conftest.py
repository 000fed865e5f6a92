"""Shared fixtures: the paper's scenario and short runs reused across tests."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc


@pytest.fixture(scope="session")
def paper() -> bc.Scenario:
    return bc.paper_scenario()


@pytest.fixture(scope="session")
def short_run(paper: bc.Scenario) -> bc.SimResult:
    """8 s of the paper's setting without saturation (so Eq. (dotVlBound3) holds exactly),
    tight tolerances and a 1 ms grid: the transient, where every term is large, is included."""
    sc = paper.replace(
        duration=8.0,
        actuator=bc.IdealActuator(),
        solver=bc.SolverOptions(rtol=1e-11, atol=1e-13),
    )
    return bc.simulate(sc)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
