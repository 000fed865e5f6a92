"""The compiled sampled-data closed loop: the loop of :func:`blfcontrol.simulate.simulate`
(``mode = "sampled"``, ``plant = "model"``) made of the components' compiled forms, for any arm
whose model has one.

At every sample ``t_j = j / rate_hz``: the true error's crossings are recorded
(:func:`~blfcontrol.records.track_crossings_kernel`), the encoder reads the plant
(:func:`~blfcontrol.sensors.read_kernel`, delay line, :func:`~blfcontrol.sensors.apply_faults_kernel`),
the controller takes the reading (:func:`~blfcontrol.controllers.blf_core.core_step`), the actuator
limits the command (:func:`~blfcontrol.actuators.apply_sampled_kernel`), and the plant is
integrated over the sample with the torque held (:func:`~blfcontrol.integrators.rk4_hold_kernel`,
split at the disturbances' switching times). Nothing of the paper's equations is written here.

The loop runs in chunks of :data:`CHUNK` samples with its state carried across in named records
(:data:`Carry`, :class:`~blfcontrol.controllers.blf_core.State`), so the working memory does not grow with the duration; only the
(decimated) log does.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

from ..actuators import apply_sampled_kernel, kernel_limits
from ..analysis import constraint_figures
from ..barriers import BARRIER_PARAMS, NONE, bound_excess, bound_excess_kernel, check_inside_bound, crossing_message, safe_gain_kernel
from ..controllers.base import FullStateController
from ..controllers.blf_core import DERIVATIVE, CoreSpec, Params, State, core_step, pack_core
from ..controllers.law_core import law_can_start, law_state, law_step, law_velocity, pack_law, why_no_law_core
from ..disturbances import Schedule, changed_by_kernel, external_torque_kernel, next_switch_kernel, theta_at_kernel
from ..errors import BoundViolationError, ConfigurationError, nonfinite_measurement
from ..integrators import rk4_hold_kernel
from ..lyapunov import lyapunov_kernel
from ..models import kernels as model_kernels
from .._kernel_records import borrowed, borrowed_fields, copy_into, struct_class
from ..records import (
    Assembling,
    Outcome,
    column_block,
    crossing_records,
    inside_bound_value_kernel,
    make_result,
    run_meta,
    status_interrupted,
    status_nonfinite_plant,
    track_crossings_kernel,
)
from ..sensors import apply_faults_kernel, kernel_faults, read_kernel
from ..models.mujoco_plant import c_step
from ..plants import make_plant
from ..trajectories import desired_motion_kernel

__all__ = ["CHUNK", "MAX_CROSSINGS", "sampled_figures", "simulate_sampled"]

#: The outcomes as the compiled loop returns them (module ints: constants to Numba).
COMPLETED, BOUND_REACHED, NONFINITE, READING_REJECTED, COULD_NOT_START, PAUSED = (
    int(o) for o in (Outcome.COMPLETED, Outcome.BOUND_REACHED, Outcome.NONFINITE, Outcome.READING_REJECTED,
                     Outcome.COULD_NOT_START, Outcome.PAUSED))
#: Samples per call of the compiled loop: the working memory is a few chunks' noise.
CHUNK = 1 << 16
#: Crossing records kept (the count goes on; the result says how many were not kept).
MAX_CROSSINGS = 10000


#: The settings of one sampled run, as the loop reads them (a settings struct: one compiled loop
#: for every arm; ``mprm``: the model's packed parameters; ``theta``: the true parameters, for
#: ``V``; ``figures``: at the rows it would log, the loop updates the figures of
#: :func:`sampled_figures` instead, from ``late_after`` on for the late error).
LoopSettings = struct_class("LoopSettings", __name__, [
    ("Ts", float, ()), ("n_samples", int, ()), ("substeps", int, ()), ("log_every", int, ()),
    ("resolution", float, ()), ("delay", int, ()), ("safe", int, ()), ("strict", int, ()),
    ("external", int, ()), ("figures", int, ()), ("late_after", float, ()),
    ("trajectory", int, ()), ("theta", float, ("p",)), ("mprm", float, ("m",)),
    ("limit", float, ("n",)), ("rate_limit", float, ("n",)), ("lower", float, ("n",)), ("upper", float, ("n",)),
], settings=True)

#: What the loop carries from one chunk to the next (besides the controller's state), and its
#: scratch (``w_*``), a state struct. The scratch lives here rather than in arrays the loop
#: allocates: the loop borrows the struct's arrays (no reference counts,
#: :func:`~blfcontrol._kernel_records.borrowed_fields`), while every view of an allocated array
#: (``Q[0]``, a row of the RK4's stages) is counted with atomic operations, which took ~40 % of the
#: loop's time (a profile of the loop).
Carry = struct_class("Carry", __name__, [
    ("q", float, ("n",)), ("dq", float, ("n",)), ("tau_prev", float, ("n",)),
    ("last_reading", float, ("n",)), ("open_crossing", int, ("n",)), ("n_crossings", int, ()),
    ("n_log", int, ()), ("n_events", int, ()), ("started", int, ()), ("e_at_start", float, ("n",)),
    ("w_Q", float, (4, "n")), ("w_Y", float, ("n", "p")), ("w_D", float, ("n", "p")),
    ("w_e", float, ("n",)), ("w_y", float, ("n",)), ("w_zeros", float, ("n",)),
    ("w_applied", float, ("n",)), ("w_over", float, ("n",)), ("w_rk4", float, (10, "n")),
    ("w_tau_ext", float, ("n",)), ("w_tau_hold", float, ("n",)), ("w_M", float, ("n", "n")),
    ("w_eta", float, ("n",)), ("w_plant", float, ("m",)),
    ("f_e", float, ("n",)), ("f_over", float, ("n",)), ("f_ratio", float, ("n",)),
    ("f_late", float, ("n",)), ("f_tau", float, ("n",)), ("f_late_rows", int, ()),
], settings=False)


#: The logged signals, one array each (rows: the logged samples): written in place by the loop,
#: they are the result's arrays (no copy; a log of records would need one, and a strided one).
LOG_COLUMNS = ("t", "q", "dq", "q_d", "dq_d", "e", "e_f", "K_e", "theta_hat", "tau_cmd", "tau", "V")
if len(LOG_COLUMNS) != 12:  # run_chunk borrows the columns one by one, and _log_row unpacks twelve
    raise ImportError("LOG_COLUMNS changed: update run_chunk and _log_row")


def new_log(rows: int, n: int, p: int) -> tuple[np.ndarray, ...]:
    """Empty columns of :data:`LOG_COLUMNS` for ``rows`` logged samples."""
    width = {"t": None, "V": None, "theta_hat": p}
    return tuple(column_block(rows, tuple(width.get(c, n) for c in LOG_COLUMNS)))


@njit(cache=True, inline="always")
def _log_row(log, k, t, q, dq, st, tau, started, model, mprm, theta, prm, bprm, Q, payloads, Gi, M, eta, e,  # noqa: PLR0913
             zeros, lower, upper, blf):  # noqa: ANN001, ANN201
    """Log row ``k`` (of the columns ``log``, :data:`LOG_COLUMNS`): the plant state, ``q_d`` and
    ``dq_d`` (from ``Q``), ``e = q_d - q`` (into ``e`` as well), the controller's signals (those of a controller that has not started
    yet: no filter output, its initial estimate, no command, the gain of the true error), the
    applied torque and V of Eq. (Vl) (NaN after a payload change, and outside the bound ``(lower,
    upper)``: :func:`~blfcontrol.records.inside_bound_value_kernel`)."""
    lt, lq, ldq, lqd, ldqd, le, lef, lke, lth, ltc, ltau, lV = log
    n = q.shape[0]
    lt[k] = t
    for i in range(n):
        lq[k, i] = q[i]
        ldq[k, i] = dq[i]
        lqd[k, i] = Q[0, i]
        ldqd[k, i] = Q[1, i]
        ltau[k, i] = tau[i]
        e[i] = Q[0, i] - q[i]
        le[k, i] = e[i]
    # the filter output and estimate as the struct's fields (borrowed, see Carry): the controller's, or before it starts none and its initial estimate
    if not blf:  # a velocity law: no filter output, no barrier gain, no estimate, no V (as its NumPy form logs)
        for i in range(n):
            lef[k, i] = np.nan
            lke[k, i] = np.nan
            ltc[k, i] = st.tau[i] if started else 0.0
        lV[k] = np.nan
        return
    e_f = st.e_f if started else zeros
    theta_hat = st.theta_hat if started else prm.theta_hat0
    for i in range(n):
        lef[k, i] = e_f[i]
        lke[k, i] = st.K_e[i] if started else safe_gain_kernel(prm.barrier, bprm[i], e[i])
        ltc[k, i] = st.tau[i] if started else 0.0
    for c in range(lth.shape[1]):
        lth[k, c] = theta_hat[c]
    lV[k] = np.nan if changed_by_kernel(payloads, t) else inside_bound_value_kernel(
        lyapunov_kernel(model, mprm, theta, q, dq, Q[1], e, e_f, theta_hat, Gi, prm.barrier, bprm, M, eta,
                        prm.gamma_diagonal), e, lower, upper)


@njit(cache=True, inline="always")
def _max(m, v):  # noqa: ANN001, ANN201
    """``max(m, v)`` as NumPy's ``max`` over rows takes it: NaN from the first NaN on."""
    return m if m != m or v <= m else v


