"""Rigorous enclosures of the inertia matrix over boxes of postures, and the proven m1, m2.

The mathematics first (the affine forms contain every value of what they enclose; the certified
eigenvalue bound lies below every point's and approaches it on small boxes), then the claim (the
proven bounds of the region hold against dense scans: the two-link arm's, random arms'), then
the report (``check`` says proven, and estimate without time to prove).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.conditions import gain_conditions, proven_inertia_bounds, region_boxes
from blfcontrol.models.enclosure import Affine, _BallMath, _flint, affine_mass_matrix, ball_mass_matrix, lambda_min_lower

from test_conditions import _random_arm_scenario, _random_arm_urdf


def _points(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """``count`` random points of the box and (up to 6 joints) all its corners."""
    pts = [rng.uniform(lo, hi) for _ in range(count)]
    if lo.size <= 6:
        pts += [np.array(c) for c in itertools.product(*zip(lo, hi))]
    return pts


def _robot(arm: str, rng: np.random.Generator, tmp_path: Path):  # noqa: ANN202
    """A bundled scenario's robot, or (``"random"``) a random three-joint URDF arm's."""
    if arm != "random":
        return bc.load_scenario(arm).robot
    from blfcontrol.models.urdf import PinocchioArm

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_random_arm_urdf(rng))
    return PinocchioArm(urdf)


def test_affine_forms_contain_every_value_of_their_expression() -> None:
    """An expression with the operations the kernels use (sums, products of forms, products with
    doubles, cos, sin), on random boxes: each value at a point of the box lies in the form's ball."""
    arb = _flint().arb
    m = _BallMath(arb)
    rng = np.random.default_rng(0)
    for _ in range(20):
        mid, rad = rng.uniform(-3, 3, 2), rng.uniform(1e-3, 0.5, 2)
        x, y = (Affine(float(mid[k]), [float(rad[k]) if j == k else 0.0 for j in range(2)], 0.0) for k in range(2))
        f = m.cos(x) * m.sin(y) * 2.5 - x * y + 0.3 * m.sin(x * 1.7 + y) - (1.0 - m.cos(y)) * x
        ball = f.ball()
        for p in _points(mid - rad, mid + rad, rng, 200):
            v = np.cos(p[0]) * np.sin(p[1]) * 2.5 - p[0] * p[1] + 0.3 * np.sin(p[0] * 1.7 + p[1]) - (1.0 - np.cos(p[1])) * p[0]
            assert ball.contains(arb(float(v))), (p, v, ball)


@pytest.mark.parametrize("arm", ["paper", "ur5", "random"])
def test_the_enclosure_contains_the_mass_matrix_at_every_posture_of_the_box(arm: str, tmp_path: Path) -> None:
    """The model's own kernel evaluated on balls contains ``M(q)`` (Pinocchio's, or the two-link
    arm's closed form) at random postures and every corner of random boxes."""
    arb = _flint().arb
    rng = np.random.default_rng(1)
    robot = _robot(arm, rng, tmp_path)
    n = robot.n
    for _ in range(3):
        c, w = rng.uniform(-2, 2, n), rng.uniform(0.01, 0.1, n)
        M = ball_mass_matrix(robot, c - w, c + w)
        for q in _points(c - w, c + w, rng, 100):
            Mq = robot.mass_matrix(q)
            for i in range(n):
                for j in range(n):
                    assert M[i, j].contains(arb(float(Mq[i, j]))), (arm, q, i, j, Mq[i, j], M[i, j])


def test_the_certified_lambda_min_is_below_every_posture_and_tight_on_small_boxes() -> None:
    """On the UR5: below the smallest eigenvalue at every sampled posture of a 0.1 rad box; on a
    2e-3 rad box within 1 % of the centre's (the bound's deficit is the eigenvalue's first-order
    change over the box plus second-order terms: ~0.05 % at this width, 0.5 % measured at 0.04 rad)."""
    robot = bc.load_scenario("ur5").robot
    rng = np.random.default_rng(2)
    c = np.array([0.1, -1.2, 1.5, -1.9, -1.57, 0.2])
    for w in (0.05, 1e-3):
        A = affine_mass_matrix(robot, c - w, c + w)
        lower = lambda_min_lower(A)
        upper = -lambda_min_lower(-A)  # lambda_max's bound
        lam = np.array([np.linalg.eigvalsh(robot.mass_matrix(q))[[0, -1]] for q in _points(c - w, c + w, rng, 300)])
        assert lower <= lam[:, 0].min() and upper >= lam[:, 1].max()
        if w < 0.01:
            centre = np.linalg.eigvalsh(robot.mass_matrix(c))
            assert lower >= 0.99 * centre[0] and upper <= 1.01 * centre[-1]


