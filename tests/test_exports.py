"""Tables for spreadsheets, pandas and polars: a run's time series as CSV / Parquet (Python and
``--export``), a sweep's rows as Parquet, and progress lines when stderr is not a terminal."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.cli import main

BASE = Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml"

HEADER_TWO_LINK = [
    "t_s", "q1_rad", "q2_rad", "dq1_rad_s", "dq2_rad_s", "q_d1_rad", "q_d2_rad", "dq_d1_rad_s", "dq_d2_rad_s",
    "e1_rad", "e2_rad", "e_f1_rad", "e_f2_rad", "tau_cmd1_Nm", "tau_cmd2_Nm", "tau1_Nm", "tau2_Nm", "K_e1", "K_e2",
    "theta_hat1_p1", "theta_hat2_p2", "theta_hat3_p3", "theta_hat4_fd1", "theta_hat5_fd2", "V",
]


@pytest.fixture(scope="module")
def run() -> bc.SimResult:
    return bc.simulate(bc.paper_scenario().replace(duration=0.5))


def _cli(*args: str) -> int:
    """Run the command line in this process; its exit code (main returns on success)."""
    try:
        main(list(args))
    except SystemExit as exc:
        return 0 if exc.code is None else int(exc.code)
    return 0


def _no_module(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    """Make ``import name`` fail as it does where the package is not installed."""
    for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, name, None)


def test_columns_csv_and_parquet_hold_the_arrays_exactly(run: bc.SimResult, tmp_path: Path) -> None:
    cols = run.columns()
    assert list(cols) == HEADER_TWO_LINK
    assert np.array_equal(cols["e2_rad"], run.e[:, 1]) and np.array_equal(cols["tau1_Nm"], run.tau[:, 0])
    assert np.array_equal(cols["theta_hat4_fd1"], run.theta_hat[:, 3])
    np.testing.assert_array_equal(cols["V"], run.lyapunov)
    path = run.to_csv(tmp_path / "r.csv")
    with path.open() as fh:
        assert next(csv.reader(fh)) == HEADER_TWO_LINK
    back = np.genfromtxt(path, delimiter=",", names=True)
    assert back.shape == run.t.shape
    for name in HEADER_TWO_LINK:  # %.17g: every float reads back bit for bit, so equality, no tolerance
        np.testing.assert_array_equal(back[name], cols[name], err_msg=name)
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(run.to_parquet(tmp_path / "r.parquet"))
    assert table.column_names == HEADER_TWO_LINK
    for name in HEADER_TWO_LINK:
        np.testing.assert_array_equal(table[name].to_numpy(), cols[name], err_msg=name)
    info = json.loads(table.schema.metadata[b"blfcontrol"])
    assert info["parameter_names"] == ["p1", "p2", "p3", "fd1", "fd2"]
    assert info["Delta_rad"] == run.Delta.tolist() and info["meta"]["scenario"] == "paper"
    assert not list(tmp_path.glob("*.tmp"))


def test_without_pyarrow_or_pandas_the_error_names_what_to_install(run: bc.SimResult, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    _no_module(monkeypatch, "pyarrow")
    with pytest.raises(bc.ConfigurationError, match=r"blfcontrol\[parquet\]"):
        run.to_parquet(tmp_path / "r.parquet")
    assert not (tmp_path / "r.parquet").exists()
    _no_module(monkeypatch, "pandas")
    with pytest.raises(ImportError, match=r"needs pandas.*columns\(\)"):
        run.to_dataframe()


def test_to_dataframe_with_pandas(run: bc.SimResult) -> None:
    pytest.importorskip("pandas")
    df = run.to_dataframe()
    assert list(df.columns) == HEADER_TWO_LINK
    np.testing.assert_array_equal(df["q1_rad"].to_numpy(), run.q[:, 0])


def test_run_export_writes_the_tables_in_the_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("pyarrow")
    out = tmp_path / "o"
    assert _cli("run", "paper", "--duration", "0.3", "--out", str(out), "--export", "csv", "--export", "parquet") == 0
    assert "result.csv, result.parquet" in capsys.readouterr().out
    with (out / "result.csv").open() as fh:
        assert next(csv.reader(fh)) == HEADER_TWO_LINK
    loaded = bc.load_result(out / "result.npz")  # still written, and the tables agree with it
    back = np.genfromtxt(out / "result.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(back["e1_rad"], loaded.e[:, 0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # nothing beside the folder (no stray temp)


@pytest.mark.parametrize("argv, missing, match", [
    (["--export", "xlsx"], None, "Invalid value for '--export': 'xlsx' is not one of 'csv', 'parquet'"),
    (["--export", "parquet"], "pyarrow", r"blfcontrol\[parquet\]"),
])
def test_bad_export_is_exit_2_and_nothing_is_written(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                     monkeypatch: pytest.MonkeyPatch, argv: list[str],
                                                     missing: str | None, match: str) -> None:
    if missing:
        _no_module(monkeypatch, missing)
    out = tmp_path / "o"
    assert _cli("run", "paper", "--duration", "0.3", "--out", str(out), *argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    import re
    assert re.search(match, err), err
    assert not out.exists() and not list(tmp_path.iterdir())


def _sweep(tmp: Path, runs: int) -> Path:
    (tmp / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.2"))
    f = tmp / "sweep.toml"
    f.write_text(f'[sweep]\nbase = "base.toml"\nname = "tiny"\nruns = {runs}\nseed = 1\nlate_after_s = 0.1\n'
                 '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = -0.5\nhigh = 0.5\n')
    return f


def test_sweep_parquet_rows_and_progress_lines_off_a_terminal(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    import blfcontrol.progress

    monkeypatch.setattr(blfcontrol.progress, "PROGRESS_EVERY_S", 0.0)  # a line per finished run (default: 5 s)
    f = _sweep(tmp_path, 4)
    assert _cli("sweep", str(f), "--out", str(tmp_path / "s"), "--workers", "1", "--export", "parquet") == 0
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.startswith("sweep tiny:")]
    # with no interval: a line at the start and one per finished run, with the elapsed time (capsys is no tty)
    assert [ln.split(":")[1].split(",")[0].strip() for ln in lines] == [f"{k}/4 runs" for k in range(5)]
    assert all(ln.endswith(" s") for ln in lines)
    assert "started on 1 local worker process" in lines[0]  # at once: what started, and where
    table = pq.read_table(tmp_path / "s" / "runs.parquet").to_pylist()
    with (tmp_path / "s" / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["run"] for r in table] == [int(r["run"]) for r in rows] == [0, 1, 2, 3]
    assert "peak_torque_Nm" in rows[0] and "peak_torque" not in rows[0]
    for a, b in zip(table, rows):
        assert a["peak_bound_ratio"] == float(b["peak_bound_ratio"])  # CSV holds repr(float): exact
        assert a["in.initial.error_rad"] == b["in.initial.error_rad"]
    # resumed (nothing left to run) and --quiet: no progress at all
    assert _cli("sweep", str(f), "--out", str(tmp_path / "s"), "--workers", "1", "--quiet") == 0
    assert capsys.readouterr().err == ""


def test_a_resumed_old_journal_gets_the_unit_in_the_torque_column(tmp_path: Path) -> None:
    f = _sweep(tmp_path, 3)
    out = tmp_path / "s"
    bc.run_sweep(bc.load_sweep(f), out, workers=1)
    journal = out / "runs.jsonl"
    old = [json.loads(x) for x in journal.read_text().splitlines()]
    old = [{("peak_torque" if k == "peak_torque_Nm" else k): v for k, v in r.items()} for r in old[:2]]
    journal.write_text("".join(json.dumps(r) + "\n" for r in old))  # as version 0.1.0 wrote it, 2 of 3 runs
    rows = bc.run_sweep(bc.load_sweep(f), out, workers=1)
    assert [r["run"] for r in rows] == [0, 1, 2]
    assert all("peak_torque_Nm" in r and "peak_torque" not in r for r in rows)
    assert rows[0]["peak_torque_Nm"] == old[0]["peak_torque"]


def test_repr_of_a_result_is_one_short_line(short_run) -> None:  # noqa: ANN001
    """repr(result) says what ran and how it ended, not its arrays (it was 5 KB of numbers)."""
    text = repr(short_run)
    assert "\n" not in text and len(text) < 300, text
    assert "scenario='paper'" in text and "status='completed'" in text and "n=2, p=5" in text
    peak = float(np.max(np.abs(short_run.e) / short_run.Delta))
    assert f"max |e|/Delta = {peak:.3g}" in text


def test_the_summary_table_is_readable_whatever_the_size_of_its_numbers(short_run) -> None:  # noqa: ANN001
    """A diverged run's max |e|/Delta of 1e20 printed 24 digits; every cell fits its column."""
    from blfcontrol.report import format_summary

    s = bc.summarize(short_run, late_after=4.0)
    s["bound_ratio"] = [1.2345e20, 0.41234]
    lines = format_summary(s).splitlines()
    row = next(ln for ln in lines if ln.startswith("max |e| / Delta"))
    assert row.split()[-2:] == ["1.23e+20", "0.412"], row
    assert all(len(ln) <= len(lines[0]) for ln in lines[:8])  # no cell widens the table
    assert any(ln.startswith("max |e|, t >= 4 s") for ln in lines)  # the window the summary was made with


