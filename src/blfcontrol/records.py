"""What every simulation path records, in one place: the result, its status, its crossings.

The reference loops (:mod:`blfcontrol.simulate`) and the compiled ones (:mod:`blfcontrol.fast`)
both build their :class:`~blfcontrol.results.SimResult` here, word their status here and keep
their crossing records here (a NumPy tracker and its compiled twin), so that the two paths give
the same result object, the same messages and the same records by construction.
"""

from __future__ import annotations

from enum import IntEnum

import math

from typing import TYPE_CHECKING, Any

import numpy as np
from . import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
from numpy.typing import NDArray

from .barriers import bound_excess, bound_excess_kernel, crossing_message
from ._interrupts import HeldInterrupts
from .controllers.guarantees import guarantee_crossings
from .errors import BoundViolationError
from .lyapunov import lyapunov_series
from .results import SimResult
from .trajectories import desired_motion_rows

if TYPE_CHECKING:
    from .scenario import Scenario

FloatArray = NDArray[np.float64]

__all__ = [
    "BOUND_EVENT_MARGIN",
    "CrossingTracker",
    "make_result",
    "output_grid",
    "run_meta",
    "status_bound_reached",
    "status_interrupted",
    "status_nonfinite_loop",
    "status_nonfinite_plant",
    "status_solver_failed",
    "status_stalled",
    "track_crossings_kernel",
    "was_interrupted",
]

#: Relative margin inside the bound at which a continuous-time barrier run is stopped as a crossing.
BOUND_EVENT_MARGIN = 1e-6


def output_grid(t0: float, duration: float, dt: float) -> FloatArray:
    """The result's time grid: ``t0, t0 + dt, ...`` and the end time, exactly (also of a run
    shorter than ``dt``: a duration of 1e-12 s gave the grid ``[0]``; and when ``n dt`` rounds past
    it: 0.1 * 6 is 0.6000000000000001, after a duration of 0.6 s, and the run lost its last row)."""
    n_steps = int(np.floor(duration / dt + 1e-9))
    t = t0 + dt * np.arange(n_steps + 1)
    end = t0 + duration
    # n dt's rounding is a few ulps of the end: with a 1e-9 s step more than 1e-9 dt
    tol = max(1e-9 * min(dt, duration), 8 * np.spacing(end))
    t = t[t <= end + tol]
    if abs(end - t[-1]) <= tol:
        t[-1] = end
    elif end > t[-1]:
        t = np.append(t, end)
    return t


def cuts_on_grid(cuts: list[float], t_grid: FloatArray) -> list[float]:
    """The segment ends ``cuts`` (``[0, switching times..., T]``) with each switching time that lies
    within a few ulps of an output time moved onto it: an integration cannot start towards an
    output time 1 ulp away (the grid's ``0.1 * 3`` is not a switching time of 0.3: LSODA stopped
    with "illegal input", CVODE with ``CV_TOO_CLOSE``). The switch moves by those ulps; a segment
    that short between two switches (a pulse of a few ulps) is dropped, as one at either end."""
    # a few ulps of the run's end (at least those of any time in the run; near 0 they would be
    # subnormals': a pulse from 4.4e-323 s made the reference LSODA run hang)
    tol = 8 * np.spacing(abs(cuts[-1]))
    inner = []
    for c in cuts[1:-1]:
        k = int(np.searchsorted(t_grid, c))
        for g in t_grid[max(k - 1, 0):k + 1]:
            if abs(g - c) <= tol:
                c = float(g)
        inner.append(c)
    kept = [cuts[0]]
    for c in sorted(set(inner)):
        if c - kept[-1] > tol and cuts[-1] - c > tol:
            kept.append(c)
    return [*kept, cuts[-1]]


# -- status messages (one wording for both paths) ------------------------------------------------
class Outcome(IntEnum):
    """How a loop ended: one code for every path (the compiled loops return it as an int, read
    from the module-level ints below; the messages are the ``status_*`` functions')."""

    COMPLETED = 0
    BOUND_REACHED = 1  #: continuous: the barrier's bound event; sampled, strict: the true error crossed
    SOLVER_FAILED = 2  #: the solver gave up (its step fell below its floor, or its own error)
    STALLED = 3  #: the solver crawled (see SolverOptions.stall_step)
    NONFINITE = 4  #: the state left the reals (the plant's, or the closed loop's)
    READING_REJECTED = 5  #: sampled, fault_mode = "stop": the controller rejected a reading
    COULD_NOT_START = 6  #: sampled: the first accepted reading is outside the bound
    PAUSED = 7  #: a compiled call handed the run back to its caller, to go on (chunks, a caller's plant)
    INTERRUPTED = 8  #: Ctrl-C or SIGTERM stopped the run (a result's outcome, never a loop's return)


