"""Closed-loop simulation: continuous-time and sampled-data.

**Continuous time** (``mode = "continuous"``) integrates ``X = [q, dq, x_c]`` with
:func:`scipy.integrate.solve_ivp`:

    ddq = M(q)^-1 (tau + tau_dist(t) - V_m(q, dq) dq - G(q) - F_d dq),  tau = actuator(tau_cmd)   Eq. (model)
    (tau_cmd, dx_c/dt) = controller.evaluate(t, q, x_c)         # output feedback: never dq

Integration is split at the disturbances' switching times so that no step straddles a jump.
For a barrier controller a terminal event stops the run when some ``|e_i|`` reaches ``Delta_i``
(to a relative ``BOUND_EVENT_MARGIN``; beyond it the barrier is undefined, and near it the loop is
too stiff for any integrator); for the baselines, crossings are found on the output grid.

**Sampled data** (``mode = "sampled"``): at ``t_j = j / rate_hz`` the encoder reads the plant, the
real-time controller computes ``tau_cmd`` (:meth:`~blfcontrol.controllers.BLFController.realtime`),
the actuator applies ``tau_j``, held constant (zero-order hold) until ``t_{j+1}``; the plant is
integrated over the interval by the classical fourth-order Runge-Kutta method with ``substeps``
steps (sub-intervals split at disturbance switching times). Crossings are found on the true error
at every sample; with ``strict`` the first one raises.

The controller never receives the velocity; the simulator uses it only to integrate the plant and,
after the run, to evaluate the Lyapunov function, Eq. (Vl), for analysis. A full-state baseline is
handed the true ``dq`` explicitly.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from . import cold_run
from .analysis import figure_keys, summarize
from .barriers import bound_excess
from .controllers.base import FullStateController
from .disturbances import Schedule
from .errors import (
    BoundViolationError,
    ConfigurationError,
    MeasurementError,
    SimulationError,
)
from .fast.continuous import simulate_continuous as compiled_continuous
from .fast.sampled import sampled_figures
from .fast.sampled import simulate_sampled as compiled_sampled
from .paths import why_not_compiled
from .plants import make_plant
from .records import (
    BOUND_EVENT_MARGIN,
    Assembling,
    Outcome,
    CrossingTracker,
    cuts_on_grid,
    make_result,
    output_grid,
    run_meta,
    status_bound_reached,
    status_interrupted,
    status_nonfinite_loop,
    status_nonfinite_plant,
    status_solver_failed,
    status_stalled,
    was_interrupted,
)
from .results import SimResult, excursions
from .scenario import Scenario

FloatArray = NDArray[np.float64]

__all__ = ["BOUND_EVENT_MARGIN", "run_figures", "simulate"]

ProgressCallback = Callable[[float], None]

def simulate(
    scenario: Scenario, *, progress: ProgressCallback | None = None, fast: bool | None = None
) -> SimResult:
    """Run ``scenario`` and return its :class:`~blfcontrol.results.SimResult`.

    A run that cannot go on (the bound reached in continuous time, a measurement the controller
    rejects in ``fault_mode = "stop"``, an integrator that fails, a non-finite state, a solver
    that stalls, see :class:`~blfcontrol.scenario.SolverOptions`) is not lost: the result holds
    what was simulated up to there and ``result.status`` (also ``meta["status"]`` and the
    summary) says where and why; ``result.completed`` is then false.

    Parameters
    ----------
    scenario : Scenario
        What to run (see :func:`blfcontrol.paper_scenario`); ``scenario.mode`` picks the loop.
    progress : callable, optional
        Called with the fraction of simulated time done (0..1), at most about 200 times.
    fast : bool, optional
        Use the compiled path (:mod:`blfcontrol.fast`) where every component has a compiled form
        (:func:`blfcontrol.paths.why_not_compiled`; the default, ``None``), never (``False``: the
        reference implementation), or insist (``True``: an error says why it does not apply).
        The compiled continuous-time path runs the configured ``solver.method`` (``RK45`` or
        ``DOP853``, SciPy's pairs compiled; ``LSODA`` through SciPy's ``odeint`` fed the compiled
        right-hand side; ``CVODE``, SUNDIALS' BDF integrator calling the compiled right-hand side
        with no Python in between, :mod:`blfcontrol.fast.sundials`, the fastest) at the configured
        tolerances. ``CVODE`` exists on the compiled path only. Which path ran, and why, is in
        ``result.meta["path"]`` and ``result.meta["path_reason"]``.

    Raises
    ------
    SimulationError
        If not even the initial state could be evaluated.
    BoundViolationError
        In strict mode, at the first crossing of the bound.
    """
    wall0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        hint = f" (for a file or a bundled name: simulate(load_scenario({scenario!r})))" if isinstance(scenario, str) else ""
        raise ConfigurationError(f"simulate() takes a Scenario, got {type(scenario).__name__}{hint}")
    if fast is not None and not isinstance(fast, (bool, np.bool_)):
        raise ConfigurationError(f"fast must be None, True or False, got {fast!r}")
    ctrl = scenario.build_controller()  # validates; every path runs this one object
    why_not = why_not_compiled(scenario, ctrl)
    if fast and why_not is not None:
        raise ConfigurationError(f"the fast path does not apply to this scenario: {why_not}")
    compiled = (fast is None or fast) and why_not is None
    if not compiled and scenario.mode != "sampled" and scenario.solver.method == "CVODE":
        raise ConfigurationError(
            "solver.method = 'CVODE' runs on the compiled path only (SUNDIALS' CVODE fed the compiled right-hand "
            f"side), and this run takes the reference path ({'fast=False' if fast is False else why_not}): choose "
            "'LSODA' (also stiff-capable) or 'BDF' for it")
    reason = "fast=False" if fast is False else why_not
    result = None
    if compiled:
        run_compiled = compiled_sampled if scenario.mode == "sampled" else compiled_continuous
        if fast is None and cold_run.reference_first(scenario):
            # the compiled code may not be built yet: a compile (15-40 s) would cost far more than
            # the reference path's run, so this process's first such run takes the reference path
            try:
                with cold_run.refusing_to_compile():
                    result = run_compiled(scenario, progress, ctrl)
            except cold_run.NotBuilt:
                cold_run.took_reference()
                compiled, reason = False, cold_run.NOT_BUILT
        else:
            result = run_compiled(scenario, progress, ctrl)
    if result is None:
        result = (_simulate_sampled if scenario.mode == "sampled" else _simulate_continuous)(scenario, progress, ctrl)
    result.meta["path"] = "fast" if compiled else "reference"
    result.meta["path_reason"] = None if compiled else reason
    if progress is not None and not was_interrupted(result):
        progress(1.0)
    result.meta["wall_time_s"] = time.perf_counter() - wall0
    _stamp(result, scenario)
    return result


def run_figures(scenario: Scenario, *, late_after: float = 30.0) -> dict[str, Any]:
    """The figures of :func:`blfcontrol.analysis.constraint_figures` (status, per-joint bound
    ratio, margin, largest error, late error, largest torque, crossings) of ``scenario``'s run, as
    :func:`~blfcontrol.analysis.summarize` of :func:`simulate` gives them, the same values: what a
    sweep's row holds. On the compiled sampled path they are computed inside the loop at the rows
    it would log, and the log (and V of Eq. (Vl)) is never made; otherwise from the whole run.
    Ctrl-C raises ``KeyboardInterrupt``: a partial run has no figures."""
    if scenario.mode == "sampled":
        ctrl = scenario.build_controller()
        if why_not_compiled(scenario, ctrl) is None:
            return sampled_figures(scenario, late_after, ctrl)
    result = simulate(scenario)
    if was_interrupted(result):
        raise KeyboardInterrupt
    s = summarize(result, late_after=late_after)
    return {k: s[k] for k in figure_keys()}


def _stamp(result: SimResult, scenario: Scenario) -> None:
    """Make the result self-describing: package version and the resolved scenario (as the TOML
    that repeats the run, seed included) go into its metadata, hence into result.npz."""
    from ._version import __version__
    from .scenario_file import dump_scenario

    result.meta["package_version"] = __version__
    try:
        result.meta["scenario_toml"] = dump_scenario(scenario)
    except ConfigurationError as exc:  # e.g. a robot class of the user's that has no file form
        result.meta["scenario_toml"] = None
        result.meta["scenario_toml_error"] = str(exc)


# -- continuous time ----------------------------------------------------------------------------
class _NoStart(Exception):  # noqa: N818 -- a signal inside _simulate_continuous, never seen outside
    """The right-hand side is not finite at a segment's start: no step can start from there."""


