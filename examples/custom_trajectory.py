"""A desired motion of your own: subclass ``blfcontrol.Trajectory``.

The controller needs ``q_d`` and its first three time derivatives (``Y_d`` of Eq. (prop5d) uses
``q_d, dq_d, ddq_d``; the velocity-free update law, Eq. (hattheta), uses ``dddq_d``), so a
trajectory provides all four, as a :class:`blfcontrol.DesiredMotion`. Two members are required:
``n`` (the number of joints) and ``__call__(t)``, which takes a scalar ``t`` (giving ``(n,)``
arrays) or a vector of times (giving ``(N, n)`` arrays, used by ``check`` and the figures).

Without a compiled form (``kernel``, ``kernel_params``; see the README's "Adding a component")
the trajectory runs everywhere on the reference (NumPy) path, and the result says why.

    python examples/custom_trajectory.py               # 10 s of the paper's arm on this motion
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

import blfcontrol as bc


@dataclass(frozen=True)
class TwoToneSine(bc.Trajectory):
    """``q_d,i = A_i [sin(w t) + 0.3 sin(3 w t)] (1 - exp(-c t^3))``: two tones, a smooth start.

    Parameters: ``A`` (rad, one per joint), ``w`` (rad/s), ``c`` (s^-3).
    """

    A: tuple[float, ...]
    w: float = 1.0
    c: float = 0.3

    @property
    def n(self) -> int:
        return len(self.A)

    def __call__(self, t: float | np.ndarray) -> bc.DesiredMotion:
        t = np.asarray(t, dtype=float)
        tt = t[..., None]                      # scalar -> (1,), vector (N,) -> (N, 1): broadcast over joints
        A, w, c = np.asarray(self.A), self.w, self.c
        # s(t) = sin(w t) + 0.3 sin(3 w t) and its derivatives
        s = [np.sin(w * tt) + 0.3 * np.sin(3 * w * tt),
             w * np.cos(w * tt) + 0.9 * w * np.cos(3 * w * tt),
             -w**2 * np.sin(w * tt) - 2.7 * w**2 * np.sin(3 * w * tt),
             -w**3 * np.cos(w * tt) - 8.1 * w**3 * np.cos(3 * w * tt)]
        # r(t) = 1 - exp(-c t^3) and its derivatives
        ex = np.exp(-c * tt**3)
        r = [1 - ex, 3 * c * tt**2 * ex, (6 * c * tt - 9 * c**2 * tt**4) * ex,
             (6 * c - 54 * c**2 * tt**3 + 27 * c**3 * tt**6) * ex]
        # Leibniz: (s r)^(k) = sum_j binom(k, j) s^(j) r^(k-j)
        binom = [[1], [1, 1], [1, 2, 1], [1, 3, 3, 1]]
        d = [A * sum(b * s[j] * r[k - j] for j, b in enumerate(binom[k])) for k in range(4)]
        return bc.DesiredMotion(*d)            # (n,) for a scalar t, (N, n) for N times


def check_derivatives(traj: bc.Trajectory, t: float = 1.3, h: float = 1e-5) -> float:
    """Largest relative gap between each derivative and a central difference of the one before."""
    m, lo, hi = traj(t), traj(t - h), traj(t + h)
    gaps = []
    for k, (a, b) in enumerate(zip(("q", "dq", "ddq"), ("dq", "ddq", "dddq"))):
        fd = (getattr(hi, a) - getattr(lo, a)) / (2 * h)
        gaps.append(np.max(np.abs(fd - getattr(m, b))) / max(1.0, np.max(np.abs(getattr(m, b)))))
    return float(max(gaps))


def main(argv: list[str] | None = None) -> bc.SimResult:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    args = ap.parse_args(argv)
    traj = TwoToneSine(A=(0.5, 0.8))
    gap = check_derivatives(traj)
    print(f"derivatives against central differences: largest relative gap {gap:.1e}")
    sc = bc.load_scenario("paper_sampled").replace(trajectory=traj, duration=args.duration)
    result = bc.simulate(sc)
    s = bc.summarize(result, late_after=0.5 * args.duration)
    print(f"path: {result.meta['path']} ({result.meta.get('path_reason')})")
    print(f"peak |e|/Delta per joint: {np.round(s['bound_ratio'], 3).tolist()}, "
          f"crossings: {s['n_crossings']}, max |tau| = {np.round(s['max_abs_torque'], 3).tolist()} N m")
    return result


if __name__ == "__main__":
    main()
