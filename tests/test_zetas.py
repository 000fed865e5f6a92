"""Proven zeta_m, zeta_c1, zeta_c2, zeta_g (Eqs. (prop4a)-(prop4d)) for any arm.

The mathematics first (forward-mode jets give the model's derivatives, Pinocchio's finite
differences and its Coriolis matrix agree; over a box they contain every point's; a box's bounds
hold Properties 4a-4d at every pair of its points), then the claims (the two-link arm's proven
zetas against its closed form, random arms' against brute-force scans of the properties' ratios),
then the report (``check`` proves Eq. (k) for a URDF arm, and says estimate without time).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.conditions import (ZETA_LINE, EQ_K, ModelConstants, gain_conditions, merged_boxes, proven_constants,
                                   proven_inertia_bounds, region_boxes, sampled_constants, theorem_gain)
from blfcontrol.models.enclosure import (ZETAS, _christoffel, _flint, box_constants, gravity_jacobian_jets,
                                         mass_matrix_jets)

from test_conditions import _random_arm_scenario, _random_arm_urdf
from test_enclosure import _points

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "three_link_arm" / "scenario.toml"


def _arm(which: str, tmp_path: Path) -> object:
    if which == "ur5":
        return bc.load_scenario("ur5").robot
    from blfcontrol.models.urdf import PinocchioArm

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_random_arm_urdf(np.random.default_rng(7)))
    return PinocchioArm(urdf)


@pytest.mark.parametrize("which", ["ur5", "random"])
def test_jets_give_the_models_derivatives(which: str, tmp_path: Path) -> None:
    """At random postures the jets' M is Pinocchio's ``crba``, their Christoffel matrices are
    Pinocchio's ``computeCoriolisMatrix`` (an independent algorithm), and dM, d2M, dG agree with
    central differences of Pinocchio's M and G."""
    robot = _arm(which, tmp_path)
    n = robot.n
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = rng.uniform(-2.0, 2.0, n)
        M, dM, d2M = mass_matrix_jets(robot, q, order=2)
        scale = 1.0 + float(np.abs(M).max())
        I = np.eye(n)
        # rounding only (the same recursions, other order): 1e-12 of the largest entry
        assert np.abs(M - robot.mass_matrix(q)).max() <= 1e-12 * scale
        v = rng.normal(size=n)
        assert np.abs(np.tensordot(v, _christoffel(dM), 1) - robot.coriolis(q, v)).max() <= 1e-11 * scale * np.abs(v).sum()
        # central differences, h = 1e-6: truncation ~h^2 |M'''|, rounding ~1e-16 |M| / h: <= 1e-8 of the scale
        h = 1e-6
        fd = np.array([(robot.mass_matrix(q + h * I[j]) - robot.mass_matrix(q - h * I[j])) / (2 * h) for j in range(n)])
        assert np.abs(dM - fd).max() <= 1e-7 * scale
        # second differences, h = 1e-4: truncation ~h^2 |M''''|, rounding ~4e-16 |M| / h^2 = 4e-8 |M|
        h = 1e-4
        fd2 = np.array([[(robot.mass_matrix(q + h * (I[j] + I[l])) - robot.mass_matrix(q + h * (I[j] - I[l]))
                          - robot.mass_matrix(q - h * (I[j] - I[l])) + robot.mass_matrix(q - h * (I[j] + I[l])))
                         / (4 * h * h) for l in range(n)] for j in range(n)])
        assert np.abs(d2M - fd2).max() <= 1e-6 * scale
        dG = gravity_jacobian_jets(robot, q)
        h = 1e-6
        fdG = np.array([(robot.gravity(q + h * I[j]) - robot.gravity(q - h * I[j])) / (2 * h) for j in range(n)]).T
        gscale = 1.0 + float(np.abs(robot.gravity(q)).max())
        assert np.abs(dG - fdG).max() <= 1e-7 * gscale


def test_jets_over_a_box_contain_the_derivatives_at_its_points() -> None:
    """The affine jets of a box of the UR5's postures contain M, dM and d2M at random points and
    every corner of the box (as computed at those points, doubles: the enclosure's slack of 1e-12
    of the largest entry covers their rounding)."""
    arb = _flint().arb
    robot = bc.load_scenario("ur5").robot
    rng = np.random.default_rng(3)
    mid = rng.uniform(-1.5, 1.5, 6)
    lo, hi = mid - 0.04, mid + 0.04
    boxes = [np.vectorize(lambda v: v.ball(), otypes=[object])(part) for part in mass_matrix_jets(robot, lo, hi, order=2)]
    for p in _points(lo, hi, rng, 10):
        for box, value in zip(boxes, mass_matrix_jets(robot, p, order=2)):
            assert all(b.contains(arb(float(v))) for b, v in zip(box.ravel(), value.ravel()))