def status_bound_reached(t: float, joint: int) -> str:
    """A continuous run stopped by the bound event; ``joint`` 1-based."""
    return (f"stopped at t = {t:.6g} s: |e_{joint}| reached the bound Delta "
            f"(to {BOUND_EVENT_MARGIN:g} relative; the barrier is undefined beyond it)")


def status_stalled(t: float, steps: int, min_step: float, method: str) -> str:
    """A continuous run stopped because the solver crawled."""
    advice = ("try method = 'Radau'" if method not in ("Radau", "BDF", "LSODA", "CVODE")
              else "the closed loop may be too stiff even for it")
    return (f"stopped at t = {t:.6g} s: the solver stalled: its last {steps} steps averaged less than "
            f"{min_step:g} s (a stiff closed loop for {method}? {advice}, or lower solver.stall_step_s)")


def status_solver_failed(t: float, message: str) -> str:
    """A continuous run whose integrator gave up (``message``: the solver's own words)."""
    return f"stopped at t = {t:.6g} s: the integrator failed: {message}"


def status_nonfinite_loop(t_stop: float, t_nonfinite: float) -> str:
    """A continuous run whose right-hand side turned NaN or inf (the solver then gave up)."""
    return f"stopped at t = {t_stop:.6g} s: the closed loop produced a non-finite value at t = {t_nonfinite:.6g} s"


def status_nonfinite_plant(t: float) -> str:
    """A sampled run whose plant state became NaN or inf."""
    return f"stopped at t = {t:.6g} s: the plant state became non-finite"


def status_interrupted(t: float) -> str:
    """A run stopped by Ctrl-C."""
    return f"stopped at t = {t:.6g} s: interrupted (Ctrl-C)"


def was_interrupted(result: Any) -> bool:
    """Whether ``result`` is a run that Ctrl-C stopped (its status of :func:`status_interrupted`)."""
    return str(result.meta.get("status", "")).endswith("interrupted (Ctrl-C)")


# -- crossings of the bound ----------------------------------------------------------------------
class CrossingTracker:
    """Excursion records of the true error on successive samples (the reference loops).

    A record opens at the first sample outside ``-Delta_lower < e < Delta_upper``, its peak grows
    while outside, and ``t_end`` is the first sample back inside. With ``strict`` the first
    crossing raises :class:`~blfcontrol.errors.BoundViolationError`.
    """

    def __init__(self, lower: FloatArray, upper: FloatArray, *, strict: bool) -> None:
        self.lower, self.upper, self.strict = np.asarray(lower), np.asarray(upper), strict
        self.records: list[dict[str, float]] = []
        self._open: list[dict[str, float] | None] = [None] * self.lower.shape[0]
        self._any_open = False

    def update(self, t: float, e: FloatArray) -> None:
        """Take the sample ``e`` (true error) at ``t``."""
        over = bound_excess(e, self.lower, self.upper)
        if not (over.max() >= 0.0 or self._any_open):
            return
        for i in range(over.shape[0]):
            rec = self._open[i]
            if over[i] >= 0.0:
                if rec is None:
                    if self.strict:
                        raise BoundViolationError(
                            crossing_message("error", i + 1, e[i], self.lower[i], self.upper[i], t))
                    rec = {"joint": i + 1, "t": t, "t_end": t, "peak_rad": float(over[i])}
                    self.records.append(rec)
                    self._open[i] = rec
                rec["peak_rad"] = max(rec["peak_rad"], float(over[i]))
                rec["peak_deg"] = float(np.rad2deg(rec["peak_rad"]))
                rec["t_end"] = t
            elif rec is not None:
                rec["t_end"] = t
                self._open[i] = None
        self._any_open = any(r is not None for r in self._open)


