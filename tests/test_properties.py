"""Property-based tests (Hypothesis): random scenario files give a run or a clear error."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import blfcontrol as bc
from blfcontrol.scenario_file import scenario_from_dict

BASE = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text())
PATHS = [(t, k) for t, v in BASE.items() if isinstance(v, dict) for k in v] + [(k, None) for k in BASE]
PATHS += [("initial", "error_rad"), ("simulation", "seed"), ("sensor", "noise_std_rad"), ("actuator", "rate_limit_Nm_s"),
          ("controller", "barrier"), ("simulation", "plant"), ("nonsense", None), ("bound", "Delta")]

values = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 70000), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(-10, 10), max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    st.sampled_from(["log", "tan", "none", "sampled", "continuous", "mujoco", "two_link", "ur5"]),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=4))
def test_random_scenario_files_run_or_fail_clearly(edits: list) -> None:
    data = copy.deepcopy(BASE)
    for (table, key), value in edits:
        if value is None:  # delete
            if key is None:
                data.pop(table, None)
            elif isinstance(data.get(table), dict):
                data[table].pop(key, None)
            continue
        if key is None:
            data[table] = value
        else:
            if not isinstance(data.get(table), dict):
                data[table] = {}
            data[table][key] = value
    try:
        scenarios = scenario_from_dict(data, source="random.toml")
    except bc.ConfigurationError as exc:
        assert str(exc).startswith("random.toml: ") and len(str(exc)) < 600
        return
    for sc in scenarios:
        try:
            r = bc.simulate(sc.replace(duration=min(sc.duration, 0.05)))
        except bc.BlfControlError:
            continue  # a typed, explained failure (e.g. strict mode at a crossing)
        assert r.t.size >= 1 and np.all(np.isfinite(r.t))


# -- Theorem 1 in continuous time ------------------------------------------------------------------
# The claim tested, with the conditions under which the theorem (as proved) makes it:
#   two-link arm (no gravity, viscous friction), any physical parameters; the smooth-start
#   sinusoid of Eq. (expdesiredtraj); bounds Delta_i; initial errors inside them; no torque
#   saturation; the log barrier with min K_i >= max Delta_i^2 (the theorem's K condition); and
#   k = (1/m1)(1 + (zeta_1^2 + zeta_2^2) k_n), Eq. (k), with k_n satisfying Eq. (dotVlBound7)
#   and zeta_1, zeta_2 computed in closed form for the sublevel set {V <= V(0)}
#   (blfcontrol.conditions.theorem_gain_two_link).
# Then V of Eq. (Vl) does not increase, so |e_i| stays below Delta_i sqrt(1 - exp(-2 V(0)/K_i))
# (< Delta_i), and chi obeys Eq. (chiBound) with those zetas along the whole run.
# Without Eq. (k) the K condition alone does not keep the bound: with theta = [0.075, 0.05, 0, 0, 0],
# Delta = 1 deg, e(0) = 0, K = Delta^2, k = 1, Gamma = 0.01 the error reaches Delta at t = 1.63 s.
K_CAP = 3e4  # the test's cost cap: Eq. (k) can ask k ~ 1e6 (legal but slow to integrate explicitly)


@st.composite
def theorem_setting(draw: st.DrawFn) -> dict:
    f = st.floats
    p2, a, r = draw(f(0.05, 0.5)), draw(f(0.5, 4.0)), draw(f(0.0, 0.7))
    theta = np.array([p2 + a, p2, r * np.sqrt(p2 * a), draw(f(0.0, 3.0)), draw(f(0.0, 3.0))])
    return {
        "theta": theta,
        "amplitude": np.array([draw(f(0.1, 0.8)), draw(f(0.1, 0.8))]),
        "omega": draw(f(0.5, 1.5)),
        "Delta": np.deg2rad([draw(f(2.0, 20.0)), draw(f(2.0, 20.0))]),
        "u": np.array([draw(f(-0.6, 0.6)), draw(f(-0.6, 0.6))]),  # e(0) = u * Delta
        "dq0": np.array([draw(f(-0.05, 0.05)), draw(f(-0.05, 0.05))]),
        "Gamma": np.array([draw(f(20.0, 200.0)) for _ in range(5)]),
        "dtheta": np.array([draw(f(-0.03, 0.03)) for _ in range(5)]),  # theta_hat(0) = theta (1 + dtheta)
        "c": draw(f(1.0, 3.0)),
    }


#: A setting Hypothesis found where Eq. (k) asks k = 2.9e4, too stiff for DOP853 (see the solver below).
_STIFF_SETTING = {
    "theta": np.array([3.48828125, 0.05078125, 0.0, 0.0, 1.0]), "amplitude": np.array([0.5, 0.78125]),
    "omega": 1.25, "Delta": np.deg2rad([5.0, 2.0]), "u": np.array([0.2265625, 0.0]), "dq0": np.array([0.0, 0.0]),
    "Gamma": np.array([20.0, 184.0, 20.0, 20.0, 20.0]), "dtheta": np.zeros(5), "c": 2.625,
}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(s=theorem_setting())
@example(s=_STIFF_SETTING)
def test_theorem_bound_holds_and_V_does_not_increase(s: dict) -> None:
    import warnings

    from hypothesis import assume, note

    from blfcontrol.conditions import theorem_gain_two_link
    from blfcontrol.lyapunov import chi

    robot = bc.TwoLinkArm(s["theta"])
    traj = bc.SmoothStartSinusoid(amplitude=s["amplitude"], frequency=s["omega"], ramp_rate=0.3)
    Delta, e0, dq0 = s["Delta"], s["u"] * s["Delta"], s["dq0"]
    theta_hat0 = s["theta"] * (1.0 + s["dtheta"])
    # V(0) without its barrier term; K is at least twice it (and >= max Delta_i^2, the theorem's
    # condition), so that the sublevel set keeps K_e moderate and Eq. (k) asks a k one can integrate
    q0 = traj(0.0).q - e0
    eta0 = e0 - dq0  # eta(0) = de(0) + e(0) + e_f(0), with dq_d(0) = 0 and e_f(0) = 0
    tt0 = s["theta"] - theta_hat0
    V0_rest = 0.5 * eta0 @ robot.mass_matrix(q0) @ eta0 + 0.5 * tt0 @ (tt0 / s["Gamma"])
    K = s["c"] * max(float((Delta**2).max()), 2.0 * V0_rest)
    V0 = V0_rest + float(np.sum(0.5 * K * np.log(1.0 / (1.0 - s["u"] ** 2))))
    g = theorem_gain_two_link(robot, traj, bc.LogBarrier(Delta=Delta, K=K), V0, s["Gamma"])
    assume(g["k"] <= K_CAP)
    note(f"k = {g['k']:.4g}, zeta_1 = {g['zeta_1']:.4g}, k_n = {g['k_n']:.4g}, V(0) = {V0:.4g}")
    with warnings.catch_warnings():
        warnings.simplefilter("error", bc.GainConditionWarning)  # the K condition is met: no warning
        sc = bc.Scenario(robot=robot, trajectory=traj, Delta=Delta, e0=e0, dq0=dq0, duration=2.0,
                         controller=bc.BLFSpec(K=K, k=g["k"], Gamma=s["Gamma"], theta_hat0=theta_hat0),
                         # the tolerances relied on below; an explicit method's stable step shrinks as
                         # the gain grows, and beyond k = 1e4 the loop can be too stiff for it (k =
                         # 2.9e4: DOP853 and LSODA stalled at t = 1.7 s, steps < 1e-7 s; CVODE, BDF,
                         # ran it in 0.6 s): there the run is integrated by CVODE, at the same tolerances
                         solver=bc.SolverOptions(method="CVODE" if g["k"] > 1e4 else "DOP853", rtol=1e-11,
                                                 atol=1e-13))
    r = bc.simulate(sc)
    assert r.completed, r.status
    V = r.lyapunov
    # V(0) of the run is the V(0) the gain was designed for (the same Eq. (Vl), two codes)
    assert V[0] == pytest.approx(V0, rel=1e-9)
    # non-increasing: the run integrates at rtol 1e-11 / atol 1e-13 (set above), so V carries
    # relative errors of that order; 1e-9 V(0) leaves a hundredfold margin over them, and the
    # absolute 1e-18 covers a start at V(0) = 0, where V is rounding noise (~1e-26) on zero
    assert np.diff(V).max() <= 1e-9 * V0 + 1e-18
    # the bound the sublevel set implies, up to the integration error (atol 1e-13 on the state)
    assert np.all(np.abs(r.e) <= g["e_max"] * (1.0 + 1e-9) + 1e-12) and np.all(np.abs(r.e) < Delta)
    # Eq. (chiBound) with the computed zetas, along the run (checks the closed-form derivation)
    qd = traj(r.t)
    eta = (r.dq_d - r.dq) + r.e + r.e_f
    x = np.sqrt((eta**2).sum(1) + (r.e_f**2).sum(1) + (r.e**2).sum(1))
    chis = np.array([np.linalg.norm(chi(robot, r.q[j], r.dq[j], qd.q[j], qd.dq[j], qd.ddq[j], r.e[j], r.e_f[j],
                                        eta[j], r.K_e[j])) for j in range(0, r.t.size, 10)])
    xs = x[::10]
    assert np.all(chis <= (g["zeta_1"] * xs + g["zeta_2"] * xs**2) * (1.0 + 1e-9) + 1e-12)


def _K_only_counterexample(method: str = "DOP853") -> bc.Scenario:
    import warnings

    Delta = np.deg2rad([1.0, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bc.GainConditionWarning)
        return bc.Scenario(robot=bc.TwoLinkArm([0.075, 0.05, 0.0, 0.0, 0.0]), trajectory=bc.paper_trajectory(),
                           Delta=Delta, duration=3.0, solver=bc.SolverOptions(method=method),
                           controller=bc.BLFSpec(K=float((Delta**2).max()), k=1.0, Gamma=0.01))


def test_the_K_condition_alone_does_not_keep_the_bound() -> None:
    # the counterexample of the comment above: min K_i = max Delta_i^2 holds, Eq. (k) does not
    # (k = 1; with V(0) = 0.41 from theta_tilde(0) and K = 3e-4 the sublevel set's bound on K_e,
    # exp(2 V(0)/K), overflows, and with it the k Eq. (k) asks), and the error reaches the bound
    r = bc.simulate(_K_only_counterexample())
    assert not r.completed and "reached the bound" in r.status
    assert r.meta["crossings"][0]["joint"] == 2 and r.meta["crossings"][0]["t"] == pytest.approx(1.63, abs=0.01)


@pytest.mark.parametrize("fast", [False, True], ids=["reference", "compiled"])
def test_LSODA_finds_the_bound_event_of_the_counterexample(fast: bool) -> None:
    # LSODA (odeint on the compiled path) reports states at the output rows only; near this event
    # the error touches the event bound and the barrier pushes it back inside within one row, so
    # a restart that integrates past the event ends inside the bounds. The compiled path once
    # reported "stalled" at t = 1.625 s here; both paths must stop at the event DOP853 locates
    dop = bc.simulate(_K_only_counterexample()).meta["crossings"][0]
    r = bc.simulate(_K_only_counterexample("LSODA"), fast=fast)
    assert not r.completed and "reached the bound" in r.status, r.status
    c = r.meta["crossings"][0]
    # the two methods integrate to rtol 1e-9 / atol 1e-11 and bisect the event to a few ulps; their
    # states' errors move the crossing by ~error / |de/dt| (measured 2e-8 s apart); 1e-6 s is far
    # below the 1 ms row in which the reported stall lay
    assert c["joint"] == dop["joint"] == 2 and c["t"] == pytest.approx(dop["t"], abs=1e-6)
