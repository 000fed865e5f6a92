"""Theorem 1's conditions for a scenario: which are met, which are not, which are estimates.

Theorem 1 asks for

* ``min K_i >= max Delta_i^2`` (so that ``-e^T K_e e <= -||e||^2``, Eq. (Bound2)); per joint the
  requirement is ``K_e,i(0) >= 1``, which for the log barrier is ``K_i >= Delta_i^2``;
* ``|e_i(0)| < Delta_i`` (the barrier is defined at the start);
* ``k = (1/m1)(1 + zeta_1^2 k_n + zeta_2^2 k_n)``, Eq. (k), with ``k_n > 1 + (lambda_2/lambda_1)
  ||z(0)||^2``, Eq. (kn), where ``m1, m2`` bound the inertia matrix, Eq. (prop1), over the region the
  robot can reach, and ``zeta_1, zeta_2`` bound ``chi``, Eq. (chiBound).

``m1, m2`` are *estimated* here by sampling the reachable region ``{q_d(t) - e : |e_i| <= Delta_i}``
and refining the extremes locally; ``||z(0)||`` uses the scenario's true ``theta`` (known in
simulation, not on a real robot). For the two-link arm with the smooth-start sinusoid and the log
barrier, Eq. (k) is checked with ``zeta_1, zeta_2`` computed in closed form
(:func:`theorem_gain_two_link`); otherwise they are not computed and only its necessary part
``k >= 1/m1`` (``zeta = 0``) is checked.
"""

from __future__ import annotations

import math
from pathlib import Path
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from .barriers import AsymmetricLogBarrier, LogBarrier, bound_excess
from .controllers.blf import BLFController
from .models.two_link import TwoLinkArm
from .scenario import Scenario
from .trajectories import SmoothStartSinusoid

__all__ = ["ModelConstants", "format_conditions", "gain_conditions", "inertia_bounds", "proven_inertia_bounds",
           "region_boxes", "sampled_constants",
           "theorem_gain", "theorem_gain_two_link", "trajectory_bounds", "two_link_constants"]

FloatArray = NDArray[np.float64]


#: The names of two conditions the report refers to by name.
ZETA_LINE = "zeta_m, zeta_c1, zeta_c2, zeta_g (Eqs. (prop4a)-(prop4d))"
EQ_K = "k = (1/m1)(1 + (zeta_1^2 + zeta_2^2) k_n) (Eq. (k))"
LINEAR_TEST = "the loop linearized about q_d is stable (a necessary test; module stability)"