def _guarantee(ctrl: object) -> Any:
    """The bound the controller keeps ``e`` inside (asked of it), or ``None``."""
    return getattr(ctrl, "guarantee", None)


def _simulate_continuous(scenario: Scenario, progress: ProgressCallback | None, ctrl: Any) -> SimResult:
    actuator = scenario.actuator
    traj = scenario.trajectory
    dist = scenario.disturbances
    n = scenario.n
    lower, upper = scenario.bounds
    T = float(scenario.duration)
    full_state = isinstance(ctrl, FullStateController)
    guarantee = _guarantee(ctrl)
    # a barrier is undefined beyond its bound: the run stops just inside it. A funnel's law has a
    # held form beyond the funnel (the rivals'): the run goes on, and its crossings are counted
    terminal = guarantee is not None and guarantee.constant

    q0, dq0 = scenario.initial_state()
    x = np.concatenate([q0, dq0, ctrl.initial_state(0.0, q0)])
    report_every = T / 200.0
    next_report = [report_every]
    # stop a hair inside the bound: as |e_i| -> Delta_i the barrier gain grows without limit
    lower_event, upper_event = lower * (1.0 - BOUND_EVENT_MARGIN), upper * (1.0 - BOUND_EVENT_MARGIN)
    t_grid = output_grid(0.0, T, scenario.effective_output_dt)
    schedule = Schedule(dist, n)
    cuts = cuts_on_grid([0.0, *schedule.between(0.0, T), T], t_grid)
    opts = scenario.solver

    ts: list[FloatArray] = []
    Xs: list[FloatArray] = []
    nfev = 0
    nonfinite_at = [math.nan]
    status = "completed"
    outcome = Outcome.COMPLETED
    crossings: list[dict[str, float]] = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a + b)
        plant = schedule.plant_at(scenario.robot, mid)
        tau_ext = schedule.torque_at(mid)
        forward = plant.forward_dynamics
        apply = actuator.apply

        def rhs(t: float, X: FloatArray, forward=forward, tau_ext=tau_ext) -> FloatArray:
            if not math.isfinite(X.sum()):  # a trial state that left the reals: the model's math
                if math.isnan(nonfinite_at[0]):  # would raise (cos(inf)); the solver rejects the step
                    nonfinite_at[0] = t
                return np.full(X.shape, np.inf)  # inf, not NaN: LSODA can go on forever on NaN; inf fails its error test
            q = X[:n]
            dq = X[n : 2 * n]
            if full_state:
                tau_cmd, dxc = ctrl.evaluate(t, q, dq, X[2 * n :])  # type: ignore[call-arg]
            else:
                tau_cmd, dxc = ctrl.evaluate(t, q, X[2 * n :])  # type: ignore[call-arg]
            ddq = forward(q, dq, apply(tau_cmd) + tau_ext)
            if progress is not None and t >= next_report[0]:
                next_report[0] = t + report_every
                progress(min(t / T, 1.0))
            dX = np.concatenate([dq, ddq, dxc])
            # a NaN or inf anywhere, or an entry whose square overflows (an integrator's norm of it:
            # LSODA's first step from a 1e300 derivative stepped without end), is not finite
            if not math.isfinite(dX @ dX):
                if t == a and np.array_equal(X, x):
                    raise _NoStart  # the derivative at the segment's start (see below)
                if math.isnan(nonfinite_at[0]):
                    # the solver rejects such steps and gives up with its partial solution, which
                    # is kept (see below)
                    nonfinite_at[0] = t
                dX[:] = np.inf  # as above (on a NaN, LSODA retried without end)
            return dX

        def make_event(i: int) -> Callable[[float, FloatArray], float]:
            def bound_event(t: float, X: FloatArray) -> float:  # the barrier's (the scenario's) bound
                return float(-bound_excess(traj(t).q[i] - X[i], lower_event[i], upper_event[i]))

            bound_event.terminal = True  # type: ignore[attr-defined]
            bound_event.direction = -1  # type: ignore[attr-defined]
            return bound_event

        seg_grid = t_grid[(t_grid >= a) & (t_grid < b)] if b < T else t_grid[t_grid >= a]
        t_eval = np.unique(np.concatenate([seg_grid, [b]])) if b < T else seg_grid
        stall = _StallGuard(opts.stall_step, opts.stall_steps)
        events = [make_event(i) for i in range(n)] if terminal else []
        try:
            # a state leaving the reals is found (nonfinite_at) and said in the status: NumPy's
            # overflow warnings from inside SciPy's step would only repeat it, less clearly
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                sol = solve_ivp(
                    rhs, (a, b), x, method=opts.method, t_eval=t_eval, rtol=opts.rtol, atol=opts.atol,
                    max_step=opts.max_step, events=[*events, stall],
                )
        except _NoStart:
            # no step can start from a non-finite derivative (e.g. dq0 = 1e300: SciPy's initial
            # step divides by its norm; LSODA then never returned): stop here, as the compiled paths do
            nfev += 1
            ts.append(np.array([a]))
            Xs.append(x[None, :])
            status, outcome = status_nonfinite_loop(a, a), Outcome.NONFINITE
            break
        except KeyboardInterrupt:
            # Ctrl-C: solve_ivp returns nothing, but the steps it accepted in this segment are in
            # the guard; they are kept at their own times (off the output grid)
            if stall.accepted_t:
                keep_t = np.asarray(stall.accepted_t)
                ts.append(keep_t)
                Xs.append(np.asarray(stall.accepted_X))
            status, outcome = status_interrupted(float(ts[-1][-1]) if ts and ts[-1].size else a), Outcome.INTERRUPTED
            break
        nfev += int(sol.nfev)
        # solve_ivp leaves t and y as empty lists when it failed before the first output time
        sol.t, sol.y = np.asarray(sol.t, dtype=float), np.asarray(sol.y, dtype=float).reshape(x.size, -1)
        keep = sol.t < b if b < T else np.ones(sol.t.size, bool)
        ts.append(sol.t[keep])
        Xs.append(sol.y.T[keep])
        if sol.status == -1 or stall.t_stall is not None:
            # failed or stalled: keep what was integrated, say why in the status
            t_end = float(sol.t[-1]) if sol.t.size else a
            if stall.t_stall is not None:
                t_end = stall.t_stall
            if stall.X_last is not None and stall.times and (not ts[-1].size or stall.times[-1] > ts[-1][-1]):
                ts.append(np.array([stall.times[-1]]))  # the last accepted state, off the output grid
                Xs.append(stall.X_last[None, :])
                t_end = stall.times[-1]
            if stall.t_stall is not None:
                status, outcome = status_stalled(t_end, opts.stall_steps, opts.stall_step, opts.method), Outcome.STALLED
            elif not math.isnan(nonfinite_at[0]):
                status, outcome = status_nonfinite_loop(t_end, nonfinite_at[0]), Outcome.NONFINITE
            else:
                status, outcome = status_solver_failed(t_end, sol.message), Outcome.SOLVER_FAILED
            break
        if sol.status == 1:
            j = min(range(n), key=lambda i: sol.t_events[i][0] if sol.t_events[i].size else np.inf)
            te, ye = float(sol.t_events[j][0]), sol.y_events[j][0]
            ts.append(np.array([te]))
            Xs.append(ye[None, :])
            crossings.append({"joint": j + 1, "t": te, "t_end": te, "peak_rad": 0.0, "peak_deg": 0.0})
            status = status_bound_reached(te, j + 1)
            outcome = Outcome.BOUND_REACHED
            break
        x = sol.y[:, -1]
    with Assembling() as asm:  # an interrupt from here on keeps the finished run (see Assembling)
        t_out = np.concatenate(ts)
        X_out = np.vstack(Xs)
        if t_out.size == 0:
            raise SimulationError(f"the run could not start: {status}")
        result = _collect_continuous(scenario, ctrl, t_out, X_out)
        if not terminal:  # the scenario's bound on the output rows (a barrier's run stops just inside it)
            crossings = excursions(result.t, result.e, lower, upper)
            if crossings and scenario.strict:
                c = crossings[0]
                raise BoundViolationError(
                    f"|e_{c['joint']}| reached the bound Delta at t = {c['t']:.6g} s (strict mode)"
                )
        elif crossings and scenario.strict:
            raise BoundViolationError(status + " (strict mode)")
        result.meta.update(run_meta(scenario, status, crossings, outcome))
        result.meta["solver"] = {"method": opts.method, "rtol": opts.rtol, "atol": opts.atol,
                                 "max_step": float(opts.max_step), "nfev": nfev, "path": "reference"}
        asm.result = result
    return asm.result