def test_proven_m1_m2_of_the_two_link_arm_hold_against_a_dense_scan() -> None:
    """M depends on q2 only: over the paper's region q2 sweeps [-1.2 - Delta, 1.2 + Delta], and the
    boxes that cover it reach 1.5 Delta past the desired motion (half a bound's move of q_d per
    box). The proven m1 lies below the region's true minimum (a dense scan) and, by the method's
    stopping rule, within tol = 3 % of the cover's (``m2`` within 10 %); the same for m2 above."""
    sc = bc.paper_scenario()
    pb = proven_inertia_bounds(sc)
    assert pb["proven"] and pb["tight"] and not pb["timed_out"]
    D = float(sc.Delta[1])

    def scan(reach: float) -> np.ndarray:
        q2 = np.linspace(-1.2 - reach, 1.2 + reach, 20001)
        return np.array([np.linalg.eigvalsh(sc.robot.mass_matrix(np.array([0.0, x])))[[0, -1]] for x in q2])

    region, cover = scan(D), scan(1.5 * D)
    # the scans' resolution (~1.5e-4 rad in q2) moves their extremes by ~1e-8 relative
    assert pb["m1"] <= region[:, 0].min() and pb["m2"] >= region[:, 1].max()
    assert pb["m1"] >= (1 - 0.03) * cover[:, 0].min() * (1 - 1e-6)
    assert pb["m2"] <= (1 + 0.10) * cover[:, 1].max() * (1 + 1e-6)
    # and the closed form over every q (cos q2 = +-1) is below the region's minimum: less tight
    from blfcontrol.conditions import two_link_constants

    assert two_link_constants(sc.robot).m1 <= region[:, 0].min()


@pytest.mark.parametrize("seed", [3, 4])
def test_proven_m1_m2_of_random_arms_hold_against_a_brute_force_scan(seed: int, tmp_path: Path) -> None:
    """Random three-joint arms (tests/test_conditions.py's): the proven m1 lies below M's smallest
    eigenvalue at every one of 4000 postures of the region and m2 above its largest, and both
    within their stopping rule (3 %, 10 %) of a scan of the boxes that cover it (plus 1 %: the
    scan's own shortfall from the true extremes of a 3-joint box, as the estimator's test allows)."""
    sc = _random_arm_scenario(seed, tmp_path)
    arm, traj = sc.robot, sc.trajectory
    pb = proven_inertia_bounds(sc, time_limit_s=60.0)
    assert pb["proven"] and pb["tight"], pb
    scan = np.random.default_rng(seed + 100)
    D = np.deg2rad(5.0)
    lam = np.array([np.linalg.eigvalsh(arm.mass_matrix(traj(float(scan.uniform(0, 8.0))).q - scan.uniform(-D, D, 3)))
                    [[0, -1]] for _ in range(4000)])
    assert pb["m1"] <= lam[:, 0].min() and pb["m2"] >= lam[:, 1].max()
    boxes, proven = region_boxes(sc)
    assert proven
    cover = np.array([np.linalg.eigvalsh(arm.mass_matrix(scan.uniform(*boxes[scan.integers(len(boxes))])))[[0, -1]]
                      for _ in range(4000)])
    assert pb["m1"] >= (1 - 0.03 - 0.01) * cover[:, 0].min()
    assert pb["m2"] <= (1 + 0.10 + 0.01) * cover[:, 1].max()


