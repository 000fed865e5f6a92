"""The figures, checked as images: size at the saved dpi, extremes inside the drawn axes, time axes
that do not put the first or last sample on the spine, legends and insets off the data, crossings
marked, distinct labels in a compare, labels with units.

Runs are short (2-4 s, sampled, reference path: no compile) so the file takes seconds.
"""

from __future__ import annotations

import io
import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

import blfcontrol as bc
from blfcontrol.actuators import TorqueSaturation
from blfcontrol.plotting import (
    FIG_WIDTH_IN,
    envelope,
    offscreen_figure,
    plot_compare,
    plot_run,
    plot_sweep,
    run_figsize,
    write_png,
)
from blfcontrol.scenario_file import load_scenario, load_scenarios

DPI = 150  # the dpi the reports save at (report.write_report, cli compare, sweeping)
#: README width: GitHub shows images at most ~900 px wide; twice that keeps fonts legible when
#: scaled down by 2 and still sharp when opened.
MAX_WIDTH_PX = 2000


@pytest.fixture(scope="module")
def paper_run() -> bc.SimResult:
    return bc.simulate(load_scenario("paper_sampled").replace(duration=4.0), fast=False)


@pytest.fixture(scope="module")
def nobarrier_run() -> bc.SimResult:
    sc = next(s for s in load_scenarios("barrier_vs_nobarrier") if s.controller.barrier == "none")
    return bc.simulate(sc.replace(duration=4.0), fast=False)


@pytest.fixture(scope="module")
def ur5_run() -> bc.SimResult:
    pytest.importorskip("pinocchio")
    return bc.simulate(load_scenario("ur5").replace(duration=2.0), fast=False)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# ---------------------------------------------------------------------------- helpers

def png_size(fig: Figure) -> tuple[int, int]:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    buf.seek(0)
    return Image.open(buf).size


def main_axes(fig: Figure) -> list[Axes]:
    """Axes with a time axis (the panels), not insets and not the legend cell."""
    return [ax for ax in fig.axes if ax.get_xlabel().startswith("time") and ax.get_gid() != "late_inset"]


def data_lines(ax: Axes) -> list[Line2D]:
    """The data curves of ``ax`` (no horizontal reference lines, no markers)."""
    return [ln for ln in ax.get_lines() if ln.get_gid() is None and len(ln.get_xdata()) > 2]


def marker_points(fig: Figure, gid: str) -> list[tuple[Axes, float, float]]:
    return [(ax, float(x), float(y)) for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid
            for x, y in zip(ln.get_xdata(), ln.get_ydata())]


def in_box(box, pts: np.ndarray) -> np.ndarray:
    """Which display points lie in the bounding box ``box`` (edges included)."""
    return ((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0) & (pts[:, 1] <= box.y1))


def check_time_axes(fig: Figure, result: bc.SimResult) -> None:
    """Every time axis strictly wider than the run: t = 0 and t_end are not on a spine."""
    axes = main_axes(fig)
    assert axes
    for ax in axes:
        lo, hi = ax.get_xlim()
        assert lo < result.t[0] and hi > result.t[-1], ax.get_title()


