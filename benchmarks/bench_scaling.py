"""How the cost grows: wall time against simulated duration and against the number of joints.

Sampled 1 kHz runs of the bundled scenarios: the two-link arm (compiled fast path) for 10, 60 and
600 s, and 10 s of the two-link, UR5 (6 joints) and Panda (7 joints; Pinocchio, reference path).
Run: ``python benchmarks/bench_scaling.py``.
"""

from __future__ import annotations

import os

import time

os.environ.setdefault("BLFCONTROL_COLD_RUN", "compile")  # this times the compiled paths: a first run compiles

import blfcontrol as bc


def wall(sc: bc.Scenario) -> float:
    w0 = time.perf_counter()
    bc.simulate(sc)
    return time.perf_counter() - w0


def main() -> None:
    two = bc.load_scenario("paper_sampled")
    bc.simulate(two.replace(duration=0.01))  # load the compiled kernels
    print("duration [s]   two-link sampled 1 kHz, wall [s]")
    for T in (10.0, 60.0, 600.0):
        print(f"{T:>12g}   {wall(two.replace(duration=T)):.3f}")
    print("joints   scenario (10 s, sampled 1 kHz)   wall [s]")
    for n, name in ((2, "paper_sampled"), (6, "ur5"), (7, "panda")):
        print(f"{n:>6}   {name:<32} {wall(bc.load_scenario(name).replace(duration=10.0)):.2f}")


if __name__ == "__main__":
    main()