def _ratios(robot: object, q: np.ndarray, qd: np.ndarray, v: np.ndarray) -> dict[str, float]:
    """The ratios Properties 4a-4d bound, from their definitions (Pinocchio's M, C and G)."""
    e = float(np.linalg.norm(q - qd))
    return {
        "zeta_m": float(np.linalg.norm(robot.mass_matrix(q) - robot.mass_matrix(qd), 2)) / e,
        "zeta_c1": float(np.linalg.norm(robot.coriolis(q, v), 2)) / float(np.linalg.norm(v)),
        "zeta_c2": float(np.linalg.norm(robot.coriolis(q, v) - robot.coriolis(qd, v), 2)) / (e * float(np.linalg.norm(v))),
        "zeta_g": float(np.linalg.norm(robot.gravity(q) - robot.gravity(qd))) / e,
    }


@pytest.mark.parametrize("which", ["ur5", "random"])
def test_a_boxs_bounds_hold_the_properties_at_its_points(which: str, tmp_path: Path) -> None:
    """Over a box, box_constants bounds the four ratios of Properties 4a-4d for pairs of its points
    and random velocities, and the same quantities' values at its points (their suprema)."""
    robot = _arm(which, tmp_path)
    n = robot.n
    rng = np.random.default_rng(4)
    mid = rng.uniform(-1.5, 1.5, n)
    lo, hi = mid - 0.05, mid + 0.05
    bound = box_constants(robot, lo, hi)
    for k in range(60):
        q = rng.uniform(lo, hi)
        qd = q + (rng.uniform(lo, hi) - q) * (1e-3 if k % 2 else 1.0)  # far and near: the derivative's side
        r = _ratios(robot, q, qd, rng.normal(size=n))
        at = box_constants(robot, q, None)
        for name in ZETAS:
            assert r[name] <= bound[name], (name, r[name], bound[name])
            assert at[name] <= bound[name], (name, at[name], bound[name])


def test_merged_boxes_cover_every_box_of_the_region() -> None:
    """Each of the region's boxes lies inside one merged box, and the UR5's periodic motion merges
    its 342 boxes into far fewer."""
    boxes, _ = region_boxes(bc.load_scenario("ur5"))
    merged = merged_boxes(boxes)
    assert len(merged) < len(boxes) / 4
    for lo, hi in boxes:
        assert any(np.all(mlo <= lo) and np.all(hi <= mhi) for mlo, mhi in merged)


def test_proven_zetas_of_the_two_link_arm_against_its_closed_form() -> None:
    """On the paper's arm the quantities have closed forms: sqrt(sum ||dM/dq_j||^2) = (1 + sqrt 2)
    p3 |sin q2|, sqrt(sum ||C_j||^2) = sqrt 3 p3 |sin q2|, the second-derivative bound sqrt 3 p3
    |cos q2|, no gravity. Over the region (|q2| <= max |q_d2| + Delta) the proven bounds must lie
    at or above those suprema and within the search's tolerance of them; so within it of
    two_link_constants (which holds for every q)."""
    from blfcontrol.conditions import two_link_constants

    sc = bc.paper_scenario()
    p3 = float(sc.robot.theta[2])
    pz = proven_constants(sc, tol=0.1, time_limit_s=60.0)
    assert pz["proven"] and pz["tight"]
    t = np.linspace(0.0, sc.duration, 600_001)
    reach = float(np.abs(sc.trajectory(t).q[:, 1]).max()) + float(sc.Delta[1])  # a grid: at most the sup
    assert reach < np.pi / 2  # so |sin| is largest at the region's edge, and q2 = 0 lies inside (|cos| = 1)
    exact = {"zeta_m": (1 + np.sqrt(2)) * p3 * np.sin(reach), "zeta_c1": np.sqrt(3) * p3 * np.sin(reach),
             "zeta_c2": np.sqrt(3) * p3, "zeta_g": 0.0}
    closed = two_link_constants(sc.robot)
    for name in ZETAS:
        assert exact[name] <= pz[name] <= 1.1 * exact[name] + 1e-300, (name, pz[name], exact[name])
        assert pz[name] <= 1.1 * getattr(closed, name) + 1e-300
        assert pz[f"{name}_point"] <= pz[name]


def test_proven_zetas_of_a_random_arm_hold_against_a_brute_force_scan(tmp_path: Path) -> None:
    """On a random arm the proven bounds lie above every ratio of Properties 4a-4d a scan of 3000
    points of the region finds (from Pinocchio's M, C, G; half with a small error, where a ratio
    tends to its derivative), and above the sampled estimates."""
    sc = _random_arm_scenario(3, tmp_path)
    pz = proven_constants(sc, time_limit_s=60.0)
    assert pz["proven"]
    est = sampled_constants(sc)
    rng = np.random.default_rng(5)
    D = float(sc.Delta[0])
    worst = dict.fromkeys(ZETAS, 0.0)
    for k in range(3000):
        qd = sc.trajectory(float(rng.uniform(0.0, sc.duration))).q
        q = qd - rng.uniform(-D, D, sc.n) * (1e-3 if k % 2 else 1.0)
        for name, value in _ratios(sc.robot, q, qd, rng.normal(size=sc.n)).items():
            worst[name] = max(worst[name], value)
    for name in ZETAS:
        assert worst[name] <= pz[name], (name, worst[name], pz[name])
        assert getattr(est, name) <= pz[name], (name, getattr(est, name), pz[name])
        assert pz[name] <= (1.0 + pz["gap"]) * pz[f"{name}_point"] * (1 + 1e-12)