class _StallGuard:
    """A terminal ``solve_ivp`` event that fires once the last ``steps`` accepted steps covered
    less than ``steps * min_step`` seconds (their mean step is below ``min_step``).

    ``solve_ivp`` evaluates events at every accepted step (times increase) and, when one changes
    sign, again at earlier times to locate the root; the guard counts only new times and answers
    the root search with the sign its trigger time implies.
    """

    terminal = True
    direction = 0

    def __init__(self, min_step: float, steps: int) -> None:
        self.min_step, self.steps = min_step, steps
        self.times: deque[float] = deque(maxlen=steps + 1)
        self.t_stall: float | None = None
        self.X_last: FloatArray | None = None
        self.accepted_t: list[float] = []  # every accepted step (kept if the run is interrupted)
        self.accepted_X: list[FloatArray] = []

    def __call__(self, t: float, X: FloatArray) -> float:
        if self.t_stall is not None:
            return -1.0 if t >= self.t_stall else 1.0
        if not self.times or t > self.times[-1]:
            self.times.append(t)
            self.X_last = X.copy()  # the last accepted state: kept when the run stops early
            self.accepted_t.append(t)
            self.accepted_X.append(self.X_last)
            if len(self.times) > self.steps and t - self.times[0] < self.steps * self.min_step:
                self.t_stall = t
                return -1.0
        return 1.0


