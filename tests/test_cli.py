"""The command line as a user runs it: real processes, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import blfcontrol as bc


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "blfcontrol.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_short_run_writes_outputs(tmp_path: Path) -> None:
    out = tmp_path / "nested" / "out"
    res = run_cli("run", "paper", "--out", str(out), "--duration", "2")
    assert res.returncode == 0, res.stderr
    assert "max |e| [deg]" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] == 2.0
    assert summary["max_abs_error_after_30s_deg"] is None  # no sample after 30 s in a 2 s run
    loaded = bc.load_result(out / "result.npz")
    assert loaded.t[-1] == 2.0 and loaded.parameter_names == ("p1", "p2", "p3", "fd1", "fd2")
    assert loaded.meta["scenario"] == "paper"
    assert not list(out.glob("*.tmp"))  # atomic writes leave no temporaries


def test_unknown_scenario_is_one_line(tmp_path: Path) -> None:
    res = run_cli("run", "no-such-scenario", "--out", str(tmp_path))
    assert res.returncode == 2
    assert "unknown scenario 'no-such-scenario'" in res.stderr
    assert "Traceback" not in res.stderr


def test_bad_duration_is_one_line_and_debug_shows_traceback(tmp_path: Path) -> None:
    res = run_cli("run", "paper", "--out", str(tmp_path), "--duration", "-3")
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == ["error: duration must be > 0, got -3.0"]
    res = run_cli("--debug", "run", "paper", "--out", str(tmp_path), "--duration", "-3")
    assert res.returncode != 0 and "Traceback" in res.stderr


def test_out_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("keep me")
    res = run_cli("run", "paper", "--out", str(f), "--duration", "1")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f.read_text() == "keep me"


def test_version() -> None:
    res = run_cli("--version")
    assert res.returncode == 0 and bc.__version__ in res.stdout


def test_result_roundtrip(short_run: bc.SimResult, tmp_path: Path) -> None:
    p = short_run.save(tmp_path / "r.npz")
    back = bc.load_result(p)
    for name, arr in short_run.arrays().items():
        np.testing.assert_array_equal(getattr(back, name), arr, err_msg=name)
    assert back.meta == json.loads(json.dumps(short_run.meta))


def test_load_result_rejects_other_files(tmp_path: Path) -> None:
    import pytest

    with pytest.raises(bc.ConfigurationError, match="does not exist"):
        bc.load_result(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.arange(3))
    with pytest.raises(bc.ConfigurationError, match="not a blfcontrol result"):
        bc.load_result(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(bc.ConfigurationError, match="cannot read"):
        bc.load_result(tmp_path / "junk.npz")
