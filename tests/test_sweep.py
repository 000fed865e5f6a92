"""Sweeps: rows, seeds, reproducibility, resume after SIGKILL, and a Dask cluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc

BASE = Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml"


def write_sweep(tmp: Path, *, runs: int, duration: float, grid: bool = True) -> Path:
    (tmp / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", f"duration_s = {duration}"))
    text = f"""
[sweep]
base = "base.toml"
runs = {runs}
seed = 5
late_after_s = {duration / 2}
"""
    if grid:
        text += """
[[sweep.grid]]
key = "controller.K"
values = [[2.0, 2.0], [4.0, 4.0]]
"""
    text += """
[[sweep.random]]
key = "initial.error"
kind = "fraction_of_bound"
low = -0.9
high = 0.9

[[sweep.random]]
key = "initial.theta_hat"
kind = "relative_to_theta"
low = -0.5
high = 0.5
"""
    f = tmp / "sweep.toml"
    f.write_text(text)
    return f


def strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_sweep_rows_and_reproducibility(tmp_path: Path) -> None:
    spec = bc.load_sweep(write_sweep(tmp_path, runs=3, duration=1.0))
    assert spec.total == 6
    rows = bc.run_sweep(spec, tmp_path / "a", workers=2)
    assert [r["run"] for r in rows] == list(range(6)) and [r["seed"] for r in rows] == [5 + i for i in range(6)]
    assert {json.loads(r["in.controller.K"])[0] for r in rows} == {2.0, 4.0}
    for r in rows:
        e0 = np.asarray(json.loads(r["in.initial.error_rad"]))
        assert np.all(np.abs(e0) <= 0.9 * np.deg2rad(7.0))
        assert 0 < r["peak_bound_ratio"] < 1 and r["crossings"] == 0
    # a row's inputs repeat its run exactly
    sc = bc.load_scenario(tmp_path / "base.toml").replace(
        e0=json.loads(rows[4]["in.initial.error_rad"]), seed=rows[4]["seed"],
        controller=bc.load_scenario(tmp_path / "base.toml").controller.replace(
            K=json.loads(rows[4]["in.controller.K"]), theta_hat0=json.loads(rows[4]["in.initial.theta_hat"])))
    assert max(bc.summarize(bc.simulate(sc))["bound_ratio"]) == pytest.approx(rows[4]["peak_bound_ratio"], rel=1e-12)
    again = bc.run_sweep(bc.load_sweep(tmp_path / "sweep.toml"), tmp_path / "b", workers=1)
    assert strip(again) == strip(rows)
    for f in ("runs.csv", "summary.json", "summary.png", "runs.jsonl"):
        assert (tmp_path / "a" / f).is_file()


def test_timeseries_on_request_and_the_python_entry_point(tmp_path: Path) -> None:
    f = write_sweep(tmp_path, runs=2, duration=1.0, grid=False)
    f.write_text(f.read_text().replace("[sweep]\n", "[sweep]\ntimeseries = true\n"))
    rows = bc.sweep(f, tmp_path / "ts", workers=1)
    files = sorted((tmp_path / "ts" / "runs").glob("*.npz"))
    assert [p.name for p in files] == ["run_000000.npz", "run_000001.npz"]
    r = bc.load_result(files[1])
    assert max(np.abs(r.e).max(0) / r.Delta) == pytest.approx(rows[1]["peak_bound_ratio"], rel=1e-12)
    assert not (tmp_path / "a").exists()


def test_sweep_on_a_dask_cluster(tmp_path: Path) -> None:
    from dask.distributed import LocalCluster

    spec = bc.load_sweep(write_sweep(tmp_path, runs=2, duration=1.0, grid=False))
    local = bc.run_sweep(spec, tmp_path / "local", workers=1)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        dist = bc.run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert strip(dist) == strip(local)


def test_sigkill_and_resume_loses_and_reruns_nothing(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, runs=40, duration=20.0, grid=False)
    cmd = [sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out", str(tmp_path / "k"),
           "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True)
    journal = tmp_path / "k" / "runs.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if journal.exists() and sum(1 for _ in journal.open()) >= 8:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {json.loads(line)["run"]: line for line in journal.open() if line.strip().endswith("}")}
    assert 8 <= len(before) < 40, len(before)
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    lines = [json.loads(x) for x in journal.open()]
    runs = [r["run"] for r in lines]
    assert sorted(runs) == list(range(40)) and len(runs) == 40  # nothing rerun, nothing lost
    for r in lines:
        if r["run"] in before:
            assert json.loads(before[r["run"]]) == r  # finished rows kept as they were
    full = bc.run_sweep(bc.load_sweep(sweep), tmp_path / "full", workers=2)
    resumed = bc.run_sweep(bc.load_sweep(sweep), tmp_path / "k", workers=1)  # nothing left to do
    assert strip(resumed) == strip(full)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[sweep]\nruns = 3\n", "sweep.base: missing"),
        ('[sweep]\nbase = "paper_sampled"\nrun = 3\n', "sweep.run: unknown key"),
        ('[sweep]\nbase = "paper_sampled"\nruns = 0\n', "sweep.runs: expected an integer >= 1"),
        ('[sweep]\nbase = "nope"\n', "unknown scenario 'nope'"),
        ('[sweep]\nbase = "paper_sampled"\n[[sweep.random]]\nkey = "initial.error"\nkind = "normal"\nlow = 0\nhigh = 1\n',
         "sweep.random\\[0\\].kind"),
        ('[sweep]\nbase = "paper_sampled"\n[[sweep.grid]]\nkey = "controller.k"\nvalues = [[80.0, -1.0]]\n',
         r"k\[2\] must be > 0.*set by the sweep"),
        ('[other]\n', "other: unknown key"),
    ],
)
def test_bad_sweep_files(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.load_sweep(tmp_path / "s.toml")


def test_a_different_sweep_is_not_resumed_into_the_same_folder(tmp_path: Path) -> None:
    f = write_sweep(tmp_path, runs=2, duration=0.5, grid=False)
    out = tmp_path / "out"
    first = bc.run_sweep(bc.load_sweep(f), out, workers=1)
    assert len(first) == 2 and json.loads((out / "sweep.json").read_text())["total"] == 2
    # the same sweep again: resumes (nothing to do), same rows
    assert strip(bc.run_sweep(bc.load_sweep(f), out, workers=1)) == strip(first)
    # a changed sweep (another seed) into the same folder would mix rows: refused, nothing touched
    f.write_text(f.read_text().replace("seed = 5", "seed = 6"))
    before = (out / "runs.jsonl").read_bytes()
    with pytest.raises(bc.ConfigurationError, match="different sweep.*another --out"):
        bc.run_sweep(bc.load_sweep(f), out, workers=1)
    assert (out / "runs.jsonl").read_bytes() == before


def test_a_run_that_raises_is_a_row_not_the_end_of_the_sweep(tmp_path: Path) -> None:
    # strict mode raises at a crossing; with a 0.5 N m torque limit every run crosses: each run
    # becomes a row saying so, and the sweep finishes with all of them
    f = write_sweep(tmp_path, runs=3, duration=3.0, grid=False)
    base = tmp_path / "base.toml"
    base.write_text(base.read_text().replace("torque_limit_Nm = [10.0, 10.0]", "torque_limit_Nm = 0.5")
                    .replace('mode = "sampled"', 'mode = "sampled"\nstrict = true'))
    rows = bc.run_sweep(bc.load_sweep(f), tmp_path / "out", workers=1)
    assert len(rows) == 3
    assert all(r["status"].startswith("failed: BoundViolationError") for r in rows)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["runs_failed"] == [0, 1, 2] and (tmp_path / "out" / "summary.png").exists()


def test_workers_are_capped_at_the_runs_and_the_cores(tmp_path) -> None:  # noqa: ANN001
    import os

    from click.testing import CliRunner

    from blfcontrol.cli import cli
    from blfcontrol.sweeping import worker_count

    cores = os.cpu_count() or 1
    assert worker_count(1000, 4) == min(4, cores) and worker_count(None, 10_000) == cores
    assert worker_count(3, 1) == 1 and worker_count(None, 0) == 1
    sw = tmp_path / "tiny.toml"
    sw.write_text('[sweep]\nbase = "paper_sampled"\nname = "tiny"\n[[sweep.grid]]\nkey = "duration_s"\nvalues = [0.02, 0.03]\n')
    res = CliRunner().invoke(cli, ["sweep", str(sw), "--out", str(tmp_path / "o"), "--workers", "1000", "--quiet"])
    assert res.exit_code == 0, res.output
    assert f"note: --workers 1000 reduced to {min(2, cores)}" in res.stderr


@pytest.mark.parametrize("bad", [0, 1])
def test_an_invalid_draw_is_a_row_and_the_sweep_goes_on(tmp_path: Path, bad: int) -> None:
    """A grid value that one run cannot use (here a negative K) gives that run a row saying why;
    the other runs are done. Also as the first run, which used to make the sweep fail to load."""
    (tmp_path / "base.toml").write_text(BASE.read_text().replace("duration_s = 60.0", "duration_s = 0.2"))
    values = [[2.0, 2.0], [4.0, 4.0]]
    values.insert(bad, [-1.0, 2.0])
    f = tmp_path / "sw.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nlate_after_s = 0.1\n[[sweep.grid]]\nkey = "controller.K"\n'
                 f'values = {values}\n')
    rows = bc.run_sweep(bc.load_sweep(f), tmp_path / "out", workers=1)
    assert [r["run"] for r in rows] == [0, 1, 2]
    assert rows[bad]["status"].startswith("failed: invalid scenario:") and "controller.K" in rows[bad]["status"]
    assert [r["status"] for r in rows if r["run"] != bad] == ["completed", "completed"]


def test_a_sweep_none_of_whose_runs_builds_is_refused_on_loading(tmp_path: Path) -> None:
    f = tmp_path / "sw.toml"
    f.write_text('[sweep]\nbase = "paper"\n[[sweep.grid]]\nkey = "controller.K"\nvalues = [[-1.0, 2.0], [-2.0, 2.0]]\n')
    with pytest.raises(bc.ConfigurationError, match=r"controller\.K.*no other run of the sweep builds"):
        bc.load_sweep(f)


def test_a_run_that_fails_inside_the_library_is_a_row_asking_for_a_report(tmp_path: Path,
                                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """An error that is not the library's own (a fault of the library) in one run: that run's row
    says so, the other runs are done (one such run stopped the whole sweep, with no table)."""
    sim = sys.modules["blfcontrol.simulate"]  # the module (the package's attribute is the function)
    f = write_sweep(tmp_path, runs=3, duration=0.05, grid=False)
    real = sim.run_figures

    def flaky(sc, **kw):  # noqa: ANN001, ANN003, ANN202
        if sc.seed == 6:  # run 1 (the sweep's seed 5, plus the run)
            raise ValueError("a fault of the library")
        return real(sc, **kw)

    monkeypatch.setattr(sim, "run_figures", flaky)
    rows = bc.run_sweep(bc.load_sweep(f), tmp_path / "out", workers=1)
    assert [r["status"].startswith("failed: internal error") for r in rows] == [False, True, False]
    assert "ValueError: a fault of the library" in rows[1]["status"]
    assert (tmp_path / "out" / "runs.csv").exists()


def test_journal_is_checked_line_by_line(tmp_path: Path) -> None:
    """A torn last line is cut and its run done again (the next row starts on its own line); an
    edited line elsewhere, a run out of range or a run listed twice is refused with its number."""
    f = write_sweep(tmp_path, runs=2, duration=0.2, grid=False)
    out = tmp_path / "out"
    rows = bc.run_sweep(bc.load_sweep(f), out, workers=1)
    journal = out / "runs.jsonl"
    lines = journal.read_text().splitlines()
    journal.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed while writing row 2
    again = bc.run_sweep(bc.load_sweep(f), out, workers=1)
    assert strip(again) == strip(rows)
    assert sorted(json.loads(x)["run"] for x in journal.read_text().splitlines()) == [0, 1]
    good = journal.read_text().splitlines()
    for bad, needle in ((["{not json", good[1]], "line 1 is not a JSON row"),
                        ([good[0], good[0]], "line 2 repeats run"),
                        ([good[0], good[1].replace('"run": 1', '"run": 7')], "line 2 is not a row of this sweep")):
        journal.write_text("\n".join(bad) + "\n")
        with pytest.raises(bc.ConfigurationError, match=needle):
            bc.run_sweep(bc.load_sweep(f), out, workers=1)


def test_too_many_runs_are_refused_before_any_work(tmp_path: Path) -> None:
    f = write_sweep(tmp_path, runs=10**9, duration=0.2, grid=True)
    with pytest.raises(bc.ConfigurationError, match=r"2e\+09 runs \(2 grid points x 1000000000 draws\)"):
        bc.load_sweep(f)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_workers_die_with_the_sweep(tmp_path: Path) -> None:
    """SIGKILL of the sweep's process takes its worker processes with it (not minutes later)."""
    sweep = write_sweep(tmp_path, runs=40, duration=20.0, grid=False)
    proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out",
                             str(tmp_path / "k"), "--workers", "2", "--quiet"])
    journal = tmp_path / "k" / "runs.jsonl"
    children: list[int] = []
    deadline = time.time() + 180
    while time.time() < deadline and not (journal.exists() and journal.stat().st_size > 0 and len(children) >= 2):
        try:
            children = [int(x) for x in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
        except OSError:
            children = []
        time.sleep(0.05)
    assert len(children) >= 2, "no worker processes seen"
    proc.kill()
    proc.wait()
    alive = children
    t0 = time.time()
    while alive and time.time() - t0 < 10:
        alive = [c for c in alive if Path(f"/proc/{c}").exists()
                 and "zombie" not in Path(f"/proc/{c}/status").read_text().lower()]
        time.sleep(0.1)
    assert not alive, f"workers {alive} outlived the sweep"


def test_a_scheduler_address_that_is_not_one_is_said(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No port, nothing listening, or a port that accepts but never answers as Dask: one clear
    error each, in bounded time, before any run."""
    import socket

    from blfcontrol import sweeping

    monkeypatch.setattr(sweeping, "SCHEDULER_TIMEOUT_S", 1.0)
    sw = tmp_path / "s.toml"
    sw.write_text('[sweep]\nbase = "paper_sampled"\n[[sweep.grid]]\nkey = "duration_s"\nvalues = [0.02, 0.03]\n')
    spec = bc.load_sweep(sw)
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(5)
    port = silent.getsockname()[1]
    try:
        for addr, needle in (("localhost", "has no port"), (f"tcp://127.0.0.1:{port}", "no answer")):
            with pytest.raises(bc.ConfigurationError, match=needle):
                bc.run_sweep(spec, tmp_path / "out", scheduler=addr)
    finally:
        silent.close()
    assert not (tmp_path / "out" / "runs.jsonl").read_text()  # nothing ran


def _journal(path: Path) -> list[dict]:
    """Every line of the journal, each a whole JSON row (a torn line fails the test)."""
    text = path.read_text()
    assert text == "" or text.endswith("\n"), "the journal ends inside a row"
    return [json.loads(line) for line in text.splitlines()]


def test_disk_full_while_writing_the_journal_keeps_whole_rows_and_the_resume_completes(tmp_path: Path) -> None:
    """A file-size limit (what a full disk looks like to the writer) stops the sweep with one clear
    error; the journal is cut back to its last whole row, and the same command without the limit
    finishes the sweep with every run exactly once."""
    import resource

    limit = 8_000  # bytes: room for a dozen rows of ~500 bytes
    sweep = write_sweep(tmp_path, runs=30, duration=2.0, grid=False)
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, preexec_fn=limited)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and "cannot append run" in res.stderr and "resume" in res.stderr
    kept = _journal(out / "runs.jsonl")
    assert 1 <= len(kept) < 30 and (out / "runs.jsonl").stat().st_size <= limit
    assert len({r["run"] for r in kept}) == len(kept)
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    rows = _journal(out / "runs.jsonl")
    assert sorted(r["run"] for r in rows) == list(range(30))
    assert rows[: len(kept)] == kept  # the rows written before the fault are kept as they were


def test_sigint_at_random_moments_of_a_sweep_loses_and_repeats_nothing(tmp_path: Path) -> None:
    """A fault campaign: Ctrl-C (SIGINT to the whole process group, as a terminal sends it) at
    random moments of start-up and of the runs; each time the command ends as interrupted without
    a traceback, the journal holds whole rows only, and the resumed sweep has every run once."""
    import random

    sweep = write_sweep(tmp_path, runs=150, duration=20.0, grid=False)
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out", str(out), "--workers", "2", "--quiet"]
    rng = random.Random(11)
    previous: list[dict] = []
    for _ in range(4):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        time.sleep(rng.uniform(0.3, 4.0))
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        # 130: the CLI's interrupted exit; -SIGINT: ended by the signal itself, as Python ends on a
        # Ctrl-C during interpreter exit (a shell reports both as 130); 0: finished before it
        assert proc.returncode in (130, -signal.SIGINT, 0), err
        assert "Traceback" not in err, err
        rows = _journal(out / "runs.jsonl") if (out / "runs.jsonl").exists() else []
        assert len({r["run"] for r in rows}) == len(rows)
        if "interrupted:" in err:  # stopped in the sweep, not while starting ("aborted"): it says what it kept
            said = (f"interrupted: {len(rows)} of 150 runs finished, kept in {out / 'runs.jsonl'}; run the same "
                    "command again to resume") if rows else ("interrupted: 0 of 150 runs finished, none kept; run "
                                                            "the same command again to start")
            assert said in err, err
        assert rows[: len(previous)] == previous  # finished rows stay as they were
        previous = rows
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    rows = _journal(out / "runs.jsonl")
    assert sorted(r["run"] for r in rows) == list(range(150))


def test_a_second_ctrl_c_while_an_interrupted_sweep_exits_is_ignored(tmp_path: Path) -> None:
    """Ctrl-C twice (or ``timeout -s INT``, which signals the process and its group): the second
    one landed in Python's shutdown, while the stopped workers were joined, and printed an
    "Exception ignored" traceback after the command's message (3 of 6 tries); it is ignored."""
    sweep = write_sweep(tmp_path, runs=400, duration=20.0, grid=False)
    out = tmp_path / "k"
    proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out", str(out),
                             "--workers", "2", "--quiet"], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 180
        while time.time() < deadline and not ((out / "runs.jsonl").exists() and (out / "runs.jsonl").stat().st_size):
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        first = proc.stderr.readline()  # the command's message: the process is on its way out
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        proc.wait(timeout=120)
    finally:
        proc.kill()
    assert first.startswith("interrupted: ") and "run the same command again to resume" in first, first + rest
    assert proc.returncode == 130 and "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest


def test_a_second_sweep_into_the_same_folder_is_refused_and_files_get_the_umask(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, runs=200, duration=20.0, grid=False)
    out = tmp_path / "k"
    proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "sweep", str(sweep), "--out", str(out),
                             "--workers", "1", "--quiet"])
    try:
        deadline = time.time() + 180
        while time.time() < deadline and not ((out / "runs.jsonl").exists() and (out / "runs.jsonl").stat().st_size):
            time.sleep(0.05)
        with pytest.raises(bc.ConfigurationError, match="being written by another blfcontrol process"):
            bc.run_sweep(bc.load_sweep(sweep), out, workers=1)
    finally:
        proc.kill()
        proc.wait()
    small = write_sweep(tmp_path, runs=2, duration=0.2, grid=False)
    mask = os.umask(0o022)
    try:
        bc.run_sweep(bc.load_sweep(small), tmp_path / "m", workers=1)
    finally:
        os.umask(mask)
    for f in (tmp_path / "m").iterdir():
        assert f.stat().st_mode & 0o777 == 0o644, f.name