@njit(cache=True, inline="always")
def _figures_row(cr, t, Q, q, tau, lower, upper, late_after):  # noqa: ANN001, ANN201
    """The figures of :func:`sampled_figures` updated with one row (what :func:`_log_row` would
    log at ``t``): per joint the largest ``|e|``, bound excess
    (:func:`~blfcontrol.barriers.bound_excess_kernel`), share of the bound used (as
    :attr:`SimResult.bound_ratio`), ``|e|`` from ``late_after`` on, and ``|tau|`` applied; with
    ``e = q_d - q`` as the result computes it, so the figures are those of the logged rows."""
    late = t >= late_after - 1e-12  # as summarize's window
    for i in range(q.shape[0]):
        e = Q[0, i] - q[i]
        a = abs(e)
        cr.f_e[i] = _max(cr.f_e[i], a)
        cr.f_over[i] = _max(cr.f_over[i], bound_excess_kernel(e, lower[i], upper[i]))
        cr.f_ratio[i] = _max(cr.f_ratio[i], e / upper[i] if e >= 0.0 else -e / lower[i])
        cr.f_tau[i] = _max(cr.f_tau[i], abs(tau[i]))
        if late:
            cr.f_late[i] = _max(cr.f_late[i], a)
    if late:
        cr.f_late_rows[0] += 1