@njit(cache=True, inline="always")
def track_crossings_kernel(cross, open_rec, n_cross, over, t):  # noqa: ANN001, ANN201
    """Compiled twin of :meth:`CrossingTracker.update` (non-strict) on the excess ``over (n,)``
    (:func:`~blfcontrol.barriers.bound_excess`): ``cross (max, 4)`` rows ``[joint (0-based),
    t, t_end, peak]``, ``open_rec (n,)`` the open row per joint (-1: none). Returns the new count,
    which keeps counting past ``max`` rows (the caller reports what did not fit)."""
    for i in range(over.shape[0]):
        r = open_rec[i]
        if over[i] >= 0.0:
            if r < 0:
                if n_cross < cross.shape[0]:
                    cross[n_cross, 0] = i
                    cross[n_cross, 1] = t
                    cross[n_cross, 2] = t
                    cross[n_cross, 3] = over[i]
                    open_rec[i] = n_cross
                n_cross += 1
            else:
                if over[i] > cross[r, 3]:
                    cross[r, 3] = over[i]
                cross[r, 2] = t
        elif r >= 0:
            cross[r, 2] = t
            open_rec[i] = -1
    return n_cross


def crossing_records(cross: FloatArray) -> list[dict[str, float]]:
    """The rows of :func:`track_crossings_kernel` as the records of :class:`CrossingTracker`."""
    return [{"joint": int(c[0]) + 1, "t": float(c[1]), "t_end": float(c[2]), "peak_rad": float(c[3]),
             "peak_deg": float(np.rad2deg(c[3]))} for c in cross]


# -- the result ----------------------------------------------------------------------------------
def column_block(rows: int, widths: tuple[int | None, ...]) -> list[FloatArray]:
    """Empty columns for ``rows`` logged rows: ``(rows,)`` for a width ``None``, ``(rows, w)``
    else (``w = 0`` included), as views of one allocation. A compiled run's log is ~10 MB of fresh memory written once: as one
    block of 4 MiB or more it gets transparent huge pages from NumPy, and writing it costs a few
    page faults instead of thousands (~3 ms of a 20 ms run when each column was allocated alone)."""
    block = np.empty(rows * sum(1 if w is None else w for w in widths))
    out, at = [], 0
    for w in widths:
        size = rows * (1 if w is None else w)
        out.append(block[at:at + size] if w is None else block[at:at + size].reshape(rows, w))
        at += size
    return out


@njit(cache=True, inline="always")
def inside_bound_value_kernel(V, e, lower, upper):  # noqa: ANN001, ANN201
    """``V`` of one logged row, or NaN if it is not finite or some ``e[i]`` is on or past its
    bound (:func:`~blfcontrol.barriers.bound_excess_kernel` >= 0): the compiled paths' twin of the
    reference path's NumPy mask in :func:`make_result`, applied in their loops as each row is
    logged (a pass over the rows afterwards took ~0.2 ms of a compiled run)."""
    outside = not math.isfinite(V)
    for i in range(e.shape[0]):
        if bound_excess_kernel(e[i], lower[i], upper[i]) >= 0.0:
            outside = True
    return np.nan if outside else V


