"""Figures of a run. Functions take ``ax=None`` (or ``fig=None``) and return what they drew on;
they never call ``plt.show()``.
"""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg", force=False)  # headless by default; an interactive backend set earlier wins

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .results import SimResult  # noqa: E402

__all__ = ["plot_compare", "plot_parameter_estimates", "plot_run", "plot_sweep", "plot_torque", "plot_tracking_error"]


def _time_span(t: np.ndarray) -> tuple[float, float]:
    """The time axis' limits; a run that stopped at its first sample still gets a visible axis."""
    return (float(t[0]), float(t[-1])) if t[-1] > t[0] else (float(t[0]) - 0.5, float(t[0]) + 0.5)


def plot_tracking_error(
    result: SimResult,
    joint: int,
    ax: Axes | None = None,
    *,
    late_after: float | None = 30.0,
    late_band_deg: float | None = None,
) -> Axes:
    """Tracking error ``e_i`` of joint ``joint`` (0-based) in degrees, with the bound ``+-Delta_i``.

    With ``late_after`` an inset zooms on ``t >= late_after``; ``late_band_deg`` draws a
    reference band there (e.g. the paper's 0.05 deg).
    """
    if ax is None:
        _, ax = plt.subplots()
    t = result.t
    e = np.rad2deg(result.e[:, joint])
    d = float(np.rad2deg(result.Delta[joint]))
    lo, up = float(np.rad2deg(result.Delta_lower[joint])), float(np.rad2deg(result.Delta_upper[joint]))
    ax.plot(t, e, color="C0", lw=1.0, label=f"$e_{joint + 1}$")
    if lo == up:
        ax.axhline(d, color="C3", ls="--", lw=1.0, label=rf"$\pm\Delta_{joint + 1}$ = $\pm${d:g}°")
        ax.axhline(-d, color="C3", ls="--", lw=1.0)
    else:  # an asymmetric bound: each side its own line
        ax.axhline(up, color="C3", ls="--", lw=1.0, label=rf"$\Delta_{{u,{joint + 1}}}$ = {up:g}°")
        ax.axhline(-lo, color="C3", ls=":", lw=1.0, label=rf"$-\Delta_{{l,{joint + 1}}}$ = {-lo:g}°")
    ax.set_xlim(*_time_span(t))
    ax.set_ylim(-1.15 * lo, 1.15 * up)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"$e_{joint + 1}$ [deg]")
    ax.set_title(f"Tracking error, link {joint + 1}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")
    if late_after is not None and t[-1] > late_after:
        late = t >= late_after
        ins = ax.inset_axes((0.5, 0.6, 0.47, 0.34))
        ins.plot(t[late], e[late], color="C0", lw=0.8)
        if late_band_deg is not None:
            ins.axhline(late_band_deg, color="C2", ls=":", lw=1.0)
            ins.axhline(-late_band_deg, color="C2", ls=":", lw=1.0)
            ins.text(
                0.02, 0.97, rf"$\pm${late_band_deg:g}°", transform=ins.transAxes,
                fontsize="x-small", color="C2", va="top",
            )
            lim = 1.3 * max(late_band_deg, float(np.max(np.abs(e[late]))))
            ins.set_ylim(-lim, lim)
        ins.set_xlim(late_after, t[-1])
        ins.tick_params(labelsize="x-small")
        ins.set_title(f"t ≥ {late_after:g} s [deg]", fontsize="x-small")
        ins.grid(True, alpha=0.3)
    return ax


def _hat_label(name: str) -> str:
    """``p1`` -> ``$\\hat{p}_{1}$``, ``fd2`` -> ``$\\hat{f}_{d2}$``: paper-style symbols for legends."""
    m = re.fullmatch(r"([A-Za-z])([A-Za-z]*)(\d*)", name)
    if not m:
        return rf"$\hat{{\theta}}$ {name}"
    head, rest, idx = m.groups()
    sub = rest + idx
    return rf"$\hat{{{head}}}_{{{sub}}}$" if sub else rf"$\hat{{{head}}}$"