@njit(cache=True)
def run_chunk(j0, j1, lp, model, tprm, prm, bprm, st, cr, hist, frozen, noise, noise_base, sched, payloads,  # noqa: ANN001, ANN201
              faults, Gi, cross, events, log, mj_step=None, mj_model=0, mj_data=0, mj_ctrl=None, mj_qfrc=None,
              mj_qpos=None, mj_qvel=None, mj_map=None, mj_scale=None, law=None, ls=None):
    """Samples ``j0 <= j < j1`` (of ``0 .. lp.n_samples``) of the loop (see the module text), for
    the model ``model`` (as :func:`~blfcontrol.models.kernels.loop_model` gives it: an argument,
    not a field of ``lp``, so that a two-link run compiles none of a tree's code).

    Reading ``r`` (``r = 0``: the reading of ``q(0)`` that fills the delay line; ``r = j + 1``:
    the reading at sample ``j``) adds ``noise[r - noise_base]`` (a ``noise`` of one row: that row
    at every reading, zeros for a run without noise) and goes to
    ``hist[r % (delay + 1)]``; sample ``j`` sees reading ``max(j + 1 - delay, 0)``. A non-finite
    reading is rejected (the controller's state unchanged) and recorded in ``events`` rows
    ``[t, joint]``; in safe mode the last command is held (zero before the controller has started:
    it starts at the first reading it accepts), otherwise the run stops. Returns ``(last sample
    done, status)``, an :class:`~blfcontrol.records.Outcome`: COMPLETED, BOUND_REACHED (strict: the
    true error crossed), NONFINITE (the plant's state), READING_REJECTED (stop mode),
    COULD_NOT_START (a first accepted reading outside the bound), PAUSED (with ``lp.external``:
    the plant is the caller's: sample ``j0`` is done up to the applied torque, ``cr.tau_prev``; the
    caller advances the plant, writes ``cr.q``, ``cr.dq`` and goes on).

    With ``mj_model`` not 0 the plant is MuJoCo, stepped here by ``mj_step`` (MuJoCo's C
    ``mj_step``, :func:`~blfcontrol.models.mujoco_plant.c_step`) as
    :class:`~blfcontrol.plants.MujocoPlantStepper` steps it: ``mj_model``, ``mj_data`` its
    addresses, ``mj_ctrl`` ... ``mj_qvel`` views of its arrays, ``mj_map`` rows ``[qpos address,
    dof address, motor (-1: torque applied directly)]`` of the joints and ``mj_scale`` the joint
    torque per unit of ``ctrl``. The model plant's runs pass the same arguments with ``mj_model =
    0`` (:func:`_no_mujoco`): one compiled loop for both plants, not one each (~25 s of compiling).

    With ``law`` (a :data:`~blfcontrol.controllers.law_core.LawParams`; ``ls`` its
    :data:`~blfcontrol.controllers.law_core.LawState`) the controller is a velocity law
    (prescribed performance, funnel control) instead of the paper's (``prm``, ``bprm``, ``st``
    then only carry the logged signals: no filter output, no barrier gain, no estimate, no V);
    ``law = None`` (the paper's controller) compiles none of it.
    """
    # the arrays and the structs' arrays without reference counts (see borrowed; the caller holds them)
    lp, prm, st, cr = borrowed_fields(lp), borrowed_fields(prm), borrowed_fields(st), borrowed_fields(cr)
    tprm, bprm, hist, frozen, noise, sched, payloads, faults, Gi, cross, events = (
        borrowed(tprm), borrowed(bprm), borrowed(hist), borrowed(frozen), borrowed(noise), borrowed(sched),
        borrowed(payloads), borrowed(faults), borrowed(Gi), borrowed(cross), borrowed(events))
    log = (borrowed(log[0]), borrowed(log[1]), borrowed(log[2]), borrowed(log[3]), borrowed(log[4]),  # LOG_COLUMNS
           borrowed(log[5]), borrowed(log[6]), borrowed(log[7]), borrowed(log[8]), borrowed(log[9]), borrowed(log[10]),
           borrowed(log[11]))
    n = cr.q.shape[0]
    # the scratch and the carried state are the struct's fields (see Carry)
    Q, Y, D, e, y, zeros = cr.w_Q, cr.w_Y, cr.w_D, cr.w_e, cr.w_y, cr.w_zeros
    applied, over, w, tau_ext, tau_hold = cr.w_applied, cr.w_over, cr.w_rk4, cr.w_tau_ext, cr.w_tau_hold
    M, eta, plant = cr.w_M, cr.w_eta, cr.w_plant
    D[:] = 0.0
    zeros[:] = 0.0
    q, dq, tau_prev, last, open_rec = cr.q, cr.dq, cr.tau_prev, cr.last_reading, cr.open_crossing
    lower, upper, limit, rate_limit = lp.lower, lp.upper, lp.limit, lp.rate_limit
    theta0, mprm0 = lp.theta, lp.mprm
    tkind, res, delay = lp.trajectory, lp.resolution, lp.delay
    strict, safe, log_every, n_samples = lp.strict, lp.safe, lp.log_every, lp.n_samples
    figures, late_after = lp.figures != 0, lp.late_after
    started = cr.started[0]
    n_cross, n_events, n_log = cr.n_crossings[0], cr.n_events[0], cr.n_log[0]
    ring = delay + 1
    derivative = prm.adaptation == DERIVATIVE
    bounded = prm.barrier != NONE
    Ts = lp.Ts
    h_max = Ts / lp.substeps
    if j0 == 0:
        read_kernel(q, res, noise[0 - noise_base], hist[0])
        copy_into(last, hist[0])
    status = COMPLETED
    j_done = j0
    for j in range(j0, j1):
        t = j * Ts
        j_done = j
        desired_motion_kernel(tkind, tprm, t, Q)
        # crossings of the true error
        for i in range(n):
            over[i] = bound_excess_kernel(Q[0, i] - q[i], lower[i], upper[i])
            if strict and over[i] >= 0.0 and open_rec[i] < 0:
                status = BOUND_REACHED
                break
        if status == BOUND_REACHED:
            break
        n_cross = track_crossings_kernel(cross, open_rec, n_cross, over, t)
        # the encoder, through the delay line
        slot = (j + 1) % ring
        read_kernel(q, res, noise[min(j + 1 - noise_base, noise.shape[0] - 1)], hist[slot])
        apply_faults_kernel(faults, frozen, last, t, hist[slot])
        bad = -1
        r = max(j + 1 - delay, 0) % ring
        for i in range(n):
            last[i] = hist[slot, i]
            y[i] = hist[r, i]
        for i in range(n):
            if bad < 0 and not math.isfinite(y[i]):
                bad = i
        if bad >= 0:  # the controller rejects it, its state unchanged
            if n_events < events.shape[0]:
                events[n_events, 0] = t
                events[n_events, 1] = bad
            n_events += 1
            if not safe:
                status = READING_REJECTED
                break
        elif law is not None:  # a velocity law (prescribed performance, funnel control)
            for i in range(n):
                e[i] = Q[0, i] - y[i]
            law_velocity(law, ls, t, y, dq, not started)
            if not started:
                if not law_can_start(law, t, e, ls.v, Q[1]):
                    copy_into(cr.e_at_start, e)
                    status = COULD_NOT_START
                    break
                started = 1
            law_step(law, ls, t, e, Q[1])
            copy_into(st.tau, ls.tau)
        else:
            for i in range(n):
                e[i] = Q[0, i] - y[i]
            model_kernels.regressor(model, mprm0, Q[0], Q[1], Q[2], Y)
            if derivative:
                model_kernels.regressor_dot(model, mprm0, Q[0], Q[1], Q[2], Q[3], D)
            if not started:
                outside = False
                for i in range(n):
                    if bound_excess_kernel(e[i], bprm[i].lower, bprm[i].upper) >= 0.0:
                        outside = True
                if bounded and outside:
                    copy_into(cr.e_at_start, e)
                    status = COULD_NOT_START
                    break
                core_step(t, e, Y, D, prm, bprm, st, True, zeros)  # reset
                started = 1
            for i in range(n):  # measured crossings, one per joint (as BLFRealtime.crossings)
                if bound_excess_kernel(e[i], bprm[i].lower, bprm[i].upper) >= 0.0:
                    st.crossings[0] += 1
            core_step(t, e, Y, D, prm, bprm, st, False, zeros)
        apply_sampled_kernel(st.tau, tau_prev, Ts if j > 0 else 0.0, limit, rate_limit, applied)
        copy_into(tau_prev, applied)
        if j % log_every == 0 or j == n_samples:  # the scenario's log_rows
            if figures:
                _figures_row(cr, t, Q, q, applied, lower, upper, late_after)
            else:
                _log_row(log, n_log, t, q, dq, st, applied, started, model, mprm0, theta0, prm, bprm, Q, payloads, Gi,
                         M, eta, e, zeros, lower, upper, law is None)
            n_log += 1
        if j == n_samples:
            break
        if lp.external:
            status = PAUSED
            break
        t_end = t + Ts
        if mj_model != 0:
            # MuJoCo over [t, t + Ts] in steps of h_max, the torque held, the disturbances switched
            # at step resolution (segments shorter than half a step are skipped), as the stepper
            a = t
            while a < t_end:
                b = next_switch_kernel(sched, a, t_end)
                if b - a >= 0.5 * h_max:
                    external_torque_kernel(sched, 0.5 * (a + b), tau_ext)
                    mj_qfrc[:] = 0.0
                    for i in range(n):
                        if mj_map[2, i] >= 0:
                            mj_ctrl[mj_map[2, i]] = applied[i] / mj_scale[i]
                            mj_qfrc[mj_map[1, i]] = tau_ext[i]
                        else:
                            mj_qfrc[mj_map[1, i]] = applied[i] + tau_ext[i]
                    for _ in range(max(1, int(np.rint((b - a) / h_max)))):
                        mj_step(mj_model, mj_data)
                a = b
            for i in range(n):
                q[i] = mj_qpos[mj_map[0, i]]
                dq[i] = mj_qvel[mj_map[1, i]]
        a = t
        while mj_model == 0 and a < t_end:  # the model plant, split at the disturbances' switches
            b = next_switch_kernel(sched, a, t_end)
            mid = 0.5 * (a + b)
            external_torque_kernel(sched, mid, tau_ext)
            for i in range(n):
                tau_hold[i] = applied[i] + tau_ext[i]
            steps = max(1, int(math.ceil((b - a) / h_max - 1e-9)))
            theta_at_kernel(sched, payloads, mprm0, mid, plant)  # the plant's parameters (a payload's)
            rk4_hold_kernel(model, plant, q, dq, tau_hold, (b - a) / steps, steps, w)
            a = b
        finite = True
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
                finite = False
        if not finite:
            status = NONFINITE
            break
    if n_log == 0:  # stopped before the first row (at j = 0): keep the initial state, never an empty result
        desired_motion_kernel(tkind, tprm, 0.0, Q)
        applied[:] = 0.0
        if figures:
            _figures_row(cr, 0.0, Q, q, applied, lower, upper, late_after)
        else:
            _log_row(log, 0, 0.0, q, dq, st, applied, False, model, mprm0, theta0, prm, bprm, Q, payloads, Gi, M, eta,
                     e, zeros, lower, upper, law is None)
        n_log = 1
    cr.started[0], cr.n_crossings[0], cr.n_events[0], cr.n_log[0] = started, n_cross, n_events, n_log
    return j_done, status


