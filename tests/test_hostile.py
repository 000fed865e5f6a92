"""Hostile inputs: one test per finding of a hostile probe, each saying what the probe did and what
must happen instead. A new probe's findings are added here, under the class they belong to.

Classes: data loss (a user's file deleted or overwritten), torn (a set of files left half
written), silent-wrong (a result that says something other than what ran), hangs (cost growing
faster than the work), tracebacks (an error that is not the package's one line).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import blfcontrol as bc
from blfcontrol.report import MANIFEST, check_output_folder, output_folder


def run_cli(*args: str, **kw) -> subprocess.CompletedProcess[str]:  # noqa: ANN003
    return subprocess.run([sys.executable, "-m", "blfcontrol.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` and its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def tiny_sweep(tmp: Path) -> Path:
    """A sweep file of two short sampled runs of the paper's arm."""
    base = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    (tmp / "base.toml").write_text(base.replace("duration_s = 60.0", "duration_s = 0.05"))
    f = tmp / "sweep.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nruns = 2\nseed = 1\nlate_after_s = 0.025\n')
    return f


def a_run_folder(out: Path) -> Path:
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 1}')
    return out


# --- data loss: blfcontrol replaces or deletes only what it wrote (its manifest says what) -------------

def test_a_run_into_a_sweeps_folder_is_refused_and_the_sweep_kept(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    bc.sweep(tiny_sweep(tmp_path), out, workers=1)
    before = snapshot(out)
    assert {"runs.jsonl", "sweep.json", "runs.csv", MANIFEST} <= set(before)
    for kind in ("run", "compare"):
        with pytest.raises(bc.ConfigurationError, match="holds a sweep's output"):
            check_output_folder(out, kind)
    res = run_cli("run", "paper", "--duration", "0.05", "--out", str(out), "--quiet")
    assert res.returncode == 2 and "holds a sweep's output" in res.stderr, res.stderr
    assert snapshot(out) == before
    runs = json.loads((out / "summary.json").read_text())["runs"]
    bc.sweep(tiny_sweep(tmp_path), out, workers=1)  # the sweep itself resumes there (nothing left to run)
    assert json.loads((out / "summary.json").read_text())["runs"] == runs >= 1


def test_a_users_file_beside_an_output_is_never_deleted(tmp_path: Path) -> None:
    out = a_run_folder(tmp_path / "out")
    (out / "thesis.tex").write_text("three years of work")
    with pytest.raises(bc.ConfigurationError, match=r"did not write there \(thesis.tex\)"):
        check_output_folder(out)
    res = run_cli("run", "paper", "--duration", "0.05", "--out", str(out), "--quiet")
    assert res.returncode == 2 and "thesis.tex" in res.stderr, res.stderr
    assert (out / "thesis.tex").read_text() == "three years of work"
    # a folder with a summary.json but no manifest (the user's, or an older version's output)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("{}")
    (mine / "thesis.tex").write_text("x")
    with pytest.raises(bc.ConfigurationError, match="earlier blfcontrol version"):
        check_output_folder(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["summary.json", "thesis.tex"]


def test_a_file_put_in_the_folder_while_the_output_is_written_stops_the_replacement(tmp_path: Path) -> None:
    out = a_run_folder(tmp_path / "out")
    with pytest.raises(bc.ConfigurationError, match="notes.txt"), output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 2}')
        (out / "notes.txt").write_text("written meanwhile")
    assert (out / "notes.txt").read_text() == "written meanwhile"
    assert json.loads((out / "summary.json").read_text()) == {"run": 1}  # the old set, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the staging folder removed


def test_a_sweep_refuses_a_users_folder_and_a_runs_folder(tmp_path: Path) -> None:
    user = tmp_path / "user"
    user.mkdir()
    (user / "runs.csv").write_text("my,own,table\n")
    run_folder = a_run_folder(tmp_path / "run")
    before = {f: snapshot(f) for f in (user, run_folder)}
    spec = tiny_sweep(tmp_path)
    with pytest.raises(bc.ConfigurationError, match="did not write"):
        bc.sweep(spec, user, workers=1)
    with pytest.raises(bc.ConfigurationError, match="holds a run's output"):
        bc.sweep(spec, run_folder, workers=1)
    res = run_cli("sweep", str(spec), "--out", str(user), "--quiet")
    assert res.returncode == 2 and "runs.csv" in res.stderr, res.stderr
    assert {f: snapshot(f) for f in (user, run_folder)} == before


def test_symlink_working_folder_and_unwritable_out_are_refused_before_the_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    with pytest.raises(bc.ConfigurationError, match="symbolic link"):
        check_output_folder(link)
    assert link.is_symlink()
    monkeypatch.chdir(target)
    for here in (".", str(tmp_path)):
        with pytest.raises(bc.ConfigurationError, match="the folder you are working in"):
            check_output_folder(here)
    if os.geteuid() != 0:  # root writes into a read-only folder all the same
        ro = a_run_folder(tmp_path / "ro")
        ro.chmod(0o555)
        try:
            with pytest.raises(bc.ConfigurationError, match="cannot write in"):
                check_output_folder(ro)
        finally:
            ro.chmod(0o755)


# --- torn: one output's staging is never another's leftover --------------------------------------------

def test_writing_res_leaves_the_live_staging_of_res_v2_alone(tmp_path: Path) -> None:
    with output_folder(tmp_path / "res.v2") as tmp_v2:
        (tmp_v2 / "result.npz").write_bytes(b"v2")
        with output_folder(tmp_path / "res") as tmp_res:  # cleans up what a killed writer of res left
            (tmp_res / "result.npz").write_bytes(b"res")
        assert (tmp_v2 / "result.npz").read_bytes() == b"v2"
    assert (tmp_path / "res.v2" / "result.npz").read_bytes() == b"v2"
    assert (tmp_path / "res" / "result.npz").read_bytes() == b"res"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "res.v2"]
