"""Fault campaign: inject faults into runs and sweeps and count what survived and what was lost.

Each case runs through the public API and writes its outputs with ``write_report`` (what
``blfcontrol run`` does); a case *survives* when its outputs load back, hold only finite numbers,
and either the run completed or its summary says where and why it stopped. A case is *lost* when
it raised, wrote nothing, or wrote something that does not load. Then sweeps are killed with
SIGKILL part-way, several times, and resumed with the same command; their final table is compared
with an uninterrupted sweep's: a run is lost if it is missing or differs.

Run: ``python examples/fault_campaign.py`` (about a minute).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import blfcontrol as bc
from blfcontrol.report import write_report


class _NaNAfter(bc.TwoLinkArm):
    """The paper's arm whose dynamics turn NaN once q_1 > 0.5 rad (a plant that blows up)."""

    def forward_dynamics(self, q, dq, tau):  # noqa: ANN001, ANN201
        out = super().forward_dynamics(q, dq, tau)
        return out * np.nan if q[0] > 0.5 else out


def cases() -> list[tuple[str, bc.Scenario]]:
    sampled = bc.load_scenario("paper_sampled").replace(duration=4.0)
    paper = bc.load_scenario("paper").replace(duration=4.0)
    out = []
    for mode in ("stop", "safe"):
        for joint in (1, 2):
            for start in (0.0, 0.5, 2.0):
                for kind, length in (("dropout", 0.05), ("dropout", 1.0), ("stuck", 0.2)):
                    f = bc.EncoderFault(joint, kind, start, start + length)
                    out.append((f"{kind} {length:g} s, joint {joint}, t = {start:g} s, {mode}",
                                sampled.replace(sensor=bc.Encoder(faults=(f,)), fault_mode=mode)))
        both = (bc.EncoderFault(1, "dropout", 1.0, 1.1), bc.EncoderFault(2, "stuck", 1.05, 1.3))
        out.append((f"dropout + stuck on both joints, {mode}", sampled.replace(sensor=bc.Encoder(faults=both),
                                                                               fault_mode=mode)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bc.GainConditionWarning)
        stiff = paper.replace(controller=paper.controller.replace(k=[1e9, 1e9]))
        weak = bc.Scenario(robot=bc.TwoLinkArm([0.075, 0.05, 0.0, 0.0, 0.0]), trajectory=bc.paper_trajectory(),
                           Delta=np.deg2rad([1.0, 1.0]), duration=3.0,
                           controller=bc.BLFSpec(K=np.deg2rad(1.0) ** 2, k=1.0, Gamma=0.01))
    out += [
        ("plant turns NaN, continuous", paper.replace(robot=_NaNAfter(paper.robot.theta))),
        ("plant turns NaN, sampled", sampled.replace(robot=_NaNAfter(paper.robot.theta))),
        ("solver stalls (k = 1e9), compiled path", stiff),
        ("bound reached in continuous time", weak),
        ("torque limit 0.5 N m: bound crossed, sampled", sampled.replace(actuator=bc.TorqueSaturation(0.5))),
        ("encoder noise 1e-2 rad", sampled.replace(sensor=bc.Encoder(noise_std=1e-2))),
        ("measurement delay 20 samples", sampled.replace(sensor=bc.Encoder(delay_samples=20))),
        ("torque pulse 50 N m", sampled.replace(disturbances=(
            bc.TorqueDisturbance(joints=(1, 2), torque=[50.0, 50.0], start=1.0, end=1.05),))),
    ]
    return out


def run_case(sc: bc.Scenario, folder: Path) -> tuple[str, str]:
    """('completed' | 'stopped' | 'lost', detail)."""
    try:
        r = bc.simulate(sc)
        summary = write_report(r, folder, scenario=sc)
        back = bc.load_result(folder / "result.npz")
        on_disk = json.loads((folder / "summary.json").read_text())
    except Exception as exc:  # noqa: BLE001 -- counting every way a case can be lost
        return "lost", f"{type(exc).__name__}: {exc}"
    finite = all(np.all(np.isfinite(getattr(back, k))) for k in ("t", "q", "dq", "e", "e_f", "theta_hat", "tau"))
    if not finite or back.t.size == 0 or on_disk["status"] != summary["status"]:
        return "lost", "outputs incomplete or non-finite"
    if back.completed:
        return "completed", f"bound held: {on_disk['constraint_held']}"
    return "stopped", back.status


SWEEP = """
[sweep]
base = "base.toml"
runs = 160
seed = 3

[[sweep.random]]
key = "initial.error"
kind = "fraction_of_bound"
low = -0.9
high = 0.9
"""


def sweep_with_kills(tmp: Path, kills: int) -> tuple[int, int, int]:
    """(runs, kills done, runs lost or changed) for a sweep SIGKILLed ``kills`` times."""
    base = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    (tmp / "base.toml").write_text(base.replace("duration_s = 60.0", "duration_s = 20.0"))
    (tmp / "sw.toml").write_text(SWEEP)
    cmd = [sys.executable, "-m", "blfcontrol.cli", "sweep", str(tmp / "sw.toml"), "--workers", "2", "--quiet"]
    subprocess.run([*cmd, "--out", str(tmp / "whole")], check=True, capture_output=True)
    done = 0
    for _ in range(kills):
        p = subprocess.Popen([*cmd, "--out", str(tmp / "killed")], start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        journal = tmp / "killed" / "runs.jsonl"
        target = (journal.read_text().count("\n") if journal.exists() else 0) + 25
        while p.poll() is None and (not journal.exists() or journal.read_text().count("\n") < target):
            time.sleep(0.05)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)  # the whole process group: the CLI and its workers
            done += 1
        p.wait()
    subprocess.run([*cmd, "--out", str(tmp / "killed")], check=True, capture_output=True)

    def table(name: str) -> dict[int, dict]:
        import csv

        with (tmp / name / "runs.csv").open() as fh:
            return {int(r["run"]): {k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)}

    whole, killed = table("whole"), table("killed")
    lost = sum(1 for i, row in whole.items() if killed.get(i) != row)
    return len(whole), done, lost


def main() -> None:
    bc.simulate(bc.load_scenario("paper_sampled").replace(duration=0.01))  # compile first
    tally = {"completed": 0, "stopped": 0, "lost": 0}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        all_cases = cases()
        for i, (name, sc) in enumerate(all_cases):
            outcome, detail = run_case(sc, tmp / f"case{i}")
            tally[outcome] += 1
            print(f"{outcome:>9}  {name:<48} {detail[:110]}")
        print(f"\n{len(all_cases)} fault cases: {tally['completed']} completed, {tally['stopped']} stopped with the "
              f"partial result and the reason saved, {tally['lost']} lost")
        runs, kills, lost = sweep_with_kills(tmp, kills=3)
        print(f"sweep of {runs} runs SIGKILLed {kills} times and resumed: {lost} runs lost or changed "
              "against the uninterrupted sweep")


if __name__ == "__main__":
    main()