@njit(cache=True)
def run_sample(j, lp, model, tprm, prm, bprm, st, cr, hist, frozen, noise, noise_base, sched, payloads,  # noqa: ANN001, ANN201
               faults, Gi, cross, events, log, mj_step=None, mj_model=0, mj_data=0, mj_ctrl=None, mj_qfrc=None,
               mj_qpos=None, mj_qvel=None, mj_map=None, mj_scale=None, law=None, ls=None):
    """:func:`run_chunk` for the one sample ``j`` of a loop whose plant the caller steps (MuJoCo).
    The ``mj_`` arguments are :func:`_no_mujoco`'s (the plant is stepped by the caller)."""
    return run_chunk(j, j + 1, lp, model, tprm, prm, bprm, st, cr, hist, frozen, noise, noise_base,
                     sched, payloads, faults, Gi, cross, events, log, mj_step, mj_model, mj_data, mj_ctrl, mj_qfrc,
                     mj_qpos, mj_qvel, mj_map, mj_scale, law, ls)


#: A C function of ``mj_step``'s type (``void (*)(void *, void *)``) that :func:`run_chunk` never
#: calls (``mj_model = 0``): what the model plant's runs pass for it, without loading MuJoCo.
_NO_MJ_STEP = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda model, data: None)


def _no_mujoco(n: int) -> tuple:
    """The ``mj_`` arguments of :func:`run_chunk` for a plant it does not step in MuJoCo:
    ``mj_model = 0``, :data:`_NO_MJ_STEP` and empty arrays of the types MuJoCo's have, so that
    both plants run the same compiled loop."""
    empty = np.zeros(0)
    return _NO_MJ_STEP, 0, 0, empty, empty, empty, empty, np.zeros((3, n), np.int64), empty