def plot_parameter_estimates(result: SimResult, ax: Axes | None = None) -> Axes:
    """Estimates ``theta_hat_j(t)`` (solid) with the true values (dashed, same colour)."""
    if ax is None:
        _, ax = plt.subplots()
    names = result.parameter_names or tuple(f"θ{j + 1}" for j in range(result.p))
    for j in range(result.p):
        c = f"C{j % 10}"
        ax.plot(result.t, result.theta_hat[:, j], color=c, lw=1.0, label=_hat_label(names[j]))
        if j < result.theta.shape[0]:
            ax.axhline(result.theta[j], color=c, ls="--", lw=0.8, alpha=0.8)
    ax.set_xlim(*_time_span(result.t))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("estimate [SI]")
    ax.grid(True, alpha=0.3)
    if result.p <= 12:
        ax.set_title("Parameter estimates (dashed: true values)")
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    else:  # a legend of dozens of base parameters would crowd out the plot
        ax.set_title(f"{result.p} base-parameter estimates (dashed: true values, same colour)")
    return ax


def plot_torque(result: SimResult, joint: int, ax: Axes | None = None) -> Axes:
    """Applied torque of joint ``joint`` (0-based), with the actuator limit when there is one."""
    if ax is None:
        _, ax = plt.subplots()
    t = result.t
    ax.plot(t, result.tau[:, joint], color="C0", lw=1.0, label=rf"$\tau_{joint + 1}$")
    lim = float(result.torque_limit[joint])
    if np.isfinite(lim):
        ax.axhline(lim, color="C3", ls="--", lw=1.0, label=rf"$\pm${lim:g} N·m limit")
        ax.axhline(-lim, color="C3", ls="--", lw=1.0)
        ax.set_ylim(-1.15 * lim, 1.15 * lim)
    ax.set_xlim(*_time_span(t))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(rf"$\tau_{joint + 1}$ [N·m]")
    ax.set_title(f"Control torque, link {joint + 1}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")
    return ax


def plot_run(
    result: SimResult,
    fig: Figure | None = None,
    *,
    late_after: float | None = 30.0,
    late_band_deg: float | None = None,
    title: str | None = None,
) -> Figure:
    """The paper's Figure 1 layout: errors (top row), estimates (middle), torques (bottom row).

    For ``n > 2`` joints the top and bottom rows hold one panel per joint.
    """
    n = result.n
    if fig is None:
        fig = plt.figure(figsize=(max(10.0, 4.2 * n), 10.5), layout="constrained")
    gs = fig.add_gridspec(3, n)
    for i in range(n):
        plot_tracking_error(
            result, i, fig.add_subplot(gs[0, i]), late_after=late_after, late_band_deg=late_band_deg
        )
        plot_torque(result, i, fig.add_subplot(gs[2, i]))
    plot_parameter_estimates(result, fig.add_subplot(gs[1, :]))
    if title:
        fig.suptitle(title)
    return fig