def test_a_sweep_from_python_shows_progress_unless_told_not_to(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """bc.sweep() writes plain progress lines on stderr by default (it was silent); progress=None
    silences it; another string is refused, naming the choices."""
    import blfcontrol.progress

    monkeypatch.setattr(blfcontrol.progress, "PROGRESS_EVERY_S", 0.0)
    f = _sweep(tmp_path, 2)
    bc.sweep(f, tmp_path / "s", workers=1)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("sweep tiny:")]
    assert [ln.split(":")[1].split(",")[0].strip() for ln in lines] == ["0/2 runs", "1/2 runs", "2/2 runs"]
    assert "started on 1 local worker process" in lines[0]
    bc.sweep(f, tmp_path / "s", workers=1)  # resumed with nothing left: one line says so
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("sweep tiny:")]
    assert len(lines) == 1 and lines[0].startswith("sweep tiny: 2/2 runs finished before (resumed),"), lines
    bc.sweep(f, tmp_path / "s2", workers=1, progress=None)
    assert "sweep tiny:" not in capsys.readouterr().err
    with pytest.raises(bc.ConfigurationError, match="progress='bar'"):
        bc.sweep(f, tmp_path / "s3", progress="bar")


def test_a_sweeps_numeric_inputs_are_numbers_in_parquet_as_in_the_csv(tmp_path: Path) -> None:
    """An input that is a number in every run (a grid over bound.Delta_deg) is a float column in
    runs.parquet, as pandas reads runs.csv, and a float in the rows bc.sweep returns; a per-joint
    list stays its JSON text in all three."""
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    (tmp_path / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.1"))
    f = tmp_path / "grid.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nname = "g"\nruns = 1\n[[sweep.grid]]\nkey = "bound.Delta_deg"\n'
                 'values = [6.0, 7.0]\n[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\n'
                 'low = -0.5\nhigh = 0.5\n')
    rows = bc.sweep(f, tmp_path / "s", workers=1, progress=None, exports=("parquet",))
    # the Python rows as the files: a float where every run set a number, JSON text for a list
    assert [r["in.bound.Delta_deg"] for r in rows] == [6.0, 7.0]
    assert all(type(r["in.bound.Delta_deg"]) is float and isinstance(r["in.initial.error_rad"], str) for r in rows)
    pq, csv_ = pd.read_parquet(tmp_path / "s" / "runs.parquet"), pd.read_csv(tmp_path / "s" / "runs.csv")
    for frame in (pq, csv_):
        assert frame["in.bound.Delta_deg"].dtype == np.float64 and list(frame["in.bound.Delta_deg"]) == [6.0, 7.0]
        col = frame["in.initial.error_rad"]  # text (object, or pandas' string dtype)
        assert not pd.api.types.is_numeric_dtype(col) and all(isinstance(v, str) for v in col)
    assert list(pq["in.initial.error_rad"]) == list(csv_["in.initial.error_rad"])