def check_inside(ax: Axes, x: float, y: float) -> None:
    """The point (x, y) lies strictly inside the axes' view limits."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < x < x1 and y0 < y < y1, (ax.get_title(), x, y, (x0, x1), (y0, y1))


def check_legends_off_data(fig: Figure) -> None:
    """No data sample of any panel lies inside a legend's box (display coordinates, after a draw).
    Stronger than 'not over the extremes near the bound': legends sit off every curve."""
    fig.canvas.draw()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends
    boxes = [lg.get_window_extent() for lg in legends]
    for ax in main_axes(fig):
        for ln in data_lines(ax) + [ln for ln in ax.get_lines() if ln.get_gid() in ("peak", "crossing")]:
            xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            disp = ax.transData.transform(xy)
            # only what is visible: samples inside the axes' own box
            in_ax = in_box(ax.get_window_extent(), disp)
            for box in boxes:
                assert not np.any(in_box(box, disp[in_ax])), (ax.get_title(), ln.get_label())


def check_insets_off_data(fig: Figure) -> None:
    """No sample of a panel's curve lies inside its inset, and no bound line crosses it (the
    inset's ticks and title included: the paper's figure had the inset's title on the 7 deg line)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for child in ax.child_axes:
            box = child.get_tightbbox(renderer)
            for ln in data_lines(ax):
                disp = ax.transData.transform(np.column_stack([ln.get_xdata(), ln.get_ydata()]))
                assert not np.any(in_box(box, disp)), ax.get_title()
            for ln in ax.get_lines():
                if ln.get_gid() == "bound":  # a horizontal line across the panel, at its data height
                    y_disp = ax.transData.transform((0.0, ln.get_ydata()[0]))[1]
                    assert not box.y0 <= y_disp <= box.y1, (ax.get_title(), "a bound line crosses the inset")


def all_text(fig: Figure) -> str:
    return "\n".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))


def legend_labels(fig: Figure) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for lg in legends for t in lg.get_texts()]


# ---------------------------------------------------------------------------- run figures

def test_paper_layout_extremes_visible_legends_off_data(paper_run: bc.SimResult) -> None:
    r = paper_run
    s = bc.summarize(r, late_after=2.0)
    fig = plot_run(r, late_after=2.0, late_band_deg=0.05)
    w, _ = png_size(fig)
    assert w <= MAX_WIDTH_PX and w <= FIG_WIDTH_IN * DPI
    check_time_axes(fig, r)
    # the paper's layout: the individual estimates, a panel each (its own scale and unit), with
    # the true value in view: on one axis the 0.2 kg m^2 estimates were flat beside 3.5 and 5.3
    est = [ax for ax in main_axes(fig) if ax.get_ylabel().startswith(r"$\hat{")]
    assert len(est) == r.p and all(len(data_lines(ax)) == 1 for ax in est)
    for j, ax in enumerate(est):
        lo, hi = ax.get_ylim()
        values = np.concatenate([r.theta_hat[:, j], [r.theta[j]]])
        assert lo <= values.min() and values.max() <= hi and (hi - lo) < 3 * (np.ptp(values) + 1e-12), ax.get_ylabel()
    assert est[1].get_ylabel() == r"$\hat{p}_{2}$ [kg·m²]" and est[3].get_ylabel() == r"$\hat{f}_{d1}$ [N·m·s/rad]"
    # the reported peaks: a ring on each, inside its panel's limits, the value in the title
    peaks = marker_points(fig, "peak")
    for i in range(r.n):
        ax_e = next(ax for ax in main_axes(fig) if ax.get_ylabel() == f"$e_{i + 1}$ [deg]")
        ax_t = next(ax for ax in main_axes(fig) if ax.get_ylabel() == rf"$\tau_{i + 1}$ [N·m]")
        (_, te, ye), = [(a, x, y) for a, x, y in peaks if a is ax_e]
        (_, tt, yt), = [(a, x, y) for a, x, y in peaks if a is ax_t]
        assert abs(ye) == pytest.approx(s["max_abs_error_deg"][i], rel=1e-9)
        assert abs(yt) == pytest.approx(s["max_abs_torque"][i], rel=1e-9)
        check_inside(ax_e, te, ye)
        check_inside(ax_t, tt, yt)
        assert f"{s['max_abs_torque'][i]:.3g} N·m" in ax_t.get_title()
    # this run's torque peaks at the first sample: it must not sit on the y-axis
    assert np.argmax(np.abs(r.tau[:, 0])) == 0
    check_legends_off_data(fig)
    check_insets_off_data(fig)
    insets = [c for ax in fig.axes for c in ax.child_axes if c.get_gid() == "late_inset"]
    assert insets, "a late-error inset was placed (where it covers no data)"
    assert not marker_points(fig, "crossing") and s["n_crossings"] == 0
    title = fig._suptitle.get_text()
    assert "paper_sampled" in title and "log barrier" in title and "7°" in title
    text = all_text(fig)
    assert "[SI]" not in text and "kg·m²" in text and "[deg]" in text
    # a q against q_d panel per joint, in degrees
    assert sum(1 for ax in main_axes(fig) if ax.get_ylabel().startswith("$q_i$")) == r.n


