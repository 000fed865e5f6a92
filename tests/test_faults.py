"""Faults at run time: encoder dropouts and stuck readings, stop and safe modes, partial results."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import blfcontrol as bc


def sampled(duration: float = 2.0) -> bc.Scenario:
    return bc.load_scenario("paper_sampled").replace(duration=duration)


def test_dropout_stops_the_run_with_the_reason_and_a_partial_result() -> None:
    sc = sampled().replace(sensor=bc.Encoder(faults=(bc.EncoderFault(2, "dropout", 1.0, 1.05),)))
    r = bc.simulate(sc)
    assert r.meta["status"].startswith("stopped at t = 1 s") and "joint 2" in r.meta["status"]
    assert r.t[-1] < 1.0 and r.t.size == 1000  # everything before the fault is kept
    for name in ("q", "e", "e_f", "theta_hat", "tau"):
        assert np.all(np.isfinite(getattr(r, name))), name
    s = bc.summarize(r)
    assert s["constraint_held"] is False and s["faults"][0]["t"] == 1.0


def test_safe_mode_holds_the_torque_and_records_every_event() -> None:
    fault = bc.EncoderFault(2, "dropout", 1.0, 1.05)
    r = bc.simulate(sampled().replace(sensor=bc.Encoder(faults=(fault,)), fault_mode="safe"))
    assert r.meta["status"] == "completed" and len(r.meta["faults"]) == 50  # 50 samples in 50 ms
    during = (r.t >= 1.0) & (r.t < 1.05)
    np.testing.assert_array_equal(r.tau_cmd[during], np.repeat(r.tau_cmd[r.t < 1.0][-1:], during.sum(), axis=0))
    # the controller's state was not corrupted: it resumes and still holds the bound
    assert bc.summarize(r)["constraint_held"]
    clean = bc.simulate(sampled())
    assert np.abs(r.e - clean.e).max() < np.deg2rad(0.5)


def test_stuck_encoder_is_a_silent_fault_that_the_crossing_record_exposes() -> None:
    r = bc.simulate(sampled(3.0).replace(sensor=bc.Encoder(faults=(bc.EncoderFault(1, "stuck", 1.0),))))
    assert r.meta["status"] == "completed"  # nothing non-finite: the controller cannot tell
    # joint 1's reading freezes while q_d moves on: the loop drives both joints off the bound
    assert {c["joint"] for c in r.meta["crossings"]} == {1, 2}
    assert max(c["peak_deg"] for c in r.meta["crossings"] if c["joint"] == 1) > 5.0


def test_cli_writes_the_partial_result_and_exits_4(tmp_path: Path) -> None:
    text = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    text = text.replace("duration_s = 60.0", "duration_s = 2.0")
    text += '\n[sensor]\n[[sensor.faults]]\njoint = 1\nkind = "dropout"\nstart_s = 0.5\nend_s = 0.6\n'
    (tmp_path / "f.toml").write_text(text)
    res = subprocess.run([sys.executable, "-m", "blfcontrol.cli", "run", str(tmp_path / "f.toml"), "--out",
                          str(tmp_path / "o"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 4 and "stopped at t = 0.5 s" in res.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"].startswith("stopped at t = 0.5 s") and summary["faults"]
    assert bc.load_result(tmp_path / "o" / "result.npz").t[-1] < 0.5
    again = bc.load_scenario(tmp_path / "o" / "scenario.toml")
    assert again.sensor.faults == (bc.EncoderFault(1, "dropout", 0.5, 0.6),)