@pytest.mark.parametrize("which", ["ur5", "asymmetric"])
def test_the_region_boxes_cover_the_desired_motion_and_the_bound(which: str) -> None:
    """Every posture q_d(t) - e of the region, at 5000 random (t, e) (e at the bound's corners
    half the time; the ends t = 0 and T among them), lies in some box of the cover: the UR5's,
    and the paper's arm with an asymmetric bound (15 deg below, 0.5 deg above)."""
    sc = bc.load_scenario("ur5") if which == "ur5" else bc.paper_scenario().replace(
        Delta_lower=np.deg2rad([15.0, 15.0]), Delta_upper=np.deg2rad([0.5, 0.5]), e0=np.deg2rad([0.2, 0.2]))
    boxes, proven = region_boxes(sc)
    assert proven
    lo, hi = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
    rng = np.random.default_rng(5)
    lower, upper = (np.asarray(b, float) for b in sc.bounds)
    for j in range(5000):
        t = float(rng.uniform(0, sc.duration)) if j > 1 else float(j * sc.duration)
        corner = rng.integers(0, 2, sc.n).astype(bool)
        e = np.where(corner, upper, -lower) if j % 2 else rng.uniform(-lower, upper)
        q = sc.trajectory(t).q - e
        assert np.any(np.all((lo <= q) & (q <= hi), axis=1)), (t, e)


def test_check_says_proven_and_estimate_without_time_to_prove() -> None:
    def inertia(rep: dict) -> dict:
        return next(c for c in rep["conditions"] if c["name"].startswith("inertia bounds"))

    sc = bc.paper_scenario()
    proven, sampled = inertia(gain_conditions(sc)), inertia(gain_conditions(sc, proof_time_s=0.0))
    assert proven["status"] == "proven" and "for every posture of the reachable region" in proven["detail"]
    assert sampled["status"] == "estimate" and "proof_time_s = 0" in sampled["detail"]
    assert proven["value"]["m1"] <= sampled["value"]["m1"] and proven["value"]["m2"] >= sampled["value"]["m2"]
    # too little time: the certified values so far, said, and the estimate used
    short = inertia(gain_conditions(bc.load_scenario("panda"), proof_time_s=0.5))
    assert short["status"] == "estimate" and "not proven in 0.5 s" in short["detail"]


def test_a_proof_time_that_is_not_a_number_of_seconds_is_refused() -> None:
    """NaN would never time out (the Panda's proof would run without end): refused, in Python and
    on the command line, naming what to give."""
    from click.testing import CliRunner

    from blfcontrol.cli import cli

    with pytest.raises(bc.ConfigurationError, match="proof_time_s must be a number of seconds >= 0"):
        gain_conditions(bc.paper_scenario(), proof_time_s=float("nan"))
    for bad in ("nan", "-1"):
        res = CliRunner().invoke(cli, ["check", "paper", "--proof-time", bad])
        assert res.exit_code == 2 and "--proof-time" in res.output, res.output


def test_k_against_1_over_m1_is_met_with_a_proof_failed_at_a_posture_or_left_undecided() -> None:
    """The unbundled three-joint arm: m1 >= 0.02373 proven, 0.02446 at a sampled posture of the
    region. k = 50 meets k >= 1/m1 with the proof; k = 30 fails it at that posture (a proof of
    failure: the posture is in the region); k = 41.5 lies between 1/0.02446 and 1/0.02373: the
    report says it is not decided instead of guessing."""
    path = Path(__file__).resolve().parents[1] / "examples" / "three_link_arm" / "scenario.toml"

    def line(k: float) -> dict:
        sc = bc.load_scenario(path, overrides={"controller.k": k, "controller.K": 1.0, "controller.Gamma_normalized": 10.0})
        return next(c for c in gain_conditions(sc)["conditions"] if c["name"].startswith("k >= 1/m1"))

    met, failed, between = line(50.0), line(30.0), line(41.5)
    assert met["status"] == "met" and "(proven)" in met["detail"]
    assert failed["status"] == "not met" and "not met at a posture of the region" in failed["detail"]
    assert between["status"] == "estimate" and "not decided" in between["detail"]