def test_no_barrier_run_titled_and_crossings_marked(nobarrier_run: bc.SimResult) -> None:
    r = nobarrier_run
    crossings = r.meta["crossings"]
    assert crossings, "the no-barrier run of barrier_vs_nobarrier crosses within 4 s"
    fig = plot_run(r, late_after=2.0)
    check_time_axes(fig, r)
    title = fig._suptitle.get_text()
    assert "without a barrier" in title and "BLF adaptive" not in title
    assert f"{len(crossings)} bound crossings" in title
    # one x per recorded excursion, on its joint's panel, at or beyond the bound
    marks = marker_points(fig, "crossing")
    assert len(marks) == len(crossings)
    for ax, t, y in marks:
        joint = int(ax.get_ylabel()[3])  # "$e_1$ [deg]"
        assert abs(y) >= np.rad2deg(r.Delta[joint - 1]) * (1 - 1e-12)
        check_inside(ax, t, y)
    assert "bound crossing (peak of excursion)" in legend_labels(fig)
    check_legends_off_data(fig)
    check_insets_off_data(fig)


def test_many_joint_layout_readable(ur5_run: bc.SimResult) -> None:
    r = ur5_run
    s = bc.summarize(r, late_after=1.0)
    fig = plot_run(r, late_after=1.0)
    w, _ = png_size(fig)
    assert w <= MAX_WIDTH_PX  # the old layout was 3780 px wide for the UR5
    check_time_axes(fig, r)
    axes = main_axes(fig)
    err = [ax for ax in axes if ax.get_ylabel().startswith(r"$e_i / \Delta_i$")]
    tau = [ax for ax in axes if ax.get_ylabel().startswith(r"$\tau_i / \tau_{\max,i}$")]
    par = [ax for ax in axes if "theta" in ax.get_ylabel()]
    pos = [ax for ax in axes if ax.get_ylabel().startswith("$q_i$")]
    # a few joints per panel, and one parameter-error curve instead of p traces
    assert len(err) == len(tau) == len(pos) >= 2
    assert sum(len(data_lines(ax)) for ax in err) == r.n and all(len(data_lines(ax)) <= 4 for ax in err)
    assert len(par) == 1 and len(data_lines(par[0])) == 1 and r.p > 20
    # the reported peaks (|e_i|/Delta_i, |tau_i|/tau_max,i) are drawn inside the axes
    ratio_peak = max(s["bound_ratio"])
    tau_peak = max(a / b for a, b in zip(s["max_abs_torque"], s["torque_limit"]))
    drawn = {id(ax): [abs(y) for a, _, y in marker_points(fig, "peak") if a is ax] for ax in axes}
    assert max(max(drawn[id(ax)]) for ax in err) == pytest.approx(ratio_peak, rel=1e-9)
    assert max(max(drawn[id(ax)]) for ax in tau) == pytest.approx(tau_peak, rel=1e-9)
    for ax, t, y in marker_points(fig, "peak"):
        check_inside(ax, t, y)
    text = all_text(fig)
    assert "[SI]" not in text
    for ax in axes:  # every value axis says its unit (or that it is a ratio)
        assert "[" in ax.get_ylabel(), ax.get_ylabel()
    check_legends_off_data(fig)


# ---------------------------------------------------------------------------- compare

