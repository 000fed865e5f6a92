"""Your own real-time loop around the controller: against the library's plant, and against MuJoCo.

The controller object is what a robot's control loop would call once per sample: ``reset(t0, q0)``
with the first measured position, then ``tau = step(t, q)``. It never needs the velocity. Its
torque is **unsaturated**: here ``torque_limit=`` makes ``step()`` clip it to the actuator's limits
(``scenario.torque_limit()``, ±10 N·m in the paper); without it, clip it yourself.

1. **The library's plant** (``blfcontrol.plants.ModelPlant``: the scenario's model, RK4, torque
   held between samples). The loop is the one ``blfcontrol.simulate`` runs for a sampled scenario,
   so the two give the same error (the script prints the largest difference).
2. **MuJoCo**, driven directly through its Python API (``mujoco.mj_step``): the two-link arm as an
   MJCF generated from the bundled URDF (the paper's parameters), torque motors, no contacts.

    python examples/realtime_loop.py                 # 20 s of the paper's setting on both plants
    python examples/realtime_loop.py --duration 5 --plant mujoco --torque-limit 5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import blfcontrol as bc
from blfcontrol.plants import ModelPlant, mujoco_source


def run_on_model(sc: bc.Scenario) -> dict[str, np.ndarray]:
    """The user's loop against the library's plant; the log of e, tau (applied) and tau_cmd."""
    ctrl = bc.realtime(sc.build_controller(), torque_limit=sc.torque_limit())
    plant = ModelPlant(sc)
    T = 1.0 / sc.rate_hz
    q, dq = sc.initial_state()                      # q(0) = q_d(0) - e(0), dq(0) = 0
    plant.reset(q, dq)
    ctrl.reset(0.0, q)
    log: dict[str, list] = {"t": [], "e": [], "tau": [], "tau_cmd": []}
    for k in range(round(sc.duration * sc.rate_hz)):
        t = k * T
        tau = ctrl.step(t, q)                       # clipped to ±torque_limit; e = q_d(t) - q
        s = ctrl.signals()                          # e, e_f, K_e, theta_hat, tau_cmd, tau
        for key, v in (("t", t), ("e", s["e"]), ("tau", tau), ("tau_cmd", s["tau_cmd"])):
            log[key].append(v)
        q, dq = plant.advance(t, T, tau)            # the plant: tau held over [t, t + T]
    return {k: np.asarray(v) for k, v in log.items()} | {"theta_hat": s["theta_hat"], "crossings": ctrl.crossings}


def run_on_mujoco(sc: bc.Scenario, substeps: int = 2) -> dict[str, np.ndarray]:
    """The user's loop against MuJoCo, stepped with its own API."""
    import mujoco

    from blfcontrol.models.mujoco_plant import mjcf_from_arm

    T = 1.0 / sc.rate_hz
    limit = sc.torque_limit()
    xml = mjcf_from_arm(mujoco_source(sc.robot), torque_limit=limit, timestep=T / substeps)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    q0, dq0 = sc.initial_state()
    d.qpos[:], d.qvel[:] = q0, dq0
    mujoco.mj_forward(m, d)
    ctrl = bc.realtime(sc.build_controller(), torque_limit=limit)
    ctrl.reset(0.0, d.qpos.copy())
    log: dict[str, list] = {"t": [], "e": [], "tau": [], "tau_cmd": []}
    for k in range(round(sc.duration * sc.rate_hz)):
        t = k * T
        tau = ctrl.step(t, d.qpos.copy())           # the measured joint positions only
        s = ctrl.signals()
        for key, v in (("t", t), ("e", s["e"]), ("tau", tau), ("tau_cmd", s["tau_cmd"])):
            log[key].append(v)
        d.ctrl[:] = tau                             # one torque motor per joint, in joint order
        mujoco.mj_step(m, d, nstep=substeps)        # zero-order hold over the sample
    return {k: np.asarray(v) for k, v in log.items()} | {"theta_hat": s["theta_hat"], "crossings": ctrl.crossings}


def report(name: str, sc: bc.Scenario, log: dict[str, np.ndarray], wall: float) -> None:
    Delta = np.asarray(sc.Delta)
    peak = np.abs(log["e"]).max(axis=0) / Delta
    late = log["t"] >= 0.5 * sc.duration
    print(f"{name}: {sc.duration:g} s at {sc.rate_hz:g} Hz in {wall:.2f} s wall")
    print(f"  peak |e|/Delta per joint   {np.array2string(peak, precision=3)}")
    print(f"  late max |e| [deg]         {np.array2string(np.rad2deg(np.abs(log['e'][late]).max(axis=0)), precision=3)}"
          f" (t >= {0.5 * sc.duration:g} s)")
    print(f"  max |tau_cmd| [N m]        {np.array2string(np.abs(log['tau_cmd']).max(axis=0), precision=4)}"
          f"  (unsaturated, what step() computes)")
    print(f"  max |tau| applied [N m]    {np.array2string(np.abs(log['tau']).max(axis=0), precision=4)}"
          f"  (limit {np.array2string(sc.torque_limit(), precision=3)})")
    print(f"  theta_hat(T)               {np.array2string(log['theta_hat'], precision=4)}")
    print(f"  crossings of the bound     {len(log['crossings'])}")


def main(argv: list[str] | None = None) -> dict[str, dict[str, np.ndarray]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--plant", choices=["model", "mujoco", "both"], default="both")
    ap.add_argument("--torque-limit", type=float, default=None,
                    help="actuator limit [N m] instead of the paper's 10 (e.g. 5: the start saturates)")
    args = ap.parse_args(argv)
    sc = bc.load_scenario("paper_sampled").replace(duration=args.duration)
    if args.torque_limit is not None:
        sc = sc.replace(actuator=bc.TorqueSaturation(args.torque_limit))
    logs = {}
    if args.plant in ("model", "both"):
        w0 = time.perf_counter()
        logs["model"] = run_on_model(sc)
        report("own loop, library plant (RK4)", sc, logs["model"], time.perf_counter() - w0)
        ref = bc.simulate(sc)  # the library's own sampled loop, for comparison
        gap = np.abs(ref.e[: len(logs["model"]["e"])] - logs["model"]["e"]).max()
        print(f"  largest |e - e of bc.simulate| = {gap:.2e} rad")
        logs["model"]["gap_to_simulate"] = gap
    if args.plant in ("mujoco", "both"):
        w0 = time.perf_counter()
        logs["mujoco"] = run_on_mujoco(sc)
        report("own loop, MuJoCo (mj_step)", sc, logs["mujoco"], time.perf_counter() - w0)
    return logs


if __name__ == "__main__":
    main()