# -- what an independent review of the proof found (each was wrong or misleading before) ---------
def test_the_cholesky_certificate_holds_for_every_symmetric_member_and_refuses_an_indefinite_one() -> None:
    """Interval Cholesky on random symmetric ball matrices: where it succeeds, symmetric matrices
    drawn inside the balls are positive definite; an indefinite one ([[1, 2], [2, 1]]) is refused."""
    from blfcontrol.models.enclosure import _cholesky_positive

    arb = _flint().arb
    rng = np.random.default_rng(11)
    accepted = 0
    for _ in range(200):
        n = int(rng.integers(2, 6))
        X = rng.normal(size=(n, n))
        mid = X @ X.T + rng.uniform(-0.5, 1.0) * np.eye(n)
        rad = np.abs(rng.normal(size=(n, n))) * rng.uniform(0.0, 0.3)
        rad = 0.5 * (rad + rad.T)
        balls = [[arb(float(mid[i, j]), float(rad[i, j])) for j in range(n)] for i in range(n)]
        G = [[arb(0.0)] * n for _ in range(n)]
        if not _cholesky_positive(balls, G, 0.0):
            continue
        accepted += 1
        for _ in range(50):
            D = rng.uniform(-1.0, 1.0, (n, n)) * rad
            D = np.triu(D) + np.triu(D, 1).T  # symmetric, inside the balls
            assert np.linalg.eigvalsh(mid + D)[0] > 0
    assert accepted > 20  # the test exercised the certificate
    ones = [[arb(1.0), arb(2.0)], [arb(2.0), arb(1.0)]]
    assert not _cholesky_positive(ones, [[arb(0.0)] * 2] * 2, 0.0)


def test_a_small_eigenvalue_coupled_to_large_varying_entries_is_certified_closely() -> None:
    """The Panda's wrist (lambda_min = 0.0065) against its base's entries, which vary by 0.06 over
    a 0.078 rad box: Gershgorin's discs feel that coupling linearly and certify only 0.0054 (17 %
    low); the Cholesky pivots feel it quadratically (|c_1j|^2 / (lambda_j - s), ~1e-4 here), so
    the bound is within 5 % of the sampled minimum and below every sampled posture's."""
    robot = bc.load_scenario("panda").robot
    boxes, _ = region_boxes(bc.load_scenario("panda"))
    lo, hi = boxes[0]
    c, h = 0.5 * (lo + hi), 0.25 * (hi - lo)
    lower = lambda_min_lower(affine_mass_matrix(robot, c - h, c + h))
    rng = np.random.default_rng(12)
    lam = min(np.linalg.eigvalsh(robot.mass_matrix(rng.uniform(c - h, c + h)))[0] for _ in range(300))
    assert 0.95 * lam <= lower <= lam


def test_a_bound_below_zero_is_certified_too() -> None:
    """``0.001 + 0.01 eps`` (and a block of it beside a large one): the smallest eigenvalue falls
    to -0.009 over the box; the bound must reach below zero (shifts below lambda_1 by Weyl's
    radius) rather than give up with -inf, and stay at or below the true minimum."""
    one = np.empty((1, 1), dtype=object)
    one[0, 0] = Affine(0.001, [0.01], 0.0)
    assert -0.009 - 1e-12 <= lambda_min_lower(one) <= -0.009
    two = np.empty((2, 2), dtype=object)
    two[0, 0], two[1, 1] = Affine(1.0, [0.5], 0.0), Affine(0.001, [0.01], 0.0)
    two[0, 1] = two[1, 0] = Affine(0.0, [0.0], 0.0)
    assert -np.inf < lambda_min_lower(two) <= -0.009


def test_a_payload_change_is_inside_the_proof() -> None:
    """The plant after a payload change (theta_1..3 times 1.5 at t = 10 s) has a larger inertia:
    the proven m2 bounds it too (a dense scan of its q2 range), and the report says so; the
    two-link closed form of the first arm alone is then not used."""
    sc = bc.paper_scenario()
    heavy = np.asarray(sc.robot.theta, float) * np.array([1.5, 1.5, 1.5, 1.0, 1.0])
    sc = sc.replace(disturbances=(bc.PayloadChange(time=10.0, theta=heavy),))
    pb = proven_inertia_bounds(sc)
    D = float(sc.Delta[1])
    q2 = np.linspace(-1.2 - D, 1.2 + D, 4001)
    lam = np.array([np.linalg.eigvalsh(m.mass_matrix(np.array([0.0, x])))[[0, -1]]
                    for m in (sc.robot, sc.robot.with_theta(heavy)) for x in q2])
    assert pb["proven"] and pb["models"] == 2
    assert pb["m1"] <= lam[:, 0].min() and pb["m2"] >= lam[:, 1].max()
    line = next(c for c in gain_conditions(sc)["conditions"] if c["name"].startswith("inertia bounds"))
    assert "every plant its payload changes make" in line["detail"] and line["value"]["m2"] >= lam[:, 1].max()


