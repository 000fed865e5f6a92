"""Bundled scenarios: TOML files in this folder, loaded by name.

``paper.toml`` is the setting of the paper's simulation section; :func:`paper_scenario` loads it.
"""

from __future__ import annotations

from ..scenario import Scenario

__all__ = ["paper_scenario"]


def paper_scenario() -> Scenario:
    """The setting of the paper's simulation section (bundled ``paper.toml``).

    Desired motion Eq. (expdesiredtraj); the two-link arm of
    :mod:`blfcontrol.models.two_link` (its parameters are an assumption, the paper gives none);
    initial error 2.9 deg on both joints (``q(0) = q_d(0) - 2.9 deg``, ``dq(0) = 0``); bound
    ``Delta = 7 deg``; ``K_i = 2``; ``k = diag(80, 20)``; ``Gamma = diag(50, 0.5, 1, 80, 2.5)``;
    ``theta_hat(0) = 0``; torque saturated at +-10 N*m; 60 s; continuous time.
    """
    from ..scenario_file import load_scenario

    return load_scenario("paper")