FIGURE_CASES = {
    "paper": {},
    "logged_every_10": dict(output_dt=0.01),
    "noise_delay_quantized": dict(sensor=bc.Encoder(counts_per_rev=4096, noise_std=[1e-4, 2e-4], delay_samples=2),
                                  seed=7),
    "rate_limited": dict(actuator=bc.TorqueSaturation([10.0, 3.0], rate_limit=[300.0, 100.0])),
    "pulse_and_payload": dict(disturbances=(
        bc.TorqueDisturbance(joints=(1, 2), torque=[2.0, -1.0], start=0.3005, end=0.6),
        bc.PayloadChange(time=0.4, theta=[3.8, 0.25, 0.3, 5.3, 1.1]))),
    "crossing": dict(actuator=bc.TorqueSaturation(0.5)),
    "asymmetric_crossing": dict(Delta_lower=np.deg2rad([7.0, 7.0]), Delta_upper=np.deg2rad([3.0, 7.0]),
                                e0=np.deg2rad([2.9, -2.9]), actuator=bc.TorqueSaturation(0.3)),
    "reading_rejected": dict(sensor=bc.Encoder(faults=(bc.EncoderFault(2, "dropout", 0.3, 0.35),)),
                             fault_mode="stop"),
    "cannot_start": dict(sensor=bc.Encoder(faults=(bc.EncoderFault(1, "dropout", 0.0, 1.0),)), fault_mode="stop"),
}


