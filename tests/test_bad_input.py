"""Bad input, everywhere a user can give it: one table of cases over the Python API, scenario
and sweep files, and the command line.

Each case names the substrings its error must contain: the setting (argument, key path or flag),
the offending value, and the fix (what is accepted instead). A case passes only when the error is
of the stated type and every substring is in its message; CLI cases must also exit with status 2
and print exactly one line (no traceback).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

import blfcontrol as bc
from blfcontrol.cli import main
from blfcontrol.models.urdf import PinocchioArm, two_link_urdf
from blfcontrol.scenario import SolverOptions
from blfcontrol.scenario_file import BUNDLED_DIR

PAPER = tomllib.loads((BUNDLED_DIR / "paper.toml").read_text())
SAMPLED = tomllib.loads((BUNDLED_DIR / "paper_sampled.toml").read_text())


@dataclass(frozen=True)
class Case:
    id: str
    action: Callable[[Path], Any]
    needles: tuple[str, ...]
    error: type[Exception] = bc.ConfigurationError


def _paper() -> bc.Scenario:
    return bc.load_scenario("paper")


def _blf(**changes: Any) -> bc.Scenario:
    sc = _paper()
    return sc.replace(controller=sc.controller.replace(**changes))


def _rt_step(q: Any, t: float = 1e-3, fast: bool | None = None) -> Any:
    sc = _paper()
    rt = sc.build_controller().realtime(fast=fast)
    rt.reset(0.0, sc.initial_state()[0])
    return rt.step(t, q)


def _write(tmp: Path, data: dict[str, Any] | str, name: str = "s.toml") -> Path:
    p = tmp / name
    p.write_text(data if isinstance(data, str) else tomli_w.dumps(data))
    return p


def _edit(base: dict[str, Any], **sections: dict[str, Any] | None) -> dict[str, Any]:
    """A copy of ``base`` with ``section={key: value}`` merged in (``None`` deletes a key)."""
    d = copy.deepcopy(base)
    for sec, kv in sections.items():
        if sec == "top":
            target = d
        else:
            target = d.setdefault(sec, {})
        for k, v in (kv or {}).items():
            if v is None:
                target.pop(k, None)
            else:
                target[k] = v
    return d


def _file(**sections: Any) -> Callable[[Path], Any]:
    base = sections.pop("_base", PAPER)
    return lambda tmp: bc.load_scenario(_write(tmp, _edit(base, **sections)))


def _bad_urdf(tmp: Path) -> Any:
    (tmp / "arm.urdf").write_text("<robot name='x'><link name='a'>")  # truncated XML
    return bc.load_scenario(_write(tmp, _edit(PAPER, robot={"model": "urdf", "urdf": "arm.urdf", "theta": None})))


def _urdf_outside_root(tmp: Path) -> Any:
    root = tmp / "root"
    root.mkdir()
    (tmp / "arm.urdf").write_text("<robot name='x'/>")
    p = _write(root, _edit(PAPER, robot={"model": "urdf", "urdf": "../arm.urdf", "theta": None}))
    return bc.load_scenario(p, root=root)


def _sweep(tmp: Path, sweep: dict[str, Any]) -> Any:
    return bc.load_sweep(_write(tmp, {"sweep": sweep}, "sw.toml"))


API_CASES = [
    Case("theta wrong length", lambda tmp: bc.TwoLinkArm([1.0, 2.0, 3.0]), ("theta", "5 entries", "got 3")),
    Case("theta NaN", lambda tmp: bc.TwoLinkArm([3.4, np.nan, 0.2, 5.3, 1.1]), ("theta[2]", "nan", "finite")),
    Case("theta: inertia not positive definite",
         lambda tmp: bc.TwoLinkArm([0.2, 0.196, 0.5, 1.0, 1.0]), ("theta", "0.5", "(p1 - p2) * p2 > p3^2")),
    Case("negative friction", lambda tmp: bc.TwoLinkArm([3.473, 0.196, 0.242, -1.0, 1.1]),
         ("fd1, fd2", "-1.0", ">= 0")),
    Case("Delta in degrees where radians are expected", lambda tmp: _paper().replace(Delta=[7.0, 7.0]),
         ("Delta[1]", "7 rad", "0.122173 rad", "Delta_deg")),
    Case("Delta infinite", lambda tmp: _paper().replace(Delta=[np.inf, 0.1]), ("Delta[1]", "inf", "finite")),
    Case("Delta negative", lambda tmp: _paper().replace(Delta=[0.1, -0.1]), ("Delta[2]", "-0.1", "> 0")),
    Case("Delta wrong shape", lambda tmp: _paper().replace(Delta=np.full((2, 2), 0.1)),
         ("Delta", "(2, 2)", "shape (2,)")),
    Case("trajectory starts outside the bound", lambda tmp: _paper().replace(e0=[0.0, 0.13]),
         ("joint 2", "7.448 deg", "enlarge Delta or start closer to q_d(0)")),
    Case("barrier direct: e0 outside", lambda tmp: bc.BLFController(
        model=bc.TwoLinkArm(), trajectory=bc.paper_trajectory(), barrier=bc.LogBarrier(Delta=[0.1, 0.1], K=2.0),
        k=[80.0, 20.0], Gamma=1.0).realtime().reset(0.0, [0.5, 0.0]), ("joint 1", "on or outside", "enlarge Delta")),
    Case("K negative", lambda tmp: _blf(K=[2.0, -2.0]), ("K[2]", "-2.0", "> 0")),
    Case("K wrong length", lambda tmp: _blf(K=[2.0, 2.0, 2.0]), ("K", "2 entries", "got 3")),
    Case("k boolean", lambda tmp: _blf(k=True), ("k", "boolean", "numeric")),
    Case("Gamma not symmetric", lambda tmp: _blf(Gamma=np.eye(5) + np.triu(np.ones((5, 5)), 1)),
         ("Gamma", "symmetric", "(G + G.T)/2")),
    Case("Gamma indefinite", lambda tmp: _blf(Gamma=np.diag([1.0, 1.0, -1.0, 1.0, 1.0])),
         ("Gamma", "smallest eigenvalue is -1", "positive definite")),
    Case("Gamma wrong size", lambda tmp: _blf(Gamma=np.eye(2)), ("Gamma", "(5, 5)", "(2, 2)")),
    Case("theta_hat0 wrong length", lambda tmp: _blf(theta_hat0=[1.0, 2.0]), ("theta_hat0", "5 entries", "got 2")),
    Case("duration zero", lambda tmp: _paper().replace(duration=0.0), ("duration", "0.0", "> 0")),
    # 1e300 s with 10 output rows: the solver ran on for ever
    Case("continuous run too long", lambda tmp: _paper().replace(duration=1e300, output_dt=1e299),
         ("duration", "1e+300", "1e+07")),
    Case("rtol below double precision", lambda tmp: SolverOptions(rtol=1e-20), ("rtol", "1e-20", ">= 1e-13")),
    # rtol = 1e300 ended in lu_factor's or brentq's ValueError; atol = 1e-300 in a ZeroDivisionError
    # of the compiled pairs and a reference LSODA that never returned
    Case("rtol of 100 % or more", lambda tmp: SolverOptions(rtol=1e300, atol=1e300), ("rtol", "1e+300", "< 1")),
    Case("atol below what the step control can use", lambda tmp: SolverOptions(rtol=1e-13, atol=1e-300),
         ("atol", "1e-300", ">= 1e-20")),
    Case("Delta so small its barrier gain overflows", lambda tmp: _paper().replace(Delta=1e-300, e0=0.0),
         ("Delta[1]", "1e-300", "too small", "radians")),
    # max_step = 5e-324 ended in lu_factor's ValueError (BDF, Radau) or a run that never returned (LSODA)
    Case("max_step not above the stall step", lambda tmp: SolverOptions(max_step=1e-9),
         ("max_step", "1e-09", "stall_step", "1e-07")),
    Case("stall step too small to fire", lambda tmp: SolverOptions(max_step=1e-3, stall_step=1e-300),
         ("stall_step", "1e-300", ">= 1e-15")),
    Case("unknown solver", lambda tmp: SolverOptions(method="euler"), ("method", "'euler'", "DOP853")),
    Case("output_dt not a multiple of the period",
         lambda tmp: _paper().replace(mode="sampled", output_dt=0.0015), ("output_dt", "0.0015", "multiple")),
    Case("contradictory: MuJoCo plant in continuous mode", lambda tmp: _paper().replace(plant="mujoco"),
         ("plant = 'mujoco'", "mode = 'sampled'")),
    Case("contradictory: rate limit in continuous mode", lambda tmp: _paper().replace(
        actuator=bc.TorqueSaturation(limit=10.0, rate_limit=1e3)), ("rate_limit", "mode = 'sampled'")),
    Case("trajectory with 3 joints for a 2-joint arm", lambda tmp: _paper().replace(
        trajectory=bc.SmoothStartSinusoid(amplitude=[0.1, 0.1, 0.1])), ("trajectory has 3 joints", "robot has 2")),
    Case("encoder resolution", lambda tmp: bc.Encoder(counts_per_rev=1), ("counts_per_rev", "got 1", "65536")),
    Case("torque limit negative", lambda tmp: bc.TorqueSaturation(limit=-1.0), ("torque limit", "-1.0", "> 0")),
    Case("URDF does not exist", lambda tmp: PinocchioArm(tmp / "nope.urdf"), ("URDF file", "nope.urdf", "does not exist")),
    Case("measurement NaN (compiled)", lambda tmp: _rt_step([np.nan, 0.0]),
         ("joint 1", "nan", "state is unchanged"), bc.MeasurementError),
    Case("measurement NaN (reference)", lambda tmp: _rt_step([0.0, np.inf], fast=False),
         ("joint 2", "inf"), bc.MeasurementError),
    Case("measurement wrong shape", lambda tmp: _rt_step([0.0, 0.0, 0.0]), ("q", "(2,)", "(3,)"),
         bc.MeasurementError),
    Case("time going backwards", lambda tmp: _rt_step([0.0, 0.0], t=-1.0, fast=False),
         ("step time t = -1", "time must not decrease")),
    Case("result file missing", lambda tmp: bc.load_result(tmp / "none.npz"), ("result file", "none.npz", "does not exist")),
    # sizes, refused before anything is allocated (scenario.SIZE_LIMITS)
    Case("duration 1e9 s", lambda tmp: _paper().replace(duration=1e9), ("1e+12 rows", "limit of 2e+07", "raise output_dt")),
    Case("output step 1e-9 s", lambda tmp: _paper().replace(output_dt=1e-9), ("6e+10 rows", "raise output_dt")),
    Case("sampled run shorter than a sample", lambda tmp: _paper().replace(mode="sampled", duration=2.5, rate_hz=1e-3),
         ("shorter than one sample period", "1000 s")),
    Case("encoder delay longer than the run", lambda tmp: _paper().replace(
        mode="sampled", sensor=bc.Encoder(delay_samples=10**9)), ("delay of 1000000000 samples", "60000 samples")),
    Case("substeps 1e6", lambda tmp: _paper().replace(mode="sampled", substeps=10**6), ("substeps = 1000000", "10000")),
    Case("URDF with no movable joint", lambda tmp: PinocchioArm(two_link_urdf(), locked_joints=["joint1", "joint2"]),
         ("no movable joint",)),
    Case("coulomb eps zero", lambda tmp: PinocchioArm(two_link_urdf(), terms=["coulomb"], coulomb_eps=0.0),
         ("coulomb_eps", "> 0")),
]

FILE_CASES = [
    Case("bare Delta is ambiguous", _file(bound={"Delta": 7.0, "Delta_deg": None}),
         ("bound.Delta", "ambiguous", "Delta_deg", "Delta_rad")),
    Case("Delta in both units", _file(bound={"Delta_rad": 0.1}), ("bound", "Delta_deg", "Delta_rad", "keep one")),
    Case("Delta_rad given in degrees", _file(bound={"Delta_rad": 7.0, "Delta_deg": None}),
         ("bound.Delta_rad", "7 rad", "Delta_deg")),
    Case("Delta NaN", _file(bound={"Delta_deg": float("nan")}), ("bound.Delta_deg", "nan", "finite")),
    Case("Delta empty list", _file(bound={"Delta_deg": []}), ("bound.Delta_deg", "empty")),
    Case("Delta wrong length", _file(bound={"Delta_deg": [7.0, 7.0, 7.0]}), ("bound.Delta_deg", "2 entries", "got 3")),
    Case("initial error outside the bound", _file(initial={"error_deg": [8.0, 0.0]}),
         ("initial.error_deg", "joint 1", "8 deg", "enlarge Delta")),
    Case("unknown key", _file(controller={"gain": 3.0}), ("controller.gain", "unknown key", "Gamma")),
    Case("string for a number", _file(top={"duration_s": "60"}), ("duration_s", "'60'", "number")),
    Case("missing required key", _file(top={"duration_s": None}), ("duration_s", "missing")),
    Case("theta_hat and theta_hat_factor", _file(initial={"theta_hat_factor": 0.5}),
         ("initial", "theta_hat", "theta_hat_factor")),
    Case("sensor noise in continuous mode", _file(sensor={"noise_std_rad": 1e-4}), ("sensor", "mode = 'sampled'")),
    Case("Gamma negative entry", _file(controller={"Gamma": [50.0, -0.5, 1.0, 80.0, 2.5]}),
         ("controller.Gamma", "Gamma[2]", "-0.5", "> 0")),
    Case("K negative", _file(controller={"K": -2.0}), ("controller.K", "-2.0", "> 0")),
    Case("theta not physical", _file(robot={"theta": [0.2, 0.196, 0.5, 1.0, 1.0]}),
         ("robot.theta", "positive definite")),
    Case("unknown robot model", _file(robot={"model": "puma"}), ("robot.model", "'puma'", "two_link")),
    Case("unknown simulation mode", _file(simulation={"mode": "discrete"}), ("simulation.mode", "'discrete'", "sampled")),
    Case("encoder fault on joint 3", _file(_base=SAMPLED, sensor={"faults": [
        {"joint": 3, "kind": "dropout", "start_s": 1.0, "end_s": 2.0}]}), ("sensor.faults", "encoder fault 1", "joint 3", "joints 1..2")),
    Case("fault ends before it starts", _file(_base=SAMPLED, sensor={"faults": [
        {"joint": 1, "kind": "stuck", "start_s": 2.0, "end_s": 1.0}]}), ("sensor.faults[0]", "start = 2.0", "end = 1.0", "start < end")),
    Case("septic times not increasing", _file(trajectory={
        "type": "septic", "waypoints_deg": [[0, 0], [10, 10], [0, 0]], "times_s": [0.0, 2.0, 1.0],
        "amplitude_rad": None, "frequency_rad_s": None, "ramp_rate_s3": None}), ("trajectory", "times_s", "increasing")),
    Case("URDF does not exist", _file(robot={"model": "urdf", "urdf": "missing.urdf", "theta": None}),
         ("robot", "missing.urdf", "does not exist")),
    Case("URDF does not parse", _bad_urdf, ("arm.urdf", "cannot parse URDF")),
    Case("URDF outside the root", _urdf_outside_root, ("robot.urdf", "outside the allowed root")),
    Case("not TOML", lambda tmp: bc.load_scenario(_write(tmp, "name = \n[robot")), ("s.toml", "not valid TOML", "line 1")),
    Case("empty file", lambda tmp: bc.load_scenario(_write(tmp, "")), ("s.toml", "duration_s", "missing")),
    Case("scenario file missing", lambda tmp: bc.load_scenario(tmp / "gone.toml"), ("gone.toml", "does not exist")),
    Case("sweep: unknown random kind", lambda tmp: _sweep(tmp, {"base": "paper_sampled", "random": [
        {"key": "initial.error", "kind": "gauss", "low": 0, "high": 1}]}), ("sweep.random[0].kind", "'gauss'", "uniform")),
    Case("sweep: random without key", lambda tmp: _sweep(tmp, {"base": "paper_sampled", "random": [
        {"kind": "uniform", "low": 0, "high": 1}]}), ("sweep.random[0].key", "missing", "initial.error")),
    Case("sweep: low above high", lambda tmp: _sweep(tmp, {"base": "paper_sampled", "random": [
        {"key": "initial.error", "kind": "fraction_of_bound", "low": 0.5, "high": 0.1}]}), ("sweep.random[0]", "low <= high")),
    Case("sweep: grid value breaks the scenario", lambda tmp: _sweep(tmp, {"base": "paper_sampled", "grid": [
        {"key": "controller.K", "values": [[-1.0, 1.0]]}]}), ("controller.K", "-1.0", "set by the sweep")),
    Case("rate limit zero names its key", _file(actuator={"rate_limit_Nm_s": 0.0}, simulation={"mode": "sampled"}),
         ("actuator.rate_limit_Nm_s", "rate_limit must be > 0")),
    Case("theta_hat_factor NaN names its key", _file(initial={"theta_hat": None, "theta_hat_factor": float("nan")}),
         ("initial.theta_hat_factor", "finite")),
]


@pytest.mark.parametrize("case", API_CASES + FILE_CASES, ids=lambda c: c.id)
def test_bad_input_gives_a_clear_error(case: Case, tmp_path: Path) -> None:
    with pytest.raises(case.error) as info:
        case.action(tmp_path)
    msg = str(info.value)
    missing = [s for s in case.needles if s not in msg]
    assert not missing, f"message {msg!r} lacks {missing}"
    assert "\n" not in msg.strip()


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    return int(info.value.code), capsys.readouterr().err


def _bad_file(tmp: Path) -> str:
    return str(_write(tmp, _edit(PAPER, bound={"Delta": 7.0, "Delta_deg": None})))


def _outside_root(tmp: Path) -> list[str]:
    (tmp / "root").mkdir()
    return [str(_write(tmp, PAPER)), "--root", str(tmp / "root")]


def _sweep_outside_root(tmp: Path) -> list[str]:
    (tmp / "r").mkdir()
    sw = _write(tmp, {"sweep": {"base": "paper_sampled"}}, "sw.toml")
    return ["sweep", str(sw), "--root", str(tmp / "r"), "--out", str(tmp / "o")]


def _sweep_base_outside_root(tmp: Path) -> list[str]:
    (tmp / "r").mkdir()
    _write(tmp, PAPER)  # tmp/s.toml: the base, one level above the root
    sw = _write(tmp / "r", {"sweep": {"base": "../s.toml"}}, "sw.toml")
    return ["sweep", str(sw), "--root", str(tmp / "r"), "--out", str(tmp / "o")]


CLI_CASES: list[tuple[str, Callable[[Path], list[str]], tuple[str, ...]]] = [
    ("unknown scenario", lambda tmp: ["run", "nosuch", "--out", str(tmp / "o")], ("'nosuch'", "bundled", "paper")),
    ("negative duration", lambda tmp: ["run", "paper", "--out", str(tmp / "o"), "--duration", "-3"],
     ("duration", "-3", "> 0")),
    ("NaN duration", lambda tmp: ["run", "paper", "--out", str(tmp / "o"), "--duration", "nan"],
     ("duration", "nan", "finite")),
    ("duration not a number", lambda tmp: ["run", "paper", "--out", str(tmp / "o"), "--duration", "abc"],
     ("--duration", "'abc'", "float", "--help")),
    ("missing --out", lambda tmp: ["run", "paper"], ("--out", "Missing")),
    ("unknown option", lambda tmp: ["run", "paper", "--out", str(tmp), "--bogus"], ("--bogus", "--help")),
    ("unknown command", lambda tmp: ["frobnicate"], ("frobnicate", "blfcontrol --help")),
    ("--root does not exist", lambda tmp: ["run", "paper", "--out", str(tmp / "o"), "--root", str(tmp / "nope")],
     ("--root", "nope", "does not exist")),
    ("scenario outside --root", lambda tmp: ["run", *_outside_root(tmp), "--out", str(tmp / "o")],
     ("s.toml", "outside the allowed root")),
    ("bad scenario file (run)", lambda tmp: ["run", _bad_file(tmp), "--out", str(tmp / "o")],
     ("bound.Delta", "ambiguous", "Delta_deg")),
    ("bad scenario file (compare)", lambda tmp: ["compare", _bad_file(tmp), "--out", str(tmp / "o")],
     ("bound.Delta", "ambiguous")),
    ("bad scenario file (check)", lambda tmp: ["check", _bad_file(tmp)], ("bound.Delta", "ambiguous")),
    ("unknown sweep", lambda tmp: ["sweep", "nosuch", "--out", str(tmp / "o")], ("'nosuch'", "paper_montecarlo")),
    ("sweep with zero workers", lambda tmp: ["sweep", "paper_montecarlo", "--out", str(tmp / "o"), "--workers", "0"],
     ("--workers", "0", "x>=1")),
    ("sweep outside --root", lambda tmp: _sweep_outside_root(tmp), ("sweep file", "sw.toml", "outside the allowed root")),
    ("sweep base outside --root", lambda tmp: _sweep_base_outside_root(tmp),
     ("sweep.base", "outside the allowed root")),
]


@pytest.mark.parametrize("case", CLI_CASES, ids=lambda c: c[0])
def test_cli_bad_input_is_one_line(case: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, argv, needles = case
    code, err = _cli(capsys, *argv(tmp_path))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    missing = [s for s in needles if s not in lines[0]]
    assert not missing, f"{lines[0]!r} lacks {missing}"


def test_out_that_is_a_file_is_refused_and_kept(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "results"
    f.write_text("a day of results")
    code, err = _cli(capsys, "run", "paper", "--out", str(f), "--duration", "0.1", "--quiet")
    assert code == 2 and err.count("\n") == 1 and str(f) in err
    assert f.read_text() == "a day of results"


def test_debug_flag_shows_the_exception(tmp_path: Path) -> None:
    with pytest.raises(bc.ConfigurationError, match="duration must be > 0"):
        main(["--debug", "run", "paper", "--out", str(tmp_path), "--duration", "-1"])


def test_root_allows_what_is_inside(tmp_path: Path) -> None:
    # the positive control of the root cases above: files inside the root load
    from blfcontrol.models.urdf import two_link_urdf

    root = tmp_path / "r"
    root.mkdir()
    (root / "arm.urdf").write_text(Path(two_link_urdf()).read_text())
    sc = bc.load_scenario(_write(root, _edit(PAPER, robot={"model": "urdf", "urdf": "arm.urdf", "theta": None},
                                             initial={"theta_hat": None}, controller={"Gamma": 1.0})), root=root)
    assert sc.robot.n == 2
    spec = bc.load_sweep(_write(root, {"sweep": {"base": "s.toml"}}, "sw.toml"), root=root)
    assert spec.total == 1 and spec.root == root