def simulate_sampled(scenario, progress=None, ctrl=None):  # noqa: ANN001, ANN201
    """The compiled sampled run of ``scenario`` (see :func:`blfcontrol.paths.why_not_compiled`);
    the same :class:`~blfcontrol.results.SimResult` as the reference loop (the tests hold the two
    to 1e-9 rad). ``ctrl``: ``scenario.build_controller()`` if the caller has it."""
    run = _run(scenario, progress, None, ctrl)
    sc, ctrl, cr, log = run.sc, run.ctrl, run.cr, run.log
    with Assembling() as asm:  # an interrupt from here on keeps the finished run (see Assembling)
        _raise_strict_crossing(run)
        if int(cr.n_log) == 0:  # interrupted before the first chunk ran: the initial state, never empty
            q0, dq0 = sc.initial_state()
            qd0 = sc.trajectory(0.0)
            idle = ctrl.idle_signals(qd0.q - q0)  # what it shows before it starts
            first = {"t": 0.0, "q": q0, "dq": dq0, "q_d": qd0.q, "dq_d": qd0.dq, "e": qd0.q - q0, "e_f": idle["e_f"],
                     "tau_cmd": 0.0, "tau": 0.0, "K_e": idle["K_e"], "theta_hat": idle["theta_hat"], "V": np.nan}
            for name, col in zip(LOG_COLUMNS, log):
                col[0] = first[name]
            cr.n_log = 1
        c = {name: col[: int(cr.n_log)] for name, col in zip(LOG_COLUMNS, log)}
        result = make_result(sc, ctrl, c["t"], c["q"], c["dq"], c["e_f"], c["K_e"], c["theta_hat"], c["tau_cmd"],
                             c["tau"], lyapunov=c["V"], desired=(c["q_d"], c["dq_d"]), error=c["e"])
        st_msg, crossings, fault_log, outcome = _outcome(run, float(c["t"][-1]))
        result.meta.update(run_meta(sc, st_msg, crossings, outcome))
        if int(cr.n_crossings) > MAX_CROSSINGS:
            result.meta["crossings_not_kept"] = int(cr.n_crossings) - MAX_CROSSINGS
        result.meta["faults"] = fault_log
        spec = sc.controller
        result.meta["sampling"] = {"plant": sc.plant, "rate_hz": sc.rate_hz, "substeps": sc.substeps,
                                   "samples": run.j_done + 1, "adaptation": getattr(spec, "adaptation", None),
                                   "filter_method": getattr(spec, "filter_method", None), "measured_crossings": int(run.st.crossings),
                                   "path": "fast"}
        if run.mujoco is not None:
            result.meta["sampling"]["mujoco"] = run.mujoco.describe() | {"stepped": "compiled" if run.mj_compiled else
                                                                         "Python"}
        asm.result = result
    if progress is not None and not run.interrupted:
        progress(1.0)
    return result


