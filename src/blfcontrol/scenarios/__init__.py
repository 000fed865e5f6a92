"""Bundled scenarios: TOML files in this folder, loaded by name.

``paper.toml`` is the setting of the paper's simulation section; :func:`paper_scenario` loads it.

This module imports nothing heavy (no NumPy, no scenario machinery); ``blfcontrol scenarios``
lists the files through :func:`blfcontrol.bundled.bundled_names`, without importing
:mod:`blfcontrol.scenario_file` (models, controllers, Numba: about 0.5 s).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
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


def __getattr__(name: str) -> object:
    """``Scenario``, which this module imported eagerly before (kept for code that took it from
    here), now imported on first use."""
    if name == "Scenario":
        from ..scenario import Scenario

        return Scenario
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
