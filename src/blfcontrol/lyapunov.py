"""The barrier Lyapunov function of the paper's analysis, and the terms of its derivative.

These need the true velocity ``dq`` and the true parameters ``theta``: they are for *analysis*
of a simulated run, never for control.

    eta = de/dt + e + e_f                                                   Eq. (eta)
    V   = 1/2 eta^T M(q) eta + 1/2 e_f^T e_f + P(e) + 1/2 theta_tilde^T Gamma^-1 theta_tilde   Eq. (Vl)
    chi = M(q) (ddq_d + eta - 2 e_f + K_e e - e) + V_m(q, dq) (dq_d + e_f + e)
          + G(q) + F_d dq - Y_d theta                                       Eq. (chi)
    dV/dt = -e_f^T e_f - e^T K_e e - eta^T M(q) k eta + eta^T chi           Eq. (dotVlBound3)

``P(e)`` is the barrier's potential (the log term of Eq. (Vl), or Eq. (Vt)); ``theta_tilde =
theta - theta_hat``, Eq. (tildetheta). For the paper's scalar ``k`` the third term of
Eq. (dotVlBound3) is ``-k eta^T M eta``; for a diagonal ``k`` it is ``-eta^T M k eta``, since Eq.
(Metadot) then carries ``-M k eta``. When the actuator saturates, the applied torque differs from
Eq. (tau) and the identity gains the term ``eta^T (tau_cmd - tau)``
(:func:`lyapunov_rate` includes it; it vanishes on an unsaturated run).
"""

from __future__ import annotations

import numpy as np
from . import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit
from numpy.typing import NDArray

from .barriers import potential_kernel
from .controllers.blf import BLFController
from .models import kernels as model_kernels
from .models.base import RobotModel

FloatArray = NDArray[np.float64]

__all__ = ["chi", "eta", "lyapunov_kernel", "lyapunov_rate", "lyapunov_series", "lyapunov_value"]


def eta(e: FloatArray, de: FloatArray, e_f: FloatArray) -> FloatArray:
    """Filtered error ``eta = de/dt + e + e_f``, Eq. (eta)."""
    return de + e + e_f


def lyapunov_value(
    plant: RobotModel,
    controller: BLFController,
    q: FloatArray,
    eta_: FloatArray,
    e: FloatArray,
    e_f: FloatArray,
    theta_hat: FloatArray,
) -> float | FloatArray:
    """Barrier Lyapunov function ``V``, Eq. (Vl), at one instant (true ``theta`` of ``plant``),
    or at every row of ``(N, .)`` inputs (then an ``(N,)`` array)."""
    M = plant.mass_matrix(q) if q.ndim == 1 else plant.mass_matrix_rows(q)  # (n, n) or (N, n, n)
    th_t = plant.theta - theta_hat  # Eq. (tildetheta)
    gi_th = np.linalg.solve(np.asarray(controller.Gamma), th_t[..., None])[..., 0]  # Gamma^-1 theta_tilde
    V = (
        0.5 * np.einsum("...i,...ij,...j->...", eta_, M, eta_)
        + 0.5 * np.einsum("...i,...i->...", e_f, e_f)
        + controller.barrier.potential(e)
        + 0.5 * np.einsum("...i,...i->...", th_t, gi_th)
    )
    return float(V) if q.ndim == 1 else V


def chi(
    plant: RobotModel,
    q: FloatArray,
    dq: FloatArray,
    q_d: FloatArray,
    dq_d: FloatArray,
    ddq_d: FloatArray,
    e: FloatArray,
    e_f: FloatArray,
    eta_: FloatArray,
    K_e: FloatArray,
) -> FloatArray:
    """Lumped term ``chi`` of Eq. (chi), shape ``(n,)``."""
    M = plant.mass_matrix(q)
    Vm = plant.coriolis(q, dq)
    Y_d = plant.regressor(q_d, dq_d, ddq_d)
    return (
        M @ (ddq_d + eta_ - 2.0 * e_f + K_e * e - e)
        + Vm @ (dq_d + e_f + e)
        + plant.gravity(q)
        + plant.friction(dq)
        - Y_d @ plant.theta
    )


def lyapunov_rate(
    plant: RobotModel,
    controller: BLFController,
    q: FloatArray,
    dq: FloatArray,
    q_d: FloatArray,
    dq_d: FloatArray,
    ddq_d: FloatArray,
    e: FloatArray,
    e_f: FloatArray,
    K_e: FloatArray,
    tau_cmd: FloatArray,
    tau: FloatArray,
) -> float:
    """Right-hand side of Eq. (dotVlBound3) plus the saturation term ``eta^T (tau_cmd - tau)``."""
    eta_ = eta(e, dq_d - dq, e_f)
    M = plant.mass_matrix(q)
    c = chi(plant, q, dq, q_d, dq_d, ddq_d, e, e_f, eta_, K_e)
    k = np.asarray(controller.k)
    return float(
        -e_f @ e_f - e @ (K_e * e) - eta_ @ M @ (k * eta_) + eta_ @ c + eta_ @ (tau_cmd - tau)
    )


def lyapunov_series(
    plant: RobotModel,
    controller: BLFController,
    q: FloatArray,
    dq: FloatArray,
    dq_d: FloatArray,
    e: FloatArray,
    e_f: FloatArray,
    theta_hat: FloatArray,
) -> FloatArray:
    """``V`` of Eq. (Vl) along a run; inputs are time-major ``(N, n)`` / ``(N, p)``, output ``(N,)``."""
    eta_ = eta(e, dq_d - dq, e_f)
    return lyapunov_value(plant, controller, q, eta_, e, e_f, theta_hat)


@njit(cache=True, inline="always")
def lyapunov_kernel(model, mprm, theta, q, dq, dq_d, e, e_f, theta_hat, Gi, barrier, bprm, M, eta_,  # noqa: ANN001, ANN201
                    diagonal=False):
    """Compiled twin of :func:`lyapunov_value` (with ``eta`` of Eq. (eta) from ``de = dq_d - dq``)
    for a compiled model (``model``: its kernel id, ``mprm``: its packed parameters, ``theta``
    the true parameters); ``Gi = Gamma^-1`` (``diagonal``: only its diagonal is non-zero); ``M (n, n)``, ``eta_ (n,)``
    scratch. NaN on or past the bound."""
    n = q.shape[0]
    p = theta.shape[0]
    model_kernels.mass_matrix(model, mprm, q, M)
    V = 0.0
    for i in range(n):
        eta_[i] = (dq_d[i] - dq[i]) + e[i] + e_f[i]
        V += 0.5 * e_f[i] * e_f[i] + potential_kernel(barrier, bprm[i], e[i])
    for i in range(n):
        for j in range(n):
            V += 0.5 * eta_[i] * M[i, j] * eta_[j]
    for r in range(p):
        if diagonal:
            acc = Gi[r, r] * (theta[r] - theta_hat[r])
        else:
            acc = 0.0
            for c in range(p):
                acc += Gi[r, c] * (theta[c] - theta_hat[c])
        V += 0.5 * (theta[r] - theta_hat[r]) * acc
    return V
