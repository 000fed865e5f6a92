"""Integrators of the closed loops: the plant's RK4 step of a sampled run, and the explicit
Runge-Kutta pairs of a continuous run, each as NumPy and as a compiled twin.

**Sampled runs** hold the torque over a sample and integrate the plant with the classical
fourth-order Runge-Kutta method (:func:`rk4_hold`, compiled :func:`rk4_hold_kernel`).

**Continuous runs** on the compiled path integrate with SciPy's own explicit pairs, ``RK45``
(Dormand-Prince 5(4)) and ``DOP853`` (Dormand-Prince 8(5,3)): the tableaus are read from
:class:`scipy.integrate.RK45` and :class:`scipy.integrate.DOP853` (:func:`tableau`), and the step
control, error norms, initial step and dense output below repeat those of
``scipy.integrate._ivp.rk`` operation for operation, so that a compiled run takes the steps
SciPy's ``solve_ivp`` takes for the same right-hand side (the tests hold the two paths to 1e-9
rad). They are written out here, not called, because SciPy's integrators call the right-hand side
through Python at every stage, which costs more than the compiled right-hand side itself. The
driver loop that calls the closed loop's right-hand side lives with it
(:mod:`blfcontrol.fast.continuous`): Numba does not cache a function that takes another compiled
function as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from . import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
from numpy.typing import NDArray

from .models import kernels as model_kernels
from .models import two_link

FloatArray = NDArray[np.float64]

__all__ = ["COMPILED_METHODS", "RK_METHODS", "Tableau", "rk4_hold", "rk4_hold_kernel", "tableau"]

#: Methods of :class:`~blfcontrol.scenario.SolverOptions` the compiled continuous path runs: SciPy's
#: explicit pairs compiled here, and LSODA (ODEPACK, through ``scipy.integrate.odeint``).
COMPILED_METHODS: tuple[str, ...] = ("RK45", "DOP853", "LSODA", "CVODE")
#: Of these, the explicit Runge-Kutta pairs whose tableaus and step control are compiled here.
RK_METHODS: tuple[str, ...] = ("RK45", "DOP853")
RK45_ID, DOP853_ID = 0, 1

# scipy.integrate._ivp.rk's step-size constants
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0


# -- the plant's step in a sampled run -----------------------------------------------------------
def rk4_hold(f: Callable[[FloatArray, FloatArray, FloatArray], FloatArray], q: FloatArray, dq: FloatArray,
             tau: FloatArray, h: float, steps: int) -> tuple[FloatArray, FloatArray]:
    """``steps`` classical RK4 steps of ``(dq, f(q, dq, tau))`` with ``tau`` held."""
    for _ in range(steps):
        a1 = f(q, dq, tau)
        v2 = dq + 0.5 * h * a1
        a2 = f(q + 0.5 * h * dq, v2, tau)
        v3 = dq + 0.5 * h * a2
        a3 = f(q + 0.5 * h * v2, v3, tau)
        v4 = dq + h * a3
        a4 = f(q + h * v3, v4, tau)
        q = q + (h / 6.0) * (dq + 2.0 * v2 + 2.0 * v3 + v4)
        dq = dq + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q, dq


@njit(cache=True, inline="always")
def _rk4_steps(fd, mprm, q, dq, tau, h, steps, w):  # noqa: ANN001, ANN201
    """``steps`` RK4 steps of ``dq/dt = fd(...)`` with the torque held, in place on ``q, dq``."""
    n = q.shape[0]
    a1, a2, a3, a4 = w[0], w[1], w[2], w[3]
    v2, v3, v4 = w[4], w[5], w[6]
    qs = w[7]
    for _ in range(steps):
        fd(mprm, q, dq, tau, a1)
        for i in range(n):
            v2[i] = dq[i] + 0.5 * h * a1[i]
            qs[i] = q[i] + 0.5 * h * dq[i]
        fd(mprm, qs, v2, tau, a2)
        for i in range(n):
            v3[i] = dq[i] + 0.5 * h * a2[i]
            qs[i] = q[i] + 0.5 * h * v2[i]
        fd(mprm, qs, v3, tau, a3)
        for i in range(n):
            v4[i] = dq[i] + h * a3[i]
            qs[i] = q[i] + h * v3[i]
        fd(mprm, qs, v4, tau, a4)
        for i in range(n):
            q[i] = q[i] + (h / 6.0) * (dq[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
            dq[i] = dq[i] + (h / 6.0) * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


@njit(cache=True)
def _tree_forward_dynamics(mprm, q, dq, tau, ddq):  # noqa: ANN001, ANN201
    model_kernels.forward_dynamics(model_kernels.URDF, mprm, q, dq, tau, ddq)


@njit(cache=True, inline="always")
def rk4_hold_kernel(model, mprm, q, dq, tau, h, steps, w):  # noqa: ANN001, ANN201
    """Twin of :func:`rk4_hold` for a compiled model (``model``: as
    :func:`~blfcontrol.models.kernels.loop_model` gives it, ``mprm``: its packed parameters), in
    place on ``q, dq``; ``w (10, n)`` is scratch. The model is chosen once per call, not in each of
    the four stages: the stages then call the model's own dynamics (measured: the per-stage runtime
    dispatch cost ~280 ns a sample of the two-link's ~850); with ``model`` ``None`` the choice is
    made when the loop is compiled."""
    if model is None:  # the two-link arm
        _rk4_steps(two_link.forward_dynamics_kernel, mprm, q, dq, tau, h, steps, w)
    else:
        _rk4_steps(_tree_forward_dynamics, mprm, q, dq, tau, h, steps, w)


# -- explicit Runge-Kutta pairs (SciPy's) --------------------------------------------------------
class Tableau(NamedTuple):
    """One of SciPy's explicit pairs as arrays (unused entries are empty)."""

    method: int  #: RK45_ID or DOP853_ID
    n_stages: int
    error_order: int  #: error_estimator_order of the SciPy class
    A: FloatArray  #: (n_stages, n_stages)
    B: FloatArray
    C: FloatArray
    E: FloatArray  #: RK45's error weights
    E3: FloatArray  #: DOP853's
    E5: FloatArray
    P: FloatArray  #: RK45's dense-output matrix
    D: FloatArray  #: DOP853's
    A_extra: FloatArray  #: DOP853's extra stages for dense output
    C_extra: FloatArray