def sampled_figures(scenario, late_after: float, ctrl=None):  # noqa: ANN001, ANN201
    """What :func:`blfcontrol.analysis.constraint_figures` gives for the :func:`simulate_sampled`
    run of ``scenario`` summarized with ``late_after``, the same values, computed inside the loop
    at the rows the run would log, without logging them (no V, no result): a sweep's row needs
    only these. Ctrl-C raises ``KeyboardInterrupt`` (no partial figures). ``ctrl``:
    ``scenario.build_controller()`` if the caller has it."""
    run = _run(scenario, None, float(late_after), ctrl)
    if run.interrupted:
        raise KeyboardInterrupt
    _raise_strict_crossing(run)
    cr = run.cr
    st_msg, crossings, _, _ = _outcome(run, 0.0)
    n_cross = int(cr.n_crossings)
    return constraint_figures(st_msg, crossings, max(n_cross - MAX_CROSSINGS, 0), cr.f_e.copy(), -cr.f_over,
                              cr.f_ratio.copy(), cr.f_late.copy() if cr.f_late_rows > 0 else None, cr.f_tau.copy())


class _Run:
    """What a compiled sampled run leaves: its scenario, controller, records, log and outcome."""

    def __init__(self, **kw) -> None:  # noqa: ANN003
        self.__dict__.update(kw)


