"""Scenario files round-trip: whatever a :class:`Scenario` accepts, ``dump_scenario`` writes and
``load_scenario`` reads back to an equal scenario.

"Equal" is decided by :func:`fingerprint`, which walks every constructor field of the scenario
and of what it holds (robot, trajectory, controller, actuator, sensor, disturbances) on its own,
without the file form, so a field the file form forgot shows up as a difference.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

import blfcontrol as bc
from blfcontrol.errors import ConfigurationError
from blfcontrol.models.mujoco_plant import bundled_mjcf
from blfcontrol.models.urdf import BUNDLED_ARMS, PinocchioArm, bundled_arm, example_robot_data_path
from blfcontrol.scenario import BARRIERS, SOLVER_METHODS, SIZE_LIMITS
from blfcontrol.sensors import EncoderFault


def fingerprint(x: Any) -> Any:
    """A comparable form of ``x`` that keeps every constructor field (floats exactly)."""
    if isinstance(x, PinocchioArm):
        return ("PinocchioArm", hashlib.sha256(x.urdf_path.read_bytes()).hexdigest(), str(x.urdf_path.resolve()),
                x.locked_joints, x.locked_positions, x.name, x.gravity_on, x.damping.tolist(), x.terms,
                x.armature.tolist(), x.coulomb.tolist(), x.coulomb_eps, x.seed, x.theta_physical.tolist(),
                x.theta.tolist(), x.effort_limit.tolist())
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return (type(x).__name__,) + tuple((f.name, fingerprint(getattr(x, f.name)))
                                           for f in dataclasses.fields(x) if f.init)
    if isinstance(x, bc.TorqueSaturation):
        return ("TorqueSaturation", fingerprint(x.limit), fingerprint(x.rate_limit))
    if isinstance(x, (str, bool, int)) or x is None:
        return x
    if isinstance(x, os.PathLike):
        return ("path", str(Path(x).resolve()))
    if isinstance(x, (tuple, list)) and any(dataclasses.is_dataclass(v) for v in x):
        return tuple(fingerprint(v) for v in x)
    a = np.asarray(x, dtype=float)
    return ("array", a.shape, a.tolist())


# -- the robots: built once (a URDF arm's base reduction takes a while) -----------------------
@pytest.fixture(scope="module")
def robots(tmp_path_factory: pytest.TempPathFactory) -> list[Any]:
    d = tmp_path_factory.mktemp("user urdfs")
    ur5 = example_robot_data_path(BUNDLED_ARMS["ur5"]["urdf"])
    panda = example_robot_data_path(BUNDLED_ARMS["panda"]["urdf"])
    # a user's own files that happen to carry a bundled arm's name, and odd names
    shutil.copy(ur5, d / "ur5.urdf")
    shutil.copy(panda, d / "panda.urdf")
    shutil.copy(ur5, d / "my arm (v2) ü.urdf")
    user_panda = PinocchioArm(d / "panda.urdf", locked_joints=BUNDLED_ARMS["panda"]["locked"],
                              locked_positions=[0.02, 0.01], name="my panda", seed=2,
                              terms=("armature",), armature=0.05)
    return [
        bc.TwoLinkArm(),
        bundled_arm("ur5"),
        PinocchioArm(d / "ur5.urdf"),
        PinocchioArm(d / "my arm (v2) ü.urdf", gravity=False, damping=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
        bundled_arm("panda", terms=("armature", "coulomb"), armature=0.1, coulomb=0.5, coulomb_eps=0.02),
        user_panda,
        user_panda.with_physical_parameters(user_panda.theta_physical * 1.05),
        PinocchioArm(d / "panda.urdf", locked_joints=["panda_joint7", *BUNDLED_ARMS["panda"]["locked"]],
                     locked_positions=[0.3, 0.0, 0.04]),
    ]


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=True)
positive = st.floats(1e-3, 1e3, allow_nan=False)
labels = st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=12)


def vec(n: int, elements: st.SearchStrategy[float] = finite) -> st.SearchStrategy[list[float]]:
    return st.lists(elements, min_size=n, max_size=n)


def gains(n: int, elements: st.SearchStrategy[float] = positive) -> st.SearchStrategy[Any]:
    return st.one_of(elements, vec(n, elements))


@st.composite
def gamma(draw: st.DrawFn, p: int) -> Any:
    if draw(st.booleans()):
        return draw(vec(p, positive))
    A = np.asarray(draw(vec(p * p, st.floats(-2, 2, allow_nan=False)))).reshape(p, p)
    return A @ A.T + draw(positive) * np.eye(p)  # symmetric positive definite


@st.composite
def scenarios(draw: st.DrawFn, robots: list[Any]) -> bc.Scenario:
    robot = draw(st.sampled_from(robots))
    n, p = robot.n, robot.p
    if draw(st.booleans()):
        traj = bc.SmoothStartSinusoid(amplitude=draw(vec(n, st.floats(-1.5, 1.5))),
                                      frequency=draw(gains(n, st.floats(0.01, 5))),
                                      ramp_rate=draw(st.floats(0.01, 3)), offset=draw(gains(n, st.floats(-1, 1))))
    else:
        m = draw(st.integers(2, 4))
        gaps = draw(vec(m - 1, st.floats(0.1, 5)))
        traj = bc.SepticWaypoints(waypoints=np.asarray(draw(vec(m * n, st.floats(-2, 2)))).reshape(m, n),
                                  times=np.concatenate([[draw(st.floats(0, 1))], gaps]).cumsum())
    Delta = np.asarray(draw(vec(n, st.floats(1e-3, 0.5))))
    kind = draw(st.sampled_from(["blf", "blf", "dcal", "pd", "ppc", "funnel"]))
    th0 = draw(st.one_of(st.none(), vec(p)))
    lower = upper = None
    if kind == "blf":
        barrier = draw(st.sampled_from(BARRIERS))
        if barrier == "log" and draw(st.booleans()):
            lower, upper = Delta, np.asarray(draw(vec(n, st.floats(1e-3, 0.5))))
            Delta = None
        ctrl = bc.BLFSpec(barrier=barrier, K=draw(gains(n)), k=draw(gains(n)), Gamma=draw(gamma(p)),
                          theta_hat0=th0, adaptation=draw(st.sampled_from(["stieltjes", "stieltjes_trapezoid",
                                                                           "derivative"])),
                          filter_method=draw(st.sampled_from(["foh", "zoh", "euler"])), label=draw(labels))
    elif kind == "dcal":
        ctrl = bc.DCALSpec(alpha=draw(gains(n)), K_p=draw(gains(n)), K_v=draw(gains(n)), Gamma=draw(gamma(p)),
                           k_n=draw(st.floats(0, 10)), theta_hat0=th0, label=draw(labels))
    elif kind == "pd":
        ctrl = bc.PDSpec(K_p=draw(gains(n)), K_d=draw(gains(n)), theta_0=th0, label=draw(labels))
    else:  # the rivals: a funnel given or from the bound, its end inside its start
        if draw(st.booleans()):
            lower, upper = Delta, np.asarray(draw(vec(n, st.floats(1e-3, 0.5))))
            Delta = None
        start = draw(st.one_of(st.none(), vec(n, st.floats(1e-3, 0.5))))
        width = np.minimum(lower, upper) if Delta is None else Delta
        ref = width if start is None else np.asarray(start)
        end = draw(st.one_of(st.none(), st.builds(lambda f: (np.asarray(f) * ref).tolist(), vec(n, st.floats(0.01, 1)))))
        v0 = draw(gains(n, st.floats(1e-2, 50)))
        v_end = (np.asarray(v0) * draw(st.floats(0.01, 1))).tolist() if np.ndim(v0) else float(v0) * draw(st.floats(0.01, 1))
        common = {"rate": draw(gains(n, st.floats(0, 5))), "rate_v": draw(gains(n, st.floats(0, 5))),
                  "velocity": draw(st.sampled_from(["dirty_derivative", "state"])),
                  "bandwidth": draw(st.floats(1, 1e4)), "label": draw(labels)}
        if kind == "ppc":
            ctrl = bc.PPCSpec(k_1=draw(gains(n)), k_2=draw(gains(n)), rho_0=start, rho_inf=end, rho_v_0=v0,
                              rho_v_inf=v_end, **common)
        else:
            ctrl = bc.FunnelSpec(varsigma_0=draw(gains(n)), varsigma_1=draw(gains(n)), psi_0=start, psi_inf=end,
                                 psi_v_0=v0, psi_v_inf=v_end, **common)
    lo = Delta if lower is None else lower
    up = Delta if upper is None else upper
    if kind in ("ppc", "funnel"):  # inside the (symmetric) funnel as well as the bound
        lo = up = np.minimum(np.minimum(lo, up), np.inf if start is None else np.asarray(start))
    frac = np.asarray(draw(vec(n, st.floats(-0.99, 0.99))))
    e0 = np.where(frac < 0, frac * lo, frac * up)  # strictly inside the bound
    mode = draw(st.sampled_from(["continuous", "sampled"]))
    rate = draw(st.floats(10, 5000))
    duration = draw(st.floats(0.01, 100))
    kw: dict[str, Any] = {}
    if mode == "sampled":
        plant = draw(st.sampled_from(["model", "mujoco"])) if isinstance(robot, PinocchioArm) else "model"
        kw |= {"plant": plant, "substeps": draw(st.integers(1, 20)), "fault_mode": draw(st.sampled_from(["stop", "safe"]))}
        if plant == "mujoco" and robot.n == 7 and robot.locked_joints[-2:] == BUNDLED_ARMS["panda"]["locked"] \
                and draw(st.booleans()):
            kw["mjcf"] = bundled_mjcf("panda_independent")
        faults = tuple(EncoderFault(joint=draw(st.integers(1, n)), kind=draw(st.sampled_from(["dropout", "stuck"])),
                                    start=s, end=s + draw(st.one_of(st.just(np.inf), st.floats(0.01, 5))))
                       for s in draw(st.lists(st.floats(0, 10), max_size=2)))
        kw["sensor"] = bc.Encoder(counts_per_rev=draw(st.one_of(st.none(), st.integers(2, 2**24))),
                                  noise_std=draw(st.one_of(st.floats(0, 1e-3), vec(n, st.floats(0, 1e-3)))),
                                  delay_samples=draw(st.integers(0, 5)), faults=faults)
        if draw(st.booleans()):
            kw["output_dt"] = draw(st.integers(1, 10)) / rate
    elif draw(st.booleans()):
        kw["output_dt"] = draw(st.floats(1e-3, 0.1))
    act = draw(st.sampled_from(["ideal", "sat", "rate"] if mode == "sampled" else ["ideal", "sat"]))
    if act == "sat":
        kw["actuator"] = bc.TorqueSaturation(limit=draw(gains(n)))
    elif act == "rate":
        kw["actuator"] = bc.TorqueSaturation(limit=draw(st.one_of(st.just(np.inf), gains(n))),
                                             rate_limit=draw(gains(n)))
    dist = []
    for _ in range(draw(st.integers(0, 2))):
        joints = draw(st.lists(st.integers(1, n), min_size=1, max_size=n, unique=True))
        start = draw(st.floats(0, 50))
        dist.append(bc.TorqueDisturbance(joints=tuple(joints), torque=draw(vec(len(joints))), start=start,
                                         end=draw(st.one_of(st.just(np.inf), st.floats(start + 0.01, 100)))))
    if type(robot) is bc.TwoLinkArm and kw.get("plant") != "mujoco" and draw(st.booleans()):
        dist.append(bc.PayloadChange(time=draw(st.floats(0, 50)), theta=draw(vec(5, st.floats(0.1, 6)))))
    max_step = draw(st.one_of(st.just(np.inf), st.floats(1e-4, 1)))
    solver = bc.SolverOptions(method=draw(st.sampled_from(SOLVER_METHODS)), rtol=draw(st.floats(1e-13, 1e-2)),
                              atol=draw(st.floats(1e-14, 1e-2)), max_step=max_step,
                              # a max_step at or below the stall step is refused (the run could only stall)
                              stall_step=draw(st.floats(1e-12, min(1e-3, max_step / 2))),
                              stall_steps=draw(st.integers(1, 10**6)))
    try:
        return bc.Scenario(robot=robot, trajectory=traj, Delta=Delta, Delta_lower=lower, Delta_upper=upper,
                           controller=ctrl, e0=e0, dq0=draw(vec(n, st.floats(-5, 5))), mode=mode, rate_hz=rate,
                           duration=duration, disturbances=tuple(dist), solver=solver, seed=draw(st.integers(0, 2**32)),
                           strict=draw(st.booleans()), name=draw(labels) or "scenario", **kw)
    except ConfigurationError as exc:  # a draw the scenario refuses (e.g. duration shorter than a sample)
        note(f"refused: {exc}")
        from hypothesis import reject
        reject()


# the draws include gains below Theorem 1's condition, which the library warns about (as
# tests/test_conditions.py asserts); here only the round trip is tested
@pytest.mark.filterwarnings("ignore::blfcontrol.GainConditionWarning")
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_scenario_file_round_trips(robots: list[Any], tmp_path_factory: pytest.TempPathFactory,
                                   data: st.DataObject) -> None:
    sc = data.draw(scenarios(robots))
    text = bc.dump_scenario(sc)
    note(text)
    # read from a folder of its own: paths in the file must not depend on where it is read from
    path = tmp_path_factory.mktemp("replay") / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    back = bc.load_scenario(path)
    assert fingerprint(back) == fingerprint(sc)
    assert bc.dump_scenario(back) == text  # the canonical form is a fixed point


def test_size_limits_are_documented() -> None:
    """Every size limit the scenario enforces is in the schema document, with its value."""
    doc = (Path(__file__).parents[1] / "docs" / "scenario-files.md").read_text()
    table = doc[doc.index("## Size limits"):]
    for key, limit in SIZE_LIMITS.items():
        assert f"| {limit:,} |" in table, key


def test_a_per_joint_zero_noise_round_trips() -> None:
    """Found by the round trip above: an encoder whose only setting is a per-joint noise of zeros
    (ideal, but given per joint) was not written, and came back as the scalar default."""
    sc = bc.load_scenario("paper_sampled").replace(sensor=bc.Encoder(noise_std=[0.0, 0.0]))
    back = bc.scenario_file.scenario_from_dict(__import__("tomllib").loads(bc.dump_scenario(sc)))[0]
    assert fingerprint(back) == fingerprint(sc)
