"""Figures of a run, of a comparison and of a sweep. Functions take ``ax=None`` (or ``fig=None``)
and return what they drew on; they never call ``plt.show()``.

What every figure does, so that it can be read as a figure of a control paper:

- the time axis has a small margin at both ends, so a peak at ``t = 0`` or at the end of the run
  is not drawn on the axis' spine; the peak ``|e_i|`` and ``|tau_i|`` of each joint carry a ring
  marker and their value is written in the panel's title;
- legends sit outside the axes, and the late-time inset of a tracking-error panel is placed only
  where no sample of the panel's curve lies (else it is left out);
- crossings of a controller's own funnel (``meta["guarantee"]["crossings"]``) a plus (``P``);
- bound crossings (``e_i`` on or outside its bound, ``meta["crossings"]``) carry an ``x`` at the
  peak of each excursion; titles, bound lines and torque limits come from each run's own values,
  its scenario and its controller (``meta["scenario"]``, ``meta["controller"]``,
  ``meta["scenario_toml"]``);
- figures are at most ``FIG_WIDTH_IN`` inches wide (1800 px at the 150 dpi the reports save at);
- every curve is drawn from its pixel-column envelope (:func:`envelope`): the samples that set
  what each column of pixels shows, every peak included, not the 60 000 of a 60 s run.

Files are written without pyplot: :func:`offscreen_figure` makes a figure on its own Agg canvas
and :func:`write_png` draws it once and encodes it (``savefig`` draws a laid-out figure twice).
With ``fig=None`` / ``ax=None`` the functions make a pyplot figure, for interactive use.

Artists that tests look for carry a ``gid``: ``"peak"`` (ring markers), ``"crossing"`` (x markers),
``"bound"`` (bound lines), ``"torque_limit"``, ``"late_inset"`` (the inset axes).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg", force=False)  # headless by default; an interactive backend set earlier wins

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from .barriers import excursions
from .labels import degrees_text, describe_controller, run_labels

if TYPE_CHECKING:
    from .results import SimResult

__all__ = [
    "ENVELOPE_DPI", "FIG_WIDTH_IN", "REPORT_DPI", "compare_figsize", "describe_controller", "envelope",
    "offscreen_figure", "plot_bound_ratio", "plot_compare", "plot_joint_positions", "plot_parameter_error",
    "plot_parameter_estimates", "plot_parameter_panels", "plot_run", "plot_sweep", "plot_torque", "plot_torque_fraction", "plot_tune",
    "plot_tracking_error", "run_figsize", "run_labels", "run_title", "warm_up", "write_png",
]

#: Widest figure [in]: 1800 px at 150 dpi, about twice a README column, so fonts stay readable.
FIG_WIDTH_IN = 12.0
#: The resolution the reports' PNG files are written at (figure.png, compare.png; a sweep's
#: summary.png too, at the same 150).
REPORT_DPI = 150
#: Columns per inch of axes width that each curve is reduced to (:func:`envelope`): twice
#: :data:`REPORT_DPI`, so a column of the envelope is half a pixel of a report. ``None`` draws
#: every sample (for a figure to be zoomed into interactively, or saved at more than 300 dpi).
ENVELOPE_DPI: float | None = 2 * REPORT_DPI
#: zlib level of the PNG files :func:`write_png` writes: level 6 (PIL's default) takes 1.6x as
#: long for files 4 % smaller (the paper's figure: 0.13 s against 0.08 s, 404 kB against 421 kB).
_PNG_COMPRESS_LEVEL = 3
#: Joints per panel in the many-joint layouts (``n > 2``).
JOINTS_PER_PANEL = 4
#: Share of the time span added at each end of the time axis.
_T_MARGIN = 0.015
#: Head room above the largest value drawn (and above the bound) on a value axis.
_HEADROOM = 1.12
#: A limit line is kept in view when the signal reaches this share of it; else it is off scale
#: (and the title says so) so that the signal is not drawn flat against far-away limits.
_LIMIT_IN_VIEW = 0.5
#: Parameter traces drawn one by one up to this many parameters; beyond, the normalized error.
_MAX_TRACES = 8
#: Estimates drawn a small panel each in a run's figure up to this many; beyond, the normalized error.
_MAX_PANELS = 6
#: A clipped command is kept in view up to this many times the torque limit.
CMD_IN_VIEW = 5.0
#: How a parameter's true value is drawn beside its estimate.
TRUE_VALUE = {"color": "0.3", "ls": ":", "lw": 1.2}
#: Units of the two-link model's parameters (``models.two_link``: kg m^2 and N m s).
_UNITS = {"p": "kg·m²", "fd": "N·m·s/rad"}

_PEAK = {"marker": "o", "ms": 6, "mfc": "none", "mew": 1.4, "ls": "none", "zorder": 6, "gid": "peak"}
_CROSS = {"marker": "x", "ms": 8, "mew": 2.0, "ls": "none", "zorder": 7, "gid": "crossing"}


# ---------------------------------------------------------------------------- what a run is

def _bound_text(result: SimResult) -> str:
    if result.meta.get("bound"):
        lo, up = np.rad2deg(result.Delta_lower), np.rad2deg(result.Delta_upper)
        return "bounds " + ", ".join(f"{-a:.3g}° < e{i + 1} < {b:.3g}°" for i, (a, b) in enumerate(zip(lo, up)))
    d = np.rad2deg(result.Delta)
    if np.allclose(d, d[0]):
        return f"bound Δ = {d[0]:.3g}° on every joint"
    return "bounds Δ = " + degrees_text(result.Delta)


def run_title(result: SimResult) -> str:
    """``scenario / controller label: what the controller is; the bound`` (and the crossings)."""
    scen = str(result.meta.get("scenario", "") or "")
    label = str(result.meta.get("controller", "") or "")
    who = " / ".join(s for s in (scen, label) if s)
    desc = describe_controller(result)
    n_cross = len(_crossings(result))
    tail = f"; {n_cross} bound crossing{'s' if n_cross != 1 else ''} (×)" if n_cross else ""
    g = result.guarantee
    own = ""
    if g is not None and not g.constant:  # a funnel of its own, inside the scenario's bound
        own = "; its funnel ρ(t): " + ", ".join(f"{a:.3g}° → {b:.3g}°" for a, b in g.widths_deg())
    parts = [x for x in (desc, _bound_text(result) + own + tail) if x]
    # one line if it fits the figure's width (~95 characters of the title font), else one each
    second = "; ".join(parts) if sum(map(len, parts)) <= 95 else "\n".join(parts)
    return f"{who}\n{second}" if who else second


def _crossings(result: SimResult) -> list[dict[str, Any]]:
    """The run's crossings (recorded in ``meta``, else found on its samples)."""
    crs = result.meta.get("crossings")
    if crs is None:
        crs = excursions(result.t, result.e, result.Delta_lower, result.Delta_upper)
    return list(crs)


#: A crossing of the controller's own funnel (not of the scenario's bound): a plus.
_FUNNEL_CROSS = {"marker": "P", "ms": 8, "ls": "none", "zorder": 7, "gid": "funnel_crossing"}


def _funnel_crossings(result: SimResult) -> list[dict[str, Any]]:
    """The recorded exits of the controller's own funnel (``meta["guarantee"]["crossings"]``)."""
    g = result.meta.get("guarantee") or {}
    return list(g.get("crossings", [])) if g.get("kind") == "exponential" else []


def _crossing_points(result: SimResult, joint: int, records: list[dict[str, Any]] | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Time and sample index of the peak of each excursion of joint ``joint`` (0-based): of the
    scenario's bound, or of the ``records`` given (the funnel's)."""
    t = result.t
    ratio = _signed_ratio(result)[:, joint]
    ts, ks = [], []
    for cr in (_crossings(result) if records is None else records):
        if int(cr["joint"]) != joint + 1:
            continue
        a = int(np.searchsorted(t, float(cr["t"]), side="left"))
        b = int(np.searchsorted(t, float(cr.get("t_end", cr["t"])), side="right"))
        a = min(a, t.size - 1)
        b = max(b, a + 1)
        k = a + int(np.nanargmax(np.abs(ratio[a:b])))
        ts.append(t[k])
        ks.append(k)
    return np.asarray(ts, float), np.asarray(ks, int)


def _signed_ratio(result: SimResult) -> np.ndarray:
    """``e_i / Delta_i`` with each side's own bound, so the bound is at ``+-1``, ``(N, n)``."""
    return np.where(result.e >= 0.0, result.e / result.Delta_upper, result.e / result.Delta_lower)