def _collect_continuous(scenario: Scenario, ctrl, t: FloatArray, X: FloatArray) -> SimResult:
    """Evaluate every logged signal on the output grid from the integrated state ``X: (N, .)``."""
    n, N = scenario.n, t.shape[0]
    q = np.ascontiguousarray(X[:, :n])
    dq = np.ascontiguousarray(X[:, n : 2 * n])
    xc = X[:, 2 * n :]
    full_state = isinstance(ctrl, FullStateController)
    if hasattr(ctrl, "signals_rows") and not full_state:  # every row in one evaluation
        sig = ctrl.signals_rows(t, q, np.ascontiguousarray(xc))
    else:
        rows = [
            ctrl.signals(float(t[j]), q[j], dq[j], xc[j]) if full_state else ctrl.signals(float(t[j]), q[j], xc[j])
            for j in range(N)
        ]
        sig = {key: np.array([r[key] for r in rows]) for key in ("e_f", "K_e", "tau_cmd", "theta_hat")}
    if sig["theta_hat"].ndim == 1:
        sig["theta_hat"] = sig["theta_hat"].reshape(N, 0)
    tau = np.asarray(scenario.actuator.apply(sig["tau_cmd"]), dtype=float).reshape(N, n)  # per joint: rows broadcast
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(sig["tau_cmd"]))):
        raise SimulationError("the closed loop produced a non-finite value")
    return make_result(scenario, ctrl, t, q, dq, sig["e_f"], sig["K_e"], sig["theta_hat"], sig["tau_cmd"], tau)