def _entry(report: dict, name: str) -> dict:
    return next(c for c in report["conditions"] if c["name"] == name)


def test_check_proves_eq_k_for_a_urdf_arm() -> None:
    """The example's three-joint URDF arm with a large k, K_e(0) = 1.02 and no initial error
    (V(0) = 0): Eq. (k) is met with every constant proven; the zetas' line says proven; without
    time to prove, the same condition is decided on estimates and says so."""
    over = {"controller.k": 8000.0, "controller.K": 0.0028, "controller.Gamma_normalized": 10.0,
            "simulation.mode": "continuous", "initial.error_deg": 0.0, "initial.theta_hat_factor": 1.0}
    sc = bc.load_scenario(EXAMPLE, overrides=over)
    report = gain_conditions(sc, proof_time_s=30.0)
    z, k = _entry(report, ZETA_LINE), _entry(report, EQ_K)
    assert z["status"] == "proven"
    assert k["status"] == "met" and k["value"]["proven"]
    assert k["value"]["zeta_m"] == z["value"]["zeta_m"]
    assert k["value"]["k"] <= 8000.0
    quick = gain_conditions(sc, proof_time_s=0.0)
    assert _entry(quick, ZETA_LINE)["status"] == "estimate"
    assert not _entry(quick, EQ_K)["value"]["proven"]
    assert "estimated by sampling" in _entry(quick, EQ_K)["detail"]


def test_theorem_gain_past_a_double_does_not_overflow() -> None:
    """K_e's bound within a double's range but its square past it (V(0) / K = 300: K_e ~ 1e261,
    zeta_1 with it): k is inf, its logarithm finite (2 log10 zeta_1 + log10 k_n - log10 m1). (A
    square written ** raised OverflowError here.)"""
    c = ModelConstants(m1=0.1, m2=1.0, zeta_m=1.0, zeta_c1=1.0, zeta_c2=1.0, zeta_g=1.0, f=1.0, proven=True, method="")
    barrier = bc.LogBarrier(K=np.array([0.01]), Delta=np.array([0.05]))
    g = theorem_gain(c, 1.0, 1.0, barrier, V0=3.0, Gamma=np.ones(1))
    assert g["k"] == math.inf and math.isfinite(g["zeta_1"]) and g["zeta_1"] > 1e200
    expected = 2 * math.log10(g["zeta_1"]) + math.log10(g["k_n"]) - math.log10(0.1)
    assert g["log10_k"] == pytest.approx(expected, rel=1e-12)


def test_a_bound_tiny_against_the_motion_is_not_searched_and_says_why() -> None:
    """Delta = 1e-8 rad on the UR5 would need about 2e9 boxes: neither proof builds them (it would
    not end), each says why, and check reports estimates."""
    ur = bc.load_scenario("ur5")
    sc = ur.replace(Delta=np.full(ur.n, 1e-8), e0=np.zeros(ur.n))
    pb = proven_inertia_bounds(sc, time_limit_s=1.0)
    pz = proven_constants(sc, time_limit_s=1.0)
    for out in (pb, pz):
        assert not out["proven"] and "boxes" in out["reason"] and "not searched" in out["reason"]
    report = gain_conditions(sc, proof_time_s=1.0)
    z = _entry(report, ZETA_LINE)
    assert z["status"] == "estimate" and "would need" in z["detail"]


def test_merging_past_its_deadline_keeps_the_boxes_left_as_they_are() -> None:
    """A merge whose deadline has passed returns every box unmerged (a cover still)."""
    boxes, _ = region_boxes(bc.load_scenario("ur5"))
    kept = merged_boxes(boxes, deadline=0.0)
    assert len(kept) == len(boxes)
    assert all(np.array_equal(a, c) and np.array_equal(b, d) for (a, b), (c, d) in zip(boxes, kept))


def test_a_k_per_joint_with_a_sampled_mu_does_not_make_eq_k_proven() -> None:
    """The paper's k = [80, 20] without time to prove mu: every other constant is in closed form,
    but Eq. (k) is compared with the sampled mu, so the line is not a proof and says why."""
    report = gain_conditions(bc.paper_scenario(), proof_time_s=0.0)
    k = _entry(report, EQ_K)
    assert not k["value"]["proven"] and "mu sampled" in k["detail"]
    proven = _entry(gain_conditions(bc.paper_scenario()), EQ_K)
    assert proven["value"]["proven"] and "mu sampled" not in proven["detail"]
