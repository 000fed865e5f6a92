"""Monte Carlo of the paper's scenario: blfcontrol's sweep against running (a) many times.

(a) is the plain NumPy closed loop of ``bench_paper.py`` (continuous time, 60 s) by LSODA, through
``odeint`` and through ``solve_ivp`` (``bench_paper``'s (a) and (a')), each run
``--baseline-runs`` times on the same cores (one process per core); the faster one's cost for N
runs is extrapolated from those. The sweep is the bundled
``paper_montecarlo`` (sampled 1 kHz, initial errors inside 0.9 Delta, parameter errors up to
+-50 %), with ``--runs`` runs on all local cores. Peak memory (max RSS of the worker processes
and of this process) is printed for two sweep sizes, to show it does not grow with the runs.
Run: ``python benchmarks/bench_sweep.py [--runs 1000] [--baseline-runs 20]``.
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
    ap.add_argument("--baseline-runs", type=int, default=40)
    args = ap.parse_args()
    from concurrent.futures import ProcessPoolExecutor

    cores = os.cpu_count() or 1
    per = {}
    with ProcessPoolExecutor(cores) as pool:
        for method in ("odeint", "LSODA"):
            list(pool.map(baseline_a, [1.0] * cores, [method] * cores))  # the workers started and warm
            w0 = time.perf_counter()
            list(pool.map(baseline_a, [60.0] * args.baseline_runs, [method] * args.baseline_runs))
            per[method] = (time.perf_counter() - w0) / args.baseline_runs  # wall per run, all cores busy
    per_a = min(per.values())
    with tempfile.TemporaryDirectory() as d:
        small_wall, small_mib = sweep_child(max(args.runs // 10, 10), os.path.join(d, "small"))
        wall, mib = sweep_child(args.runs, os.path.join(d, "big"))
    est_a = per_a * args.runs
    split = per_run_split()
    with tempfile.TemporaryDirectory() as d:
        fixed, _ = sweep_child(cores, os.path.join(d, "tiny"))
    print(f"{args.runs}-run Monte Carlo of the paper's scenario on {os.cpu_count()} cores")
    print(f"(a) plain NumPy + LSODA on {cores} processes, wall time a run ({args.baseline_runs} runs each): "
          f"odeint {per['odeint']:.3f} s, solve_ivp {per['LSODA']:.3f} s; {args.runs} runs of the faster ~ "
          f"{est_a:.0f} s")
    print(f"blfcontrol sweep: {wall:.1f} s  -> {est_a / wall:.0f}x faster than the faster (a), "
          f"{per['LSODA'] * args.runs / wall:.0f}x than solve_ivp's")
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
