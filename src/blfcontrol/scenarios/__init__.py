"""Bundled scenarios."""

from __future__ import annotations

import numpy as np

from ..actuators import TorqueSaturation
from ..models.two_link import TwoLinkArm
from ..scenario import BLFSpec, Scenario
from ..trajectories import paper_trajectory

__all__ = ["paper_scenario"]


def paper_scenario() -> Scenario:
    """The setting of the paper's simulation section.

    Desired motion Eq. (expdesiredtraj); the two-link arm of
    :mod:`blfcontrol.models.two_link` (its parameters are an assumption, the paper gives none);
    initial error 2.9 deg on both joints (``q(0) = q_d(0) - 2.9 deg``, ``dq(0) = 0``); bound
    ``Delta = 7 deg``; ``K_i = 2``; ``k = diag(80, 20)``; ``Gamma = diag(50, 0.5, 1, 80, 2.5)``;
    ``theta_hat(0) = 0``; torque saturated at +-10 N*m; 60 s.
    """
    return Scenario(
        name="paper",
        robot=TwoLinkArm(),
        trajectory=paper_trajectory(),
        Delta=np.deg2rad([7.0, 7.0]),
        controller=BLFSpec(
            barrier="log",
            K=[2.0, 2.0],
            k=[80.0, 20.0],
            Gamma=[50.0, 0.5, 1.0, 80.0, 2.5],
            theta_hat0=None,
        ),
        e0=np.deg2rad([2.9, 2.9]),
        dq0=[0.0, 0.0],
        actuator=TorqueSaturation(10.0),
        duration=60.0,
    )
