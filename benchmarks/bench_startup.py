"""What a user waits for: whole-process wall times of the installed command, as ratios to a plain
SciPy script in the same run.

The anchor is ``python benchmarks/plain_scipy.py``: ``import numpy, scipy``, the paper's 60 s as a
NumPy right-hand side under ``odeint`` (LSODA), nothing compiled. Each blfcontrol command is run
as a new process twice: **cold**, with an empty ``NUMBA_CACHE_DIR`` (nothing compiled: a first run
where the wheel's cache does not apply, or with a ``NUMBA_CACHE_DIR`` of the user's), then **warm** (the same cache: a later run). A cold run takes the reference path and
starts the compiled code's build in a process of its own (``blfcontrol.compiling``'s cold-run
policy); the warm runs start once that build has ended, and the table gives the seconds it went on
after the cold run had returned (no user waits for them, but a later run before they end takes
the reference path again). Measured:

- ``blfcontrol --help`` and ``blfcontrol scenarios`` (warm only: they compile nothing);
- ``blfcontrol run paper``, ``run paper_sampled`` and a URDF arm's run (``run ur5``, its 20 s),
  with the figure and with ``--no-figure``;
- ``bc.realtime(...)`` of the paper's sampled controller: the seconds it takes to return, and the
  slowest of the first 1000 ``step()`` calls after it (compiling must be over before it returns).

With ``--after-install``, the first run of each of ``run paper``, ``run paper_sampled``, ``run ur5``,
``run panda`` (an arm size the wheel's build did not run: its loops are typed by kind, not size) and
``realtime()`` is also timed as a new user meets it: the wheel is built from this
checkout (``pip wheel``: its build compiles the paper's and the UR5's loops into it, see ``setup.py``) and
installed into a new virtual environment (which sees this Python's packages for the
dependencies), and each command is run there once, with no ``NUMBA_CACHE_DIR``; the build's own
seconds are printed too (they are the install's, not a run's).

``PYTHONDONTWRITEBYTECODE`` is dropped from the commands' environment: with it every process compiles
every module's source again (an installed package has its ``.pyc`` files; so does a user's Python).

Run: ``python benchmarks/bench_startup.py [--rounds 3] [--after-install]`` (the best of
``--rounds`` warm runs is printed; a cold run is one run, each in a cache of its own). About 5 min
on a 2-core machine, 8 with ``--after-install``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLAIN = [sys.executable, str(HERE / "plain_scipy.py")]

WAIT = [sys.executable, "-c", "from blfcontrol.cold_run import wait_for_background_build as w; w()"]

REALTIME = r"""
import time
w0 = time.perf_counter()
import numpy as np
import blfcontrol as bc
sc = bc.load_scenario("paper_sampled")
ctrl = bc.realtime(sc.build_controller(), torque_limit=sc.torque_limit())
made = time.perf_counter() - w0
q, _ = sc.initial_state()
ctrl.reset(0.0, q)
worst = 0.0
for k in range(1, 1001):
    t = k * 1e-3
    s0 = time.perf_counter()
    ctrl.step(t, sc.trajectory(t).q - 0.01)
    worst = max(worst, time.perf_counter() - s0)
