"""Long runs: memory is flat in the simulated duration when the log is decimated.

The paper's sampled scenario with a 16-bit encoder and 1e-4 rad noise (``paper_encoder16``) for
6, 30 and 60 minutes of simulated time (0.36 to 3.6 million controller samples), each logged on
36 001 rows (every 10, 50 and 100 ms), so that the result has the same size; each run in a fresh
process. Printed: wall time, the process's peak resident memory (which includes the ~250 MB of
Python, NumPy, SciPy and the compiled kernels), whether the bound held, the largest |e| after
30 s, and the largest |theta_hat - theta| over the last third of the run.
Run: ``python benchmarks/bench_longrun.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, os, resource, sys, time
import numpy as np
os.environ.setdefault("BLFCONTROL_COLD_RUN", "compile")  # this times the compiled path: a first run compiles
import blfcontrol as bc
minutes = float(sys.argv[1])
sc = bc.load_scenario("paper_encoder16").replace(duration=60.0 * minutes, output_dt=minutes / 600.0)
bc.simulate(sc.replace(duration=0.1, output_dt=None))  # load the compiled kernels first
w0 = time.perf_counter()
r = bc.simulate(sc)
wall = time.perf_counter() - w0
late = r.t >= 30.0
third = r.t >= 2.0 * r.t[-1] / 3.0
print(json.dumps({
    "wall": wall, "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "rows": int(r.t.size),
    "held": bool(np.all(np.abs(r.e) < np.asarray(sc.Delta))), "finite": bool(np.all(np.isfinite(r.q))),
    "late_deg": np.rad2deg(np.abs(r.e[late]).max(axis=0)).tolist(),
    "theta_err": float(np.abs(r.theta_hat[third] - np.asarray(sc.robot.theta)).max()),
}))
"""


def main() -> None:
    print("simulated [min]  samples  rows    wall [s]  peak RSS [MiB]  bound held  late max|e| [deg]  "
          "max|theta_hat - theta| (last third)")
    for minutes in (6, 30, 60):
        out = subprocess.run([sys.executable, "-c", CHILD, str(minutes)], capture_output=True, text=True, check=True)
        m = json.loads(out.stdout.strip().splitlines()[-1])
        late = ", ".join(f"{x:.4f}" for x in m["late_deg"])
        print(f"{minutes:>15}  {int(minutes * 60000):>7}  {m['rows']:>6}  {m['wall']:>8.2f}  {m['rss_mib']:>14.1f}  "
              f"{str(m['held'] and m['finite']):>10}  {late:>17}  {m['theta_err']:.4f}")


if __name__ == "__main__":
    main()