def test_compare_distinct_labels_own_bounds_and_limits(paper_run: bc.SimResult) -> None:
    base = load_scenario("paper_sampled").replace(duration=3.0)
    tight = base.replace(name="paper_tight", Delta=np.deg2rad(5.0), actuator=TorqueSaturation(15.0))
    r_tight = bc.simulate(tight, fast=False)
    results = [paper_run, r_tight]
    assert paper_run.meta["controller"] == r_tight.meta["controller"]  # the case that read "BLF (log)" twice
    fig = plot_compare(results, title="paper_sampled vs paper_tight")
    w, _ = png_size(fig)
    assert w <= MAX_WIDTH_PX
    labels = legend_labels(fig)
    runs = [lab for lab in labels if lab.startswith("paper")]
    assert len(runs) == 2 and len(set(runs)) == 2
    assert "paper_sampled" in runs[0] and "paper_tight" in runs[1]
    assert not any("bound" in lab and "limit" in lab for lab in labels)
    # each run's own Delta in the titles, each run's own torque limit drawn
    titles = [ax.get_title() for ax in main_axes(fig)]
    assert any("7° | 5°" in t for t in titles)
    limits = {abs(float(ln.get_ydata()[0])) for ax in fig.axes for ln in ax.get_lines()
              if ln.get_gid() == "torque_limit"}
    assert limits == {10.0, 15.0}
    check_time_axes(fig, r_tight)
    for ax, t, y in marker_points(fig, "peak"):
        check_inside(ax, t, y)
    peaks = [abs(y) for _, _, y in marker_points(fig, "peak")]
    for r in results:  # every run's reported peak torque is one of the drawn peaks
        for v in np.abs(r.tau).max(axis=0):
            assert any(p == pytest.approx(v, rel=1e-12) for p in peaks)
    check_legends_off_data(fig)


def test_compare_marks_crossings(paper_run: bc.SimResult, nobarrier_run: bc.SimResult) -> None:
    fig = plot_compare([paper_run, nobarrier_run])
    assert len(marker_points(fig, "crossing")) == len(nobarrier_run.meta["crossings"])
    labels = legend_labels(fig)
    assert len(set(labels)) == len(labels)
    check_legends_off_data(fig)


# ---------------------------------------------------------------------------- sweep

def _rows(points: list[float], per_point: int) -> list[dict]:
    """Sweep rows as ``run_one`` writes them, with a grid over ``controller.K`` and a random
    ``initial.error``; the last run of each point crossed the bound."""
    rng = np.random.default_rng(1)
    rows = []
    for g, K in enumerate(points):
        for j in range(per_point):
            crossed = j == per_point - 1
            ratio = 1.05 + 0.01 * g if crossed else float(rng.uniform(0.2, 0.9))
            rows.append({"run": len(rows), "seed": len(rows), "in.controller.K": json.dumps([K, K]),
                         "in.initial.error_rad": json.dumps(rng.uniform(-0.1, 0.1, 2).tolist()),
                         "peak_bound_ratio": ratio, "crossings": int(crossed),
                         "late_error_deg": float(rng.uniform(0.01, 0.2)), "status": "completed"})
    return rows


