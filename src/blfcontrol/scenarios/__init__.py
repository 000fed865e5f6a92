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

__all__ = ["PAPER_SETTING_TABLES", "is_paper_setting", "paper_scenario"]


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


#: What makes a scenario the paper's setting, for its claims: these tables of the file form equal
#: the paper's, and of ``[controller]`` its kind and gains (its sampled forms, the run's mode,
#: sampling, encoder, solver and name may differ: the claims are then checked on that run).
PAPER_SETTING_TABLES = ("robot", "trajectory", "bound", "initial", "actuator")
_PAPER_GAINS = ("type", "barrier", "K", "k", "Gamma")


def is_paper_setting(sc: Scenario) -> bool:
    """Whether ``sc`` is the paper's setting (:data:`PAPER_SETTING_TABLES` and the controller's
    kind and gains equal the paper's, to 1e-12 relative) and lasts the paper's 30 s at least:
    the runs whose summary checks the paper's claims. A tighter bound, other gains or another
    arm is another setting, whatever its name."""
    import numpy as np

    from ..scenario_file import scenario_to_dict

    if sc.duration < 30.0:
        return False
    mine, paper = scenario_to_dict(sc), scenario_to_dict(paper_scenario())

    def same(a: object, b: object) -> bool:
        if isinstance(a, dict) and isinstance(b, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        if isinstance(a, str) or isinstance(b, str) or a is None or b is None:
            return a == b
        try:
            x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        except (TypeError, ValueError):
            return a == b
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=1e-12, atol=0.0))

    c, cp = mine.get("controller", {}), paper["controller"]
    return (all(same(mine.get(t), paper.get(t)) for t in PAPER_SETTING_TABLES)
            and "controllers" not in mine and all(same(c.get(k), cp.get(k)) for k in _PAPER_GAINS))


def __getattr__(name: str) -> object:
    """``Scenario``, which this module imported eagerly before (kept for code that took it from
    here), now imported on first use."""
    if name == "Scenario":
        from ..scenario import Scenario

        return Scenario
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