def test_asymmetric_bounds_report_points_of_their_own_region() -> None:
    """Lower side 15 deg, upper 0.5 deg: q2 = q_d2 - e sweeps [-1.2 - 0.5 deg, 1.2 + 15 deg]. The
    proven bounds lie outside the true extremes, and the 'points of the region' the report gives
    lie inside them (the sampled estimate covers |e| <= 15 deg on both sides: not used there)."""
    sc = bc.paper_scenario().replace(Delta_lower=np.deg2rad([15.0, 15.0]), Delta_upper=np.deg2rad([0.5, 0.5]),
                                     e0=np.deg2rad([0.2, 0.2]))
    line = next(c for c in gain_conditions(sc)["conditions"] if c["name"].startswith("inertia bounds"))
    v = line["value"]
    q2 = np.linspace(-1.2 - np.deg2rad(0.5), 1.2 + np.deg2rad(15.0), 20001)
    lam = np.array([np.linalg.eigvalsh(sc.robot.mass_matrix(np.array([0.0, x])))[[0, -1]] for x in q2])
    assert line["status"] == "proven"
    # (the scan's resolution, ~1e-4 rad in q2, moves its extremes by ~1e-8 relative)
    assert v["m1"] <= lam[:, 0].min() <= v["m1_point"] * (1 + 1e-6)
    assert v["m2"] >= lam[:, 1].max() >= v["m2_point"] * (1 - 1e-6)


def test_a_trajectory_without_a_closed_form_speed_bound_is_not_searched_and_says_why() -> None:
    sc = bc.paper_scenario().replace(trajectory=bc.SepticWaypoints(waypoints=[[0.0, 0.0], [0.5, -0.4], [0.0, 0.0]],
                                                                    times=[0.0, 3.0, 6.0]), duration=6.0)
    pb = proven_inertia_bounds(sc)
    assert not pb["proven"] and pb["boxes"] == 0 and "speed bound is sampled" in pb["reason"]
    assert not pb["tight"] and pb["gap"]["m1"] == np.inf
    line = next(c for c in gain_conditions(sc)["conditions"] if c["name"].startswith("inertia bounds"))
    assert line["status"] == "estimate" and "speed bound is sampled" in line["detail"]


def test_a_mujoco_plant_of_its_own_mjcf_is_said_not_to_be_enclosed() -> None:
    """The proof is of the robot model's M; a MuJoCo plant built from another MJCF (here every
    inertia 20 % heavier) is another model, and the line says so instead of claiming it."""
    folder = Path(__file__).resolve().parents[1] / "examples" / "three_link_arm"
    sc = bc.load_scenario(folder / "scenario.toml",
                          overrides={"controller.k": 50.0, "controller.K": 1.0, "controller.Gamma_normalized": 10.0})
    line = next(c for c in gain_conditions(sc.replace(plant="mujoco", mjcf=folder / "arm_heavy.xml"))["conditions"]
                if c["name"].startswith("inertia bounds"))
    assert line["status"] == "proven" and "arm_heavy.xml is another model, not enclosed" in line["detail"]


# -- the second-order Taylor form and the vertices' bound (what proves the Panda's boxes) -------
def _form_at(f: Affine, eps: np.ndarray):  # noqa: ANN202
    """The ball of the form ``f`` at the normalized angles ``eps``: ``c + sum a_k eps_k +- e``."""
    arb = _flint().arb
    return sum((a * float(x) for a, x in zip(f.a, eps)), f.c if isinstance(f.c, arb) else arb(f.c)) + arb(0.0, float(
        f.e.upper() if isinstance(f.e, arb) else f.e))


