"""The paper's simulation, reproduced by ``blfcontrol run paper``, and its claims checked."""

from __future__ import annotations

import numpy as np
import pytest

import blfcontrol as bc


def test_files_and_summary_keys(paper_run: tuple) -> None:
    summary, arrays, out = paper_run
    assert (out / "figure.png").stat().st_size > 50_000
    for key in ("constraint_deg", "max_abs_error_deg", "late_max_abs_error_deg", "late_after_s", "constraint_held",
                "theta_hat_final", "max_abs_torque", "duration_s", "wall_time_s"):
        assert key in summary, key
    for key in ("t", "q", "dq", "q_d", "e", "e_f", "theta_hat", "tau_cmd", "tau", "K_e", "lyapunov"):
        assert key in arrays, key
    N = arrays["t"].size
    assert N == 60001 and arrays["t"][-1] == 60.0
    assert arrays["q"].shape == (N, 2) and arrays["theta_hat"].shape == (N, 5) and arrays["lyapunov"].shape == (N,)
    assert summary["status"] == "completed"


def test_summary_agrees_with_arrays(paper_run: tuple) -> None:
    summary, a, _ = paper_run
    np.testing.assert_allclose(summary["max_abs_error_deg"], np.rad2deg(np.abs(a["e"]).max(0)), rtol=1e-14)
    late = a["t"] >= 30.0
    np.testing.assert_allclose(summary["late_max_abs_error_deg"], np.rad2deg(np.abs(a["e"][late]).max(0)), rtol=1e-14)
    np.testing.assert_allclose(summary["theta_hat_final"], a["theta_hat"][-1], rtol=1e-14)
    np.testing.assert_allclose(a["e"], a["q_d"] - a["q"], rtol=0, atol=1e-15)


def test_claim_error_inside_bound(paper_run: tuple) -> None:
    summary, a, _ = paper_run
    assert np.all(np.abs(a["e"]) < np.deg2rad(7.0))
    assert summary["constraint_held"] is True
    assert summary["constraint_deg"] == pytest.approx([7.0, 7.0])


def test_claim_late_error_below_005_deg(paper_run: tuple) -> None:
    _, a, _ = paper_run
    late = a["t"] >= 30.0
    assert np.all(np.rad2deg(np.abs(a["e"][late])) < 0.05)


def test_claim_torque_within_limit(paper_run: tuple) -> None:
    _, a, _ = paper_run
    assert np.all(np.abs(a["tau"]) <= 10.0)
    np.testing.assert_array_equal(a["tau"], np.clip(a["tau_cmd"], -10.0, 10.0))


def test_claim_estimates_settle(paper_run: tuple) -> None:
    summary, a, _ = paper_run
    assert summary["paper_claims"]["estimates_settle"] is True
    last = a["t"] >= 50.0
    drift = np.ptp(a["theta_hat"][last], axis=0)
    assert np.all(drift <= 0.01 * np.maximum(np.abs(a["theta_hat"][-1]), 1e-3))
    assert all(summary["paper_claims"].values()), summary["paper_claims"]


def test_halving_tolerances_changes_max_error_by_less_than_1e6() -> None:
    """The reference path's default tolerances are converged: rtol/2 and atol/2 move max |e| by
    < 1e-6 rad (the compiled path's are tighter still, and it agrees with the reference to 1e-9:
    tests/test_fast.py)."""
    default = bc.SolverOptions()
    sc = bc.paper_scenario()
    a = bc.simulate(sc, fast=False)
    r = bc.simulate(sc.replace(solver=bc.SolverOptions(rtol=default.rtol / 2, atol=default.atol / 2)), fast=False)
    assert a.meta["solver"]["path"] == "reference"
    assert np.max(np.abs(np.abs(r.e).max(0) - np.abs(a.e).max(0))) < 1e-6
    # and the whole time series moves by no more than that either
    assert np.max(np.abs(r.e - a.e)) < 1e-6


def test_the_torque_claim_is_judged_on_the_commanded_torque(paper_run: tuple) -> None:
    """The applied torque is clipped to the limit, so judged on it the claim could not fail."""
    summary, _, _ = paper_run
    assert summary["paper_claims"]["torque_within_limit"] is True  # 8.19 N*m commanded, 10 N*m allowed
    saturated = {**summary, "max_abs_torque_cmd": [31.0, 2.0], "max_abs_torque": [10.0, 2.0]}
    assert bc.check_claims(saturated)["torque_within_limit"] is False


def test_the_readme_shows_what_run_paper_prints(tmp_path) -> None:  # noqa: ANN001
    """The Quick start's table is ``blfcontrol run paper``'s output to the digit (only the wall
    time of the simulation, which is the machine's, is left out of the comparison)."""
    import re
    from pathlib import Path

    from click.testing import CliRunner

    from blfcontrol.cli import cli

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    quick = readme[readme.index("## Quick start"):readme.index("## The paper's simulation")]
    blocks = re.findall(r"```[a-z]*\n(.*?)\n```", quick, flags=re.S)
    (shown,) = [b for b in blocks if "bound Delta [deg]" in b]
    res = CliRunner().invoke(cli, ["run", "paper", "--out", str(tmp_path / "out"), "--no-figure"])
    assert res.exit_code == 0, res.output

    def table(text: str) -> list[str]:
        lines = [ln.rstrip() for ln in text.splitlines()]
        start = next(i for i, ln in enumerate(lines) if "joint 1" in ln)
        end = next(i for i, ln in enumerate(lines) if ln.startswith("paper's claims"))
        return [re.sub(r"simulated 60 s in [0-9.]+ s", "simulated 60 s in ? s", ln) for ln in lines[start:end + 1]]

    assert table(res.stdout) == table(shown)


def test_the_claims_are_checked_for_the_papers_setting_whatever_its_name(tmp_path) -> None:  # noqa: ANN001
    """The claims line follows the setting, not a name prefix: the paper under another name and
    the paper sampled with 16-bit encoders are checked; a tighter bound or other gains are not."""
    import json

    from click.testing import CliRunner

    from blfcontrol.cli import cli
    from blfcontrol.scenario_file import load_scenario
    from blfcontrol.scenarios import is_paper_setting

    assert is_paper_setting(load_scenario("paper_encoder16")) and is_paper_setting(load_scenario("paper_sampled"))
    assert not is_paper_setting(load_scenario("paper", overrides={"bound.Delta_deg": 6.9}))
    assert not is_paper_setting(load_scenario("paper", overrides={"controller.k": [80.0, 21.0]}))
    assert not is_paper_setting(load_scenario("paper", overrides={"duration_s": 20.0}))  # the late claim needs 30 s
    for sets, checked in ((["--set", "name=mine"], True), (["--set", "bound.Delta_deg=6.9"], False)):
        out = tmp_path / str(checked)
        res = CliRunner().invoke(cli, ["run", "paper", "--out", str(out), "--no-figure", *sets])
        assert res.exit_code == 0, res.output
        summary = json.loads((out / "summary.json").read_text())
        assert ("paper_claims" in summary) is checked and ("paper's claims" in res.stdout) is checked
        assert "constraint held: yes (margin " in res.stdout