def inertia_bounds(scenario: Scenario, *, samples: int = 4000, seed: int = 0,
                   k: Any = None) -> dict[str, Any]:
    """Estimated ``(m1, m2)`` of Eq. (prop1) over the reachable region of ``scenario``.

    The region is ``{q_d(t) - e : t in [0, duration], |e_i| <= Delta_i}``; ``samples`` random
    points of it (and the ``q_d`` grid itself) are evaluated, and the extreme ones refined with
    bounded L-BFGS-B. The result is an estimate: a sampled extremum can miss a narrow one.

    With per-joint gains ``k`` also ``mu``, the smallest ``lambda_min(sym(M(q) diag(k)))``: the
    constant of Eq. (Bound1) with a ``k`` per joint, ``-eta^T M diag(k) eta <= -mu ||eta||^2``
    (``M diag(k)`` is what multiplies ``eta`` in Eq. (Metadot) when ``k`` differs per joint; with
    one ``k``, ``mu = k m1``).
    """
    rng = np.random.default_rng(seed)
    n = scenario.n
    T = float(scenario.duration)
    Delta = np.asarray(scenario.Delta)
    plant = scenario.robot

    def q_of(z: np.ndarray) -> np.ndarray:
        return scenario.trajectory(float(z[0])).q - z[1:]

    def lam(z: np.ndarray) -> np.ndarray:
        return np.linalg.eigvalsh(plant.mass_matrix(q_of(z)))

    ts = np.concatenate([np.linspace(0.0, T, min(samples, 2001)), rng.uniform(0.0, T, samples)])
    es = np.concatenate([np.zeros((min(samples, 2001), n)), rng.uniform(-1, 1, (samples, n)) * Delta])
    Z = np.column_stack([ts, es])
    L = np.array([lam(z)[[0, -1]] for z in Z])
    bounds = [(0.0, T)] + [(-d, d) for d in Delta]
    lo_best, hi_best = float(L[:, 0].min()), float(L[:, 1].max())
    for z0 in Z[np.argsort(L[:, 0])[:3]]:
        r = minimize(lambda z: lam(z)[0], z0, method="L-BFGS-B", bounds=bounds)
        lo_best = min(lo_best, float(r.fun))
    for z0 in Z[np.argsort(-L[:, 1])[:3]]:
        r = minimize(lambda z: -lam(z)[-1], z0, method="L-BFGS-B", bounds=bounds)
        hi_best = max(hi_best, float(-r.fun))
    out = {"m1": lo_best, "m2": hi_best, "points": int(Z.shape[0]),
           "method": f"{Z.shape[0]} samples of the reachable region + L-BFGS-B refinement"}
    if k is not None:
        kk = np.broadcast_to(np.asarray(k, float), (n,))

        def mu_at(z: np.ndarray) -> float:
            MK = plant.mass_matrix(q_of(z)) * kk[None, :]
            return float(np.linalg.eigvalsh(0.5 * (MK + MK.T))[0])

        mus = np.array([mu_at(z) for z in Z[:: max(1, Z.shape[0] // 1500)]])  # a third of the points
        mu = float(mus.min())
        for z0 in Z[:: max(1, Z.shape[0] // 1500)][np.argsort(mus)[:3]]:
            r = minimize(mu_at, z0, method="L-BFGS-B", bounds=bounds)
            mu = min(mu, float(r.fun))
        out["mu"] = mu
    return out


#: The most boxes a proof's cover may have (about 10 s to build them): a bound tiny against the
#: motion would need millions.
MAX_REGION_BOXES = 500_000


class _TooManyBoxes(Exception):
    """The region's cover would need more than :data:`MAX_REGION_BOXES` boxes."""


def region_boxes(scenario: Scenario, *, spread: float = 0.5) -> tuple[list[tuple[FloatArray, FloatArray]], bool]:
    """Boxes of postures that cover the region ``{q_d(t) - e : t in [0, duration], -Delta_lower
    <= e <= Delta_upper}``, and whether the cover is proven. The run is cut into intervals over
    which each joint's ``q_d`` moves at most ``spread`` times half its bound's width; over one,
    ``q_d(t)`` lies within ``q_d(t_m) +- v_i h / 2`` (``v_i`` a bound of ``|dq_d,i|``, ``h`` its
    length, ``t_m`` its middle): in closed form for the smooth-start sinusoid (proven), else
    sampled (:func:`trajectory_bounds`' way, per joint: not proven). Raises ``_TooManyBoxes``
    past :data:`MAX_REGION_BOXES`."""
    traj = scenario.trajectory
    T = float(scenario.duration)
    lower, upper = (np.asarray(b, float) for b in scenario.bounds)
    rounding = 1e-12
    if isinstance(traj, SmoothStartSinusoid):
        v, _ = _smooth_start_joint_bounds(traj)
        proven = True
        # q_d(t_m) in doubles: sin's argument omega t carries its rounding (~1e-16 omega T)
        rounding = 1e-12 + 1e-15 * float(np.max(np.abs(traj.frequency))) * T * float(np.max(np.abs(traj.amplitude)))
    else:
        N = int(min(200_000, max(2_000, np.ceil(T / 1e-3)))) + 1
        t = np.linspace(0.0, T, N)
        m = traj(t)
        v = np.abs(m.dq).max(axis=0) + 0.5 * (T / (N - 1)) * np.abs(m.ddq).max(axis=0)
        proven = False
    side = 0.5 * (lower + upper)  # half the bound's width: a box's own half-width in e
    h = float(np.min(np.where(v > 0, 2.0 * spread * side / np.maximum(v, 1e-300), np.inf)))
    pieces = max(1, int(min(np.ceil(T / h), 1e18))) if math.isfinite(h) else 1
    if pieces > MAX_REGION_BOXES:
        raise _TooManyBoxes(f"the region's cover would need {pieces:.3g} boxes (more than {MAX_REGION_BOXES}: the "
                            "bound is tiny against the desired motion's speed), so it is not searched")
    edges = np.linspace(0.0, T, pieces + 1)
    boxes = []
    for ta, tb in zip(edges[:-1], edges[1:]):
        qm = traj(0.5 * (ta + tb)).q
        half = v * (0.5 * (tb - ta)) + rounding * (1.0 + np.abs(qm))  # (the rounding of q_d(t_m))
        boxes.append((qm - half - upper, qm + half + lower))  # q = q_d - e
    return boxes, proven


def _plants(scenario: Scenario) -> list[Any]:
    """The robot model and the plant each payload change makes (a proof holds for all of them)."""
    from .disturbances import PayloadChange

    return [scenario.robot] + [scenario.robot.with_theta(d.theta) for d in scenario.disturbances
                               if isinstance(d, PayloadChange)]


def _cover(scenario: Scenario, spread: float) -> tuple[list[tuple[FloatArray, FloatArray]], bool, str | None]:
    """:func:`region_boxes`, or no boxes and why where there would be too many."""
    try:
        boxes, proven = region_boxes(scenario, spread=spread)
    except _TooManyBoxes as exc:
        return [], False, str(exc)
    return boxes, proven, None


def _certify_min(items: list[tuple[Any, FloatArray, FloatArray]], evaluate: Any, names: list[str],
                 tol: dict[str, float], time_limit_s: float, t_start: float, start: dict[str, float],
                 progress: Any, stop: Any = None, centres_in_region: bool = True) -> dict[str, Any]:
    """Branch and bound: certified lower bounds of ``min`` over the boxes ``items`` (``(robot, lo,
    hi)``) of each quantity ``names``. ``evaluate(robot, lo, hi, which, parent)`` gives, per name of
    ``which``, ``(a bound below every value in the box, the value at its centre, per joint the
    share of the box's width in the bound)``, and what the box's halves are handed as ``parent``
    (``None`` for the first boxes; e.g. bounds that hold over the box, hence over its halves).
    With ``centres_in_region`` false the first boxes' centres are points of the cover, not of the
    region: ``first`` is then ``start`` alone. Each box is evaluated once for all names; then the
    name furthest from its tolerance has its box with the worst bound halved along the joint with
    the largest share (not the widest joint: a base's yaw leaves ``M`` unchanged), until every
    bound is within ``tol[name]`` (relative) of the best centre's value (``start`` values, reached
    elsewhere, included), or ``time_limit_s`` since ``t_start`` has passed (a box not evaluated
    yet counts as ``-inf``). Returns ``certified``, ``first`` (the best value at the first boxes'
    centres and ``start``), ``target`` (at every centre), ``done`` (per name: within its
    tolerance), ``evaluated``, ``timed_out`` and ``stopped``. ``progress(evaluations)`` after
    each; ``stop(certified, target)``, if given, ends the search early when it returns true (the
    bounds so far decide what they are for)."""
    import heapq
    import time

    heaps: dict[str, list] = {name: [] for name in names}
    first = {name: start.get(name, np.inf) for name in names}
    target = dict(first)
    evaluated, counter, timed_out = 0, 0, False
    for robot, lo, hi in items:
        if time.perf_counter() - t_start > time_limit_s:  # the boxes left are not certified
            timed_out = True
            for name in names:
                heapq.heappush(heaps[name], (-np.inf, counter, robot, lo, hi, None, None))
                counter += 1
            continue
        values, carry = evaluate(robot, lo, hi, tuple(names), None)
        evaluated += 1
        for name in names:
            bound, point, share = values[name]
            if centres_in_region:
                first[name] = min(first[name], point)
            target[name] = min(target.get(name, np.inf), point, first[name])
            heapq.heappush(heaps[name], (bound, counter, robot, lo, hi, share, carry))
            counter += 1
        if progress is not None:
            progress(evaluated)

    def gap(name: str) -> float:
        """How far the worst bound is past its tolerance (<= 0: within it)."""
        lb = heaps[name][0][0]
        # (1e-300: a quantity that is exactly zero, whose bound rounds up to the smallest double)
        allowed = tol[name] * abs(target[name]) + 1e-300
        return math.inf if not math.isfinite(lb) else (target[name] - lb - allowed) / (abs(target[name]) + 1e-300)

    stopped = False
    while not timed_out:
        worst = max(names, key=gap)
        if gap(worst) <= 0:
            break
        if stop is not None and all(math.isfinite(heaps[name][0][0]) for name in names) and stop(
                {name: heaps[name][0][0] for name in names}, dict(target)):
            stopped = True
            break
        if time.perf_counter() - t_start > time_limit_s:
            timed_out = True
            break
        _, _, robot, lo, hi, share, parent = heapq.heappop(heaps[worst])
        j = int(np.argmax(hi - lo if share is None or not np.any(share > 0) else share))
        cut = 0.5 * (lo[j] + hi[j])
        for a, b in ((lo, np.where(np.arange(lo.size) == j, cut, hi)), (np.where(np.arange(lo.size) == j, cut, lo), hi)):
            values, carry = evaluate(robot, a, b, (worst,), parent)
            bound, point, child_share = values[worst]
            evaluated += 1
            if progress is not None:
                progress(evaluated)
            target[worst] = min(target[worst], point)  # a point of the cover: the best a bound can reach
            heapq.heappush(heaps[worst], (bound, counter, robot, a, b, child_share, carry))
            counter += 1
    done = {name: gap(name) <= 0 for name in names}
    return {"certified": {name: heaps[name][0][0] for name in names}, "first": first, "target": target,
            "done": done, "evaluated": evaluated, "timed_out": timed_out, "stopped": stopped,
            "gap": {name: max(0.0, (target[name] - heaps[name][0][0]) / (abs(target[name]) + 1e-300)) for name in names}}


#: At most this many angles of a box have their vertices enumerated where the Taylor form's bound
#: is tried (``lambda_min_lower``'s ``vertices``: 2^8 interval factorizations at most a box).
VERTEX_ANGLES = 8


def _gap(point: float, bound: float) -> float:
    """``(point - bound) / |point|``: how far a lower bound lies below a value reached (inf if either is
    not a number)."""
    gap = (point - bound) / abs(point) if point != 0 else math.inf
    return float(gap) if math.isfinite(gap) else math.inf


def proven_inertia_bounds(scenario: Scenario, *, k: Any = None, tol: float = 0.03, tol_m2: float = 0.1,
                          time_limit_s: float = 30.0, spread: float = 0.5, known: dict[str, float] | None = None,
                          progress: Any = None) -> dict[str, Any]:
    """``m1, m2`` of Eq. (prop1) over the region Theorem 1 needs (:func:`region_boxes`),
    *proven*: lower and upper bounds that hold for every posture of the region, by branch and
    bound on rigorous enclosures (:mod:`blfcontrol.models.enclosure`: the model's compiled mass
    matrix evaluated in affine arithmetic on balls, and
    :func:`~blfcontrol.models.enclosure.lambda_min_lower`; where a box's affine form is too wide,
    also its second-order Taylor form, :func:`~blfcontrol.models.enclosure.taylor_mass_matrix`,
    whose bound enumerates the vertices of up to :data:`VERTEX_ANGLES` of its angles), for the
    scenario's robot model and, after each payload change, the plant it becomes (the bounds hold
    for all of them).

    The search runs over the region's boxes merged where they overlap (:func:`merged_boxes`: a
    periodic ``q_d`` revisits its postures). Each box's certified bound is compared with the best
    value found at a point: the region's boxes' centres (``q_d(t_m)``, in the region), ``known``
    (values reached at points of the region, e.g. :func:`inertia_bounds`' ``m1``, ``m2``, ``mu``),
    and the searched boxes' centres (in the cover only); the box with the worst certified bound is halved (``_certify_min``: along the
    joint that moves its entries most, :func:`~blfcontrol.models.enclosure.smear`) until that bound is within ``tol`` (relative; ``tol_m2`` for ``m2``,
    which Eq. (k) needs less tightly) of that value, or ``time_limit_s`` has passed. The certified ``m1`` is the smallest
    certified bound over the boxes then left (``m2`` the largest); ``m1_point``, ``m2_point``
    the extreme values at points of the region (the region's boxes' centres and ``known``): the
    true extremes lie between. With per-joint gains ``k`` also ``mu``'s certified lower bound
    (``lambda_min(sym(M diag(k)))``). ``proven`` (``m1`` and ``m2``; ``mu_proven`` for ``mu``)
    once every box of the cover has been enclosed and the certified ``m1`` is positive (the bounds
    hold then, however far from the points' values the search left them: ``gap``, relative);
    false when the region's cover is not proven (a trajectory without a closed-form speed bound:
    then nothing is searched, ``reason`` says so), or the time ran out before every box was
    enclosed (a box not enclosed yet counts as ``-inf``) or before ``m1 > 0`` was certified.
    ``tight`` (``mu_tight``): every bound within its tolerance. ``progress(enclosures)`` is called
    after each enclosure."""
    import time

    from .models.enclosure import affine_mass_matrix, centres, lambda_min_lower, smear, taylor_mass_matrix

    t_start = time.perf_counter()
    boxes, cover_proven, too_many = _cover(scenario, spread)
    kk = None if k is None else np.broadcast_to(np.asarray(k, float), (scenario.n,))
    names = ["m1", "m2"] + ([] if kk is None else ["mu"])
    models = _plants(scenario)
    out: dict[str, Any] = {"region_boxes": len(boxes), "cover_proven": cover_proven, "tol": tol, "models": len(models)}
    if not cover_proven:
        nan = math.nan
        out.update(m1=-np.inf, m2=np.inf, m1_point=nan, m2_point=nan, boxes=0, seconds=0.0, proven=False,
                   tight=False, gap={"m1": np.inf, "m2": np.inf}, timed_out=False,
                   reason=too_many or ("the desired motion's speed bound is sampled (not in closed form), so the "
                                       "boxes are not proven to cover the region"),
                   method="not searched")
        if kk is not None:
            out.update(mu=-np.inf, mu_point=nan, mu_proven=False, mu_tight=False)
        return out

    def matrices(A: np.ndarray) -> dict[str, np.ndarray]:
        mats = {"m1": A, "m2": -A}  # lambda_max(A) = -lambda_min(-A)
        if kk is not None:
            D = np.diag(kk)
            mats["mu"] = 0.5 * (A @ D + D @ A)
        return mats

    def centre(A: np.ndarray) -> float:
        c = centres(A)
        return float(np.linalg.eigvalsh(0.5 * (c + c.T))[0])

    tols = {name: tol_m2 if name == "m2" else tol for name in names}
    taylor_forms = 0
    renew = max(2, scenario.n)  # halvings after which a box's bounds are its own again (each joint's ~once)
    deadline = t_start + time_limit_s

    def evaluate(robot: Any, lo: FloatArray, hi: FloatArray, which: tuple[str, ...],  # noqa: ANN401
                 parent: tuple[np.ndarray, int] | None) -> tuple[dict, tuple[np.ndarray, int] | None]:
        # the affine form first (a tenth of the cost); where its bound would have the box halved
        # (short of the box's centre by more than the tolerance), the Taylor form too, and the
        # better of the two bounds (both hold). The second derivatives' bounds are the parent's
        # (``renew`` halvings at most: a fortieth of the cost), or the box's own.
        nonlocal taylor_forms
        mats, taylor = matrices(affine_mass_matrix(robot, lo, hi)), None
        carry = None if parent is None else (parent[0], parent[1] + 1)
        out = {}
        for name in which:
            bound, point = lambda_min_lower(mats[name]), centre(mats[name])
            # (past the time limit no Taylor form is started: with many joints one takes seconds)
            if bound < point - tols[name] * abs(point) and (taylor is not None or time.perf_counter() < deadline):
                if taylor is None:
                    if carry is not None and carry[1] >= renew:
                        carry = None
                    T, S = taylor_mass_matrix(robot, lo, hi, None if carry is None else carry[0])
                    carry = (S, 0) if carry is None else carry
                    taylor = matrices(T)
                    taylor_forms += 1
                bound = max(bound, lambda_min_lower(taylor[name], vertices=VERTEX_ANGLES))
            out[name] = (bound, point, smear(mats[name]))
        return out, carry

    known = dict(known or {})
    # the values at points of the region, the region's boxes' centres (each box is centred on q_d(t_m)),
    # which the merged boxes' need not be; and the merged boxes searched (a periodic q_d revisits its
    # postures: the bundled arms' 342 boxes are 31, each enclosed once instead of about ten times)
    for robot in models:
        for m, (lo, hi) in enumerate(boxes):
            if m % 256 == 0 and time.perf_counter() > deadline:
                break  # (values at points only: the search's time is the proof's)
            Mc = np.asarray(robot.mass_matrix(0.5 * (lo + hi)), float)
            lam = np.linalg.eigvalsh(Mc)
            at = {"m1": lam[0], "m2": lam[-1]}
            if kk is not None:
                at["mu"] = np.linalg.eigvalsh(0.5 * (Mc * kk + kk[:, None] * Mc))[0]
            for name, v in at.items():
                known[name] = float(v) if name not in known else (max if name == "m2" else min)(known[name], float(v))
    region_count = len(boxes)
    boxes = merged_boxes(boxes, deadline=deadline)
    start = {name: (-known[name] if name == "m2" else known[name]) for name in names if name in known}
    bb = _certify_min([(robot, lo, hi) for robot in models for lo, hi in boxes], evaluate, names, tols,
                      time_limit_s, t_start, start, progress, centres_in_region=False)
    certified, region_point, done, evaluated, timed_out = (bb[key] for key in
                                                           ("certified", "first", "done", "evaluated", "timed_out"))
    # a proof once every box of the cover is enclosed (a bound is then finite) and m1 > 0, an
    # inertia bound Eq. (prop1) can be: however far the search left it from the values at points
    enclosed = all(math.isfinite(certified[name]) for name in ("m1", "m2"))
    proven = enclosed and certified["m1"] > 0
    seconds = time.perf_counter() - t_start
    reason = (None if proven else f"the cover's boxes were not all enclosed in {time_limit_s:g} s" if not enclosed
              else f"the certified m1 is not positive after {seconds:.1f} s (m1 >= {certified['m1']:.4g})")
    m1_point = region_point["m1"] if math.isfinite(region_point["m1"]) else math.nan  # (none reached in time)
    m2_point = -region_point["m2"] if math.isfinite(region_point["m2"]) else math.nan
    out.update({
        "m1": certified["m1"], "m2": -certified["m2"], "m1_point": m1_point, "m2_point": m2_point,
        "boxes": evaluated, "seconds": seconds,
        "proven": proven, "tight": bool(proven and done["m1"] and done["m2"]), "timed_out": timed_out,
        # how far below (above) the values at the region's points the bounds are, relative
        "gap": {"m1": _gap(m1_point, certified["m1"]), "m2": _gap(-m2_point, certified["m2"])},
        "reason": reason,
        "method": (f"branch and bound over {len(boxes)} boxes covering the region (merged from its {region_count})"
                   + (f", for the arm and its {len(models) - 1} payload change(s)" if len(models) > 1 else "")
                   + f", {evaluated} enclosures of M in affine arithmetic on balls ({taylor_forms} also as a "
                   "second-order Taylor form)"),
    })
    if kk is not None:
        out["mu"], out["mu_point"] = certified["mu"], region_point["mu"] if math.isfinite(region_point["mu"]) else math.nan
        out["mu_proven"] = bool(math.isfinite(certified["mu"]))
        out["mu_tight"] = bool(out["mu_proven"] and done["mu"])
    return out


def merged_boxes(boxes: list[tuple[FloatArray, FloatArray]], growth: float = 0.25,
                 deadline: float = math.inf) -> list[tuple[FloatArray, FloatArray]]:
    """Fewer boxes covering what ``boxes`` cover: each box joins the first kept box whose hull with
    it is at most ``1 + growth`` times the box's own width on every joint (and the hull replaces
    it), else it is kept. A periodic desired motion revisits its postures, and its region's boxes
    (:func:`region_boxes`, cut by time) with it: the bundled arms' 342 boxes merge into about 30.
    Past ``deadline`` (a ``time.perf_counter()`` value) the boxes left are kept as they are (the
    comparisons grow with the square of the count: a tiny bound makes hundreds of thousands)."""
    import time

    lo_k: list[FloatArray] = []
    hi_k: list[FloatArray] = []
    for m, (lo, hi) in enumerate(boxes):
        if m % 256 == 0 and time.perf_counter() > deadline:
            lo_k += [np.array(b[0], float) for b in boxes[m:]]
            hi_k += [np.array(b[1], float) for b in boxes[m:]]
            break
        if lo_k:
            L, H = np.array(lo_k), np.array(hi_k)
            hull = np.maximum(H, hi) - np.minimum(L, lo)
            ok = np.all(hull <= (1.0 + growth) * (hi - lo), axis=1)  # (the box's own width: no snowball)
            if ok.any():
                i = int(np.argmax(ok))
                lo_k[i], hi_k[i] = np.minimum(lo_k[i], lo), np.maximum(hi_k[i], hi)
                continue
        lo_k.append(np.array(lo, float))
        hi_k.append(np.array(hi, float))
    return list(zip(lo_k, hi_k))


def proven_constants(scenario: Scenario, *, tol: float = 0.1, time_limit_s: float = 30.0, spread: float = 0.5,
                     progress: Any = None, stop: Any = None) -> dict[str, Any]:
    """``zeta_m, zeta_c1, zeta_c2, zeta_g`` of Eqs. (prop4a)-(prop4d) over the region Theorem 1
    needs, *proven*: upper bounds that hold for every posture of the region (and every segment
    from ``q_d(t)`` to a posture ``q_d(t) - e`` of it, which the region's box at ``t`` holds), by
    branch and bound (``_certify_min``) over :func:`merged_boxes` of :func:`region_boxes` on
    :func:`~blfcontrol.models.enclosure.box_constants`: the model's own kernels differentiated
    forward (to second order for ``zeta_c2``) in affine arithmetic on balls, the norms bounded in
    ball arithmetic. Each is the supremum of a bound that holds at each posture (the mean value
    theorem and Cauchy-Schwarz, see ``box_constants``), so it can lie above the best constant (a
    ratio of differences, which :func:`sampled_constants` estimates): that is the method's
    conservatism, apart from the search's ``tol`` (relative, against the same quantity at the
    boxes' centres, ``*_point``, which need not lie in the region). For the robot model and each
    plant a payload change makes.

    Every bound is proven once each box of the cover has been enclosed (``proven``; false when the
    cover is not proven, a trajectory without a closed-form speed bound, or the time ran out
    before); the search then tightens them until each is within ``tol`` of its ``*_point``
    (``tight``; ``gap`` the largest relative gap left), ``time_limit_s`` has passed, or
    ``stop(upper, at_points)`` (dicts of the four) returns true: e.g. when the bounds decide Eq. (k)
    either way. ``progress(evaluations)`` after each box."""
    import time

    from .models.enclosure import ZETAS, box_constants

    t_start = time.perf_counter()
    region, cover_proven, too_many = _cover(scenario, spread)
    boxes = merged_boxes(region, deadline=t_start + time_limit_s)
    models = _plants(scenario)
    out: dict[str, Any] = {"region_boxes": len(region), "merged_boxes": len(boxes), "cover_proven": cover_proven,
                           "tol": tol, "models": len(models)}
    if not cover_proven:
        out.update(dict.fromkeys(ZETAS, np.inf), proven=False, tight=False, gap=np.inf, stopped=False,
                   timed_out=False, evaluated=0, seconds=0.0,
                   reason=too_many or ("the desired motion's speed bound is sampled (not in closed form), so the "
                                       "boxes are not proven to cover the region"), method="not searched")
        return out

    def evaluate(robot: Any, lo: FloatArray, hi: FloatArray, which: tuple[str, ...],  # noqa: ANN401
                 parent: None) -> tuple[dict, None]:  # noqa: ARG001
        up = box_constants(robot, lo, hi, which)
        at = box_constants(robot, 0.5 * (lo + hi), None, which)
        # a maximum as the minimum of its negative
        return {name: (-up[name], -at[name], up["smear"][name]) for name in which}, None

    def decided(certified: dict[str, float], target: dict[str, float]) -> bool:
        return bool(stop({name: -v for name, v in certified.items()}, {name: -v for name, v in target.items()}))

    bb = _certify_min([(robot, lo, hi) for robot in models for lo, hi in boxes], evaluate, list(ZETAS),
                      dict.fromkeys(ZETAS, tol), time_limit_s, t_start, {}, progress,
                      None if stop is None else decided)
    out.update({name: -bb["certified"][name] for name in ZETAS})
    out.update({f"{name}_point": -bb["target"][name] for name in ZETAS})
    proven = all(math.isfinite(out[name]) for name in ZETAS)
    out.update({
        "proven": proven, "tight": all(bb["done"].values()), "gap": max(bb["gap"].values()),
        "stopped": bb["stopped"], "timed_out": bb["timed_out"], "evaluated": bb["evaluated"],
        "seconds": time.perf_counter() - t_start,
        "reason": None if proven else f"the cover's boxes were not all enclosed in {time_limit_s:g} s",
        "method": (f"branch and bound over {len(boxes)} boxes covering the region (merged from its {len(region)})"
                   + (f", for the arm and its {len(models) - 1} payload change(s)" if len(models) > 1 else "")
                   + f", {bb['evaluated']} enclosures of M's and G's derivatives in affine arithmetic on balls"),
    })
    return out


def _smooth_start_bounds(traj: SmoothStartSinusoid) -> tuple[float, float]:
    """Upper bounds of ``sup_t ||dq_d||`` and ``sup_t ||ddq_d||`` for Eq. (expdesiredtraj).

    With ``s = 1 - exp(-c t^3)``: ``dq_d,i = A_i (w_i cos(w_i t) s + sin(w_i t) s')`` and
    ``ddq_d,i = A_i (-w_i^2 sin s + 2 w_i cos s' + sin s'')``, ``0 <= s < 1``. In ``u = c t^3``,
    ``s' = 3 c^(1/3) u^(2/3) e^-u <= 3 c^(1/3) (2/3)^(2/3) e^(-2/3)`` and
    ``|s''| <= (6 c^(2/3) u^(1/3) + 9 c^(2/3) u^(4/3)) e^-u``, each term at its own maximum
    (``u = 1/3`` and ``u = 4/3``). Closed form, so the bounds hold for every ``t``, not only on a grid.
    """
    v, a = _smooth_start_joint_bounds(traj)
    return float(np.linalg.norm(v)), float(np.linalg.norm(a))


def _smooth_start_joint_bounds(traj: SmoothStartSinusoid) -> tuple[FloatArray, FloatArray]:
    """Per joint, upper bounds of ``sup_t |dq_d,i|`` and ``sup_t |ddq_d,i|`` (see
    :func:`_smooth_start_bounds`)."""
    A = np.abs(np.asarray(traj.amplitude))
    w = np.abs(np.asarray(traj.frequency))
    c = float(traj.ramp_rate)
    s1 = 3.0 * c ** (1 / 3) * (2 / 3) ** (2 / 3) * np.exp(-2 / 3)
    s2 = c ** (2 / 3) * (6.0 * (1 / 3) ** (1 / 3) * np.exp(-1 / 3) + 9.0 * (4 / 3) ** (4 / 3) * np.exp(-4 / 3))
    return A * (w + s1), A * (w * w + 2.0 * w * s1 + s2)


@dataclass(frozen=True)
class ModelConstants:
    """The constants Theorem 1's proof uses, over a set of postures ``q``:

    * ``m1, m2``: ``m1 I <= M(q) <= m2 I``, Eq. (prop1);
    * ``zeta_m``: ``||M(q) - M(q_d)|| <= zeta_m ||q - q_d||``, Eq. (prop4a) (with ``q_d`` on the
      desired motion);
    * ``zeta_c1``: ``||V_m(q, v)|| <= zeta_c1 ||v||``, Eq. (prop4b);
    * ``zeta_c2``: ``||V_m(q, v) - V_m(q_d, v)|| <= zeta_c2 ||q - q_d|| ||v||``, Eq. (prop4c);
    * ``zeta_g``: ``||G(q) - G(q_d)|| <= zeta_g ||q - q_d||``, Eq. (prop4d);
    * ``f``: ``||F(v) - F(u)|| <= f ||v - u||``, the friction's Lipschitz constant (``max F_d`` for
      viscous friction; a Coulomb term ``F_c tanh(v / eps)`` adds ``F_c / eps``).

    Spectral norms. ``proven``: computed in closed form (bounds that hold for every ``q``), or
    estimated (``method`` says how)."""

    m1: float
    m2: float
    zeta_m: float
    zeta_c1: float
    zeta_c2: float
    zeta_g: float
    f: float
    proven: bool
    method: str


def two_link_constants(robot: TwoLinkArm) -> ModelConstants:
    """:class:`ModelConstants` of the two-link arm in closed form, for every ``q``.

    ``M(q) - M(q_d) = p3 (cos q2 - cos q_d2) [[2, 1], [1, 0]]`` gives ``zeta_m = (1 + sqrt 2) p3``
    (``|cos a - cos b| <= |a - b|``; ``||[[2, 1], [1, 0]]|| = 1 + sqrt 2``), and
    ``V_m(q, v) = p3 sin q2 [[-v2, -(v1 + v2)], [v1, 0]] = p3 sin q2 (v1 C_1 + v2 C_2)`` with
    ``||C_1|| = 1, ||C_2|| = sqrt 2`` gives ``||V_m(q, v)|| <= sqrt 3 p3 ||v||`` (Cauchy-Schwarz),
    so ``zeta_c1 = zeta_c2 = sqrt 3 p3``; no gravity; ``f = max(fd1, fd2)``. ``m1, m2`` are the
    extreme eigenvalues of ``M`` at ``cos q2 = +-1`` (``M`` is affine in ``cos q2``, so its smallest
    eigenvalue is concave and its largest convex in it)."""
    p1, p2, p3, fd1, fd2 = (float(x) for x in robot.theta)
    eig = [np.linalg.eigvalsh(np.array([[p1 + 2 * p3 * c, p2 + p3 * c], [p2 + p3 * c, p2]])) for c in (-1.0, 1.0)]
    return ModelConstants(
        m1=min(float(e[0]) for e in eig), m2=max(float(e[-1]) for e in eig), zeta_m=(1.0 + np.sqrt(2.0)) * p3,
        zeta_c1=np.sqrt(3.0) * p3, zeta_c2=np.sqrt(3.0) * p3, zeta_g=0.0, f=max(fd1, fd2), proven=True,
        method="closed form, every q")


def _coriolis_columns(robot: Any, q: FloatArray) -> list[FloatArray]:
    """``C_j = V_m(q, e_j)``: ``V_m(q, v) = sum_j v_j C_j`` (``V_m`` is linear in ``v``)."""
    n = q.size
    return [np.asarray(robot.coriolis(q, np.eye(n)[j]), float) for j in range(n)]


def _coriolis_bound(cols: list[FloatArray]) -> float:
    """``sqrt(sum_j ||C_j||^2)``, which bounds ``||sum_j v_j C_j|| / ||v||`` for every ``v``
    (Cauchy-Schwarz): a bound at this ``q``, not an estimate of one."""
    return float(np.sqrt(sum(np.linalg.norm(c, 2) ** 2 for c in cols)))


def friction_lipschitz(robot: Any) -> float:
    """``f`` of :class:`ModelConstants`: ``max_i (F_d,i + F_c,i / eps)`` for an arm with those
    attributes; otherwise the largest slope of the friction at rest, by central differences."""
    if hasattr(robot, "damping") and hasattr(robot, "coulomb"):
        return float(np.max(np.asarray(robot.damping, float) + np.asarray(robot.coulomb, float) / robot.coulomb_eps))
    n, h = robot.n, 1e-7
    return float(max(abs(robot.friction(h * np.eye(n)[i])[i] - robot.friction(-h * np.eye(n)[i])[i]) / (2 * h)
                     for i in range(n)))


def sampled_constants(scenario: Scenario, *, samples: int = 3000, seed: int = 0,
                      inertia: dict[str, Any] | None = None) -> ModelConstants:
    """:class:`ModelConstants` of ``scenario``'s arm over the region the bound keeps it in,
    ``{q_d(t) - e : t in [0, duration], |e_i| <= Delta_i}``, *estimated*: ``samples`` random
    ``(t, e)`` of it (half of them with a small ``e``, where a ratio such as ``||M(q) - M(q_d)||
    / ||e||`` tends to its derivative), each extreme then refined by bounded L-BFGS-B from the
    three worst samples. ``zeta_c1`` at each posture is a bound (``sqrt(sum ||C_j||^2)``), its
    maximum over the region an estimate. Not a proof: an extreme narrower than the samples'
    spacing can be missed (the tests hold the estimates against brute-force scans). ``inertia``:
    an :func:`inertia_bounds` result to take ``m1, m2`` from."""
    rng = np.random.default_rng(seed)
    n = scenario.n
    T = float(scenario.duration)
    Delta = np.maximum(np.asarray(scenario.bounds[0]), np.asarray(scenario.bounds[1]))
    robot, traj = scenario.robot, scenario.trajectory
    ib = inertia_bounds(scenario, samples=samples, seed=seed) if inertia is None else inertia  # (one m1 per report)

    def parts(z: FloatArray) -> tuple[FloatArray, FloatArray]:
        qd = traj(float(z[0])).q
        return qd, qd - z[1:]

    def ratios(z: FloatArray) -> FloatArray:
        """``[zeta_m, zeta_c1, zeta_c2, zeta_g]`` candidates at ``z = (t, e)``."""
        qd, q = parts(z)
        e = max(float(np.linalg.norm(z[1:])), 1e-12)
        cq, cd = _coriolis_columns(robot, q), _coriolis_columns(robot, qd)
        return np.array([
            np.linalg.norm(robot.mass_matrix(q) - robot.mass_matrix(qd), 2) / e,
            _coriolis_bound(cq),
            _coriolis_bound([a - b for a, b in zip(cq, cd)]) / e,
            np.linalg.norm(np.asarray(robot.gravity(q)) - np.asarray(robot.gravity(qd))) / e,
        ])

    m = max(64, samples // 4)  # Coriolis columns cost n model calls a posture: fewer samples
    ts = rng.uniform(0.0, T, m)
    scale = np.where(rng.uniform(size=(m, 1)) < 0.5, 1e-3, 1.0)  # half near q_d: the derivative's side
    es = rng.uniform(-1.0, 1.0, (m, n)) * Delta * scale
    Z = np.column_stack([ts, es])
    R = np.array([ratios(z) for z in Z])
    best = R.max(axis=0)
    bounds = [(0.0, T)] + [(-d, d) for d in Delta]
    for c in range(4):
        for z0 in Z[np.argsort(-R[:, c])[:3]]:
            if R[:, c].max() == 0.0:
                break
            r = minimize(lambda z, c=c: -ratios(z)[c], z0, method="L-BFGS-B", bounds=bounds)
            best[c] = max(best[c], float(-r.fun))
    return ModelConstants(
        m1=ib["m1"], m2=ib["m2"], zeta_m=float(best[0]), zeta_c1=float(best[1]), zeta_c2=float(best[2]),
        zeta_g=float(best[3]), f=friction_lipschitz(robot), proven=False,
        method=f"m1, m2: {ib['method']}; the zetas estimated over the reachable region, {m} samples + L-BFGS-B")


def trajectory_bounds(trajectory: Any, duration: float) -> tuple[float, float, bool]:
    """``(v_d, a_d, proven)``: bounds of ``sup_t ||dq_d||`` and ``sup_t ||ddq_d||``. In closed form
    (every ``t``) for the smooth-start sinusoid; otherwise sampled every 1 ms or finer (at most
    200 001 samples), each widened by half a step times the next derivative's sampled maximum."""
    if isinstance(trajectory, SmoothStartSinusoid):
        v, a = _smooth_start_bounds(trajectory)
        return v, a, True
    N = int(min(200_000, max(2_000, np.ceil(duration / 1e-3)))) + 1
    t = np.linspace(0.0, float(duration), N)
    m = trajectory(t)
    h = float(duration) / (N - 1)
    v = np.linalg.norm(m.dq, axis=1).max() + 0.5 * h * np.linalg.norm(m.ddq, axis=1).max()
    a = np.linalg.norm(m.ddq, axis=1).max() + 0.5 * h * np.linalg.norm(m.dddq, axis=1).max()
    return float(v), float(a), False


def theorem_gain(c: ModelConstants, v_d: float, a_d: float, barrier: LogBarrier, V0: float, Gamma: Any,
                 *, margin: float = 1.01) -> dict[str, Any]:
    """The gain ``k`` of Eq. (k) from the constants ``c`` and the desired motion's bounds.

    Inside the sublevel set ``{V <= V0}`` of Eq. (Vl) (where Theorem 1's proof keeps the state):
    the log term bounds ``K_e,i <= (K_i/Delta_i^2) exp(2 V0 / K_i)``, and with it ``chi`` of
    Eq. (chi) obeys Eq. (chiBound), ``||chi|| <= zeta_1 ||x|| + zeta_2 ||x||^2``, with

        zeta_1 = sqrt(A_eta^2 + A_f^2 + A_e^2),      zeta_2 = sqrt(6) zeta_c1,
        A_eta = m2 + zeta_c1 v_d + f,   A_f = 2 m2 + 2 zeta_c1 v_d + f,
        A_e   = zeta_m a_d + m2 (K_e,max - 1) + zeta_c2 v_d^2 + 2 zeta_c1 v_d + zeta_g + f,

    from writing ``dq = dq_d + e + e_f - eta`` in Eq. (chi), subtracting ``Y_d theta`` of
    Eq. (prop5d) term by term and bounding each (Properties 1, 3, 4; ``v_d, a_d`` bound
    ``||dq_d||, ||ddq_d||``). ``k_n = margin * (1 + V0 / lambda_1) / 4`` satisfies Eq. (dotVlBound7),
    the condition the proof uses (Eq. (kn) is a more conservative form of it). Returns the
    constants, the terms and ``k``."""
    K, Delta = np.asarray(barrier.K, float), np.asarray(barrier.Delta, float)
    log_Ke = float(np.max(np.log(K / Delta**2) + 2.0 * V0 / K))  # ln K_e,max: it can pass a double's range
    Ke_max = math.exp(log_Ke) if log_Ke < 700.0 else math.inf
    A_eta = c.m2 + c.zeta_c1 * v_d + c.f
    A_f = 2.0 * c.m2 + 2.0 * c.zeta_c1 * v_d + c.f
    A_e = (c.zeta_m * a_d + c.m2 * (Ke_max - 1.0) + c.zeta_c2 * v_d**2 + 2.0 * c.zeta_c1 * v_d + c.zeta_g + c.f)
    zeta1 = math.hypot(A_eta, A_f, A_e)  # (no overflow: A_e can be near a double's largest)
    zeta2 = float(np.sqrt(6.0) * c.zeta_c1)
    gi = np.linalg.eigvalsh(np.linalg.inv(np.atleast_2d(np.diag(Gamma) if np.ndim(Gamma) == 1 else Gamma)))
    lam1 = 0.5 * min(c.m1, 1.0, float(K.min() / (Delta**2).max()), float(gi[0]))
    k_n = margin * 0.25 * (1.0 + V0 / lam1)
    k = (1.0 + (zeta1 * zeta1 + zeta2 * zeta2) * k_n) / c.m1  # (products: inf past a double, where ** raises)
    if math.isfinite(k):
        log10_k = math.log10(k)
    elif math.isfinite(zeta1):  # k past a double, zeta_1 not: k ~ zeta_1^2 k_n / m1
        log10_k = 2.0 * math.log10(zeta1) + math.log10(k_n) - math.log10(c.m1)
    else:  # K_e's bound past a double: zeta_1 ~ m2 K_e,max dominates, k ~ (m2 K_e,max)^2 k_n / m1
        log10_k = 2.0 * (math.log10(c.m2) + log_Ke / math.log(10.0)) + math.log10(k_n) - math.log10(c.m1)
    e_max = Delta * np.sqrt(-np.expm1(-2.0 * V0 / K))  # |e_i| <= this while V <= V0
    return {"m1": c.m1, "m2": c.m2, "zeta_m": c.zeta_m, "zeta_c1": c.zeta_c1, "zeta_c2": c.zeta_c2,
            "zeta_g": c.zeta_g, "f": c.f, "v_d": v_d, "a_d": a_d, "K_e_max": Ke_max, "A_eta": A_eta, "A_f": A_f,
            "A_e": A_e, "zeta_1": zeta1, "zeta_2": zeta2, "lambda_1": lam1, "k_n": k_n, "k": float(k),
            "log10_k": log10_k, "log10_K_e_max": log_Ke / math.log(10.0),
            "e_max": e_max, "proven": c.proven, "method": c.method}


def theorem_gain_two_link(
    robot: TwoLinkArm, trajectory: SmoothStartSinusoid, barrier: LogBarrier, V0: float, Gamma: Any,
    *, margin: float = 1.01,
) -> dict[str, Any]:
    """The gain ``k`` of Eq. (k) for the two-link arm, with every constant computed in closed form
    (:func:`two_link_constants`, :func:`_smooth_start_bounds`), not estimated: :func:`theorem_gain`."""
    v_d, a_d = _smooth_start_bounds(trajectory)
    return theorem_gain(two_link_constants(robot), v_d, a_d, barrier, V0, Gamma, margin=margin)


#: How long :func:`gain_conditions` spends proving ``m1, m2`` by default [s].
PROOF_TIME_S = 30.0


def _proven_inertia(scenario: Scenario, ib: dict[str, Any], k: Any, proof_time_s: float,
                    progress: Any = None) -> tuple[Any, str]:
    """:func:`proven_inertia_bounds` of ``scenario`` (starting from the sampled ``ib``), or
    ``None`` and why it was not tried."""
    from .models.enclosure import have_balls

    robot = scenario.robot
    if not proof_time_s >= 0:  # NaN too: it would never time out
        from .errors import ConfigurationError

        raise ConfigurationError(f"proof_time_s must be a number of seconds >= 0 (inf: no limit), got {proof_time_s!r}")
    if proof_time_s == 0:
        return None, "no time was given to prove them (proof_time_s = 0)"
    if not (isinstance(robot, TwoLinkArm) or (getattr(robot, "kernel", None) is not None
                                              and hasattr(robot, "kernel_params") and hasattr(robot, "model"))):
        return None, f"{type(robot).__name__} has no compiled mass matrix to enclose"
    if not have_balls():
        return None, "python-flint (ball arithmetic) is not installed"
    symmetric = bool(np.array_equal(*scenario.bounds))  # the sampled points lie in the region then
    known = {key: ib[key] for key in ("m1", "m2", "mu") if key in ib} if symmetric else None
    if k is not None and symmetric and ib["mu"] < 1.0:
        k = None  # mu >= 1 fails at a sampled posture of the region: nothing for a proof to decide
    return proven_inertia_bounds(scenario, k=k, known=known, time_limit_s=proof_time_s, progress=progress), ""


def _two_link_worst(scenario: Scenario) -> ModelConstants:
    """:func:`two_link_constants` of the arm and of each plant its payload changes make, the
    worst of each (the smallest ``m1``, the largest of the rest)."""

    cs = [two_link_constants(r) for r in _plants(scenario)]
    worst = {key: max(getattr(c, key) for c in cs) for key in ("m2", "zeta_m", "zeta_c1", "zeta_c2", "zeta_g", "f")}
    return replace(cs[0], m1=min(c.m1 for c in cs), **worst,
                   method=cs[0].method + (f", the arm and its {len(cs) - 1} payload change(s)" if len(cs) > 1 else ""))


def _before_linear(conds: list[dict[str, Any]]) -> int:
    """Where a line about the model goes: before the linear test's (the theorem's lines together)."""
    return next((i for i, c in enumerate(conds) if c["name"] == LINEAR_TEST), len(conds))


def _proven_zetas(scenario: Scenario, sampled: ModelConstants, proven_m: bool, proof_time_s: float, progress: Any,
                  conds: list[dict[str, Any]], needed_mu: Any, mu: float) -> ModelConstants:
    """The zetas of a URDF arm proven (:func:`proven_constants`), searched until they decide Eq. (k)
    (``needed_mu(constants) <= mu`` met with the upper bounds, or failed with their values at the
    boxes' centres, which the bounds cannot go below) or ``proof_time_s`` runs out; a condition
    line reports them (or why they were not proven) next to the sampled estimates. Returns the
    constants Eq. (k) uses: proven if ``m1, m2`` are too (``proven_m``) and the friction's ``f``
    is in closed form."""
    from .models.enclosure import ZETAS, have_balls

    est = ", ".join(f"{name} = {getattr(sampled, name):.4g}" for name in ZETAS)
    robot = scenario.robot
    f_exact = hasattr(robot, "damping") and hasattr(robot, "coulomb")
    why = ("no time was given to prove them (proof_time_s = 0)" if proof_time_s == 0 else
           f"{type(robot).__name__} has no compiled model to enclose" if getattr(robot, "kernel", None) is None
           or not hasattr(robot, "kernel_params") else
           "python-flint (ball arithmetic) is not installed" if not have_balls() else
           "its friction's Lipschitz constant f is estimated (no damping and Coulomb terms to read)" if not f_exact
           else "")

    def estimated(why_not: str) -> ModelConstants:
        conds.insert(_before_linear(conds), {
            "name": ZETA_LINE, "status": "estimate", "value": {name: getattr(sampled, name) for name in ZETAS},
            "detail": f"{est} over the reachable region (estimated by sampling: {sampled.method}); not proven: {why_not}"})
        return sampled

    if why:
        return estimated(why)

    def decided(up: dict[str, float], at: dict[str, float]) -> bool:
        return needed_mu(replace(sampled, **up)) <= mu or needed_mu(replace(sampled, **at)) > mu

    report = None if progress is None else (lambda n: progress(n, what="zeta_m, zeta_c1, zeta_c2, zeta_g"))
    pz = proven_constants(scenario, time_limit_s=proof_time_s, progress=report, stop=decided)
    if not pz["proven"]:
        return estimated(pz["reason"] if not pz["cover_proven"] else
                         f"{pz['reason']} ({pz['evaluated']} of the {pz['merged_boxes']} boxes; give check more time "
                         "with --proof-time)")
    upper = {name: pz[name] for name in ZETAS}
    conds.insert(_before_linear(conds), {
        "name": ZETA_LINE, "status": "proven",
        "value": upper | {f"{name}_point": pz[f"{name}_point"] for name in ZETAS}
                 | {f"{name}_sampled": getattr(sampled, name) for name in ZETAS} | {"gap": pz["gap"],
                                                                                  "seconds": pz["seconds"]},
        "detail": (", ".join(f"{name} <= {pz[name]:.4g}" for name in ZETAS)
                   + f" over the reachable region, proven ({pz['method']}; {pz['seconds']:.1f} s); each bound at "
                   f"most {1 + pz['gap']:.3g} times the quantity it bounds at a box's centre"
                   + ((" (the search stopped there: these bounds settle Eq. (k)'s inequality"
                       + ("" if proven_m else " with the sampled m1, m2") + ")") if pz["stopped"] else
                      " (the time ran out before the search's tolerance)" if pz["timed_out"] else "")
                   + f"; the ratios they bound, sampled: {est} (each a bound of a derivative's norm, so a proven "
                     "zeta can lie above the best constant)"),
    })
    if not proven_m:
        return replace(sampled, **upper, proven=False,
                       method=f"the zetas proven by branch and bound over the region (the line above), f in closed "
                              f"form, but {sampled.method.split(';')[0]}")
    return replace(sampled, **upper, proven=True,
                   method="m1, m2 and the zetas proven by branch and bound over the region (the lines above), f in "
                          "closed form")


def gain_conditions(scenario: Scenario, *, proof_time_s: float = PROOF_TIME_S, progress: Any = None) -> dict[str, Any]:
    """Theorem 1's conditions for ``scenario``, each with a status and the numbers behind it.

    Status is ``"met"``, ``"not met"``, ``"proven"`` (a bound computed with a proof, no
    pass/fail), ``"estimate"`` (a bound estimated by sampling) or ``"not checked"`` (cannot be
    decided from the scenario), with a plain-language ``detail``. ``m1, m2`` are proven
    (:func:`proven_inertia_bounds`) within ``proof_time_s`` seconds where that succeeds, and
    then used in every condition that needs them; otherwise sampled (:func:`inertia_bounds`).
    ``progress``: :func:`proven_inertia_bounds`' (called as the proof goes on).
    """
    ctrl = scenario.build_controller()
    out: dict[str, Any] = {"scenario": scenario.name, "controller": scenario.controller.label,
                           "conditions": []}
    conds: list[dict[str, Any]] = out["conditions"]
    Delta = np.asarray(scenario.Delta)
    e0 = np.asarray(scenario.e0)
    if not isinstance(ctrl, BLFController):
        conds.append({"name": "controller", "status": "not checked",
                      "detail": f"{scenario.controller.label} is not the paper's controller: Theorem 1 concerns the BLF controller"})
        guarantee = getattr(ctrl, "guarantee", None)
        if guarantee is not None and not guarantee.constant:
            _funnel_conditions(scenario, guarantee, conds)
        return out
    barrier = ctrl.barrier
    g0 = barrier.gain_at_zero()
    if isinstance(barrier, (LogBarrier, AsymmetricLogBarrier)):  # Delta: the larger side if asymmetric
        K = np.asarray(barrier.K)
        ok = float(K.min()) >= float((Delta**2).max())
        conds.append({
            "name": "min K_i >= max Delta_i^2", "status": "met" if ok else "not met",
            "value": {"min_K": float(K.min()), "max_Delta_sq": float((Delta**2).max())},
            "detail": (f"min K_i = {K.min():.4g} {'>=' if ok else '<'} max Delta_i^2 = {(Delta**2).max():.4g} rad^2"
                       + ("" if ok else ": -e^T K_e e <= -||e||^2 (Eq. (Bound2)) may fail; the smallest K that "
                          f"meets it is {(Delta**2).max():.4g} on every joint")),
        })
    ok = bool(np.all(g0 >= 1.0))
    conds.append({
        "name": "K_e(0) >= 1 per joint", "status": "met" if ok else "not met",
        "value": [float(v) for v in g0],
        "detail": "small-error barrier gain per joint" + (" (the smaller of its two sides)" if not np.array_equal(
            *barrier.gain_at_zero_sides()) else "") + ": " + ", ".join(f"{v:.4g}" for v in g0)
                  + ("" if ok else " (below 1: Eq. (Bound2) fails near e = 0; raise K on the joints below 1"
                     + (f", for the log barrier to K_i = Delta_i^2 = {', '.join(f'{v:.4g}' for v in Delta**2)})"
                        if isinstance(barrier, LogBarrier) else ")")),
    })
    margin = -bound_excess(e0, *scenario.bounds)  # to the side e_i(0) is on
    ok = bool(np.all(margin > 0))
    conds.append({
        "name": "|e_i(0)| < Delta_i" if scenario.Delta_lower is None and scenario.Delta_upper is None
        else "-Delta_lower,i < e_i(0) < Delta_upper,i", "status": "met" if ok else "not met",
        "value": [float(v) for v in np.rad2deg(margin)],
        "detail": "margin per joint [deg]: " + ", ".join(f"{v:.4g}" for v in np.rad2deg(margin)),
    })
    k = np.broadcast_to(np.asarray(ctrl.k, float), (scenario.n,))
    uniform = bool(np.all(k == k[0]))
    ib = inertia_bounds(scenario, k=None if uniform else k)
    pb, why_not = _proven_inertia(scenario, ib, None if uniform else k, proof_time_s, progress)
    proven_m = pb is not None and pb["proven"]
    if proven_m:
        m1, m2 = pb["m1"], pb["m2"]
        if isinstance(scenario.robot, TwoLinkArm) and pb["models"] == 1:  # its closed form (every q) is proven
            closed = two_link_constants(scenario.robot)  # too (without a payload change): the tighter of each
            m1, m2 = max(m1, closed.m1), min(m2, closed.m2)
        # Eq. (Bound1), -k eta^T M eta <= -k m1 ||eta||^2, with one k; with a k per joint the term is
        # -eta^T M diag(k) eta <= -mu ||eta||^2, and the proof goes on with mu for k m1
        mu_proven = uniform or pb.get("mu_proven", False)
        mu = float(k[0]) * m1 if uniform else pb["mu"] if mu_proven else ib["mu"]
        symmetric = bool(np.array_equal(*scenario.bounds))  # (else the samples reach past the region)
        p1 = min(pb["m1_point"], ib["m1"]) if symmetric else pb["m1_point"]
        p2 = max(pb["m2_point"], ib["m2"]) if symmetric else pb["m2_point"]
        conds.append({
            "name": "inertia bounds m1, m2 (Eq. (prop1))", "status": "proven",
            "value": {"m1": m1, "m2": m2, "m1_point": p1, "m2_point": p2, "seconds": pb["seconds"]},
            "detail": (f"m1 >= {m1:.5g}, m2 <= {m2:.5g} kg m^2 for every posture of the reachable region"
                       + (" and every plant its payload changes make" if pb["models"] > 1 else "")
                       + (f" (of the robot model: the MuJoCo plant's own MJCF {Path(scenario.mjcf).name} is another "
                          "model, not enclosed)" if scenario.plant == "mujoco" and scenario.mjcf is not None else "")
                       + f", proven ({pb['method']}; {pb['seconds']:.1f} s); at points of it m1 = {p1:.5g}, "
                       f"m2 = {p2:.5g}: the true bounds lie between"
                       + ("" if pb["tight"] else
                          f" (the search ended short of its tolerance, m1 {100 * _gap(p1, m1):.0f} % and m2 "
                          f"{100 * _gap(-p2, -m2):.0f} % from these values: more --proof-time tightens them)")),
        })
    else:
        m1, m2 = ib["m1"], ib["m2"]
        mu = float(k[0]) * m1 if uniform else ib["mu"]  # (see above)
        mu_proven = False
        if pb is not None:
            so_far = ", ".join(f"{key} {op} {pb[key]:.4g}" for key, op in (("m1", ">="), ("m2", "<="))
                               if math.isfinite(pb[key])) or "none yet"
            why_not = (f"not proven: {pb['reason']}" if not pb["cover_proven"] else
                       f"not proven in {proof_time_s:g} s: {pb['reason']} (certified over the whole region so far: "
                       f"{so_far}; {pb['boxes']} enclosures of the region's {pb['region_boxes']} boxes and their "
                       "halves; give check more time with --proof-time)")
        conds.append({
            "name": "inertia bounds m1, m2 (Eq. (prop1))", "status": "estimate",
            "value": {"m1": m1, "m2": m2},
            "detail": f"m1 = {m1:.5g}, m2 = {m2:.5g} kg m^2 over the reachable region ({ib['method']}); {why_not}",
        })
    Gamma = np.asarray(ctrl.Gamma)
    gi = np.linalg.eigvalsh(np.linalg.inv(Gamma))
    K_e0 = barrier.gain(e0)
    min_ratio = float(np.min(g0))
    lam1 = 0.5 * min(m1, 1.0, min_ratio, float(gi[0]))
    lam2 = 0.5 * max(m2, 1.0, float(np.max(K_e0)), float(gi[-1]))
    q0, dq0 = scenario.initial_state()
    qd0 = scenario.trajectory(0.0)
    eta0 = (qd0.dq - dq0) + e0  # e_f(0) = 0
    theta_tilde0 = np.asarray(scenario.robot.theta) - np.asarray(ctrl.theta_hat0)
    z0_sq = float(eta0 @ eta0 + e0 @ e0 + theta_tilde0 @ theta_tilde0)
    kn_min = 1.0 + lam2 / lam1 * z0_sq
    conds.append({
        # an estimate whatever m1, m2 are: z(0) needs the true theta, which a real robot does not give
        "name": "k_n > 1 + (lambda_2/lambda_1) ||z(0)||^2 (Eq. (kn))", "status": "estimate",
        "value": {"lambda_1": lam1, "lambda_2": lam2, "z0_sq": z0_sq, "k_n_min": kn_min},
        "detail": (f"lambda_1 = {lam1:.4g}, lambda_2 = {lam2:.4g}, ||z(0)||^2 = {z0_sq:.4g} "
                   f"(uses the true theta) -> k_n > {kn_min:.4g}"
                   + (" (from the proven m1, m2)" if proven_m else " (from the sampled m1, m2)")),
    })
    # decided with a proof where the proven lower bound meets it, or a posture of the region (a sampled
    # value, reached there: the bounds symmetric, so the samples lie in the region) fails it
    point = float(k[0]) * ib["m1"] if uniform else ib["mu"]
    at_point = bool(np.array_equal(*scenario.bounds)) and point < 1.0
    mu_lower = mu if (proven_m and mu_proven) else None
    ok = mu >= 1.0 if mu_lower is None else mu_lower >= 1.0
    if mu_lower is not None and not ok and not at_point:  # the proof's bound is short of 1, no posture fails it
        status, how = "estimate", f"not decided: mu lies between {mu_lower:.4g} (proven) and {point:.4g} (sampled)"
    else:
        status = "met" if ok and not at_point else "not met"
        how = ("proven" if mu_lower is not None and ok else "not met at a posture of the region (sampled)" if at_point
               else "estimated by sampling")
        ok = status == "met"
    if uniform:
        conds.append({
            "name": "k >= 1/m1 (necessary part of Eq. (k))", "status": status,
            "value": {"min_k": float(k.min()), "one_over_m1": 1.0 / m1, "mu": mu},
            "detail": f"k = {k[0]:.4g} {'>=' if ok else '<'} 1/m1 = {1.0 / m1:.4g} ({how})"
                      + ("" if ok else f": the smallest k that meets it is {1.0 / m1:.4g}"),
        })
    else:
        conds.append({
            "name": "mu = min lambda_min(sym(M diag(k))) >= 1 (necessary part of Eq. (k), a k per joint)",
            "status": status, "value": {"mu": mu, "k": k.tolist()},
            "detail": (f"with a k per joint, Eq. (Bound1) reads -eta^T M diag(k) eta <= -mu ||eta||^2: mu = {mu:.4g} "
                       f"over the reachable region ({how})"
                       + ("" if ok else (f"; every k_i times {1.0 / mu:.4g} meets it" if mu > 0 else
                                         "; mu <= 0: M diag(k) is not positive definite there, so no common "
                                         "factor on these k meets it: make the k_i closer to each other"))),
        })
    from .stability import format_linear_check, linear_check

    lin = linear_check(scenario)
    conds.append({
        "name": LINEAR_TEST,
        "status": {"stable": "met", "unstable": "not met", "marginal": "estimate", "windows": "estimate"}[lin.verdict],
        "value": lin.as_dict(), "detail": format_linear_check(lin),
    })
    if type(barrier) is LogBarrier:
        from .lyapunov import lyapunov_value

        V0 = float(lyapunov_value(scenario.robot, ctrl, q0, eta0, e0, np.zeros(scenario.n),
                                  np.asarray(ctrl.theta_hat0)))
        v_d, a_d, traj_proven = trajectory_bounds(scenario.trajectory, scenario.duration)
        if type(scenario.robot) is TwoLinkArm:
            consts = _two_link_worst(scenario)
        else:
            consts = sampled_constants(scenario, inertia={"m1": m1, "m2": m2, "method": (
                "proven by branch and bound (the inertia bounds above)" if proven_m else ib["method"])})
            consts = _proven_zetas(scenario, consts, proven_m, proof_time_s, progress, conds,
                                   lambda c: theorem_gain(c, v_d, a_d, barrier, V0, Gamma)["k"] * c.m1, mu)
        g = theorem_gain(consts, v_d, a_d, barrier, V0, Gamma)
        # with one k, Eq. (k) compares k with the constants' own m1; with a k per joint it needs mu, whose
        # provenance (proven, or sampled) the proof's then shares
        mu = float(k[0]) * g["m1"] if uniform else mu
        proven = consts.proven and traj_proven and (uniform or mu_proven)
        needed_mu = g["k"] * g["m1"]  # Eq. (k) as k m1 >= 1 + (zeta_1^2 + zeta_2^2) k_n, i.e. mu >= this
        ok = bool(np.isfinite(g["k"]) and mu >= needed_mu)
        need = (f"{g['k']:.4g}" if math.isfinite(g["k"]) else
                f"about 10^{g['log10_k']:.0f} (K_e's bound over the sublevel set is 10^{g['log10_K_e_max']:.0f}: "
                "V(0) is large against the smallest K_i, so the set reaches all but a sliver of the bound; no "
                "gain a double can hold meets it)")
        how = (f"proven bounds ({consts.method}; v_d, a_d in closed form)" if proven else
               f"proven bounds ({consts.method}; v_d, a_d in closed form) but mu sampled (not a proof: a k per "
               "joint needs mu proven, and its proof was not run or did not finish)"
               if consts.proven and traj_proven else
               f"bounds estimated by sampling (not a proof: {consts.method}; v_d, a_d "
               f"{'in closed form' if traj_proven else 'sampled'})")
        # the theorem is about the continuous loop with the torque of Eq. (tau) as designed
        sampled = scenario.mode == "sampled"
        limited = bool(np.any(np.isfinite(scenario.torque_limit())))
        applies = ("" if not (sampled or limited) else
                   "; Theorem 1 is about the continuous-time loop with the torque of Eq. (tau) unsaturated"
                   + (f": this run is sampled at {scenario.rate_hz:g} Hz (the linear test is about the loop "
                      "that runs)" if sampled else "") + ("; its torque is limited" if limited else ""))
        conds.append({
            "name": EQ_K, "status": ("not checked" if sampled else "met" if ok else "not met"),
            "value": {key: (v.tolist() if isinstance(v, np.ndarray) else v) for key, v in g.items()} | {
                "proven": proven},
            "detail": (f"{how} over {{V <= V(0) = {V0:.4g}}}: m1 = {g['m1']:.4g}, m2 = {g['m2']:.4g}, zeta_m = "
                       f"{g['zeta_m']:.4g}, zeta_c1 = {g['zeta_c1']:.4g}, zeta_c2 = {g['zeta_c2']:.4g}, zeta_g = "
                       f"{g['zeta_g']:.4g}, f = {g['f']:.4g}, v_d = {g['v_d']:.4g}, a_d = {g['a_d']:.4g}; "
                       f"zeta_1 = {g['zeta_1']:.4g}, zeta_2 = {g['zeta_2']:.4g}, K_e <= {g['K_e_max']:.4g}, "
                       f"k_n = {g['k_n']:.4g} (Eq. (dotVlBound7)) -> k >= {need}"
                       + (f"; k = {k[0]:.4g}" if uniform else
                          f" (with a k per joint: mu >= {needed_mu:.4g}, here mu = {mu:.4g})")
                       + ("" if ok else (f": short by a factor {needed_mu / mu:.3g}" if math.isfinite(g["k"]) and mu > 0
                                         else "") + ("; that k on every joint meets it" if uniform else
                                                     "; the k_i times that factor meet it")
                          + " (for these K and Gamma: they set V(0) and K_e's bound). The theorem is sufficient, "
                          "not necessary")
                       + applies),
        })
    else:
        conds.append({
            "name": EQ_K, "status": "not checked",
            "detail": (f"the bound of K_e over the sublevel set is derived for the paper's symmetric log barrier only "
                       f"(this is {type(barrier).__name__}); with k_n = {kn_min:.4g} Eq. (k) asks "
                       f"k >= {1.0 / m1:.4g} (1 + {kn_min:.4g} (zeta_1^2 + zeta_2^2))"),
        })
    theorem = [c for c in conds if c["name"] != LINEAR_TEST]
    out["summary"] = {
        "met": [c["name"] for c in theorem if c["status"] == "met"],
        "not_met": [c["name"] for c in theorem if c["status"] == "not met"],
        "estimates": [c["name"] for c in theorem if c["status"] == "estimate"],
        "proven": [c["name"] for c in theorem if c["status"] == "proven"],
        "not_checked": [c["name"] for c in theorem if c["status"] == "not checked"],
        "linear_test": lin.verdict,
    }
    return out


def _funnel_conditions(scenario: Scenario, funnel: Any, conds: list[dict[str, Any]]) -> None:
    """What a controller with a funnel of its own (prescribed performance, funnel control) needs
    of the scenario for its paper's guarantee to say something about the bound: a start inside the
    funnel, and the funnel inside the scenario's bound."""
    e0 = np.asarray(scenario.e0)
    r0 = funnel.rho(0.0)
    ok = bool(np.all(np.abs(e0) < r0))
    conds.append({
        "name": "|e_i(0)| < rho_i(0) (a start inside its funnel)", "status": "met" if ok else "not met",
        "value": {"margin_deg": np.rad2deg(r0 - np.abs(e0)).tolist()},
        "detail": "margin per joint [deg]: " + ", ".join(f"{v:.3g}" for v in np.rad2deg(r0 - np.abs(e0))),
    })
    lower, upper = scenario.bounds
    room = np.minimum(lower, upper) - funnel.rho_0  # rho narrows from rho_0 (ExponentialFunnel checks it)
    ok = bool(np.all(room >= 0.0))
    conds.append({
        "name": "rho_i(t) <= Delta_i for all t (its guarantee implies the bound)", "status": "met" if ok else "not met",
        "value": {"room_deg": np.rad2deg(room).tolist()},
        "detail": ("room per joint [deg]: " + ", ".join(f"{v:.3g}" for v in np.rad2deg(room))
                   + ("" if ok else ": where the funnel is wider than the bound, it does not keep e inside the bound")),
    })
    conds.append({
        "name": "its paper's theorem (the funnel held for all t)", "status": "not checked",
        "detail": ("proved with the ideal velocity and an unsaturated input; here it is checked by simulation "
                   "(tests/test_rivals.py), not from the scenario"),
    })


def format_conditions(report: dict[str, Any]) -> str:
    """Plain-text form of :func:`gain_conditions`."""
    lines = [f"Theorem 1's conditions for {report['scenario']} ({report['controller']}):"]
    mark = {"met": "[met]      ", "not met": "[NOT MET]  ", "estimate": "[estimate] ", "proven": "[proven]   ",
            "not checked": "[unchecked]"}
    for c in report["conditions"]:
        lines.append(f"  {mark[c['status']]} {c['name']}")
        lines.append(f"               {c['detail']}")
    s = report.get("summary")
    if s:
        verdict = ("all of Theorem 1's checkable conditions are met" if not s["not_met"]
                   else f"{len(s['not_met'])} of Theorem 1's conditions not met: its guarantee does not apply")
        lines.append(f"  => {verdict}; {len(s['not_checked'])} could not be checked.")
        if "linear_test" in s:
            lines.append("  => the linear test (not part of the theorem): "
                         + {"stable": "stable about q_d at every instant checked",
                            "marginal": "marginal: unstable briefly or slowly, likely fine",
                            "windows": "unstable in brief windows: not decided (a run shows it)",
                            "unstable": "UNSTABLE: these gains or this rate cannot work (blfcontrol tune designs "
                                        "gains)"}[s["linear_test"]])
    return "\n".join(lines)


# -- joint position limits ------------------------------------------------------------------------
# With e = q_d - q kept inside -Delta_lower < e < Delta_upper, the joint stays inside
#     q_d(t) - Delta_upper < q(t) < q_d(t) + Delta_lower,
# so the bound guarantees the position limits q_min <= q <= q_max when, over the run,
#     min_t q_d - Delta_upper >= q_min   and   max_t q_d + Delta_lower <= q_max.
def _desired_extremes(scenario: Scenario, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, float]:
    """``min_t q_d``, ``max_t q_d`` over ``[0, duration]`` sampled every ``dt`` (at most 200 001
    samples), made rigorous: between two samples a C^2 function dips at most ``h^2/8 max|ddq_d|``
    below the smaller one, which is returned as the third value (rad) and widens both extremes."""
    T = float(scenario.duration)
    N = int(min(200_000, max(2_000, np.ceil(T / dt)))) + 1
    t = np.linspace(0.0, T, N)
    m = scenario.trajectory(t)
    h = T / (N - 1)
    slack = float(h * h / 8.0 * np.max(np.abs(m.ddq)))
    return m.q.min(axis=0) - slack, m.q.max(axis=0) + slack, slack


def joint_limit_report(scenario: Scenario, limits: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
    """For each joint, whether the bound guarantees the robot's position limits over the run
    (``limits``: other ``(q_min, q_max)``, e.g. an MJCF plant's joint ranges).

    Per joint: ``status`` ``"guaranteed"`` (both margins >= 0), ``"not guaranteed"`` (a margin is
    negative: the bound allows positions past a limit, by that much), ``"trajectory outside"``
    (``q_d`` itself leaves the limits) or ``"no limits"``; the margins ``lower_margin_deg`` =
    ``min q_d - Delta_upper - q_min`` and ``upper_margin_deg`` = ``q_max - (max q_d + Delta_lower)``.
    """
    lo_lim, up_lim = scenario.robot.position_limits() if limits is None else limits
    lower, upper = scenario.bounds
    qd_min, qd_max, slack = _desired_extremes(scenario)
    joints = []
    for i in range(scenario.n):
        low_m = float(qd_min[i] - upper[i] - lo_lim[i])
        up_m = float(up_lim[i] - (qd_max[i] + lower[i]))
        if not (np.isfinite(lo_lim[i]) or np.isfinite(up_lim[i])):
            status = "no limits"
        elif qd_min[i] < lo_lim[i] or qd_max[i] > up_lim[i]:
            status = "trajectory outside"
        else:
            status = "guaranteed" if low_m >= 0.0 and up_m >= 0.0 else "not guaranteed"
        joints.append({
            "joint": i + 1, "status": status,
            "q_min_deg": float(np.rad2deg(lo_lim[i])), "q_max_deg": float(np.rad2deg(up_lim[i])),
            "q_d_min_deg": float(np.rad2deg(qd_min[i])), "q_d_max_deg": float(np.rad2deg(qd_max[i])),
            "lower_margin_deg": float(np.rad2deg(low_m)), "upper_margin_deg": float(np.rad2deg(up_m)),
        })
    return {"scenario": scenario.name, "sampling_slack_deg": float(np.rad2deg(slack)), "joints": joints}


def format_joint_limits(report: dict[str, Any]) -> str:
    """Plain-text form of :func:`joint_limit_report`."""
    lines = [f"Joint position limits for {report['scenario']} (q = q_d - e with e inside the bound):",
             "  joint  limits [deg]          q_d range [deg]       margins below / above [deg]  verdict"]
    for j in report["joints"]:
        lim = f"{j['q_min_deg']:8.4g} .. {j['q_max_deg']:<8.4g}"
        rng = f"{j['q_d_min_deg']:8.4g} .. {j['q_d_max_deg']:<8.4g}"
        if j["status"] == "no limits":
            margins, verdict = "-", "no limits in the model"
        else:
            margins = f"{j['lower_margin_deg']:9.4g} / {j['upper_margin_deg']:<9.4g}"
            verdict = {"guaranteed": "the bound guarantees the limits",
                       "not guaranteed": "NOT guaranteed: the bound allows positions past a limit by "
                                         f"{-min(j['lower_margin_deg'], j['upper_margin_deg']):.4g} deg",
                       "trajectory outside": "NOT guaranteed: q_d itself leaves the limits"}[j["status"]]
        lines.append(f"  {j['joint']:>5}  {lim}  {rng}  {margins:<27}  {verdict}")
    lines.append(f"  (q_d sampled every 1 ms or finer; extremes widened by {report['sampling_slack_deg']:.2g} deg "
                 "for what lies between samples)")
    return "\n".join(lines)


def bounds_from_joint_limits(scenario: Scenario) -> Scenario:
    """``scenario`` with each joint's bound tightened so that it guarantees the position limits.

    The rule (per joint, with ``q_d`` over the run):

        Delta_upper = min(Delta_upper, min_t (q_d - q_min)),
        Delta_lower = min(Delta_lower, min_t (q_max - q_d)),

    the largest bound inside the one given that keeps ``q = q_d - e`` between the limits for every
    ``e`` inside it (a joint without limits keeps its bound). Raises
    :class:`~blfcontrol.errors.ConfigurationError` when ``q_d`` itself reaches a limit (no bound
    can then keep the joint inside), or when the initial error is outside the tightened bound.
    """
    from .errors import ConfigurationError

    lo_lim, up_lim = scenario.robot.position_limits()
    qd_min, qd_max, _ = _desired_extremes(scenario)
    lower, upper = scenario.bounds
    room_below, room_above = qd_min - lo_lim, up_lim - qd_max
    for i in range(scenario.n):
        for room, what, lim, qd in ((room_below[i], "lower", lo_lim[i], qd_min[i]),
                                    (room_above[i], "upper", up_lim[i], qd_max[i])):
            if room <= 0.0:
                raise ConfigurationError(
                    f"the desired motion of joint {i + 1} reaches {np.rad2deg(qd):.4g} deg, on or past its {what} "
                    f"position limit {np.rad2deg(lim):.4g} deg: no bound can keep the joint inside its limits; "
                    "change the trajectory (or the limits)", field="bound.from_joint_limits")
    new_upper = np.minimum(upper, room_below)
    new_lower = np.minimum(lower, room_above)
    return scenario.replace(Delta_lower=new_lower, Delta_upper=new_upper)