@pytest.mark.parametrize("arm", ["paper", "ur5", "random"])
def test_the_taylor_form_contains_the_mass_matrix_at_every_posture_of_the_box(arm: str, tmp_path: Path) -> None:
    """``M(c) + sum_j dM/dq_j(c) delta_j`` with Lagrange's remainder: at random postures and the
    corners of random boxes (0.01-0.15 rad half-widths) each entry of ``M(q)`` (Pinocchio's, or
    the two-link arm's closed form) lies within the form's remainder of its linear part, at the
    posture's own ``eps``; so it does on a half of the box with the whole box's second-derivative
    bounds (what a search's halves inherit)."""
    from blfcontrol.models.enclosure import _box_numbers, taylor_mass_matrix

    arb = _flint().arb
    rng = np.random.default_rng(21)
    robot = _robot(arm, rng, tmp_path)
    n = robot.n
    for _ in range(2):
        c, w = rng.uniform(-2, 2, n), rng.uniform(0.01, 0.15, n)
        A, S = taylor_mass_matrix(robot, c - w, c + w)
        half_hi = c + w
        half_hi[0] = c[0]
        H, _ = taylor_mass_matrix(robot, c - w, half_hi, S)
        for T, lo, hi in ((A, c - w, c + w), (H, c - w, half_hi)):
            mid, rad = _box_numbers(lo, hi)
            for q in _points(lo, hi, rng, 60):
                Mq, eps = robot.mass_matrix(q), (q - mid) / rad
                for i in range(n):
                    for j in range(n):
                        assert _form_at(T[i, j], eps).contains(arb(float(Mq[i, j]))), (arm, q, i, j)


def test_the_vertex_bound_is_exact_for_an_affine_family_and_below_every_member() -> None:
    """``A(eps) = A0 + sum_k A_k eps_k``: positive definiteness at the vertices carries to the box
    (a convex cone), and lambda_min is concave in ``eps``, so its minimum over the box is the
    smallest vertex's. Without remainders the bound reaches it to the bisection's resolution
    (1e-3 of lambda_1(A0), plus the balls' rounding) and never passes it; with remainders ``|Y_ij|
    <= e_ij`` it lies below every member drawn (vertices and random points, random symmetric Y)."""
    rng = np.random.default_rng(22)
    checked = 0
    for trial in range(40):
        n, m = int(rng.integers(2, 6)), int(rng.integers(1, 5))
        X = rng.normal(size=(n, n))
        A0 = X @ X.T + 0.5 * np.eye(n)
        Ak = [0.2 * (B + B.T) for B in rng.normal(size=(m, n, n))]
        e = np.zeros((n, n)) if trial % 2 == 0 else 0.02 * np.abs(rng.normal(size=(n, n)))
        e = 0.5 * (e + e.T)
        A = np.empty((n, n), dtype=object)
        for i in range(n):
            for j in range(n):
                A[i, j] = Affine(float(A0[i, j]), [float(B[i, j]) for B in Ak], float(e[i, j]))
        vertex_min = min(np.linalg.eigvalsh(A0 + sum(s * B for s, B in zip(v, Ak)))[0]
                         for v in itertools.product((-1.0, 1.0), repeat=m))
        lam1 = np.linalg.eigvalsh(A0)[0]
        if not 0 < vertex_min:  # (the bisection searches [lambda_1 - |lambda_1|, lambda_1])
            continue
        bound = lambda_min_lower(A, vertices=m)
        if trial % 2 == 0:
            checked += 1
            assert vertex_min - 2e-3 * abs(lam1) <= bound <= vertex_min + 1e-12 * np.abs(A0).max()
        else:
            for _ in range(200):
                eps = rng.choice([-1.0, 1.0], m) if rng.random() < 0.5 else rng.uniform(-1, 1, m)
                Y = rng.uniform(-1, 1, (n, n)) * e
                Y = np.triu(Y) + np.triu(Y, 1).T
                assert bound <= np.linalg.eigvalsh(A0 + sum(s * B for s, B in zip(eps, Ak)) + Y)[0]
    assert checked >= 8  # the exactness was exercised