def tableau(method: str) -> Tableau:
    """The tableau of SciPy's ``method`` (one of :data:`RK_METHODS`)."""
    from scipy.integrate import DOP853, RK45

    empty = np.zeros(0)
    e2 = np.zeros((0, 0))
    if method == "RK45":
        c = RK45
        A = np.zeros((c.n_stages, c.n_stages))
        A[:, : c.A.shape[1]] = c.A
        return Tableau(RK45_ID, c.n_stages, c.error_estimator_order, A, np.asarray(c.B, float), np.asarray(c.C, float),
                       np.asarray(c.E, float), empty, empty, np.asarray(c.P, float), e2, e2, empty)
    if method == "DOP853":
        c = DOP853
        return Tableau(DOP853_ID, c.n_stages, c.error_estimator_order, np.asarray(c.A, float), np.asarray(c.B, float),
                       np.asarray(c.C, float), empty, np.asarray(c.E3, float), np.asarray(c.E5, float), e2,
                       np.asarray(c.D, float), np.asarray(c.A_EXTRA, float), np.asarray(c.C_EXTRA, float))
    raise ValueError(f"no compiled tableau of {method!r}; compiled pairs: {', '.join(RK_METHODS)}")


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def rms_norm(x):  # noqa: ANN001, ANN201
    """``norm(x) / sqrt(x.size)`` of ``scipy.integrate._ivp.common``."""
    s = 0.0
    for v in x:
        s += v * v
    return math.sqrt(s / x.size)


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def stage_input(x, K, a, s, h, out):  # noqa: ANN001, ANN201
    """``out = x + h * K[:s].T @ a[:s]``: the state at which stage ``s`` is evaluated."""
    for j in range(x.size):
        acc = 0.0
        for r in range(s):
            acc += K[r, j] * a[r]
        out[j] = x[j] + acc * h


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def error_norm(method, K, h, x, x_new, rtol, atol, E, E3, E5, w):  # noqa: ANN001, ANN201
    """The error norm of SciPy's ``_estimate_error_norm`` for the step ``x -> x_new`` (``w``:
    scratch of the state's size)."""
    m = x.size
    ns = K.shape[0]
    if method == RK45_ID:
        for j in range(m):
            acc = 0.0
            for r in range(ns):
                acc += K[r, j] * E[r]
            w[j] = acc * h / (atol + max(abs(x[j]), abs(x_new[j])) * rtol)
        return rms_norm(w)
    e5 = 0.0
    e3 = 0.0
    for j in range(m):
        scale = atol + max(abs(x[j]), abs(x_new[j])) * rtol
        a5 = 0.0
        a3 = 0.0
        for r in range(ns):
            a5 += K[r, j] * E5[r]
            a3 += K[r, j] * E3[r]
        e5 += (a5 / scale) ** 2
        e3 += (a3 / scale) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * m)


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def step_factor(err, exponent, rejected):  # noqa: ANN001, ANN201
    """SciPy's factor on ``h`` after an accepted step (``err < 1``)."""
    factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** exponent)
    return min(1.0, factor) if rejected else factor


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def dense_coefficients(method, x_old, x_new, f_old, f_new, K, h, P, D, F):  # noqa: ANN001, ANN201
    """The interpolant of the last step into ``F`` (RK45: ``Q = K.T @ P`` as rows; DOP853:
    SciPy's ``F`` after its three extra stages, which the caller has put in ``K``)."""
    m = x_old.size
    if method == RK45_ID:
        for c in range(P.shape[1]):
            for j in range(m):
                acc = 0.0
                for r in range(K.shape[0]):
                    acc += K[r, j] * P[r, c]
                F[c, j] = acc
        return
    for j in range(m):
        dy = x_new[j] - x_old[j]
        F[0, j] = dy
        F[1, j] = h * f_old[j] - dy
        F[2, j] = 2.0 * dy - h * (f_new[j] + f_old[j])
    for c in range(D.shape[0]):
        for j in range(m):
            acc = 0.0
            for r in range(K.shape[0]):
                acc += D[c, r] * K[r, j]
            F[3 + c, j] = h * acc


@njit(cache=True, error_model="numpy")  # NumPy float semantics, as the SciPy code it twins
def dense_eval(method, t_old, h, x_old, F, t, out):  # noqa: ANN001, ANN201
    """The state at ``t`` inside the last step, as SciPy's ``RkDenseOutput`` /
    ``Dop853DenseOutput``."""
    m = x_old.size
    x = (t - t_old) / h
    if method == RK45_ID:
        for j in range(m):
            acc = 0.0
            p = 1.0
            for c in range(F.shape[0]):
                p *= x
                acc += F[c, j] * p
            out[j] = h * acc + x_old[j]
        return
    nf = F.shape[0]
    for j in range(m):
        y = 0.0
        for i in range(nf):
            y += F[nf - 1 - i, j]
            if i % 2 == 0:
                y *= x
            else:
                y *= 1.0 - x
        out[j] = y + x_old[j]