def _run(sc, progress, late_after, ctrl):  # noqa: ANN001, ANN202, PLR0915
    """The loop of ``sc`` in chunks: logging its rows, or (``late_after`` given) the figures of
    :func:`sampled_figures` in their place (a log of one row); ``ctrl``: ``sc``'s controller, or
    ``None`` to build it."""
    spec = sc.controller
    ctrl = sc.build_controller() if ctrl is None else ctrl  # validates, and gives the checked gains
    n, p = sc.n, sc.robot.p
    law = pack_law(ctrl) if why_no_law_core(ctrl) is None else None  # a velocity law's compiled form
    if law is None:  # the paper's controller
        core = pack_core(ctrl, adaptation=spec.adaptation, filter_method=spec.filter_method)
        p_log, Gi, law_args = p, np.linalg.inv(np.asarray(ctrl.Gamma, float)), ()
    else:  # the paper's controller's records only carry the logged signals (no estimate: p = 0)
        core = CoreSpec(Params.make(n=n, p=0, k=np.ones(n), Gamma=np.zeros((0, 0)), gamma_diagonal=1,
                                    theta_hat0=np.zeros(0), barrier=NONE, adaptation=0, filter=0, strict=0),
                        np.zeros(n, dtype=BARRIER_PARAMS))
        p_log, Gi, law_args = 0, np.zeros((0, 0)), (law, law_state(n))
    n_samples = sc.n_samples
    mprm = sc.robot.kernel_params()
    st = State.zeros(n=n, p=p_log)
    cr = Carry.zeros(n=n, p=p, m=mprm.size)
    for name in ("f_e", "f_over", "f_ratio", "f_late", "f_tau"):
        setattr(cr, name, -np.inf)
    mujoco = make_plant(sc) if sc.plant != "model" else None
    mj_args = _no_mujoco(n)
    mj_compiled = False  # MuJoCo stepped inside the compiled loop
    stepper = None  # a plant stepped from Python between compiled samples
    if mujoco is not None:
        mujoco.reset(*sc.initial_state())
        fn = c_step() if mujoco.plant.contact_free else None
        if fn is not None:  # MuJoCo stepped inside the compiled loop through its C API
            mj_compiled = True
            pl = mujoco.plant
            jm = pl.joint_map
            mj_args = (fn, pl.model._address, pl.data._address, pl.data.ctrl, pl.data.qfrc_applied, pl.data.qpos,
                       pl.data.qvel, np.stack([jm.qpos, jm.dof, jm.actuator]).astype(np.int64), jm.scale.copy())
        else:
            stepper = mujoco
    limit, rate_limit = kernel_limits(sc.actuator, n)
    # logging every k > n_samples samples logs sample 0 (and the last) alone, as every n_samples + 1
    # does (a log_every of a huge rate's short run does not fit the loop's integers)
    lp = LoopSettings.make(
        n=n, p=p, m=mprm.size, Ts=1.0 / sc.rate_hz, n_samples=n_samples, substeps=int(sc.substeps),
        log_every=min(sc.log_every, n_samples + 1), resolution=float(sc.sensor.resolution),
        delay=int(sc.sensor.delay_samples), safe=sc.fault_mode == "safe", strict=bool(sc.strict),
        external=stepper is not None, figures=late_after is not None,
        late_after=np.nan if late_after is None else late_after, trajectory=type(sc.trajectory).kernel,
        theta=np.asarray(sc.robot.theta, float), mprm=mprm, limit=limit, rate_limit=rate_limit,
        lower=sc.bounds[0], upper=sc.bounds[1])
    model = model_kernels.loop_model(type(sc.robot).kernel)
    cr.q, cr.dq = sc.initial_state()
    cr.open_crossing = -1
    std = np.broadcast_to(np.asarray(sc.sensor.noise_std, float), (n,))
    # the same draws, in the same order, as sensors.EncoderState's one (n,) call per reading:
    # NumPy's Generator fills blocks in the order of successive calls (checked by the tests), so
    # drawing them a chunk at a time gives the same stream
    rng = np.random.default_rng(sc.seed) if np.any(std > 0) else None
    no_noise = np.zeros((1, n))  # one row of zeros for every reading (a chunk's worth cost ~0.3 ms a run)
    sched, payloads = Schedule(sc.disturbances, n).kernel_tables(p)
    faults = kernel_faults(sc.sensor)
    hist, frozen = np.zeros((lp.delay + 1, n)), np.zeros((faults.shape[0], 2))
    # every rejected reading falls inside a fault's window: that many samples bound the events
    n_events = sum(int(math.ceil((min(f.end, sc.duration + 1.0 / sc.rate_hz) - f.start) * sc.rate_hz)) + 2
                   for f in sc.sensor.faults if f.start <= sc.duration)
    events = np.zeros((max(n_events, 1), 2))
    cross = np.zeros((MAX_CROSSINGS, 4))
    log = new_log(1 if late_after is not None else sc.log_rows, n, p_log)
    tprm = sc.trajectory.kernel_params()
    j0, r_next, status, j_done = 0, 0, COMPLETED, 0
    interrupted = False
    # Ctrl-C: keep the chunks done. The try holds the whole loop, not each call: a signal that came
    # during a compiled call is raised where Python next looks for one, which without a progress
    # callback is the loop's own test, after the call (a try around the call alone missed it)
    try:
        while j0 <= n_samples and status == COMPLETED:
            j1 = min(j0 + CHUNK, n_samples + 1)
            n_read = j1 + 1 - r_next  # readings r_next .. j1
            noise = std * rng.standard_normal((n_read, n)) if rng is not None else no_noise
            if stepper is None:
                j_done, status = run_chunk(j0, j1, lp, model, tprm, core.params, core.barrier, st, cr, hist, frozen, noise,
                                           r_next, sched, payloads, faults, Gi, cross, events, log, *mj_args, *law_args)
            else:
                j_done, status = _external_chunk(sc, stepper, j0, j1, (lp, model, tprm, core.params, core.barrier, st, cr,
                                                 hist, frozen, noise, r_next, sched, payloads, faults, Gi, cross,
                                                 events, log, *mj_args, *law_args), cr)
            r_next, j0 = j1 + 1, j1
            if progress is not None and status == COMPLETED:
                progress(min(j1 / (n_samples + 1), 1.0))
    except KeyboardInterrupt:
        interrupted = True
    return _Run(sc=sc, ctrl=ctrl, st=st, cr=cr, log=log, cross=cross, events=events, status=status, j_done=j_done,
                interrupted=interrupted, mujoco=mujoco, mj_compiled=mj_compiled)