def test_the_taylor_form_certifies_a_box_of_the_panda_that_the_affine_form_cannot() -> None:
    """The first box of the bundled Panda's region (0.14-0.16 rad wide): its wrist's lambda_min =
    0.0065 lies below the affine form's remainders (0.2 in its base's entries), which certify only
    a negative bound; the Taylor form's (0.04), with the vertices of its seven angles, certify it
    positive definite, below every sampled posture's smallest eigenvalue."""
    from blfcontrol.models.enclosure import taylor_mass_matrix

    sc = bc.load_scenario("panda_real")
    lo, hi = region_boxes(sc)[0][0]
    robot = sc.robot
    affine = lambda_min_lower(affine_mass_matrix(robot, lo, hi))
    taylor = lambda_min_lower(taylor_mass_matrix(robot, lo, hi)[0], vertices=7)
    rng = np.random.default_rng(23)
    lam = min(np.linalg.eigvalsh(robot.mass_matrix(q))[0] for q in _points(lo, hi, rng, 300))
    assert affine < 0 < taylor <= lam


def test_a_proof_short_of_its_tolerance_is_proven_not_tight() -> None:
    """The example's three-joint arm: every box of its cover enclosed, the search then stopped by
    its time limit long before an unreachable tolerance (1e-6): the bounds hold (4000 postures of
    the region), so they are proven; ``tight`` says the search did not reach its tolerance, and
    ``gap`` how far it was."""
    path = Path(__file__).resolve().parents[1] / "examples" / "three_link_arm" / "scenario.toml"
    sc = bc.load_scenario(path, overrides={"controller.k": 60.0, "controller.K": 0.01, "controller.Gamma_normalized": 10.0})
    pb = proven_inertia_bounds(sc, tol=1e-6, tol_m2=1e-6, time_limit_s=3.0)
    assert pb["proven"] and not pb["tight"] and pb["timed_out"] and pb["gap"]["m1"] > 1e-6
    rng = np.random.default_rng(24)
    D = np.asarray(sc.Delta, float)
    lam = np.array([np.linalg.eigvalsh(sc.robot.mass_matrix(sc.trajectory(float(rng.uniform(0, sc.duration))).q
                                                            - rng.uniform(-D, D)))[[0, -1]] for _ in range(4000)])
    assert 0 < pb["m1"] <= lam[:, 0].min() and pb["m2"] >= lam[:, 1].max()


def test_forms_of_doubles_are_rounded_as_balls() -> None:
    """A nearly singular symmetric matrix of doubles (lambda_min = 1.65465762e-9, found by a
    review's random search) as forms with double centres: the products V^T A V of its congruence
    were rounded as doubles, without their error, and the bound came out 4e-17 above the true
    smallest eigenvalue. The forms now hold balls, so ``A - bound I`` is positive definite, as
    an exact LDL^T factorization in rationals shows."""
    from fractions import Fraction

    hexes = [["0x1.9c7154d240735p+0", "-0x1.067179394267cp-2", "-0x1.7db3f89e84985p+0"],
             ["-0x1.067179394267cp-2", "0x1.39cfeeeb7b291p+0", "0x1.caaef31b889ebp-3"],
             ["-0x1.7db3f89e84985p+0", "0x1.caaef31b889ebp-3", "0x1.614acabe56c44p+0"]]
    A0 = [[float.fromhex(h) for h in row] for row in hexes]
    A = np.empty((3, 3), dtype=object)
    for i in range(3):
        for j in range(3):
            A[i, j] = Affine(A0[i][j], [0.0], 0.0)
    for vertices in (0, 1):
        bound = lambda_min_lower(A, vertices=vertices)
        M = [[Fraction(A0[i][j]) - (Fraction(bound) if i == j else 0) for j in range(3)] for i in range(3)]
        for k in range(3):  # Gaussian elimination: the pivots of an LDL^T factorization
            assert M[k][k] > 0, (vertices, bound, k)
            for i in range(k + 1, 3):
                f = M[i][k] / M[k][k]
                for j in range(k, 3):
                    M[i][j] -= f * M[k][j]


def test_a_proof_given_no_time_says_nothing_was_enclosed() -> None:
    """No time at all: no box enclosed, no value reached at a point; nothing proven, nothing tight,
    the gap infinite (not 0 from a NaN) and the points' values NaN (not +-inf)."""
    pb = proven_inertia_bounds(bc.paper_scenario(), time_limit_s=0.0)
    assert not pb["proven"] and not pb["tight"] and pb["m1"] == -np.inf and pb["m2"] == np.inf
    assert "not all enclosed" in pb["reason"]
    assert pb["gap"] == {"m1": np.inf, "m2": np.inf} and np.isnan(pb["m1_point"]) and np.isnan(pb["m2_point"])