def test_a_sweep_says_each_warning_once_not_once_per_worker(tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    """Theorem 1's K condition fails at one grid point of four runs on two worker processes: the
    warning is said once (each worker printed it before), and runs.csv names the runs that warned."""
    (tmp_path / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.05"))
    f = tmp_path / "k.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nname = "k"\nruns = 2\nseed = 3\n[[sweep.grid]]\nkey = "controller.K"\n'
                 'values = [0.01, 2.0]\n[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\n'
                 'low = -0.5\nhigh = 0.5\n')
    assert _cli("sweep", str(f), "--out", str(tmp_path / "s"), "--workers", "2", "--quiet") == 0
    err = capfd.readouterr().err
    assert err.count("min K_i = 0.01 < max Delta_i^2") == 1, err
    with (tmp_path / "s" / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    warned = [r["run"] for r in rows if r["warnings"]]
    assert warned == ["0", "1"] and all("min K_i = 0.01" in r["warnings"] for r in rows if r["warnings"])


def test_progress_lines_say_what_started_then_the_count(capsys: pytest.CaptureFixture) -> None:
    """Off a terminal the first line comes at once and says what started (a resumed sweep: how
    many were done and how many are left, and where they run); the end gets its line."""
    from blfcontrol.progress import ProgressLines

    cb = ProgressLines("sweep s", 10, "runs").for_sweep(lambda left: f"{left} workers")
    cb(4, 10)
    cb(10, 10)
    cb(10, 10)  # after the end: nothing more
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("sweep s: 4/10 runs finished before (resumed), 6 to run on 6 workers, ")
    assert lines[1].startswith("sweep s: 10/10 runs, ") and lines[1].endswith(" s")