@pytest.mark.parametrize("grid_keys", [["controller.K"], None])  # given, and guessed from the rows
def test_sweep_separates_grid_points_claim_line_and_defines_late_error(grid_keys) -> None:
    rows = _rows([1.0, 2.0, 4.0], per_point=6)
    fig = plot_sweep(rows, grid_keys=grid_keys, late_after_s=30.0, claim_deg=0.05)
    w, _ = png_size(fig)
    assert w <= MAX_WIDTH_PX
    labels = legend_labels(fig)
    assert sum(1 for lab in labels if "K = " in lab) == 3  # one entry per grid point
    assert any("0.05°" in lab for lab in labels)
    ax_late = next(ax for ax in fig.axes if "late error" in ax.get_ylabel())
    assert r"t \geq 30" in ax_late.get_ylabel()  # the window is defined on the axis
    claims = [ln for ln in ax_late.get_lines() if ln.get_gid() == "claim"]
    assert len(claims) == 1 and claims[0].get_ydata()[0] == 0.05
    # every run is inside the drawn limits, crossings included
    late = np.array([r["late_error_deg"] for r in rows])
    ratio = np.array([r["peak_bound_ratio"] for r in rows])
    (x0, x1), (y0, y1) = ax_late.get_xlim(), ax_late.get_ylim()
    assert x0 <= ratio.min() and ratio.max() < x1 and y0 < late.min() and late.max() < y1
    crossed = [c for c in ax_late.collections if c.get_gid() == "crossing"]
    assert len(crossed) == 1 and len(crossed[0].get_offsets()) == sum(r["crossings"] > 0 for r in rows)
    # the grid-point panel: one group of points per grid point
    ax_grid = next(ax for ax in fig.axes if ax.get_xlabel().startswith("grid point"))
    assert len(ax_grid.get_xticks()) == 3


def test_sweep_without_grid_is_one_distribution() -> None:
    rows = _rows([1.0], per_point=20)
    fig = plot_sweep(rows, late_after_s=30.0)
    labels = legend_labels(fig)
    assert not any("K = " in lab for lab in labels)  # nothing repeats but the single grid value
    assert not [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == "claim"]
    ax_hist = next(ax for ax in fig.axes if ax.get_ylabel() == "runs")
    assert sum(p.get_height() for p in ax_hist.patches) == len(rows)


# ---------------------------------------------------------------------------- curves and PNG files

def _columns_of(t: np.ndarray, columns: int) -> np.ndarray:
    """The envelope's columns: ``columns`` equal widths over ``t[0] .. t[-1]`` (the last one closed)."""
    return np.minimum(((t - t[0]) * (columns / (t[-1] - t[0]))).astype(int), columns - 1)


def test_envelope_keeps_the_peaks_the_ends_and_every_column_extreme() -> None:
    """A 60 s run's 60 001 samples, reduced for a 700-pixel panel: each series keeps its maximum
    and minimum (exactly: they are samples), its first and last points, and in every column the
    lowest and highest sample, so the drawn curve spans what the full one spans there."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 60.0, 60_001)
    spiky = np.sin(1.1 * t) + 0.02 * np.cumsum(rng.normal(size=t.size))  # a wiggle on every sample
    spiky[[1234, 45_678]] += (9.0, -7.0)  # one-sample spikes: an every-k-th decimation would drop them
    series = {"spiky": spiky, "step": np.where(t < 20.0, 0.0, 1.0), "ramp": 3.0 * t, "flat": np.full(t.size, 2.5)}
    columns = 700
    for name, y in series.items():
        k = envelope(t, y, columns)
        assert np.all(np.diff(k) > 0), name  # increasing indices: the curve in time order
        assert k.size <= 4 * columns < t.size // 20, name  # at most 4 samples a column
        assert k[0] == 0 and k[-1] == t.size - 1, name
        assert y[k].max() == y.max() and y[k].min() == y.min(), name
        col = _columns_of(t, columns)
        for c in np.unique(col):  # every column spans what the full curve spans in it
            full, kept = y[col == c], y[k][col[k] == c]
            assert kept.min() == full.min() and kept.max() == full.max(), (name, c)


def test_envelope_keeps_gaps_and_leaves_short_or_unordered_curves_whole() -> None:
    t = np.linspace(0.0, 10.0, 20_001)
    y = np.cos(t)
    y[5_000:5_010] = np.nan  # a gap in the curve (a run that stopped a signal): it must stay a gap
    k = envelope(t, y, 300)
    assert k.size < t.size // 10
    assert set(range(4_999, 5_011)) <= set(k.tolist())  # the gap and the samples that bound it
    assert np.nanmax(y[k]) == np.nanmax(y) and np.nanmin(y[k]) == np.nanmin(y)
    np.testing.assert_array_equal(envelope(t[:1000], y[:1000], 300), np.arange(1000))  # <= 4 a column
    back = t[::-1].copy()  # x decreasing: no columns to speak of, drawn whole
    np.testing.assert_array_equal(envelope(back, y, 300), np.arange(t.size))


def _count_draws(fig: Figure) -> list[int]:
    """A counter of ``fig``'s draws (each ``Figure.draw``, a layout pass included)."""
    calls = [0]
    draw = fig.draw

    def counted(renderer):  # noqa: ANN001, ANN202
        calls[0] += 1
        return draw(renderer)

    fig.draw = counted
    return calls


