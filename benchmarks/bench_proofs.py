"""Time and tightness of the proofs ``check`` runs: ``m1, m2`` (Eq. (prop1)) and the zetas of
Eqs. (prop4a)-(prop4d), over each scenario's reachable region.

Prints, per scenario, each proof's wall time on this machine (its own time limit, ``--seconds``),
the number of box enclosures, and per constant the proven bound against the same quantity at
points of the cover (the boxes' centres), as a ratio: how conservative the search left it. The
zetas' search here runs to its tolerance (10 %) or the limit, without ``check``'s early stop
once Eq. (k) is settled. Run: ``python benchmarks/bench_proofs.py [--seconds 60] [NAME ...]``
(names: bundled scenarios or scenario files; default the paper's arm, the example's three-joint
arm and the UR5; ``panda_real`` shows a proof that needs minutes).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import blfcontrol as bc
from blfcontrol.conditions import proven_constants, proven_inertia_bounds
from blfcontrol.models.enclosure import ZETAS

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "three_link_arm" / "scenario.toml"
GAINS = {"controller.k": 60.0, "controller.K": 0.01, "controller.Gamma_normalized": 10.0}


def _scenario(name: str) -> bc.Scenario:
    if name == "paper":
        return bc.paper_scenario()
    if name == "three_link":
        return bc.load_scenario(EXAMPLE, overrides=GAINS)
    return bc.load_scenario(name)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=["paper", "three_link", "ur5"])
    ap.add_argument("--seconds", type=float, default=60.0, help="time limit of each proof")
    args = ap.parse_args()
    print(f"{'scenario':<12} {'proof':<7} {'time s':>7} {'boxes':>6}  bound / value at a point of the cover")
    for name in args.names:
        sc = _scenario(name)
        t0 = time.perf_counter()
        pb = proven_inertia_bounds(sc, time_limit_s=args.seconds)
        t_m = time.perf_counter() - t0
        ratios = (f"m1 {pb['m1']:.5g} / {pb['m1_point']:.5g} = {pb['m1'] / pb['m1_point']:.3f}, "
                  f"m2 {pb['m2']:.5g} / {pb['m2_point']:.5g} = {pb['m2'] / pb['m2_point']:.3f}")
        print(f"{name:<12} {'m1, m2':<7} {t_m:7.1f} {pb['boxes']:6d}  {ratios}"
              + ("" if pb["tight"] else "  (proven, not within its tolerance)" if pb["proven"] else "  (not proven)"))
        t0 = time.perf_counter()
        pz = proven_constants(sc, time_limit_s=args.seconds)
        t_z = time.perf_counter() - t0
        ratios = ", ".join(f"{z} {pz[z]:.4g} / {pz[z + '_point']:.4g}"
                           + (f" = {pz[z] / pz[z + '_point']:.3f}" if pz[z + "_point"] > 0 else "") for z in ZETAS)
        state = "" if pz["tight"] else "  (proven, not within 10 %)" if pz["proven"] else "  (not proven)"
        print(f"{'':<12} {'zetas':<7} {t_z:7.1f} {pz['evaluated']:6d}  {ratios}{state}")


if __name__ == "__main__":
    main()