@pytest.mark.parametrize("late_after", [0.5, 1.0, 30.0])
@pytest.mark.parametrize("case", sorted(FIGURE_CASES))
def test_run_figures_are_the_summary_of_the_whole_run(case: str, late_after: float) -> None:
    """A sweep row's figures, computed inside the compiled sampled loop without its log, are
    exactly (==) those of summarize(simulate(...)): the same rows, the same floating-point
    operations; completed, crossing, stopped and not-started runs, a late window inside, at the
    end of and after the run."""
    from blfcontrol.analysis import figure_keys
    from blfcontrol.simulate import run_figures

    sc = bc.load_scenario("paper_sampled").replace(duration=1.0, **FIGURE_CASES[case])
    got = run_figures(sc, late_after=late_after)
    s = bc.summarize(bc.simulate(sc), late_after=late_after)
    assert list(got) == list(figure_keys())
    assert got == {k: s[k] for k in figure_keys()}
    # and the cases are what they are named for
    if case.endswith("crossing"):
        assert got["n_crossings"] > 0 and not got["constraint_held"]
    elif case in ("reading_rejected", "cannot_start"):
        assert got["status"].startswith("stopped at t = ") and not got["constraint_held"]
    else:
        assert got["status"] == "completed" and got["constraint_held"]