def make_result(scenario: Scenario, ctrl: Any, t: FloatArray, q: FloatArray, dq: FloatArray, e_f: FloatArray,
                K_e: FloatArray, theta_hat: FloatArray, tau_cmd: FloatArray, tau: FloatArray,
                lyapunov: FloatArray | None = None,
                desired: tuple[FloatArray, FloatArray] | None = None, error: FloatArray | None = None) -> SimResult:
    """The :class:`SimResult` of a run from its logged signals; ``V`` of Eq. (Vl) is computed
    here unless a compiled path computed it (``lyapunov``: NaN already where
    :func:`inside_bound_value_kernel` puts it), ``(q_d, dq_d)`` at ``t`` unless given, and
    ``e = q_d - q`` unless given (``error``: the compiled paths log it as they log ``q``, which
    spares ~0.5 ms of a 60 000-row run here, most of it page faults of a fresh array)."""
    if desired is not None:
        q_d, dq_d = desired
    else:  # a compiled path (it computed V) gets q_d from the trajectory's compiled form as well
        qd = desired_motion_rows(scenario.trajectory, t) if lyapunov is not None else scenario.trajectory(t)
        q_d, dq_d = qd.q, qd.dq
    e = q_d - q if error is None else error
    lower, upper = scenario.bounds
    if lyapunov is not None or getattr(ctrl, "has_lyapunov", False):
        # Eq. (Vl) is defined only inside the bound, and for the plant's parameters in force
        # (the same rows on both paths, whatever each computed there)
        if lyapunov is not None:  # computed by a compiled path, each row masked as it was logged
            V = np.asarray(lyapunov, dtype=float)  # (inside_bound_value_kernel)
        else:  # the reference path: NumPy only
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                V = lyapunov_series(scenario.robot, ctrl, q, dq, dq_d, e, e_f, theta_hat)
            outside = ~np.isfinite(V)
            excess = bound_excess(e, lower, upper)
            for i in range(excess.shape[1]):  # a column at a time (np.any(axis=1) of a narrow array is slow)
                outside |= excess[:, i] >= 0.0
            V[outside] = np.nan
        for d in scenario.disturbances:
            if hasattr(d, "theta"):
                V[t >= d.time] = np.nan  # theta_tilde is relative to the old parameters: not shown
    else:
        V = np.full(t.shape[0], np.nan)
    meta: dict[str, Any] = {}
    guarantee = getattr(ctrl, "guarantee", None)
    if guarantee is not None:  # what the controller promised, so a saved result still knows it
        meta["guarantee"] = guarantee.describe()
        if not guarantee.constant:  # a funnel: its own crossings (a constant one is the scenario's bound)
            meta["guarantee"]["crossings"] = guarantee_crossings(guarantee, t, e)
    if not np.array_equal(lower, upper):
        meta["bound"] = {"lower_rad": [float(v) for v in lower], "upper_rad": [float(v) for v in upper]}
    return SimResult(
        t=t, q=q, dq=dq, q_d=q_d, dq_d=dq_d, e=e, e_f=e_f, theta_hat=theta_hat, tau_cmd=tau_cmd,
        tau=tau, K_e=K_e, lyapunov=V,
        Delta=np.asarray(scenario.Delta, dtype=float).copy(),
        theta=np.asarray(scenario.robot.theta, dtype=float).copy(),
        torque_limit=scenario.torque_limit().copy(),
        parameter_names=tuple(ctrl.parameter_names),
        meta=meta,
    )


def run_meta(scenario: Scenario, status: str, crossings: list[dict[str, float]], outcome: Outcome) -> dict[str, Any]:
    """The metadata every result carries: ``status`` in words, ``outcome`` its
    :class:`Outcome` (``meta["outcome"]``: the member's name in lower case, the same on every path)."""
    meta = {
        "scenario": scenario.name,
        "outcome": Outcome(outcome).name.lower(),
        "controller": scenario.controller.label,
        "controller_description": scenario.controller.describe(),  # what it is, in its kind's words
        "mode": scenario.mode,
        "status": status,
        "crossings": crossings,
        "duration_s": float(scenario.duration),
        "seed": int(scenario.seed),
    }
    if scenario.mode == "sampled":
        last = scenario.n_samples / scenario.rate_hz
        if last < scenario.duration * (1 - 1e-12):  # the duration is not a whole number of samples
            meta["note"] = (f"the last sample is at t = {last:.9g} s: duration {scenario.duration:g} s is not a whole "
                            f"number of sample periods (1/rate_hz = {1 / scenario.rate_hz:g} s)")
    return meta


class Assembling:
    """``with Assembling() as asm: ...; asm.result = result`` around the work after a run's
    integration (logged signals, ``V``, the result): Ctrl-C or SIGTERM there is held until the
    result exists, then raised as the caller's handler would raise it, as a ``KeyboardInterrupt``
    that carries the finished run in ``.result`` (the command line writes it; a Python caller
    stops as usual). Without it, an interrupt in the last moments of a long run lost all of it."""

    def __init__(self) -> None:
        self.result: SimResult | None = None
        self._held = HeldInterrupts()

    def __enter__(self) -> Assembling:
        self._held.__enter__()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        import signal

        held = self._held
        held.__exit__()
        if not held.pending or exc_type is not None or self.result is None:
            held.deliver()  # as if they had come now
            return
        handler = held.previous.get(held.pending[0], signal.default_int_handler)
        try:
            if callable(handler):
                handler(held.pending[0], None)  # the caller's own reaction (e.g. the CLI's SIGTERM)
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            interrupt.result = self.result  # type: ignore[attr-defined]
            raise