def plot_compare(results: list[SimResult], fig: Figure | None = None, *, title: str | None = None) -> Figure:
    """Controllers side by side: ``e_i / Delta_i`` per joint (top row, bound at +-1) and applied
    torque per joint (bottom row), one colour per run (labelled by ``meta["controller"]``, and by
    ``scenario / controller`` where two runs share a controller label)."""
    n = results[0].n
    if fig is None:
        fig = plt.figure(figsize=(max(10.0, 4.5 * n), 7.5), layout="constrained")
    gs = fig.add_gridspec(2, n)
    labels = [str(r.meta.get("controller", f"run {c + 1}")) for c, r in enumerate(results)]
    if len(set(labels)) < len(labels):  # the same controller in different scenarios: say which
        labels = [f"{r.meta.get('scenario', f'run {c + 1}')} / {lab}" for c, (r, lab) in enumerate(zip(results, labels))]
    for i in range(n):
        ax_e = fig.add_subplot(gs[0, i])
        ax_t = fig.add_subplot(gs[1, i])
        for c, r in enumerate(results):
            label = labels[c]
            ax_e.plot(r.t, r.e[:, i] / r.Delta[i], color=f"C{c % 10}", lw=1.0, label=label)
            ax_t.plot(r.t, r.tau[:, i], color=f"C{c % 10}", lw=1.0, label=label)
            for cr in r.meta.get("crossings", []):
                if cr["joint"] == i + 1:
                    ax_e.plot([cr["t"]], [np.sign(np.interp(cr["t"], r.t, r.e[:, i])) * 1.0], "x",
                              color=f"C{c % 10}", ms=7, mew=2)
        ax_e.axhline(1.0, color="k", ls="--", lw=1.0)
        ax_e.axhline(-1.0, color="k", ls="--", lw=1.0, label=r"bound $\pm\Delta$")
        ax_e.plot([], [], "x", color="0.3", ms=7, mew=2, label="crossing")
        ax_e.set_ylabel(rf"$e_{i + 1} / \Delta_{i + 1}$")
        ax_e.set_title(f"Joint {i + 1}: error / bound (Δ = {np.rad2deg(results[0].Delta[i]):g}°)")
        lim = float(results[0].torque_limit[i])
        if np.isfinite(lim):
            ax_t.axhline(lim, color="k", ls="--", lw=1.0)
            ax_t.axhline(-lim, color="k", ls="--", lw=1.0)
        ax_t.set_ylabel(rf"$\tau_{i + 1}$ [N·m]")
        ax_t.set_title(f"Applied torque, joint {i + 1}")
        for ax in (ax_e, ax_t):
            ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.set_xlim(results[0].t[0], max(r.t[-1] for r in results))
        if i == 0:
            handles, labels = ax_e.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 5), fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def plot_sweep(rows: list[dict], fig: Figure | None = None, *, title: str | None = None) -> Figure:
    """Distribution of the peak bound ratio ``max_i max_t |e_i| / Delta_i`` over a sweep's runs
    (left) and the late error against it (right), crossings marked."""
    if fig is None:
        fig = plt.figure(figsize=(11.0, 4.5), layout="constrained")
    ratios = np.array([r["peak_bound_ratio"] for r in rows], dtype=float)
    late = np.array([r["late_error_deg"] for r in rows], dtype=float)
    crossed = np.array([r["crossings"] > 0 for r in rows], dtype=bool)
    ax1, ax2 = fig.subplots(1, 2)
    bins = np.linspace(0.0, max(1.05, float(np.nanmax(ratios)) * 1.02 if ratios.size else 1.05), 41)
    ax1.hist(ratios[~crossed], bins=bins, color="C0", label="bound held")
    if crossed.any():
        ax1.hist(ratios[crossed], bins=bins, color="C3", label="crossed")
    ax1.axvline(1.0, color="k", ls="--", lw=1.0, label="bound")
    ax1.set_xlabel(r"peak bound ratio $\max_i \max_t |e_i| / \Delta_i$")
    ax1.set_ylabel("runs")
    ax1.set_title(f"crossing rate {100 * crossed.mean():.1f} % of {len(rows)} runs" if rows else "no runs")
    ax1.legend(fontsize="small")
    ax2.scatter(ratios[~crossed], late[~crossed], s=8, color="C0", label="bound held")
    if crossed.any():
        ax2.scatter(ratios[crossed], late[crossed], s=10, color="C3", marker="x", label="crossed")
    ax2.set_xlabel("peak bound ratio")
    ax2.set_ylabel("late error [deg]")
    ax2.set_yscale("log")
    ax2.set_title("late error against peak bound ratio")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return fig
