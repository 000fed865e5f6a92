"""The paper's setting sampled at 0.5-4 kHz against the continuous-time run.

Prints, for each filter discretization of Eq. (wdot) and each rate, the largest gap to the
continuous-time run in e (deg), e_f (deg) and applied torque (N*m), and the late error (t >= 30 s).
The gap of a zero-order-hold loop is first order in the sampling period: it should halve as the
rate doubles. Run: ``python examples/sampled_vs_continuous.py [--quick]``.

``--replay`` isolates the filter's discretization instead: the continuous run's positions are fed
to the sampled controller open loop, and its e_f and torque are compared with the continuous
controller's at the same instants.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import blfcontrol as bc


def main() -> None:
    quick = "--quick" in sys.argv
    base = bc.paper_scenario()
    if quick:
        base = base.replace(duration=10.0)
    ref = bc.simulate(base)
    print(f"continuous: max|e| = {np.rad2deg(np.abs(ref.e).max(0))} deg")
    head = f"{'filter':>6} {'adapt':>10} {'rate':>6} {'gap e [deg]':>12} {'gap e_f [deg]':>14} {'gap tau':>9} {'late |e| [deg]':>22} {'wall':>6}"
    print(head)
    every_rate = (500, 1000, 2000, 4000)
    # every filter rule with the Stieltjes adaptation at every rate; the derivative form at 1 kHz
    combos = [(fm, "stieltjes", rate) for fm in ("foh", "zoh", "euler") for rate in every_rate]
    combos += [(fm, "derivative", 1000) for fm in ("foh", "zoh", "euler")]
    for fm, ad, rate in combos:
        spec = base.controller.replace(adaptation=ad, filter_method=fm)
        sc = base.replace(mode="sampled", rate_hz=float(rate), controller=spec)
        w0 = time.perf_counter()
        r = bc.simulate(sc)
        wall = time.perf_counter() - w0
        idx = np.minimum(np.searchsorted(ref.t, r.t), ref.t.size - 1)
        ok = np.abs(ref.t[idx] - r.t) < 1e-9  # compare at the times both runs logged
        gap_e = np.rad2deg(np.abs(r.e[ok] - ref.e[idx[ok]]).max())
        gap_ef = np.rad2deg(np.abs(r.e_f[ok] - ref.e_f[idx[ok]]).max())
        gap_tau = np.abs(r.tau[ok] - ref.tau[idx[ok]]).max()
        late = r.t >= 30.0
        late_txt = ", ".join(f"{v:.4f}" for v in np.rad2deg(np.abs(r.e[late]).max(0))) if late.any() else "-"
        print(f"{fm:>6} {ad:>10} {rate:>6} {gap_e:>12.4e} {gap_ef:>14.4e} {gap_tau:>9.4f} {late_txt:>22} "
              f"{wall:>5.1f}s", flush=True)


if __name__ == "__main__" and "--replay" not in sys.argv:
    main()


def _replay_errors(ctrl, ref, rate: float, **opts) -> tuple[float, float, float]:  # noqa: ANN001
    every = int(round(4000 / rate))
    rt = ctrl.realtime(**opts)
    rt.reset(float(ref.t[0]), ref.q[0])
    ef = th = tau_err = 0.0
    for j in range(0, ref.t.size, every):
        tau = rt.step(float(ref.t[j]), ref.q[j])
        s = rt.signals()
        ef = max(ef, float(np.abs(s["e_f"] - ref.e_f[j]).max()))
        th = max(th, float(np.abs(s["theta_hat"] - ref.theta_hat[j]).max()))
        tau_err = max(tau_err, float(np.abs(tau - ref.tau_cmd[j]).max()))
    return ef, th, tau_err


def replay() -> None:
    """Isolate the discretizations: feed the continuous run's q(t_j) to the sampled controller
    (open loop) and compare its e_f, theta_hat and tau_cmd with the continuous controller's."""
    base = bc.paper_scenario().replace(duration=10.0)
    ref = bc.simulate(base.replace(output_dt=2.5e-4))
    ctrl = base.build_controller()
    print("filter of Eq. (wdot), with the stieltjes_trapezoid adaptation")
    print(f"{'filter':>6} {'rate':>6} {'max|e_f err| [deg]':>20} {'max|tau err| [N*m]':>20}")
    for fm in ("foh", "zoh", "euler"):
        for rate in (500, 1000, 2000, 4000):
            ef, _, tau = _replay_errors(ctrl, ref, rate, filter_method=fm, adaptation="stieltjes_trapezoid")
            print(f"{fm:>6} {rate:>6} {np.rad2deg(ef):>20.4e} {tau:>20.4e}", flush=True)
    print("adaptation, Eq. (hattheta), with the foh filter")
    print(f"{'adaptation':>20} {'rate':>6} {'max|theta_hat err|':>20} {'max|tau err| [N*m]':>20}")
    for ad in ("stieltjes", "stieltjes_trapezoid", "derivative"):
        for rate in (500, 1000, 2000, 4000):
            _, th, tau = _replay_errors(ctrl, ref, rate, adaptation=ad)
            print(f"{ad:>20} {rate:>6} {th:>20.4e} {tau:>20.4e}", flush=True)


if __name__ == "__main__" and "--replay" in sys.argv:
    replay()