def test_run_figures_raise_in_strict_mode_as_the_run_does() -> None:
    from blfcontrol.simulate import run_figures

    sc = bc.load_scenario("paper_sampled").replace(duration=1.0, strict=True, actuator=bc.TorqueSaturation(0.5))
    with pytest.raises(bc.BoundViolationError) as whole:
        bc.simulate(sc)
    with pytest.raises(bc.BoundViolationError) as figures:
        run_figures(sc)
    assert str(figures.value) == str(whole.value)


def test_run_figures_on_a_mujoco_plant_stepped_in_the_loop() -> None:
    from blfcontrol.analysis import figure_keys
    from blfcontrol.simulate import run_figures

    sc = bc.load_scenario("ur5_mujoco").replace(duration=0.2)
    got = run_figures(sc, late_after=0.1)
    r = bc.simulate(sc)
    assert r.meta["sampling"]["mujoco"]["stepped"] == "compiled"
    s = bc.summarize(r, late_after=0.1)
    assert got == {k: s[k] for k in figure_keys()}


def test_interrupts_are_held_while_a_finished_sweep_writes_its_table_and_summary() -> None:
    """Ctrl-C or SIGTERM during the last writes (a first import of matplotlib's C extensions
    there aborted the process) lands after them, at the handler that was in place."""
    from blfcontrol.report import held_interrupts

    got: list[int] = []
    old = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt):
            with held_interrupts():
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # a signal is handled between bytecodes: none may reach here
                assert got == []
                done = True
        assert done and got == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, old)