print(f"{made:.3f} {worst * 1e3:.3f}")
"""


def blfcontrol_exe() -> str:
    """The installed command beside this Python (a virtual environment's), else ``blfcontrol``."""
    exe = Path(sys.executable).with_name("blfcontrol")
    return str(exe) if exe.exists() else "blfcontrol"


def wall(cmd: list[str], env: dict[str, str]) -> tuple[float, str]:
    """Seconds of ``cmd`` as a new process, and its standard output; fails loudly."""
    w0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - w0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {out.returncode}:\n{out.stderr[-2000:]}")
    return seconds, out.stdout


def after_install(tmp_path: Path, env: dict[str, str]) -> list[tuple[str, float, float | None]]:
    """Build the wheel, install it into a new virtual environment and time each first run there
    (see the module text). Returns ``(label, seconds, the plain script's seconds just before)``
    (``None``: no ratio), the wheel's build first."""
    # a copy of the checkout without its build products: setuptools builds in the tree's build/,
    # and a cache an earlier build left there (of the same sources) would be reused, not compiled
    repo = tmp_path / "checkout"
    shutil.copytree(HERE.parent, repo, ignore=shutil.ignore_patterns(
        ".git", "build", "dist", "*.egg-info", "__pycache__", "results", ".venv"))
    wheels, venv = tmp_path / "wheel", tmp_path / "venv"
    built = wall([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(repo)], env)[0]
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    (wheel,) = wheels.glob("blfcontrol-*.whl")
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)], env=env, check=True)
    exe, out = str(venv / "bin" / "blfcontrol"), str(tmp_path / "out_installed")
    times: list[tuple[str, float, float | None]] = [
        ("pip wheel . (its build compiles the paper's and the UR5's loops)", built, None)]
    wait = [str(py), *WAIT[1:]]
    for label, cmd in (("run paper", ["run", "paper"]), ("run paper_sampled", ["run", "paper_sampled"]),
                       ("run ur5", ["run", "ur5"]), ("run panda", ["run", "panda"])):
        anchor = wall(PLAIN, env)[0]  # the plain script just before: its ratio is the row's own
        times.append((label, wall([exe, *cmd, "--out", out, "--quiet"], env)[0], anchor))
        wall(wait, env)  # a background build (ur5's) must not overlap the next command
    made, worst = (float(v) for v in wall([str(py), "-c", REALTIME], env)[1].split())
    times.append((f"realtime(): returns after (slowest of 1000 step() calls: {worst:.3f} ms)", made, None))
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3, help="warm runs of each command (the best is printed)")
    ap.add_argument("--warm-only", action="store_true",
                    help="no cold runs: the warm ones on the package's own cache (filled first, untimed)")
    ap.add_argument("--after-install", action="store_true",
                    help="also time each first run after building and installing the wheel in a new environment")
    args = ap.parse_args()
    from bench_paper import cpu_name

    exe = blfcontrol_exe()
    # a user's defaults: no cache of ours, the default cold-run policy (bench_paper, imported above,
    # sets BLFCONTROL_COLD_RUN=compile for its own in-process timings)
    base_env = {k: v for k, v in os.environ.items()
                if k not in ("NUMBA_CACHE_DIR", "BLFCONTROL_COLD_RUN", "PYTHONDONTWRITEBYTECODE")}
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        tmp_path = Path(tmp)
        plain = min(wall(PLAIN, base_env)[0] for _ in range(args.rounds))
        rows: list[tuple[str, float | None, float, float, float]] = []

        def measure(label: str, cmd: list[str], *, cold: bool = True) -> None:
            if args.warm_only:  # the package's own cache, filled by a first run that is not timed
                env, cold = dict(base_env), False
                wall(cmd, env)
                wall(WAIT, env)
            else:
                env = dict(base_env, NUMBA_CACHE_DIR=str(tmp_path / f"cache_{len(rows)}"))
            t_cold = wall(cmd, env)[0] if cold else None
            built = wall(WAIT, env)[0] if cold else 0.0  # the background build the cold run started
            # the warm rounds alternate with the plain script's, and each ratio is to the plain
            # script's best in the same rounds: this machine's speed drifts over minutes
            warm, anchor = [], []
            for _ in range(args.rounds):
                anchor.append(wall(PLAIN, base_env)[0])
                warm.append(wall(cmd, env)[0])
            rows.append((label, t_cold, min(warm), built, min(anchor)))
            print(f"  {label}: cold {'-' if t_cold is None else f'{t_cold:.2f} s'}, background build went on "
                  f"{built:.1f} s, warm {min(warm):.2f} s (plain script {min(anchor):.2f} s)", flush=True)

        out = str(tmp_path / "out")
        measure("blfcontrol --help", [exe, "--help"], cold=False)
        measure("blfcontrol scenarios", [exe, "scenarios"], cold=False)
        for scenario, extra in (("paper", []), ("paper_sampled", []), ("ur5", [])):
            measure(f"run {scenario} {' '.join(extra)}".rstrip(),
                    [exe, "run", scenario, "--out", out, "--quiet", *extra])
            measure(f"run {scenario} {' '.join(extra)} --no-figure".replace("  ", " "),
                    [exe, "run", scenario, "--out", out, "--quiet", "--no-figure", *extra])
        installed = after_install(tmp_path, base_env) if args.after_install else []
        for label, seconds, _ in installed:
            print(f"  after install: {label}: {seconds:.2f} s", flush=True)
        rt = []
        for cold in (True, False):
            env = dict(base_env, NUMBA_CACHE_DIR=str(tmp_path / "cache_rt"))
            rt.append([float(v) for v in wall([sys.executable, "-c", REALTIME], env)[1].split()])

    print(f"\nwhole-process wall times on {cpu_name()}, {os.cpu_count()} cores; plain SciPy script "
          f"(the anchor): {plain:.2f} s")
    print(f"{'command':<42} {'cold':>8} {'x plain':>8} {'warm':>8} {'plain':>8} {'x plain':>8} {'build after [s]':>16}")
    for label, t_cold, t_warm, built, anchor in rows:
        c = f"{t_cold:8.2f} {t_cold / plain:7.1f}x" if t_cold is not None else f"{'-':>8} {'-':>8}"
        print(f"{label:<42} {c} {t_warm:8.2f} {anchor:8.2f} {t_warm / anchor:7.2f}x {built:16.1f}")
    print("(cold: x the plain script's best of the first rounds; warm: x its best in the rounds "
          "alternating with the command's)")
    if installed:
        print("\nthe first run after installing the wheel (its cache as the build left it, no NUMBA_CACHE_DIR):")
        for label, seconds, anchor in installed:
            ratio = (f"{seconds / anchor:7.2f}x the plain script just before ({anchor:.2f} s)" if anchor
                     else f"{seconds / plain:7.1f}x plain")
            print(f"{label:<70} {seconds:8.2f} s {ratio}")
    for name, (made, worst) in zip(("cold", "warm"), rt):
        print(f"realtime() of paper_sampled, {name}: returns after {made:.2f} s; slowest of the next 1000 "
              f"step() calls {worst:.3f} ms")


if __name__ == "__main__":
    main()