def test_write_png_draws_once_the_image_savefig_draws_twice(paper_run: bc.SimResult) -> None:
    """figure.png, written by write_png, is the image savefig writes, pixel for pixel, from one
    draw instead of two; from a pyplot figure at its own dpi too (which it keeps). Each from a
    new figure: drawing a figure again can move its constrained layout by a pixel."""
    makers = {"offscreen": lambda: plot_run(paper_run, offscreen_figure(run_figsize(paper_run)), late_after=2.0,
                                            late_band_deg=0.05),
              "pyplot": lambda: plot_run(paper_run, late_after=2.0, late_band_deg=0.05)}
    for kind, make in makers.items():
        fig, ref_fig = make(), make()
        dpi = fig.dpi
        draws, ref_draws = _count_draws(fig), _count_draws(ref_fig)
        fast, ref = io.BytesIO(), io.BytesIO()
        write_png(fig, fast)
        ref_fig.savefig(ref, format="png", dpi=DPI)
        assert draws[0] == 1 and ref_draws[0] == 2, kind  # savefig: a pass for the layout, then the drawing
        assert fig.dpi == dpi, kind
        a, b = Image.open(fast), Image.open(ref)
        assert a.size == b.size == (round(run_figsize(paper_run)[0] * DPI), round(run_figsize(paper_run)[1] * DPI))
        assert a.info["dpi"] == b.info["dpi"] and a.info["Software"] == b.info["Software"], kind  # pHYs: 150.0124
        assert np.array_equal(np.asarray(a.convert("RGBA")), np.asarray(b.convert("RGBA"))), kind  # no tolerance


def test_a_saturated_run_shows_the_commanded_torque_and_q_d_over_q() -> None:
    """The torque panel of a saturated run draws the command beside the applied torque, with its
    peak and the time saturated in the title (an applied torque alone looked like a flat limit);
    q_d is drawn after q, in black, so it stays visible where the two agree."""
    sc = bc.paper_scenario().replace(duration=1.0, e0=[0.1, 0.1])
    r = bc.simulate(sc.replace(controller=sc.controller.replace(k=[300.0, 200.0])))
    assert np.abs(r.tau_cmd).max() > 2 * r.torque_limit.max()  # the case: commanded far past the limit
    fig = plot_run(r, late_after=None)
    for i in range(r.n):
        ax_t = next(ax for ax in main_axes(fig) if ax.get_ylabel() == rf"$\tau_{i + 1}$ [N·m]")
        cmd = [ln for ln in data_lines(ax_t) if "cmd" in ln.get_label()]
        assert len(cmd) == 1
        peak = float(np.abs(r.tau_cmd[:, i]).max())
        share = 100.0 * float(np.mean(np.abs(r.tau_cmd[:, i]) > r.torque_limit[i]))
        assert f"commanded (grey): max {peak:.3g} N·m; saturated {share:.2g} %" in ax_t.get_title()
        assert ax_t.get_ylim()[1] >= min(peak, 5.0 * r.torque_limit[i])  # the command in view (up to 5 limits)
        ax_q = [ax for ax in main_axes(fig) if ax.get_ylabel().startswith("$q_i$")][i]
        q_line, qd_line = data_lines(ax_q)
        assert qd_line.get_color() == "k" and q_line.get_color() != "k"
        assert "joint" in ax_t.get_title() and "link" not in ax_t.get_title()
        shaded = [c for c in ax_t.collections if c.get_gid() == "saturated"]
        assert len(shaded) == 1  # the time saturated, shaded
    assert r"$\tau_i$ commanded" in legend_labels(fig) and "saturated" in legend_labels(fig)
    # result.plot(): plot_run's figure (the same panels, titles and drawn data)
    mine = r.plot(late_after=None)
    assert [ax.get_title() for ax in main_axes(mine)] == [ax.get_title() for ax in main_axes(fig)]
    for a, b in zip(main_axes(mine), main_axes(fig)):
        assert all(np.array_equal(x.get_ydata(), y.get_ydata()) for x, y in zip(data_lines(a), data_lines(b)))


