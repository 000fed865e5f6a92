"""Monte Carlo of the paper's scenario: blfcontrol's sweep against running (a) many times.

(a) is the plain NumPy closed loop of ``bench_paper.py`` (continuous time, 60 s) by LSODA, through
``odeint`` and through ``solve_ivp`` (``bench_paper``'s (a) and (a')), each run
``--baseline-runs`` times on the same cores (one process per core), then the sweep, in each of
``--rounds`` rounds: the faster one's cost for N runs is extrapolated from those of the round, and
the ratio taken within it (the machine's speed varies over seconds). The sweep is the bundled
``paper_montecarlo`` (sampled 1 kHz, initial errors inside 0.9 Delta, parameter errors up to
+-50 %), with ``--runs`` runs on all local cores. Peak memory (max RSS of the worker processes
and of this process) is printed for two sweep sizes, to show it does not grow with the runs.
Run: ``python benchmarks/bench_sweep.py [--runs 1000] [--baseline-runs 20] [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_paper import baseline_a, time_inside  # noqa: E402


def sweep_child(runs: int, out: str) -> tuple[float, float]:
    """Run the sweep in a fresh process; return (wall s, peak RSS MiB of it and its workers)."""
    code = (
        "import resource, sys, time, blfcontrol as bc\n"
        "from blfcontrol.sweeping import load_sweep, resolve_sweep_path\n"
        "import dataclasses\n"
        f"spec = dataclasses.replace(load_sweep(resolve_sweep_path('paper_montecarlo')), runs={runs})\n"
        "w0 = time.perf_counter()\n"
        f"bc.run_sweep(spec, {out!r})\n"
        "wall = time.perf_counter() - w0\n"
        "me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
        "print(wall, max(me, kids) / 1024)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall, mib = map(float, res.stdout.split())
    return wall, mib


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--baseline-runs", type=int, default=20, help="runs of each (a) per round")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of (a) then the sweep: the ratio is taken within each round, so a slow "
                         "phase of the machine falls on both sides of it alike")
    args = ap.parse_args()
    from concurrent.futures import ProcessPoolExecutor

    cores = os.cpu_count() or 1
    rounds = []  # (odeint's wall a run, solve_ivp's, the sweep's wall) of each round
    with ProcessPoolExecutor(cores) as pool, tempfile.TemporaryDirectory() as d:
        for method in ("odeint", "LSODA"):
            list(pool.map(baseline_a, [1.0] * cores, [method] * cores))  # the workers started and warm
        _, small_mib = sweep_child(max(args.runs // 10, 10), os.path.join(d, "small"))
        half = max(args.baseline_runs // 2, cores)

        def baseline(method: str) -> float:
            w0 = time.perf_counter()
            list(pool.map(baseline_a, [60.0] * half, [method] * half))
            return time.perf_counter() - w0

        for k in range(args.rounds):
            # half of each baseline's runs before the sweep and half after, in mirrored order, so
            # a drift of the machine's speed over the round weighs on both sides alike
            odeint_s, ivp_s = baseline("odeint"), baseline("LSODA")
            wall, mib = sweep_child(args.runs, os.path.join(d, f"big{k}"))
            ivp_s, odeint_s = ivp_s + baseline("LSODA"), odeint_s + baseline("odeint")
            rounds.append((odeint_s / (2 * half), ivp_s / (2 * half), wall))  # wall a run, all cores busy
    split = per_run_split()
    with tempfile.TemporaryDirectory() as d:
        fixed, _ = sweep_child(cores, os.path.join(d, "tiny"))
    odeint_s, ivp_s, wall = sorted(rounds, key=lambda r: min(r[:2]) / r[2])[len(rounds) // 2]  # the median round
    print(f"{args.runs}-run Monte Carlo of the paper's scenario on {os.cpu_count()} cores, {args.rounds} rounds of "
          f"(a) ({2 * half} runs each of odeint and solve_ivp on {cores} processes, half before the sweep and half "
          "after); "
          "the round of the median ratio:")
    print(f"(a) plain NumPy + LSODA, wall time a run with all cores busy: odeint {odeint_s:.3f} s, solve_ivp "
          f"{ivp_s:.3f} s; {args.runs} runs of the faster ~ {min(odeint_s, ivp_s) * args.runs:.0f} s")
    print(f"blfcontrol sweep: {wall:.1f} s  -> {min(odeint_s, ivp_s) * args.runs / wall:.0f}x faster than the "
          f"faster (a), {ivp_s * args.runs / wall:.0f}x than solve_ivp's")
    print("  each round: sweep " + ", ".join(f"{w:.1f} s" for _, _, w in rounds) + "; ratio to the faster (a) "
          + ", ".join(f"{min(o, s) * args.runs / w:.1f}x" for o, s, w in rounds) + "; to solve_ivp "
          + ", ".join(f"{s * args.runs / w:.1f}x" for _, s, w in rounds))
    print(f"peak memory: {small_mib:.0f} MiB for {max(args.runs // 10, 10)} runs, {mib:.0f} MiB for {args.runs} runs")
    print(f"where a sweep's time goes: a run in one process (no other load) {split['run']:.2f} ms = the scenario "
          f"from the sweep's values {split['scenario']:.2f} ms + the compiled loop computing the row's figures "
          f"{split['loop']:.2f} ms + the rest (set-up, row) {split['run'] - split['scenario'] - split['loop']:.2f} ms; "
          f"a sweep of {cores} runs (start-up: worker processes, loading the compiled code, output files) "
          f"{fixed:.2f} s")


def per_run_split(runs: int = 100) -> dict[str, float]:
    """Mean ms a run in this process: the whole row (``run_one``), its scenario, its loop."""
    import blfcontrol.fast.sampled as fs
    from blfcontrol.sweeping import _scenario_for, load_sweep, resolve_sweep_path, run_one

    spec = load_sweep(resolve_sweep_path("paper_montecarlo"))
    run_one(spec, 0, None)  # the compiled code loaded
    w0 = time.perf_counter()
    for i in range(runs):
        _scenario_for(spec, i)
    scenario = (time.perf_counter() - w0) / runs
    total, (loop,) = time_inside(lambda: [run_one(spec, i, None) for i in range(runs)], [(fs, "run_chunk")],
                                 repeat=1)
    run, loop = total / runs, loop / runs
    return {"run": run * 1e3, "scenario": scenario * 1e3, "loop": loop * 1e3}


if __name__ == "__main__":
    main()
