"""Closed-loop simulation: plant and controller state integrated together.

Continuous-time mode integrates ``X = [q (n), dq (n), x_c (controller states)]`` with
:func:`scipy.integrate.solve_ivp`:

    dq/dt  = dq
    ddq    = M(q)^-1 (tau - V_m(q, dq) dq - G(q) - F_d dq),  tau = actuator(tau_cmd)   Eq. (model)
    dx_c/dt, tau_cmd = controller.evaluate(t, q, x_c)      # output feedback: never dq

The controller receives ``(t, q)`` and its own state only. The velocity is known to the simulator
(it integrates it) and is used after the run to evaluate the Lyapunov function, Eq. (Vl), for
analysis. A terminal event stops the run if some ``|e_i|`` reaches ``Delta_i`` (to a relative
``BOUND_EVENT_MARGIN``; possible only when the theorem's assumptions are broken, e.g. by
saturation): the result then ends there and its ``meta["status"]`` and ``meta["crossings"]``
say where and when.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from .controllers.blf import BLFController
from .errors import SimulationError
from .lyapunov import lyapunov_series
from .results import SimResult
from .scenario import Scenario

FloatArray = NDArray[np.float64]

__all__ = ["simulate"]

ProgressCallback = Callable[[float], None]

#: Relative margin inside ``Delta`` at which a continuous-time run is stopped as a crossing.
BOUND_EVENT_MARGIN = 1e-6


def _output_grid(duration: float, dt: float) -> FloatArray:
    n_steps = int(np.floor(duration / dt + 1e-9))
    t = dt * np.arange(n_steps + 1)
    if duration - t[-1] > 1e-9 * dt:
        t = np.append(t, duration)
    return t


def simulate(scenario: Scenario, *, progress: ProgressCallback | None = None) -> SimResult:
    """Run ``scenario`` in continuous time and return its :class:`~blfcontrol.results.SimResult`.

    Parameters
    ----------
    scenario : Scenario
        What to run (see :func:`blfcontrol.paper_scenario`).
    progress : callable, optional
        Called with the fraction of simulated time done (0..1), at most about 200 times.

    Raises
    ------
    SimulationError
        If the integrator fails or the state becomes non-finite.
    """
    wall0 = time.perf_counter()
    plant = scenario.robot
    ctrl = scenario.build_controller()
    actuator = scenario.actuator
    traj = scenario.trajectory
    n = plant.n
    Delta = np.asarray(scenario.Delta)
    T = float(scenario.duration)

    q0, dq0 = scenario.initial_state()
    x0 = np.concatenate([q0, dq0, ctrl.initial_state(0.0, q0)])
    evaluate = ctrl.evaluate
    apply = actuator.apply
    forward = plant.forward_dynamics

    # The run stops a hair inside the bound: as |e_i| -> Delta_i the barrier gain grows without
    # limit and the closed loop becomes so stiff that no integrator reaches Delta_i itself.
    Delta_event = Delta * (1.0 - BOUND_EVENT_MARGIN)

    report_every = T / 200.0
    next_report = [report_every]

    def rhs(t: float, x: FloatArray) -> FloatArray:
        q = x[:n]
        dq = x[n : 2 * n]
        tau_cmd, dxc = evaluate(t, q, x[2 * n :])
        ddq = forward(q, dq, apply(tau_cmd))
        if progress is not None and t >= next_report[0]:
            next_report[0] = t + report_every
            progress(min(t / T, 1.0))
        dx = np.concatenate([dq, ddq, dxc])
        if not math.isfinite(dx.sum()):  # a NaN or inf anywhere makes the sum non-finite
            raise SimulationError(f"the closed loop produced a non-finite value at t = {t:.6g} s")
        return dx

    def make_event(i: int) -> Callable[[float, FloatArray], float]:
        def bound_event(t: float, x: FloatArray) -> float:
            return float(Delta_event[i] - abs(traj(t).q[i] - x[i]))

        bound_event.terminal = True  # type: ignore[attr-defined]
        bound_event.direction = -1  # type: ignore[attr-defined]
        return bound_event

    t_grid = _output_grid(T, scenario.output_dt)
    opts = scenario.solver
    sol = solve_ivp(
        rhs,
        (0.0, T),
        x0,
        method=opts.method,
        t_eval=t_grid,
        rtol=opts.rtol,
        atol=opts.atol,
        max_step=opts.max_step,
        events=[make_event(i) for i in range(n)],
    )
    if sol.status == -1:
        raise SimulationError(f"the integrator failed: {sol.message}")
    status = "completed"
    crossings: list[dict[str, float]] = []
    if sol.status == 1:
        for i, te in enumerate(sol.t_events):
            if te.size:
                crossings.append({"t": float(te[0]), "joint": i + 1})
        first = min(crossings, key=lambda c: c["t"])
        status = (
            f"stopped at t = {first['t']:.6g} s: |e_{first['joint']}| reached the bound Delta "
            f"(to {BOUND_EVENT_MARGIN:g} relative; the barrier is undefined beyond it)"
        )
    if progress is not None:
        progress(1.0)

    t_out, X_out = sol.t, sol.y.T
    if sol.status == 1:  # end the record with the state at the crossing itself
        j = min(range(n), key=lambda i: sol.t_events[i][0] if sol.t_events[i].size else np.inf)
        t_out = np.append(t_out, sol.t_events[j][0])
        X_out = np.vstack([X_out, sol.y_events[j][0]])
    result = _collect(scenario, ctrl, t_out, X_out)
    wall = time.perf_counter() - wall0
    result.meta.update(
        {
            "scenario": scenario.name,
            "mode": "continuous",
            "status": status,
            "crossings": crossings,
            "solver": {
                "method": opts.method,
                "rtol": opts.rtol,
                "atol": opts.atol,
                "nfev": int(sol.nfev),
                "message": sol.message,
            },
            "duration_s": T,
            "wall_time_s": wall,
        }
    )
    return result


def _collect(scenario: Scenario, ctrl: BLFController, t: FloatArray, X: FloatArray) -> SimResult:
    """Evaluate every logged signal on the output grid from the integrated state ``X: (N, .)``."""
    plant = scenario.robot
    n, N = plant.n, t.shape[0]
    q = np.ascontiguousarray(X[:, :n])
    dq = np.ascontiguousarray(X[:, n : 2 * n])
    xc = X[:, 2 * n :]
    qd = scenario.trajectory(t)
    p = len(ctrl.parameter_names)
    e_f = np.empty((N, n))
    K_e = np.empty((N, n))
    tau_cmd = np.empty((N, n))
    theta_hat = np.empty((N, p))
    for j in range(N):
        s = ctrl.compute(float(t[j]), q[j], xc[j])
        e_f[j], K_e[j], tau_cmd[j], theta_hat[j] = s.e_f, s.K_e, s.tau, s.theta_hat
    tau = scenario.actuator.apply(tau_cmd)
    e = qd.q - q
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(tau_cmd))):
        raise SimulationError("the closed loop produced a non-finite value")
    V = lyapunov_series(plant, ctrl, q, dq, qd.dq, e, e_f, theta_hat)
    return SimResult(
        t=t,
        q=q,
        dq=dq,
        q_d=qd.q,
        dq_d=qd.dq,
        e=e,
        e_f=e_f,
        theta_hat=theta_hat,
        tau_cmd=tau_cmd,
        tau=tau,
        K_e=K_e,
        lyapunov=V,
        Delta=np.asarray(scenario.Delta, dtype=float).copy(),
        theta=np.asarray(plant.theta, dtype=float).copy(),
        torque_limit=scenario.torque_limit().copy(),
        parameter_names=tuple(ctrl.parameter_names),
        meta={},
    )