def check_texts_apart(fig: Figure) -> None:
    """No two texts of different panels overlap (titles, axis labels, tick labels, the legend and
    the suptitle), nor a text another panel's frame: what a fixed layout must keep."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    items = []  # (owner, what, bbox)
    for k, ax in enumerate(main_axes(fig)):
        items.append((k, "frame", ax.get_window_extent()))
        for what, text in (("title", ax.title), ("xlabel", ax.xaxis.label), ("ylabel", ax.yaxis.label)):
            if text.get_text():
                items.append((k, what, text.get_window_extent(renderer)))
        frame = ax.get_window_extent()
        for axis, labels in ((0, ax.get_xticklabels()), (1, ax.get_yticklabels())):
            for t in labels:  # the drawn ones: matplotlib also lists labels of ticks outside the view
                box = t.get_window_extent(renderer)
                centre = (box.x0 + box.x1) / 2 if axis == 0 else (box.y0 + box.y1) / 2
                lo, hi = (frame.x0, frame.x1) if axis == 0 else (frame.y0, frame.y1)
                if t.get_text() and t.get_visible() and lo - 1 <= centre <= hi + 1:
                    items.append((k, "tick", box))
    items += [(-1, "legend", lg.get_window_extent()) for lg in fig.legends]
    if fig._suptitle is not None:
        items.append((-2, "suptitle", fig._suptitle.get_window_extent(renderer)))
    for i, (a, wa, ba) in enumerate(items):
        for b, wb, bb in items[i + 1:]:
            if a != b and not (wa == wb == "frame") and ba.overlaps(bb):
                names = {k: ax.get_title().split("\n")[0] or ax.get_ylabel() for k, ax in enumerate(main_axes(fig))}
                pytest.fail(f"{wa} of panel {names.get(a, a)!r} overlaps {wb} of panel {names.get(b, b)!r}: {ba} / {bb}")


@pytest.mark.parametrize("which", ["paper", "saturated", "ur5"])
def test_the_reports_fixed_layout_keeps_every_text_apart(which: str, paper_run: bc.SimResult,
                                                         ur5_run: bc.SimResult) -> None:
    """The written figure is laid out by fixed margins (no constrained layout: half the time);
    its titles (up to three lines), labels, ticks, legend and suptitle never overlap, and the
    legend sits off the data, for the paper's layout, a saturated run's and a 6-joint arm's."""
    from blfcontrol.plotting import offscreen_figure, run_figsize

    if which == "saturated":
        sc = bc.paper_scenario().replace(duration=1.0, e0=[0.1, 0.1])
        r = bc.simulate(sc.replace(controller=sc.controller.replace(k=[300.0, 200.0])), fast=False)
    else:
        r = paper_run if which == "paper" else ur5_run
    fig = plot_run(r, offscreen_figure(run_figsize(r), layout=None), late_after=2.0, late_band_deg=0.05)
    assert fig.get_layout_engine() is None
    check_texts_apart(fig)
    check_legends_off_data(fig)
    check_insets_off_data(fig)


# ---------------------------------------------------------------------------- the figure process

