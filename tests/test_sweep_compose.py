"""Sweeps compose: a draw relative to the scenario uses the scenario of its own grid point, and
the bundled sweeps are listed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.cli import main

BASE = Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml"


def _sweep(tmp: Path, grid: str, random: str, runs: int = 8) -> Path:
    (tmp / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.05"))
    f = tmp / "sweep.toml"
    f.write_text(f'[sweep]\nbase = "base.toml"\nruns = {runs}\nseed = 3\nlate_after_s = 0.02\n{grid}\n{random}\n')
    return f


def test_fraction_of_bound_uses_the_bound_of_its_own_grid_point(tmp_path: Path) -> None:
    """Delta gridded at 1 and 7 deg (the base has 7 deg and e(0) = 2.9 deg): every drawn e(0) lies
    inside 0.9 of its own point's Delta and every run completes. Before, the draw took the base's
    7 deg, and the sweep could not even be loaded (run 0's e(0) up to 6.3 deg, outside 1 deg)."""
    f = _sweep(tmp_path, '[[sweep.grid]]\nkey = "bound.Delta_deg"\nvalues = [1.0, 7.0]\n',
               '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = -0.9\nhigh = 0.9\n')
    spec = bc.load_sweep(f)  # raised "outside the bound" when the draw used the base's Delta
    rows = bc.run_sweep(spec, tmp_path / "out", workers=1)
    assert len(rows) == 16
    for r in rows:
        Delta = np.deg2rad(r["in.bound.Delta_deg"])  # a number: a float in the rows
        e0 = np.asarray(json.loads(r["in.initial.error_rad"]))
        assert np.all(np.abs(e0) <= 0.9 * Delta * (1 + 1e-12)), (r["run"], e0, Delta)  # 1e-12: float rounding
        assert not str(r["status"]).startswith("failed"), r["status"]
    small = [r for r in rows if r["in.bound.Delta_deg"] == 1.0]
    # the draws really are scaled to the point's bound, not merely clipped below it: with 8 runs of
    # u ~ U(-0.9, 0.9) per joint, the largest |u| is above 0.45 unless 16 draws all fall inside
    # (-0.45, 0.45), which has probability 0.5^16
    largest = max(np.max(np.abs(json.loads(r["in.initial.error_rad"]))) for r in small)
    assert largest > 0.45 * np.deg2rad(1.0)


def test_relative_to_theta_uses_a_gridded_theta(tmp_path: Path) -> None:
    """robot.theta gridded: theta_hat(0) = theta * (1 + u) around the point's own theta, so the
    ratio theta_hat(0) / theta lies in [1 - 0.2, 1 + 0.2] for the point's theta, and the two
    points' estimates differ by the factor between their thetas (far outside that band)."""
    theta_a = [3.473, 0.196, 0.242, 5.3, 1.1]
    theta_b = [2 * x for x in theta_a]
    f = _sweep(tmp_path, f'[[sweep.grid]]\nkey = "robot.theta"\nvalues = [{theta_a}, {theta_b}]\n',
               '[[sweep.random]]\nkey = "initial.theta_hat"\nkind = "relative_to_theta"\nlow = -0.2\nhigh = 0.2\n',
               runs=3)
    spec = bc.load_sweep(f)
    for i in range(spec.total):
        sc, values = bc.sweeping._scenario_for(spec, i)
        ratio = np.asarray(values["initial.theta_hat"]) / np.asarray(sc.robot.theta)
        assert np.all((ratio >= 0.8 - 1e-12) & (ratio <= 1.2 + 1e-12)), (i, ratio)  # 1e-12: float rounding
        assert np.array_equal(sc.robot.theta, theta_a if i < 3 else theta_b)


def test_a_draw_relative_to_an_earlier_draw(tmp_path: Path) -> None:
    """A drawn Delta (uniform, in deg) and then e(0) as a fraction of it: the fraction is of the
    drawn Delta, the draw listed first."""
    f = _sweep(tmp_path, "",
               '[[sweep.random]]\nkey = "bound.Delta_deg"\nkind = "uniform"\nlow = 0.5\nhigh = 2.0\n\n'
               '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = 0.5\nhigh = 0.9\n',
               runs=6)
    spec = bc.load_sweep(f)
    for i in range(spec.total):
        sc, values = bc.sweeping._scenario_for(spec, i)
        frac = np.asarray(values["initial.error_rad"]) / np.deg2rad(values["bound.Delta_deg"])
        assert np.all((frac >= 0.5 - 1e-12) & (frac <= 0.9 + 1e-12)), (i, frac)  # 1e-12: float rounding
        assert np.allclose(sc.Delta, np.deg2rad(values["bound.Delta_deg"]))


def test_a_run_builds_its_grid_point_alone() -> None:
    """``point(k)`` is ``points[k]`` (itertools.product's order) for a grid of three keys, and
    ``total`` is the product of the value counts times the runs."""
    spec = bc.sweeping.SweepSpec(base={}, base_dir=Path("."), random=({"key": "x"},), runs=5, grid=(
        ("a", (1, 2)), ("b.c", ([0.1, 0.2], [0.3, 0.4], [0.5, 0.6])), ("d", ("u", "v", "w", "z"))))
    assert [spec.point(k) for k in range(24)] == spec.points and len(spec.points) == 24
    assert list(spec.point(23)) == ["a", "b.c", "d"]  # the keys in the grid's order
    assert spec.total == 24 * 5


def test_a_relative_draw_after_a_draw_of_another_table_is_taken_as_if_rebuilt(tmp_path: Path,
                                                                           monkeypatch) -> None:  # noqa: ANN001
    """The scenario a relative draw is taken against is built again only after a draw of a key
    of the robot or bound tables: the draws of a sweep whose other draws (an initial error, a
    gain) come between relative ones are those of rebuilding it before every relative draw, and a
    drawn robot.theta is what a later theta_hat is drawn around."""
    f = _sweep(tmp_path, '[[sweep.grid]]\nkey = "bound.Delta_deg"\nvalues = [2.0, 7.0]\n',
               '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = -0.9\nhigh = 0.9\n\n'
               '[[sweep.random]]\nkey = "controller.K"\nkind = "uniform"\nlow = 1.0\nhigh = 50.0\nsize = 2\n\n'
               '[[sweep.random]]\nkey = "robot.theta"\nkind = "relative_to_theta"\nlow = 0.5\nhigh = 1.0\n\n'
               '[[sweep.random]]\nkey = "initial.theta_hat"\nkind = "relative_to_theta"\nlow = -0.1\nhigh = 0.1\n',
               runs=4)
    spec = bc.load_sweep(f)
    reused = [bc.sweeping._run_inputs(spec, i) for i in range(spec.total)]
    assert _rebuilt_before_every_draw(spec, monkeypatch) == reused  # exactly: the same draws
    base_theta = np.asarray(bc.load_scenario(BASE).robot.theta)
    for values in reused:
        drawn = np.asarray(values["robot.theta"])
        assert np.all((drawn >= 1.5 * base_theta * (1 - 1e-12)) & (drawn <= 2.0 * base_theta * (1 + 1e-12)))
        ratio = np.asarray(values["initial.theta_hat"]) / drawn  # around the drawn theta, not the base's
        assert np.all((ratio >= 0.9 - 1e-12) & (ratio <= 1.1 + 1e-12)), ratio  # 1e-12: float rounding


class _Every:
    """A stand-in for ``_REFERENCE_SECTIONS`` that holds every table: each relative draw rebuilds."""

    def __contains__(self, key: object) -> bool:
        return True


def _rebuilt_before_every_draw(spec, monkeypatch) -> list:  # noqa: ANN001
    with monkeypatch.context() as m:
        m.setattr(bc.sweeping, "_REFERENCE_SECTIONS", _Every())
        return [bc.sweeping._run_inputs(spec, i) for i in range(spec.total)]


@pytest.mark.parametrize("case", ["bound from the joint limits", "reference built without the later draws"])
def test_reusing_the_reference_scenario_changes_no_draw(tmp_path: Path, monkeypatch, case: str) -> None:  # noqa: ANN001
    """Two cases where the scenario of the first relative draw is not that of the next one: with
    ``bound.from_joint_limits`` a drawn trajectory amplitude moves the Panda's bounds (the bound
    keeps the whole trajectory inside the joint limits), and a draw whose scenario could be built
    only with the base's values of the later draws' keys (the bound's Delta, drawn later, has no
    default), which a later relative draw of robot.theta would not be taken against. Both
    rebuild: the draws are those of rebuilding before every draw (found by a review: both
    differed before)."""
    if case == "bound from the joint limits":
        base = (Path(bc.__file__).parent / "scenarios" / "panda.toml").read_text()
        (tmp_path / "base.toml").write_text(base.replace("[bound]\n", "[bound]\nfrom_joint_limits = true\n", 1))
        draws = [("initial.theta_hat", "relative_to_theta", -0.5, 0.5, None),
                 ("trajectory.amplitude_rad", "uniform", 0.68, 0.70, 7),
                 ("initial.error", "fraction_of_bound", -0.9, 0.9, None)]
    else:  # the base's theta doubled: the fallback's scenario keeps it, the rebuild drops it
        base = BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.05")
        base = base.replace("theta = [3.473, 0.196, 0.242, 5.3, 1.1]", "theta = [6.946, 0.392, 0.484, 10.6, 2.2]")
        (tmp_path / "base.toml").write_text(base)
        draws = [("initial.error", "fraction_of_bound", -0.5, 0.5, None),
                 ("robot.theta", "relative_to_theta", -0.1, 0.1, None),
                 ("bound.Delta_deg", "uniform", 6.0, 8.0, 2)]
    text = '[sweep]\nbase = "base.toml"\nruns = 4\nseed = 0\n'
    for key, kind, lo, hi, size in draws:
        text += f'[[sweep.random]]\nkey = "{key}"\nkind = "{kind}"\nlow = {lo}\nhigh = {hi}\n'
        text += f"size = {size}\n" if size else ""
    (tmp_path / "sweep.toml").write_text(text)
    spec = bc.load_sweep(tmp_path / "sweep.toml")
    assert [bc.sweeping._run_inputs(spec, i) for i in range(spec.total)] == _rebuilt_before_every_draw(spec, monkeypatch)


def test_a_run_whose_draw_is_invalid_lists_every_draw_and_the_error(tmp_path: Path) -> None:
    """A relative draw, a drawn gain that may not be positive, a second relative draw: the run's
    inputs hold all three draws (the second relative draw is taken against the scenario the first
    was, which the gain does not change), and building a run with a bad gain says what is wrong
    with it. (Before, the second relative draw built the scenario again, with the bad gain, and
    the run's row listed none of its draws.)"""
    f = _sweep(tmp_path, "",
               '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = -0.9\nhigh = 0.9\n\n'
               '[[sweep.random]]\nkey = "controller.K"\nkind = "uniform"\nlow = -40.0\nhigh = 40.0\nsize = 2\n\n'
               '[[sweep.random]]\nkey = "initial.theta_hat"\nkind = "relative_to_theta"\nlow = -0.5\nhigh = 0.5\n',
               runs=12)
    spec = bc.load_sweep(f)
    bad = 0
    for i in range(spec.total):
        values = bc.sweeping._run_inputs(spec, i)
        assert set(values) == {"initial.error_rad", "controller.K", "initial.theta_hat"}
        if min(values["controller.K"]) <= 0:
            bad += 1
            with pytest.raises(bc.ConfigurationError, match=r"controller\.K.*set by the sweep"):
                bc.sweeping._scenario_for(spec, i)
    assert 0 < bad < spec.total  # 12 runs of two gains in U(-40, 40): all valid has probability 4^-12


def test_sweeps_lists_the_bundled_sweeps(capsys) -> None:  # noqa: ANN001
    main(["sweeps"])
    out = capsys.readouterr().out.split()
    assert out == bc.sweeping.bundled_sweeps() and "paper_montecarlo" in out