# -- sampled data -------------------------------------------------------------------------------
def _simulate_sampled(scenario: Scenario, progress: ProgressCallback | None, ctrl: Any) -> SimResult:
    full_state = isinstance(ctrl, FullStateController)
    options = getattr(scenario.controller, "realtime_options", dict)()  # the kind's sampled-data forms
    if getattr(ctrl, "barrier", None) is not None:  # the paper's controller: its NumPy form on this path
        options |= {"strict": False, "fast": False}
    rt = ctrl.realtime(**options)
    n = scenario.n
    Ts = scenario.sample_period
    n_samples = scenario.n_samples
    log_every = scenario.log_every
    act = scenario.actuator

    q, dq = scenario.initial_state()
    plant = make_plant(scenario)
    plant.reset(q, dq)
    sensor = scenario.sensor.start(q, scenario.seed)
    n_log = scenario.log_rows
    L = {name: np.empty((n_log, n)) for name in ("q", "dq", "e_f", "K_e", "tau_cmd", "tau")}
    L["t"] = np.empty(n_log)
    L["theta_hat"] = np.empty((n_log, len(ctrl.parameter_names)))
    tracker = CrossingTracker(*scenario.bounds, strict=scenario.strict)
    faults: list[dict[str, object]] = []
    tau_cmd_prev = np.zeros(n)
    tau_prev = np.zeros(n)
    report_every = max(1, n_samples // 200)
    status = "completed"
    outcome = Outcome.COMPLETED
    li = 0
    last_j = 0
    started = False
    try:
        for j in range(n_samples + 1):
            t = j * Ts
            last_j = j
            tracker.update(t, scenario.trajectory(t).q - q)
            y = sensor.measure(q, t)
            try:
                if not started:  # the controller starts at the first reading it accepts
                    try:
                        if full_state:
                            rt.reset(t, y, dq)  # type: ignore[call-arg]
                        else:
                            rt.reset(t, y)  # type: ignore[call-arg]
                    except ConfigurationError as exc:  # a reading outside the bound: it cannot start
                        faults.append({"t": t, "message": str(exc)})
                        status = f"stopped at t = {t:.6g} s: the controller could not start: {exc}"
                        outcome = Outcome.COULD_NOT_START
                        break
                    started = True
                tau_cmd = rt.step(t, y, dq) if full_state else rt.step(t, y)  # type: ignore[call-arg]
            except MeasurementError as exc:
                # the controller rejected the reading and kept its state as it was
                faults.append({"t": t, "message": str(exc)})
                if scenario.fault_mode == "stop":
                    status, outcome = f"stopped at t = {t:.6g} s: {exc}", Outcome.READING_REJECTED
                    break
                # safe mode: hold the last command for this sample (zero torque before the first one)
                tau_cmd = tau_cmd_prev
            tau_cmd_prev = tau_cmd
            tau = act.apply_sampled(tau_cmd, tau_prev, Ts if j else 0.0) if j else act.apply_sampled(tau_cmd, tau_cmd, 0.0)
            tau_prev = tau
            if j % log_every == 0 or j == n_samples:  # the scenario's log_rows
                s = rt.signals() if started else ctrl.idle_signals(scenario.trajectory(t).q - q)
                _log_row(L, li, t, q, dq, s | {"tau_cmd": tau_cmd}, tau)
                li += 1
            if j == n_samples:
                break
            # hold tau over [t, t + Ts) (zero-order hold); the plant splits at disturbance switches
            q, dq = plant.advance(t, Ts, tau)
            if not (math.isfinite(q.sum()) and math.isfinite(dq.sum())):
                status, outcome = status_nonfinite_plant(t + Ts), Outcome.NONFINITE
                break
            if progress is not None and j % report_every == 0:
                progress(j / n_samples)
    except KeyboardInterrupt:
        # Ctrl-C: keep what was simulated; the caller decides what to do with it
        status, outcome = status_interrupted(L["t"][li - 1] if li else 0.0), Outcome.INTERRUPTED
    with Assembling() as asm:  # an interrupt from here on keeps the finished run (see Assembling)
        if li == 0:  # stopped before the first row: keep the plant's initial state, a result is never empty
            t0 = 0.0
            _log_row(L, 0, t0, q, dq, ctrl.idle_signals(scenario.trajectory(t0).q - q), np.zeros(n))
            li = 1
        n_rec = li
        result = make_result(
            scenario, ctrl, L["t"][:n_rec], L["q"][:n_rec], L["dq"][:n_rec], L["e_f"][:n_rec], L["K_e"][:n_rec],
            L["theta_hat"][:n_rec], L["tau_cmd"][:n_rec], L["tau"][:n_rec],
        )
        result.meta.update(run_meta(scenario, status, tracker.records, outcome))
        result.meta["faults"] = faults
        result.meta["sampling"] = {
            "plant": scenario.plant,
            "rate_hz": scenario.rate_hz, "substeps": scenario.substeps, "samples": last_j + 1,
            "adaptation": getattr(scenario.controller, "adaptation", None),
            "filter_method": getattr(scenario.controller, "filter_method", None),
            "measured_crossings": len(getattr(rt, "crossings", [])),
            "path": "reference",
        }
        if hasattr(plant, "describe"):
            result.meta["sampling"]["mujoco"] = plant.describe()
        asm.result = result
    return asm.result


def _log_row(L: dict[str, FloatArray], i: int, t: float, q: FloatArray, dq: FloatArray,
             s: dict[str, FloatArray], tau: FloatArray) -> None:
    L["t"][i] = t
    L["q"][i], L["dq"][i] = q, dq
    L["e_f"][i], L["K_e"][i], L["theta_hat"][i] = s["e_f"], s["K_e"], s["theta_hat"]
    L["tau_cmd"][i], L["tau"][i] = s["tau_cmd"], tau