def _pixels(path) -> np.ndarray:  # noqa: ANN001
    with Image.open(path) as im:
        return np.asarray(im)


def test_the_figure_process_draws_the_figure_the_process_would(paper_run: bc.SimResult, tmp_path) -> None:  # noqa: ANN001
    """A figure drawn by :class:`FigureProcess` (forked, matplotlib imported there) is the figure
    drawn in the process: the same pixels, the same vector file; the child wrote it."""
    from blfcontrol.report import FigureProcess, draw_run_figure

    here = draw_run_figure(paper_run, tmp_path / "here", ("png", "svg"), 2.0, None)
    fp = FigureProcess()
    try:
        assert fp.draw(paper_run, tmp_path / "there", ("png", "svg"), 2.0, None)
        assert fp.finished()
    finally:
        fp.close()
    assert not fp._proc.is_alive()
    assert np.array_equal(_pixels(here[0]), _pixels(tmp_path / "there.png"))
    # the SVG names its clip paths by ids of its own; the drawing itself is the same
    strip = lambda p: "".join(p.read_text().split('id="')[1:]).count("<path")  # noqa: E731
    assert strip(here[1]) == strip(tmp_path / "there.svg") > 0


def test_write_report_draws_the_figure_itself_when_the_process_cannot(paper_run: bc.SimResult, tmp_path) -> None:  # noqa: ANN001
    """The figure is written whatever becomes of the process: killed before its job, or sent a
    result that does not pickle; and the report's figure is the figure either way."""
    import dataclasses
    import os
    import signal

    from blfcontrol.report import FigureProcess, write_report

    reference = tmp_path / "reference"
    write_report(paper_run, reference, late_after=2.0)
    fp = FigureProcess()
    os.kill(fp._proc.pid, signal.SIGKILL)
    fp._proc.join()
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "figure.png.k3x9q1.tmp").write_bytes(b"half a PNG")  # what a child killed mid-write leaves
    try:
        write_report(paper_run, killed, late_after=2.0, figure_process=fp)
    finally:
        fp.close()
    assert np.array_equal(_pixels(reference / "figure.png"), _pixels(killed / "figure.png"))
    assert not list(killed.glob("*.tmp"))  # nothing in the set that its manifest would not name

    unpicklable = dataclasses.replace(paper_run, meta={**paper_run.meta, "callback": lambda: None})
    fp = FigureProcess()
    try:
        assert not fp.draw(unpicklable, tmp_path / "x", ("png",), 2.0, None)  # said, not raised; nothing sent
        assert fp.draw(paper_run, tmp_path / "y", ("png",), 2.0, None) and fp.finished()  # the pipe still clean
    finally:
        fp.close()
    assert not (tmp_path / "x.png").exists()
    assert np.array_equal(_pixels(reference / "figure.png"), _pixels(tmp_path / "y.png"))


def test_a_report_that_fails_leaves_no_file_of_the_figure_process(paper_run: bc.SimResult, tmp_path,  # noqa: ANN001
                                                                   monkeypatch) -> None:  # noqa: ANN001
    """A write that fails after the figure was sent stops the child before the error goes on, so
    nothing of it lands in a folder the caller then rolls back (or re-creates that folder)."""
    import shutil
    import time

    from blfcontrol.report import FigureProcess, write_report

    def failing_save(self, path):  # noqa: ANN001, ANN202
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(bc.SimResult, "save", failing_save)
    out = tmp_path / "staging"
    fp = FigureProcess()
    try:
        with pytest.raises(OSError, match="No space left"):
            write_report(paper_run, out, late_after=2.0, figure_process=fp)
        assert not fp._proc.is_alive()  # stopped before the error reached the caller
    finally:
        fp.close()
    shutil.rmtree(out)  # the caller's rollback
    time.sleep(2.0)  # longer than the figure takes to draw: a child left running would write it now
    assert not out.exists()