def _raise_strict_crossing(run: _Run) -> None:
    """Strict mode's stop (BOUND_REACHED): the true error's first new crossing, in the reference's words."""
    if run.status != BOUND_REACHED:
        return
    sc, cr = run.sc, run.cr
    t_c = run.j_done / sc.rate_hz
    e = sc.trajectory(t_c).q - cr.q
    lower, upper = sc.bounds
    over = bound_excess(e, lower, upper)
    i = int(np.flatnonzero((over >= 0) & (cr.open_crossing < 0))[0])
    raise BoundViolationError(crossing_message("error", i + 1, e[i], lower[i], upper[i], t_c))


def _outcome(run: _Run, t_last: float) -> tuple[str, list, list, Outcome]:
    """The run's status message, its crossing records, its fault log and its
    :class:`~blfcontrol.records.Outcome` (``t_last``: the last logged time, for an interrupted run)."""
    sc, cr, j_done, status = run.sc, run.cr, run.j_done, run.status
    crossings = crossing_records(run.cross[: min(int(cr.n_crossings), MAX_CROSSINGS)])
    fault_log = [{"t": float(t_ev), "message": nonfinite_measurement(int(j_ev) + 1, t_ev, "nan")}
                 for t_ev, j_ev in run.events[: int(cr.n_events)]]
    t_stop = j_done / sc.rate_hz
    if status == COMPLETED:
        st_msg = "completed"
    elif status == READING_REJECTED:
        st_msg = f"stopped at t = {t_stop:.6g} s: {fault_log[-1]['message']}"
    elif status == COULD_NOT_START:
        try:  # the reference's message for the same measured error
            law = getattr(run.ctrl, "law", None)
            if law is not None:  # a velocity law: outside its funnels (the velocity it was given: at rest, or dq)
                qd = sc.trajectory(t_stop)
                v = cr.dq.copy() if isinstance(run.ctrl, FullStateController) else np.zeros(sc.n)
                law.check_start(t_stop, cr.e_at_start.copy(), v, qd.dq)
            else:
                check_inside_bound(cr.e_at_start.copy(), *sc.bounds)
            why = "the first reading is outside the bound"
        except ConfigurationError as exc:
            why = str(exc)
        fault_log.append({"t": t_stop, "message": why})
        st_msg = f"stopped at t = {t_stop:.6g} s: the controller could not start: {why}"
    else:
        st_msg = status_nonfinite_plant((j_done + 1) / sc.rate_hz)
    outcome = Outcome(status)
    if run.interrupted:
        st_msg, outcome = status_interrupted(t_last), Outcome.INTERRUPTED
    return st_msg, crossings, fault_log, outcome


def _external_chunk(sc, stepper, j0, j1, args, cr):  # noqa: ANN001, ANN201
    """Samples ``j0 <= j < j1`` with the caller's plant: one compiled call a sample (the control
    part of the loop), then the plant (MuJoCo's C calls) over the sample with the torque held."""
    Ts = 1.0 / sc.rate_hz
    q_view, dq_view, tau = cr.q, cr.dq, cr.tau_prev  # the carried struct's arrays
    j_done, status = j0, COMPLETED
    for j in range(j0, j1):
        j_done, status = run_sample(j, *args)
        if status != PAUSED:
            return j_done, status
        q, dq = stepper.advance(j * Ts, Ts, tau)
        q_view[:] = q
        dq_view[:] = dq
        if not (math.isfinite(q.sum()) and math.isfinite(dq.sum())):
            return j, NONFINITE
    return j_done, COMPLETED
