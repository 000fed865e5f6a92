"""What a run is, in words: its controller, its bounds and distinct labels for a legend or a table.

Here, below both :mod:`blfcontrol.results` and :mod:`blfcontrol.plotting`, so that a table names
its runs without matplotlib and a figure labels them without the results module.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .results import SimResult

__all__ = ["controller_data", "degrees_text", "describe_controller", "run_labels"]


def controller_data(result: SimResult) -> dict[str, Any]:
    """The ``[controller]`` table of the run's resolved scenario, ``{}`` if it was not recorded."""
    text = result.meta.get("scenario_toml")
    if not text:
        return {}
    try:
        data = tomllib.loads(str(text))
    except tomllib.TOMLDecodeError:
        return {}
    ctrl = data.get("controller")
    return ctrl if isinstance(ctrl, dict) else {}


def describe_controller(result: SimResult) -> str:
    """What the run's controller is: as its kind described itself (``meta["controller_description"]``),
    or for a result saved before it did, from its resolved scenario (``""`` when not recorded)."""
    said = result.meta.get("controller_description")
    if isinstance(said, str):
        return said
    c = controller_data(result)
    kind = c.get("type")
    if kind == "blf":
        barrier = c.get("barrier")
        if barrier == "none":
            return "adaptive output feedback without a barrier (constant gain K/Δ²)"
        name = {"log": "log", "tan": "tangent, Eq. (Ketr)", "tan_scaled": "scaled tangent"}.get(barrier, barrier)
        return f"BLF adaptive output feedback, {name} barrier"
    if kind == "dcal":
        return "DCAL, full-state feedback"
    if kind == "pd":
        return "PD with fixed desired compensation, full-state feedback"
    return ""


def degrees_text(x: np.ndarray) -> str:
    """Angles [rad] as degrees for a label: ``7°`` when all are equal, else ``7°, 5°``."""
    d = np.rad2deg(np.asarray(x, float))
    return f"{d[0]:.3g}°" if np.allclose(d, d[0]) else ", ".join(f"{v:.3g}°" for v in d)


def run_labels(results: Sequence[SimResult]) -> list[str]:
    """Distinct legend labels: ``scenario: controller`` (the scenario left out when all runs share
    it), with each run's ``Delta`` and torque limits where the runs differ in them."""
    scen = [str(r.meta.get("scenario", "") or "") for r in results]
    ctrl = [str(r.meta.get("controller", "") or "") or describe_controller(r) or f"run {c + 1}"
            for c, r in enumerate(results)]
    labels = ctrl if len(set(scen)) <= 1 else [f"{s}: {c}" if s else c for s, c in zip(scen, ctrl)]
    n = min(r.n for r in results)

    def differ(arrs: list[np.ndarray]) -> bool:
        return any(not np.array_equal(a[:n], arrs[0][:n]) for a in arrs)

    if differ([np.concatenate([r.Delta_lower, r.Delta_upper]) for r in results]):
        labels = [f"{lab} (Δ = {degrees_text(r.Delta)})" for lab, r in zip(labels, results)]
    if differ([np.asarray(r.torque_limit, float) for r in results]):
        def lims(r: SimResult) -> str:
            v = np.asarray(r.torque_limit, float)
            return f"{v[0]:.3g}" if np.allclose(v, v[0]) or np.all(~np.isfinite(v)) else ", ".join(f"{x:.3g}" for x in v)
        labels = [f"{lab} (τ_max = {lims(r)} N·m)" for lab, r in zip(labels, results)]
    seen: dict[str, int] = {}
    out = []
    for lab in labels:  # still the same (one scenario, one controller twice): number them
        seen[lab] = seen.get(lab, 0) + 1
        out.append(lab if labels.count(lab) == 1 else f"{lab} #{seen[lab]}")
    return out