# ---------------------------------------------------------------------------- curves and files

def envelope(x: np.ndarray, y: np.ndarray, columns: int) -> np.ndarray:
    """Indices (increasing) of the samples of the curve ``(x, y)`` that draw the same picture on
    ``columns`` pixel columns spanning ``x[0] .. x[-1]`` (up to the antialiasing of the stroke's
    edges, by about what matplotlib's own path simplification changes).

    Why: a 60 s run has 60 001 samples a curve, a panel 700 pixel columns; drawing every segment
    costs time for nothing, as most land in a column already inked. In one column the curve inks
    the span from its lowest to its highest sample there, entering at the column's first sample
    and leaving at its last; those four (in time order) ink the same span and connect to the
    neighbouring columns as before. So every peak stays (each series' maximum and minimum are
    kept, ``x[0]`` and ``x[-1]`` too), unlike a plain every-k-th decimation that can drop a spike.
    A gap (a non-finite sample) stays a gap: it is kept with its neighbours. Curves with at most
    four samples a column, or whose ``x`` decreases somewhere, are returned whole.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    every = np.arange(n)
    if columns < 1 or n <= 4 * columns:
        return every
    span = x[-1] - x[0]
    if not span > 0.0 or np.any(np.diff(x) < 0.0):
        return every
    col = np.minimum(((x - x[0]) * (columns / span)).astype(np.intp), columns - 1)
    first = np.flatnonzero(np.diff(col, prepend=-1))  # first sample of each column with samples
    last = np.append(first[1:] - 1, n - 1)
    which = np.repeat(np.arange(first.size), np.diff(np.append(first, n)))  # column number of each sample
    finite = np.isfinite(y)
    keep = [first, last]
    for fill, reduce in ((np.inf, np.minimum), (-np.inf, np.maximum)):
        v = np.where(finite, y, fill)
        hits = np.flatnonzero(v == reduce.reduceat(v, first)[which])
        keep.append(hits[np.diff(which[hits], prepend=-1) != 0])  # the first extreme of each column
    if not finite.all():
        bad = np.flatnonzero(~finite)
        keep += [bad, np.maximum(bad - 1, 0), np.minimum(bad + 1, n - 1)]
    return np.unique(np.concatenate(keep))


def _curve(ax: Axes, x: np.ndarray, y: np.ndarray, *, width_in: float | None = None, **kw: Any) -> Line2D:
    """``ax.plot(x, y, **kw)`` of the curve's :func:`envelope` for ``ax``'s width (``width_in``, or
    the axes' share of its figure before the layout, which only narrows it: so at least
    :data:`ENVELOPE_DPI` columns per inch drawn)."""
    x = np.asarray(x)
    y = np.asarray(y)
    if ENVELOPE_DPI is not None:
        if width_in is None:
            width_in = ax.get_position().width * ax.get_figure(root=True).get_figwidth()
        k = envelope(x, y, max(1, math.ceil(width_in * ENVELOPE_DPI)))
        if k.size < x.size:
            x, y = x[k], y[k]
    (line,) = ax.plot(x, y, **kw)
    return line


def offscreen_figure(figsize: tuple[float, float], *, layout: str | None = "constrained") -> Figure:
    """A figure on its own Agg canvas, at :data:`REPORT_DPI`: for writing a file (:func:`write_png`).
    Outside pyplot: no window, no figure manager, nothing to close. ``layout=None``: no layout
    engine; :func:`plot_run` then places its panels by fixed margins (:data:`RUN_MARGINS_IN`),
    which saves the constrained layout's measuring of every text (0.7 s of a run's 1.4 s figure)."""
    fig = Figure(figsize=figsize, dpi=REPORT_DPI, layout=layout)
    FigureCanvasAgg(fig)
    return fig


#: :func:`plot_run`'s margins [in] on a figure without a layout engine: room for the suptitle
#: (top), the legend and the last time axis (bottom), the value axes' labels (left), and between
#: panels for a title of up to three lines over a time axis (rows) and a value axis (columns).
RUN_MARGINS_IN = {"top": 1.25, "bottom": 1.15, "left": 0.75, "right": 0.2, "row_gap": 1.2, "col_gap": 0.8,
                  "panel_gap": 0.95}


def _fixed_grid(fig: Figure, rows: int, cols: int, height_ratios: Sequence[float] | None = None) -> Any:
    """A gridspec of ``fig`` placed by :data:`RUN_MARGINS_IN` (used when ``fig`` has no layout engine)."""
    w, h = fig.get_size_inches()
    m = RUN_MARGINS_IN
    ratios = list(height_ratios or [1.0] * rows)
    axes_h = (h - m["top"] - m["bottom"] - (rows - 1) * m["row_gap"]) / rows
    axes_w = (w - m["left"] - m["right"] - (cols - 1) * m["col_gap"]) / cols
    return fig.add_gridspec(rows, cols, height_ratios=ratios, left=m["left"] / w, right=1 - m["right"] / w,
                            top=1 - m["top"] / h, bottom=m["bottom"] / h, hspace=m["row_gap"] / axes_h,
                            wspace=m["col_gap"] / axes_w)


def write_png(fig: Figure, fh: Any, *, dpi: float = REPORT_DPI) -> None:
    """Write ``fig`` as a PNG image at ``dpi`` to the binary file ``fh``, drawing it once.

    ``fig.savefig`` draws a figure with a layout engine twice (a pass to lay it out, then one to
    render); here the figure is drawn once on its Agg canvas (the layout runs inside that draw)
    and its pixels go to PIL. The image is the one ``savefig`` makes (the same pixels: checked in
    ``tests/test_figures.py``), in RGB when every pixel is opaque (the alpha channel then says
    nothing), with the same ``Software`` and dpi records. A figure on another canvas (an
    interactive backend's), or savefig settings that change the image (``savefig.facecolor``,
    ``savefig.edgecolor``, ``savefig.transparent``, ``savefig.bbox``), go through ``savefig``.
    """
    rc = matplotlib.rcParams
    if (type(fig.canvas) is not FigureCanvasAgg or rc["savefig.facecolor"] != "auto"
            or rc["savefig.edgecolor"] != "auto" or rc["savefig.transparent"] or rc["savefig.bbox"] is not None):
        fig.savefig(fh, format="png", dpi=dpi)
        return
    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    old = fig.dpi
    try:
        if dpi != old:
            fig.dpi = dpi
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
    finally:  # the figure as it was: its own dpi
        if fig.dpi != old:
            fig.dpi = old
    height, width = rgba.shape[:2]
    img = Image.frombuffer("RGBA", (width, height), np.ascontiguousarray(rgba), "raw", "RGBA", 0, 1)
    if rgba[..., 3].min() == 255:  # opaque: RGB (PIL's conversion; NumPy's strided copy took 2-3 times as long)
        img = img.convert("RGB")
    info = PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    img.save(fh, format="png", pnginfo=info, dpi=(dpi, dpi), compress_level=_PNG_COMPRESS_LEVEL)


def warm_up() -> None:
    """Pay now what the first figure of a process pays on top of drawing it: loading the fonts,
    building the mathtext parser, the first text layouts and the Agg renderer (0.07-0.14 s, and
    0.1-0.25 s less for the run figure drawn after it, measured on a 2-core VM). Draws a small
    figure with the run figure's kinds of text (titles, tick labels, a mathtext legend) and
    throws it away; :class:`~blfcontrol.report.FigureProcess` calls it while the run it will
    draw is read and simulated."""
    fig = offscreen_figure((3.0, 2.0), layout=None)
    ax = fig.add_subplot()
    ax.plot([0.0, 1.0], [0.0, 1.0], marker="o", mfc="none")
    ax.set_title(r"Tracking error, joint 1; max $|e_1|$ = 2.936° at t = 0.5 s", fontsize="medium")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"$e_1$ [deg]")
    ax.tick_params(labelsize="x-small")
    fig.legend(handles=[Line2D([], [], label=r"$\pm\Delta_i$ (bound), $\hat{p}_{1}$, $\tau_i$")], fontsize="small")
    fig.suptitle("paper / BLF (log)")
    fig.canvas.draw()


def _pyplot() -> Any:
    """``matplotlib.pyplot``, for the figures and axes made when the caller gives none."""
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------------------- axis helpers

def _time_span(t: np.ndarray) -> tuple[float, float]:
    """The time axis' limits: the run plus a small margin at both ends (so an extreme at ``t = 0``
    or at the end is not drawn on the spine); a run that stopped at its first sample gets 1 s."""
    t0, t1 = float(t[0]), float(t[-1])
    if t1 <= t0:
        return t0 - 0.5, t0 + 0.5
    m = _T_MARGIN * (t1 - t0)
    return t0 - m, t1 + m


def _peak_index(y: np.ndarray) -> int | None:
    a = np.abs(np.asarray(y, float))
    return None if not np.any(np.isfinite(a)) else int(np.nanargmax(a))


def _mark_peak(ax: Axes, t: np.ndarray, y: np.ndarray, color: str) -> int | None:
    """A ring on the sample of largest ``|y|``; returns its index."""
    k = _peak_index(y)
    if k is not None:
        ax.plot([t[k]], [y[k]], mec=color, **_PEAK)
    return k


def _finite_max(y: np.ndarray) -> float:
    a = np.abs(np.asarray(y, float))
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else 0.0


def _limits_in_view(peak: float, limits: Sequence[float]) -> tuple[list[float], list[float]]:
    """The finite limits kept in view (the signal reaches ``_LIMIT_IN_VIEW`` of them) and the others."""
    fin = [float(v) for v in limits if np.isfinite(v) and v > 0]
    keep = [v for v in fin if peak >= _LIMIT_IN_VIEW * v]
    return keep, [v for v in fin if v not in keep]


def _symmetric_ylim(ax: Axes, peak: float, also: Sequence[float] = ()) -> None:
    top = _HEADROOM * max([peak, *also]) if max([peak, *also], default=0.0) > 0 else 1.0
    ax.set_ylim(-top, top)


def _style_time_axis(ax: Axes, t: np.ndarray) -> None:
    ax.set_xlim(*_time_span(t))
    ax.set_xlabel("time t [s]")
    ax.grid(True, alpha=0.3)


def _late_inset(ax: Axes, t: np.ndarray, y: np.ndarray, late_after: float, band: float | None,
                lines: Sequence[float] = ()) -> Axes | None:
    """An inset zooming on ``t >= late_after``, placed where no sample of ``(t, y)`` and no
    horizontal line at the heights ``lines`` (the bound) lies, its ticks and title included;
    None where there is no such place."""
    # candidate boxes in axes fractions (x0, y0, w, h), then the margin its labels take: fractions
    # of a constrained-layout panel, or (fixed margins: the panel's size is known now) the same
    # inches, 0.39 in of tick labels left, 0.22 in below, 0.18 in of title above
    pad_l, pad_b, pad_r, pad_t = 0.09, 0.10, 0.01, 0.08
    fig = ax.get_figure(root=True)
    if fig.get_layout_engine() is None:
        pos = ax.get_position()
        w_in, h_in = pos.width * fig.get_figwidth(), pos.height * fig.get_figheight()
        pad_l, pad_b, pad_t = 0.39 / w_in, 0.22 / h_in, 0.18 / h_in
    # the largest first; right (late times) before left; from the top down, then from the bottom
    # up (in steps of 0.02: under a bound line near the top, over one near the bottom)
    steps = [0.02 * k for k in range(8)]
    boxes = [(x0, y0, w, h) for w, h in ((0.46, 0.32), (0.34, 0.32), (0.46, 0.24), (0.34, 0.24), (0.30, 0.20))
             for x0 in (0.97 - w, 0.02 + pad_l)
             for y0 in [0.98 - pad_t - h - d for d in steps] + [0.02 + pad_b + d for d in steps]]
    x_line = np.linspace(*ax.get_xlim(), 400)
    pts = ax.transLimits.transform(np.vstack([np.column_stack([t, y]),
                                              *(np.column_stack([x_line, np.full_like(x_line, v)]) for v in lines)]))
    inside_x = (pts[:, 0] >= 0) & (pts[:, 0] <= 1)
    for x0, y0, w, h in boxes:
        hit = (inside_x & (pts[:, 0] >= x0 - pad_l) & (pts[:, 0] <= x0 + w + pad_r)
               & (pts[:, 1] >= y0 - pad_b) & (pts[:, 1] <= y0 + h + pad_t))
        if not hit.any():
            break
    else:
        return None
    late = t >= late_after
    ins = ax.inset_axes((x0, y0, w, h))
    ins.set_gid("late_inset")
    _curve(ins, t[late], y[late], width_in=w * ax.get_position().width * ax.get_figure(root=True).get_figwidth(),
           color="C0", lw=0.8)
    lim = 1.3 * _finite_max(y[late])
    if band is not None:
        for s in (1, -1):
            ins.axhline(s * band, color="C2", ls=":", lw=1.0)
        lim = max(lim, 1.3 * band)
    if lim > 0:
        ins.set_ylim(-lim, lim)
    ins.set_xlim(late_after, t[-1])
    ins.tick_params(labelsize="x-small")
    ins.set_title(f"t ≥ {late_after:g} s [deg]", fontsize="x-small", pad=2)
    ins.grid(True, alpha=0.3)
    return ins


def _joint_groups(n: int) -> list[list[int]]:
    """Joints split into balanced panels of at most ``JOINTS_PER_PANEL``."""
    k = math.ceil(n / JOINTS_PER_PANEL)
    return [list(g) for g in np.array_split(np.arange(n), k)]


def _joints_text(joints: Sequence[int]) -> str:
    return f"joint {joints[0] + 1}" if len(joints) == 1 else f"joints {joints[0] + 1}–{joints[-1] + 1}"


# ---------------------------------------------------------------------------- panels of a run

def _angle(deg: float) -> str:
    """An angle for a title, with the same decimals as its neighbours (``2.936°`` beside
    ``2.900°``, not ``%g``'s ``2.94°`` beside ``2.9°``): four significant digits of the larger
    part, fixed point below 1e4."""
    if not np.isfinite(deg) or abs(deg) >= 1e4:
        return f"{deg:.3g}°"
    places = max(0, 3 - int(np.floor(np.log10(abs(deg))))) if deg != 0 else 3
    return f"{deg:.{places}f}°"


def plot_tracking_error(
    result: SimResult,
    joint: int,
    ax: Axes | None = None,
    *,
    late_after: float | None = 30.0,
    late_band_deg: float | None = None,
) -> Axes:
    """Tracking error ``e_i`` of joint ``joint`` (0-based) in degrees, with the bound ``+-Delta_i``,
    the peak ``|e_i|`` (ring, value in the title) and the crossings (x).

    With ``late_after`` an inset zooms on ``t >= late_after`` where it covers no data;
    ``late_band_deg`` draws a reference band there (e.g. the paper's 0.05 deg).
    """
    if ax is None:
        _, ax = _pyplot().subplots()
    t = result.t
    e = np.rad2deg(result.e[:, joint])
    lo, up = float(np.rad2deg(result.Delta_lower[joint])), float(np.rad2deg(result.Delta_upper[joint]))
    j = joint + 1
    _curve(ax, t, e, color="C0", lw=1.0, label=rf"$e_{j}$")
    ax.axhline(up, color="C3", ls="--", lw=1.0, gid="bound")
    ax.axhline(-lo, color="C3", ls="--", lw=1.0, gid="bound")
    funnel = result.funnel()
    if funnel is not None:  # the controller's own bound (a funnel), inside the scenario's
        r = np.rad2deg(funnel[:, joint])
        _curve(ax, t, r, color="C2", ls="-.", lw=1.0, gid="funnel")
        _curve(ax, t, -r, color="C2", ls="-.", lw=1.0, gid="funnel")
    k = _mark_peak(ax, t, e, "C0")
    tc, kc = _crossing_points(result, joint)
    if tc.size:
        ax.plot(tc, e[kc], color="C3", **_CROSS)
    tf, kf = _crossing_points(result, joint, _funnel_crossings(result))
    if tf.size:
        ax.plot(tf, e[kf], color="C2", **_FUNNEL_CROSS)
    peak = _finite_max(e)
    ax.set_ylim(-_HEADROOM * max(lo, peak), _HEADROOM * max(up, peak))
    _style_time_axis(ax, t)
    ax.set_ylabel(rf"$e_{j}$ [deg]")
    bound = (rf"$\Delta_{j}$ = {up:.4g}°" if lo == up  # as given (7°, not 7.000°)
             else rf"$-\Delta_{{l,{j}}}$ = {-lo:.4g}°, $\Delta_{{u,{j}}}$ = {up:.4g}°")
    peak_txt = "" if k is None else rf"; max $|e_{j}|$ = {_angle(peak)} at t = {t[k]:.3g} s"
    ax.set_title(f"Tracking error, joint {j}\n{bound}{peak_txt}", fontsize="medium")
    if late_after is not None and t[-1] > late_after:
        _late_inset(ax, t, e, late_after, late_band_deg, lines=(up, -lo))
    return ax


def _theta_source(result: SimResult) -> str | None:
    """None when ``result.theta`` is the plant's true value; else what it is (a MuJoCo plant from
    its own MJCF file: ``theta`` is the controller model's, the plant's is not known)."""
    mj = (result.meta.get("sampling") or {}).get("mujoco") or {}
    if mj.get("mjcf"):
        name = str(mj["mjcf"]).replace("\\", "/").rsplit("/", 1)[-1]
        return f"the model's θ; the plant ({name}) differs"
    return None


def _param_unit(name: str) -> str | None:
    m = re.fullmatch(r"([A-Za-z]+?)(\d*)", name)
    return _UNITS.get(m.group(1)) if m else None


def _hat_label(name: str) -> str:
    """``p1`` -> ``$\\hat{p}_{1}$``, ``fd2`` -> ``$\\hat{f}_{d2}$``: paper-style symbols for legends."""
    m = re.fullmatch(r"([A-Za-z])([A-Za-z]*)(\d*)", name)
    if not m:
        return rf"$\hat{{\theta}}$ {name}"
    head, rest, idx = m.groups()
    sub = rest + idx
    return rf"$\hat{{{head}}}_{{{sub}}}$" if sub else rf"$\hat{{{head}}}$"


def plot_parameter_estimates(result: SimResult, ax: Axes | None = None) -> Axes:
    """Estimates ``theta_hat_j(t)`` (solid) with the true values (dashed, same colour), the
    paper's Figure 1 panel; each legend entry says its unit where the model's units are known."""
    if ax is None:
        _, ax = _pyplot().subplots()
    names = result.parameter_names or tuple(f"θ{j + 1}" for j in range(result.p))
    units = [_param_unit(nm) for nm in names]
    for j in range(result.p):
        c = f"C{j % 10}"
        unit = f" [{units[j]}]" if units[j] else ""
        _curve(ax, result.t, result.theta_hat[:, j], color=c, lw=1.0, label=_hat_label(names[j]) + unit)
        if j < result.theta.shape[0]:
            ax.axhline(result.theta[j], color=c, ls="--", lw=0.8, alpha=0.8)
    _style_time_axis(ax, result.t)
    ax.set_ylabel("estimate (unit in legend)" if all(units) else "estimate [model's parameter units]")
    src = _theta_source(result)
    ax.set_title(f"Parameter estimates (dashed: {'true values' if src is None else src})", fontsize="medium")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    return ax


def plot_parameter_panels(result: SimResult, fig: Figure, spec: Any) -> list[Axes]:
    """Each estimate ``theta_hat_j(t)`` on a small panel of its own, inside the subplot spec
    ``spec`` of ``fig``, with its true value (dashed) and its unit on its own axis: estimates of
    different units and sizes (the two-link arm's 3.5 kg m^2 beside 0.2) on one axis left the
    small ones flat. Returns the panels."""
    names = result.parameter_names or tuple(f"θ{j + 1}" for j in range(result.p))
    if fig.get_layout_engine() is None:  # fixed margins (see RUN_MARGINS_IN): room for each panel's value axis
        w = fig.get_size_inches()[0] * (spec.get_position(fig).x1 - spec.get_position(fig).x0)
        gap = RUN_MARGINS_IN["panel_gap"]
        sub = spec.subgridspec(1, result.p, wspace=gap / ((w - (result.p - 1) * gap) / result.p))
    else:
        sub = spec.subgridspec(1, result.p)
    src = _theta_source(result)
    axes = []
    for j in range(result.p):
        ax = fig.add_subplot(sub[0, j])
        c = f"C{j % 10}"
        _curve(ax, result.t, result.theta_hat[:, j], color=c, lw=1.0)
        if j < result.theta.shape[0]:
            ax.axhline(result.theta[j], color=TRUE_VALUE["color"], ls=TRUE_VALUE["ls"], lw=TRUE_VALUE["lw"])
        _style_time_axis(ax, result.t)
        unit = _param_unit(names[j])
        ax.set_ylabel(_hat_label(names[j]) + (f" [{unit}]" if unit else ""))
        end = result.theta_hat[-1, j] if result.t.size else float("nan")
        true = f"\ntrue {result.theta[j]:.4g}" if j < result.theta.shape[0] and src is None else ""
        ax.set_title(f"{_hat_label(names[j])}(T) = {end:.4g}{true}", fontsize="small")
        axes.append(ax)
    return axes


def plot_parameter_error(result: SimResult, ax: Axes | None = None) -> Axes:
    """Normalized parameter error ``||theta_hat(t) - theta|| / ||theta||`` (dimensionless), one
    curve in place of dozens of estimates."""
    if ax is None:
        _, ax = _pyplot().subplots()
    theta = np.asarray(result.theta, float)[: result.p]
    err = np.linalg.norm(result.theta_hat[:, : theta.size] - theta, axis=1) / max(np.linalg.norm(theta), 1e-300)
    _curve(ax, result.t, err, color="C0", lw=1.2)
    k = _mark_peak(ax, result.t, err, "C0")
    top = _finite_max(err)
    ax.set_ylim(0.0, _HEADROOM * top if top > 0 else 1.0)
    _style_time_axis(ax, result.t)
    ax.set_ylabel(r"$\|\hat\theta - \theta\| \,/\, \|\theta\|$  [–]")
    end = f"; at the end {err[-1]:.3g}" if err.size else ""
    peak = "" if k is None else f"max {top:.3g} at t = {result.t[k]:.3g} s"
    src = _theta_source(result)
    against = "" if src is None else f"; θ here is {src}"
    ax.set_title(f"Parameter error, {result.p} parameters ({peak}{end}{against})", fontsize="medium")
    return ax


def plot_torque(result: SimResult, joint: int, ax: Axes | None = None) -> Axes:
    """Applied torque of joint ``joint`` (0-based) in N·m, its peak (ring, value in the title)
    and the actuator limit when there is one (kept in view when the torque comes near it)."""
    if ax is None:
        _, ax = _pyplot().subplots()
    t = result.t
    tau = result.tau[:, joint]
    cmd = result.tau_cmd[:, joint]
    j = joint + 1
    lim = float(result.torque_limit[joint])
    clipped = bool(np.isfinite(lim) and np.any(np.abs(cmd) > lim))
    if clipped:  # the command the controller asked for, behind what the actuator applied
        _curve(ax, t, cmd, color="0.55", lw=0.8, ls="--", label=rf"$\tau_{{{j},\mathrm{{cmd}}}}$")
        # the time saturated, shaded over the panel's height (one collection, however many spans)
        ax.fill_between(t, 0, 1, where=np.abs(cmd) > lim, transform=ax.get_xaxis_transform(), color="C3",
                        alpha=0.12, lw=0, gid="saturated")
    _curve(ax, t, tau, color="C0", lw=1.0, label=rf"$\tau_{j}$")
    k = _mark_peak(ax, t, tau, "C0")
    peak = _finite_max(tau)
    peak_cmd = _finite_max(cmd)
    # the command in view up to CMD_IN_VIEW limits (beyond, off scale: its peak is in the title),
    # so that a command blowing up at the bound (1e6 N*m) does not flatten the applied torque
    view = max(peak, min(peak_cmd, CMD_IN_VIEW * lim)) if clipped else peak
    keep, off = _limits_in_view(view, [lim])
    if np.isfinite(lim):
        for s in (1, -1):
            ax.axhline(s * lim, color="C3", ls="-.", lw=1.0, gid="torque_limit")
    _symmetric_ylim(ax, view, keep)
    _style_time_axis(ax, t)
    ax.set_ylabel(rf"$\tau_{j}$ [N·m]")
    lim_txt = "" if not np.isfinite(lim) else f"; limit ±{lim:.3g} N·m" + (" (off scale)" if off else "")
    peak_txt = "" if k is None else rf"max $|\tau_{j}|$ = {peak:.3g} N·m at t = {t[k]:.3g} s"
    if clipped:
        share = 100.0 * float(np.mean(np.abs(cmd) > lim))
        lim_txt += f"\ncommanded (grey): max {peak_cmd:.3g} N·m; saturated {share:.2g} %"
    ax.set_title(f"Control torque, joint {j}\n{peak_txt}{lim_txt}", fontsize="medium")
    return ax


def plot_joint_positions(result: SimResult, joints: Sequence[int] | None = None, ax: Axes | None = None) -> Axes:
    """Joint positions ``q_i`` (solid) against the desired ``q_d,i`` (dashed, same colour), deg."""
    if ax is None:
        _, ax = _pyplot().subplots()
    joints = list(range(result.n)) if joints is None else list(joints)
    for i in joints:  # q_d black dashed over q: both stay visible where they agree to a fraction of a degree
        c = f"C{i % 10}" if len(joints) > 1 else "C0"
        _curve(ax, result.t, np.rad2deg(result.q[:, i]), color=c, lw=1.6)
        _curve(ax, result.t, np.rad2deg(result.q_d[:, i]), color="k", ls=(0, (3, 3)), lw=0.9)
    _style_time_axis(ax, result.t)
    ax.set_ylabel(r"$q_i$, $q_{d,i}$ [deg]")
    ax.set_title(rf"Position $q_i$ (colour) and desired $q_{{d,i}}$ (black, dashed), {_joints_text(joints)}",
                 fontsize="medium")
    return ax


def _funnel_ratio(ax: Axes, result: SimResult, funnel: np.ndarray, i: int, color: str) -> None:
    """The controller's own bound (its funnel) of joint ``i`` on the ``e_i / Delta_i`` scale
    (each side over its own ``Delta``, as :func:`_signed_ratio`)."""
    _curve(ax, result.t, funnel[:, i] / result.Delta_upper[i], color=color, ls="-.", lw=0.8, gid="funnel")
    _curve(ax, result.t, -funnel[:, i] / result.Delta_lower[i], color=color, ls="-.", lw=0.8, gid="funnel")


def plot_bound_ratio(result: SimResult, joints: Sequence[int] | None = None, ax: Axes | None = None) -> Axes:
    """``e_i / Delta_i`` of several joints on one panel (each side of an asymmetric bound its own
    ``Delta``), the bound at ``+-1``, each joint's peak (ring) and the crossings (x)."""
    if ax is None:
        _, ax = _pyplot().subplots()
    joints = list(range(result.n)) if joints is None else list(joints)
    ratio = _signed_ratio(result)
    funnel = result.funnel()
    best = (-1.0, 0, 0.0)
    for i in joints:
        c = f"C{i % 10}"
        _curve(ax, result.t, ratio[:, i], color=c, lw=0.9)
        if funnel is not None:
            _funnel_ratio(ax, result, funnel, i, c)
        k = _mark_peak(ax, result.t, ratio[:, i], c)
        if k is not None and abs(ratio[k, i]) > best[0]:
            best = (abs(float(ratio[k, i])), i, float(result.t[k]))
        tc, kc = _crossing_points(result, i)
        if tc.size:
            ax.plot(tc, ratio[kc, i], color=c, **_CROSS)
        tf, kf = _crossing_points(result, i, _funnel_crossings(result))
        if tf.size:
            ax.plot(tf, ratio[kf, i], color=c, **_FUNNEL_CROSS)
    for s in (1, -1):
        ax.axhline(s, color="k", ls="--", lw=1.0, gid="bound")
    ax.set_ylim(-_HEADROOM * max(1.0, best[0]), _HEADROOM * max(1.0, best[0]))
    _style_time_axis(ax, result.t)
    ax.set_ylabel(r"$e_i / \Delta_i$  [–]")
    ax.set_title(f"Error / bound, {_joints_text(joints)}\nmax {best[0]:.3g} (joint {best[1] + 1}, "
                 f"t = {best[2]:.3g} s)", fontsize="medium")
    return ax


def plot_torque_fraction(result: SimResult, joints: Sequence[int] | None = None, ax: Axes | None = None) -> Axes:
    """Applied torque of several joints as a fraction of each joint's limit ``tau_i / tau_max,i``
    (in N·m where some joint has no limit), each joint's peak (ring)."""
    if ax is None:
        _, ax = _pyplot().subplots()
    joints = list(range(result.n)) if joints is None else list(joints)
    lim = np.asarray(result.torque_limit, float)[joints]
    frac = bool(np.all(np.isfinite(lim)) and np.all(lim > 0))
    best = (-1.0, 0, 0.0)
    for i in joints:
        c = f"C{i % 10}"
        y = result.tau[:, i] / result.torque_limit[i] if frac else result.tau[:, i]
        _curve(ax, result.t, y, color=c, lw=0.9)
        k = _mark_peak(ax, result.t, y, c)
        if k is not None and abs(y[k]) > best[0]:
            best = (abs(float(y[k])), i, float(result.t[k]))
    unit = "of the limit" if frac else "N·m"
    if frac:
        for s in (1, -1):
            ax.axhline(s, color="C3", ls="-.", lw=1.0, gid="torque_limit")
        keep, off = _limits_in_view(best[0], [1.0])
        _symmetric_ylim(ax, best[0], keep)
        ax.set_ylabel(r"$\tau_i / \tau_{\max,i}$  [–]")
        lims = f"{lim[0]:.3g}" if np.allclose(lim, lim[0]) else ", ".join(f"{v:.3g}" for v in lim)
        extra = f"; limit{'s' if len(set(lim)) > 1 else ''} {lims} N·m" + (" (±1: off scale)" if off else " (±1)")
    else:
        _symmetric_ylim(ax, best[0])
        ax.set_ylabel(r"$\tau_i$ [N·m]")
        extra = ""
    what = "Applied torque / limit" if frac else "Applied torque (no limit on some joint)"
    ax.set_title(f"{what}, {_joints_text(joints)}\nmax {best[0]:.3g} {unit} (joint {best[1] + 1}, "
                 f"t = {best[2]:.3g} s){extra}", fontsize="medium")
    _style_time_axis(ax, result.t)
    return ax


# ---------------------------------------------------------------------------- figures

def _style_handles(*, bound: str, limit: bool, crossings: bool, band: float | None = None,
                   bound_color: str = "k", cross_color: str = "C3") -> list[Line2D]:
    h = [Line2D([], [], color="0.2", ls="none", marker="o", mfc="none", mew=1.4, label="max |·| of each curve")]
    h.append(Line2D([], [], color=bound_color, ls="--", lw=1.0, label=bound))
    if limit:
        h.append(Line2D([], [], color="C3", ls="-.", lw=1.0, label="torque limit"))
    if crossings:
        h.append(Line2D([], [], color=cross_color, marker="x", mew=2, ls="none",
                        label="bound crossing (peak of excursion)"))
    if band is not None:
        h.append(Line2D([], [], color="C2", ls=":", lw=1.0, label=f"±{band:g}° (inset)"))
    return h


def run_figsize(result: SimResult) -> tuple[float, float]:
    """The size [in] of :func:`plot_run`'s figure of ``result`` (its layout depends on the joints)."""
    return (min(FIG_WIDTH_IN, 5.2 * max(result.n, 2)), 13.0) if result.n <= 2 else (FIG_WIDTH_IN, 12.5)


def plot_run(
    result: SimResult,
    fig: Figure | None = None,
    *,
    late_after: float | None = 30.0,
    late_band_deg: float | None = None,
    title: str | None = None,
) -> Figure:
    """A run's figure. Two joints: the paper's Figure 1 layout (errors top, estimates middle,
    torques bottom), then ``q`` against ``q_d``. More joints: ``q`` against ``q_d``, ``e_i/Delta_i``
    and ``tau_i/tau_max,i`` on one panel per few joints, and the normalized parameter error.

    ``title=None`` makes the title from the run (:func:`run_title`); ``""`` leaves it out.
    """
    n = result.n
    crossed = bool(_crossings(result))
    has_limit = bool(np.any(np.isfinite(result.torque_limit)))
    if fig is None:
        fig = _pyplot().figure(figsize=run_figsize(result), layout="constrained")
    fixed = fig.get_layout_engine() is None  # placed by RUN_MARGINS_IN (offscreen_figure(layout=None))
    if n <= 2:
        gs = _fixed_grid(fig, 4, n) if fixed else fig.add_gridspec(4, n)
        for i in range(n):
            plot_tracking_error(result, i, fig.add_subplot(gs[0, i]), late_after=late_after,
                                late_band_deg=late_band_deg)
            plot_torque(result, i, fig.add_subplot(gs[2, i]))
            plot_joint_positions(result, [i], fig.add_subplot(gs[3, i]))
        if result.p == 0:  # a model-free controller estimates nothing: the bounds in use instead
            plot_bound_ratio(result, list(range(n)), fig.add_subplot(gs[1, :]))
        elif result.p <= _MAX_PANELS:  # one small panel an estimate: each its own scale and unit
            plot_parameter_panels(result, fig, gs[1, :])
        else:
            plot_parameter_error(result, fig.add_subplot(gs[1, :]))
        sat = bool(np.any(np.abs(result.tau_cmd) > result.torque_limit))
        src = _theta_source(result)
        true = ([Line2D([], [], label=r"true $\theta_j$" if src is None else src, **TRUE_VALUE)]
                if 0 < result.p <= _MAX_PANELS else [])
        handles = [Line2D([], [], color="C0", lw=1.0, label=r"$e_i$, $\tau_i$, $q_i$"),
                   Line2D([], [], color="k", ls=(0, (3, 3)), lw=0.9, label=r"$q_{d,i}$"),
                   *([Line2D([], [], color="0.55", ls="--", lw=0.8, label=r"$\tau_i$ commanded"),
                      Rectangle((0, 0), 1, 1, color="C3", alpha=0.12, lw=0, label="saturated")] if sat else []),
                   *true,
                   *_style_handles(bound=r"$\pm\Delta_i$ (bound)", limit=has_limit, crossings=crossed, bound_color="C3",
                                   band=late_band_deg if late_after is not None else None)]
        if result.funnel() is not None:
            handles.append(Line2D([], [], color="C2", ls="-.", lw=1.0, label=r"$\pm\rho_i(t)$ (its funnel)"))
        if _funnel_crossings(result):
            handles.append(Line2D([], [], color="C2", label="its funnel crossed", **{
                k: v for k, v in _FUNNEL_CROSS.items() if k not in ("gid", "zorder")}))
    else:
        groups = _joint_groups(n)
        gs = (_fixed_grid(fig, 4, len(groups), (1, 1, 1, 0.8)) if fixed
              else fig.add_gridspec(4, len(groups), height_ratios=(1, 1, 1, 0.8)))
        for g, joints in enumerate(groups):
            plot_joint_positions(result, joints, fig.add_subplot(gs[0, g]))
            plot_bound_ratio(result, joints, fig.add_subplot(gs[1, g]))
            plot_torque_fraction(result, joints, fig.add_subplot(gs[2, g]))
        if result.p:
            plot_parameter_error(result, fig.add_subplot(gs[3, :]))
        else:  # a model-free controller estimates nothing
            ax = fig.add_subplot(gs[3, :])
            ax.axis("off")
            ax.text(0.5, 0.5, f"{result.meta.get('controller', 'the controller')}: no parameter estimates",
                    ha="center", va="center", transform=ax.transAxes)
        handles = [Line2D([], [], color=f"C{i % 10}", lw=1.5, label=f"joint {i + 1}") for i in range(n)]
        handles.append(Line2D([], [], color="k", ls=(0, (3, 3)), lw=0.9, label=r"$q_{d,i}$ (black, dashed)"))
        handles += _style_handles(bound=r"$e_i = \pm\Delta_i$ (bound)", limit=has_limit, crossings=crossed)
        if result.funnel() is not None:
            handles.append(Line2D([], [], color="0.3", ls="-.", lw=0.8, label=r"$\pm\rho_i(t)$ (its funnel)"))
        if _funnel_crossings(result):
            handles.append(Line2D([], [], color="0.3", label="its funnel crossed", **{
                k: v for k, v in _FUNNEL_CROSS.items() if k not in ("gid", "zorder")}))
    rows = math.ceil(len(handles) / 6)  # as many a row, on as few rows as 6 a row take
    where = {"loc": "lower center", "bbox_to_anchor": (0.5, 0.005)} if fixed else {"loc": "outside lower center"}
    fig.legend(handles=handles, ncols=math.ceil(len(handles) / rows), fontsize="small", **where)
    if title is None:
        title = run_title(result)
    if title:
        fig.suptitle(title, **({"y": 1 - 0.12 / fig.get_size_inches()[1]} if fixed else {}))
    return fig


def _compare_grid(n: int) -> tuple[int, int]:
    """Columns and blocks (a row of error panels over a row of torque panels) for ``n`` joints."""
    ncols = n if n <= 2 else min(n, 3)
    return ncols, math.ceil(n / ncols)


def compare_figsize(results: Sequence[SimResult]) -> tuple[float, float]:
    """The size [in] of :func:`plot_compare`'s figure of ``results``."""
    n = min(r.n for r in results)
    ncols, blocks = _compare_grid(n)
    return min(FIG_WIDTH_IN, 5.5 * max(ncols, 2)), 7.5 if n <= 2 else 4.3 * blocks + 1.2


def plot_compare(results: list[SimResult], fig: Figure | None = None, *, title: str | None = None) -> Figure:
    """Runs side by side, one colour per run: ``e_i / Delta_i`` per joint (bound at +-1, each run
    normalized by its own ``Delta``) and applied torque per joint with each run's own limit.
    Legend labels are distinct (``scenario: controller``, plus ``Delta`` and limits where the runs
    differ); each run's peaks carry a ring, its crossings an x."""
    n = min(r.n for r in results)
    labels = run_labels(results)
    ncols, blocks = _compare_grid(n)
    if fig is None:
        fig = _pyplot().figure(figsize=compare_figsize(results), layout="constrained")
    gs = fig.add_gridspec(2 * blocks, ncols)
    t_all = np.concatenate([[r.t[0], r.t[-1]] for r in results])
    any_cross = any(_crossings(r) for r in results)
    for i in range(n):
        row, col = 2 * (i // ncols), i % ncols
        ax_e = fig.add_subplot(gs[row, col])
        ax_t = fig.add_subplot(gs[row + 1, col])
        peak_e, peak_t = 0.0, 0.0
        for c, r in enumerate(results):
            color = f"C{c % 10}"
            ratio = _signed_ratio(r)[:, i]
            _curve(ax_e, r.t, ratio, color=color, lw=1.0)
            funnel = r.funnel()
            if funnel is not None:
                _funnel_ratio(ax_e, r, funnel, i, color)
            _curve(ax_t, r.t, r.tau[:, i], color=color, lw=1.0)
            _mark_peak(ax_e, r.t, ratio, color)
            _mark_peak(ax_t, r.t, r.tau[:, i], color)
            tc, kc = _crossing_points(r, i)
            if tc.size:
                ax_e.plot(tc, ratio[kc], color=color, **_CROSS)
            peak_e = max(peak_e, _finite_max(ratio))
            peak_t = max(peak_t, _finite_max(r.tau[:, i]))
        for s in (1, -1):
            ax_e.axhline(s, color="k", ls="--", lw=1.0, gid="bound")
        _symmetric_ylim(ax_e, peak_e, [1.0])
        ax_e.set_ylabel(rf"$e_{i + 1} / \Delta_{i + 1}$  [–]")
        deltas = {(float(r.Delta_lower[i]), float(r.Delta_upper[i])) for r in results}
        if len(deltas) == 1:
            lo, up = next(iter(deltas))
            d = (rf"$\Delta_{{{i + 1}}}$ = {np.rad2deg(up):.3g}°" if lo == up
                 else rf"$-\Delta_{{l,{i + 1}}}$ = {-np.rad2deg(lo):.3g}°, $\Delta_{{u,{i + 1}}}$ = {np.rad2deg(up):.3g}°")
        else:
            d = rf"$\Delta_{{{i + 1}}}$ = " + " | ".join(f"{np.rad2deg(r.Delta[i]):.3g}°" for r in results) + " (run order)"
        ax_e.set_title(f"Joint {i + 1}: error / bound\n{d}; max {peak_e:.3g}", fontsize="medium")
        lims = [float(r.torque_limit[i]) for r in results]
        keep, off = _limits_in_view(peak_t, lims)
        shared = len(set(lims)) == 1
        for c, (r, lim) in enumerate(zip(results, lims)):
            if np.isfinite(lim) and (not shared or c == 0):
                for s in (1, -1):
                    ax_t.axhline(s * lim, color="C3" if shared else f"C{c % 10}", ls="-.", lw=1.0,
                                 gid="torque_limit")
        _symmetric_ylim(ax_t, peak_t, keep)
        ax_t.set_ylabel(rf"$\tau_{i + 1}$ [N·m]")
        fin = [v for v in lims if np.isfinite(v)]
        if not fin:
            lim_txt = "no limit"
        elif shared:
            lim_txt = f"limit ±{fin[0]:.3g} N·m" + (" (off scale)" if off else "")
        else:
            lim_txt = "limits " + " | ".join(f"±{v:.3g}" for v in lims) + " N·m (run order)" + (
                ", some off scale" if off else "")
        ax_t.set_title(f"Joint {i + 1}: applied torque\nmax {peak_t:.3g} N·m; {lim_txt}", fontsize="medium")
        for ax in (ax_e, ax_t):
            _style_time_axis(ax, np.array([t_all.min(), t_all.max()]))
    handles = [Line2D([], [], color=f"C{c % 10}", lw=1.5, label=lab) for c, lab in enumerate(labels)]
    if any(r.funnel() is not None for r in results):
        handles.append(Line2D([], [], color="0.3", ls="-.", lw=0.8, label=r"a run's funnel $\pm\rho_i(t)$"))
    handles += _style_handles(bound=r"bound $e_i = \pm\Delta_i$", limit=bool(np.isfinite(
        np.concatenate([r.torque_limit for r in results])).any()), crossings=any_cross, cross_color="0.2")
    if n % ncols:  # the empty cells of the last block hold the legend
        ax_l = fig.add_subplot(gs[2 * (blocks - 1):, n % ncols:])
        ax_l.axis("off")
        ax_l.legend(handles=handles, loc="center", fontsize="small")
    else:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3 if n > 2 else 4),
                   fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def _grid_points(rows: list[dict], grid_keys: Sequence[str] | None) -> tuple[list[str], np.ndarray]:
    """Each row's grid point as a label, and its index; one point when there is no grid.

    Without ``grid_keys`` the grid is guessed: the ``in.*`` columns whose values repeat (random
    draws do not repeat; a grid with one run per point then shows as no grid).
    """
    if grid_keys is None:
        cols = sorted({k for r in rows for k in r if k.startswith("in.")})
        grid_keys = [k[3:] for k in cols if len({str(r.get(k)) for r in rows}) < len(rows)]
    keys = [k if k.startswith("in.") else f"in.{k}" for k in grid_keys]
    if not keys:
        return ["all runs"], np.zeros(len(rows), int)
    names: list[str] = []
    idx = []
    for r in rows:
        parts = []
        for k in keys:
            v = r.get(k)
            try:
                v = json.loads(v) if isinstance(v, str) else v
            except json.JSONDecodeError:
                pass
            parts.append(f"{k[3:].rsplit('.', 1)[-1]} = {v}")
        name = ", ".join(parts)
        if name not in names:
            names.append(name)
        idx.append(names.index(name))
    return names, np.asarray(idx, int)


def plot_sweep(
    rows: list[dict],
    fig: Figure | None = None,
    *,
    title: str | None = None,
    grid_keys: Sequence[str] | None = None,
    late_after_s: float | None = None,
    claim_deg: float | None = None,
) -> Figure:
    """A sweep's runs: the peak bound ratio ``max_i max_t |e_i| / Delta_i`` (left: its
    distribution, or one column of runs per grid point) and the late error
    ``max_i max_{t >= late_after_s} |e_i|`` against it (right), one colour per grid point,
    crossings as x; ``claim_deg`` draws a claimed late-error line (e.g. the paper's 0.05 deg).

    ``grid_keys``: the sweep's grid keys (``None``: guessed from the rows, see ``_grid_points``).
    """
    if fig is None:
        fig = _pyplot().figure(figsize=(FIG_WIDTH_IN, 5.0), layout="constrained")
    ratios = np.array([r["peak_bound_ratio"] for r in rows], dtype=float)
    late = np.array([r["late_error_deg"] for r in rows], dtype=float)
    crossed = np.array([r["crossings"] > 0 for r in rows], dtype=bool)
    names, gi = _grid_points(rows, grid_keys)
    ax1, ax2 = fig.subplots(1, 2)
    top = max(1.05, _HEADROOM * _finite_max(ratios))
    handles: list[Any] = []
    if len(names) == 1:
        bins = np.linspace(0.0, top, 41)
        ax1.hist(ratios[~crossed], bins=bins, color="C0")
        if crossed.any():
            ax1.hist(ratios[crossed], bins=bins, color="C3")
        ax1.set_xlabel(r"peak bound ratio $\max_i \max_t |e_i| / \Delta_i$  [–]")
        ax1.set_ylabel("runs")
        ax1.axvline(1.0, color="k", ls="--", lw=1.0, gid="bound")
        handles.append(Rectangle((0, 0), 1, 1, color="C0", label="runs: bound held"))
        if crossed.any():
            handles.append(Rectangle((0, 0), 1, 1, color="C3", label="runs: bound crossed"))
    else:  # one column of runs per grid point, jittered so the runs do not hide each other
        jitter = np.random.default_rng(0).uniform(-0.25, 0.25, len(rows))
        for g, name in enumerate(names):
            sel = gi == g
            ax1.scatter(g + jitter[sel & ~crossed], ratios[sel & ~crossed], s=8, color=f"C{g % 10}")
            handles.append(Line2D([], [], color=f"C{g % 10}", marker="o", ls="none", label=name))
        if crossed.any():
            ax1.scatter(np.asarray(gi[crossed], float) + jitter[crossed], ratios[crossed], color="C3", s=30, **{
                k: v for k, v in _CROSS.items() if k in ("marker", "zorder")})
        ax1.set_xticks(range(len(names)), [f"#{g + 1}" for g in range(len(names))])
        ax1.set_xlim(-0.6, len(names) - 0.4)
        ax1.set_xlabel("grid point (see legend)")
        ax1.set_ylabel(r"peak bound ratio $\max_i \max_t |e_i| / \Delta_i$  [–]")
        ax1.axhline(1.0, color="k", ls="--", lw=1.0, gid="bound")
        ax1.set_ylim(0.0, top)
        handles = [Line2D([], [], color=h.get_color(), marker="o", ls="none", label=f"#{g + 1}: {h.get_label()}")
                   for g, h in enumerate(handles)]
    n_cross = int(crossed.sum())
    ax1.set_title(f"{n_cross} of {len(rows)} runs crossed the bound ({100 * crossed.mean():.1f} %)"
                  if rows else "no runs", fontsize="medium")
    ax1.grid(True, alpha=0.3)
    for g in range(len(names)):
        sel = (gi == g) & ~crossed
        ax2.scatter(ratios[sel], late[sel], s=8, color="C0" if len(names) == 1 else f"C{g % 10}")
    if crossed.any():
        ax2.scatter(ratios[crossed], late[crossed], s=30, color="C3", marker="x", zorder=7, gid="crossing")
        handles.append(Line2D([], [], color="C3", marker="x", mew=2, ls="none", label="bound crossed"))
    ax2.axvline(1.0, color="k", ls="--", lw=1.0, gid="bound")
    handles.append(Line2D([], [], color="k", ls="--", lw=1.0, label="bound (ratio 1)"))
    if claim_deg is not None:
        ax2.axhline(claim_deg, color="C2", ls=":", lw=1.5, gid="claim")
        above = int(np.sum(late > claim_deg))
        handles.append(Line2D([], [], color="C2", ls=":", lw=1.5,
                              label=f"claim: late error < {claim_deg:g}° ({above} of {len(rows)} runs above)"))
    window = (rf"t \geq {late_after_s:g}\,\mathrm{{s}}" if late_after_s is not None else r"t \geq t_{\mathrm{late}}")
    ax2.set_ylabel(rf"late error $\max_i \max_{{{window}}} |e_i(t)|$ [deg]")
    ax2.set_xlabel(r"peak bound ratio $\max_i \max_t |e_i| / \Delta_i$  [–]")
    pos = late[np.isfinite(late) & (late > 0)]
    if pos.size:
        ax2.set_yscale("log")
        lo_y, hi_y = float(pos.min()), float(pos.max())
        if claim_deg is not None:
            lo_y, hi_y = min(lo_y, claim_deg), max(hi_y, claim_deg)
        ax2.set_ylim(lo_y / 1.5, hi_y * 1.5)
    ax2.set_xlim(0.0, top)
    ax2.set_title("late error against peak bound ratio", fontsize="medium")
    ax2.grid(True, alpha=0.3)
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def plot_tune(trials: list[dict], best: dict | None, start: dict, proven: dict, fig: Figure | None = None, *,
              margin: float | None = None, title: str | None = None) -> Figure:
    """A tune (:func:`blfcontrol.tuning.tune`): the cost of each trial and the best feasible one
    so far (left; infeasible trials as x at their own cost, or on the top edge when no run judged
    them), each trial's peak bound ratio against its margin (middle), and the chosen gains ``k``
    and ``K`` per joint against the start's and, where computed, Theorem 1's
    ``k`` of Eq. (k) (right, log scale)."""
    if fig is None:
        fig = _pyplot().figure(figsize=(FIG_WIDTH_IN, 5.0), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    num = np.array([t["trial"] for t in trials])
    cost = np.array([t["cost"] for t in trials], dtype=float)
    ok = np.array([bool(t.get("feasible")) for t in trials])
    judged = cost < 1e3  # blfcontrol.tuning.UNJUDGED: no run judged the trial
    top = float(np.max(cost[judged])) * 1.5 if judged.any() else 1.0
    ax1.scatter(num[ok], cost[ok], s=14, color="C0", label="feasible")
    bad = ~ok & judged
    ax1.scatter(num[bad], cost[bad], s=20, color="C3", marker="x", label="bound margin not kept")
    if (~judged).any():
        ax1.scatter(num[~judged], np.full(int((~judged).sum()), top), s=20, color="C3", marker="^",
                    label="unstable or failed (no cost)")
    if ok.any():
        order = np.argsort(num)
        run_best = np.minimum.accumulate(np.where(ok[order], cost[order], np.inf))
        shown = np.isfinite(run_best)
        ax1.step(num[order][shown], run_best[shown], where="post", color="k", lw=1.2, label="best feasible so far")
    if judged.any() and np.all(cost[judged] > 0):
        ax1.set_yscale("log")
    ax1.set_xlabel("trial")
    ax1.set_ylabel("cost J [–]")
    ax1.set_title("cost", fontsize="medium")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize="small")
    ratio = np.array([t.get("peak_bound_ratio", np.nan) for t in trials], dtype=float)
    ax2.scatter(num[ok], ratio[ok], s=14, color="C0")
    ax2.scatter(num[~ok], ratio[~ok], s=20, color="C3", marker="x")
    ax2.axhline(1.0, color="k", ls="--", lw=1.0, gid="bound", label="bound (ratio 1)")
    if margin is not None:
        ax2.axhline(margin, color="C2", ls=":", lw=1.5, label=f"margin {margin:g}")
    finite = ratio[np.isfinite(ratio)]
    ax2.set_ylim(0.0, max(1.1, min(3.0, float(finite.max()) * 1.1)) if finite.size else 1.1)
    ax2.set_xlabel("trial")
    ax2.set_ylabel(r"peak $|e_i| / \Delta_i$ in the worst condition [–]")
    ax2.set_title("the bound in the worst condition", fontsize="medium")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize="small")
    n = len(start["k"])
    x = np.arange(1, n + 1)
    w = 0.2
    ax3.bar(x - 1.5 * w, start["k"], w, color="0.7", label="k, start")
    ax3.bar(x - 0.5 * w, start["K"], w, color="0.85", hatch="//", label="K, start")
    if best is not None:
        ax3.bar(x + 0.5 * w, best["k"], w, color="C0", label="k, tuned")
        ax3.bar(x + 1.5 * w, best["K"], w, color="C1", label="K, tuned")
    top = max([*start["k"], *start["K"], *([] if best is None else [*best["k"], *best["K"]])])
    if proven.get("k") is not None and float(proven["k"]) < 1e4 * top:  # a line near the bars, else a note
        ax3.axhline(float(proven["k"]), color="C3", ls="--", lw=1.2,
                    label=f"k of Theorem 1, Eq. (k){'' if proven.get('proven') else ', estimated'}: {proven['k']:.3g}")
    elif proven.get("log10_k") is not None:
        ax3.set_xlabel(f"Theorem 1's Eq. (k){'' if proven.get('proven') else ', estimated'}"
                       f"{', continuous time' if proven.get('status') == 'not checked' else ''}: "
                       f"k ≥ 1e{proven['log10_k']:.0f} (off the scale)", color="C3", fontsize="small")
    ax3.set_yscale("log")
    ax3.set_xticks(x, [f"joint {i}" for i in x], fontsize="small")
    ax3.set_ylabel("gain, in the scenario file's units [–]")
    ax3.set_title("gains" + ("" if best is None else f" (tuned: trial {best['trial']})"), fontsize="medium")
    ax3.grid(True, alpha=0.3, axis="y")
    ax3.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return fig
