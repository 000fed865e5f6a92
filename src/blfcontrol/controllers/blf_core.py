"""The compiled core of the paper's controller, for any ``n`` joints and ``p`` parameters.

One core serves every compiled path: :func:`core_signals` is the continuous-time controller of
:meth:`BLFController.compute <blfcontrol.controllers.blf.BLFController.compute>` (the right-hand
side of a continuous run), :func:`core_step` is one sample of
:class:`~blfcontrol.controllers.blf.BLFRealtime` (the sampled loop and the real-time step). Both
are compositions of the compiled twins of the equations in :mod:`blfcontrol.controllers.blf`,
:mod:`blfcontrol.controllers.discretize` and :mod:`blfcontrol.barriers`; nothing here writes an
equation of the paper a second time. What the core does not know is the robot and the desired
motion: the caller hands it ``e``, ``Y_d`` and ``dY_d/dt``.

Parameters and state are *named* records, read by field in the kernels: :data:`Params` holds the
gains, :data:`State` the sampled-data controller state and :data:`Signals` one evaluation of the
continuous controller: structs of arrays of any arm's sizes (every compiled path is compiled once
for every arm, see :func:`~blfcontrol._kernel_records.struct_class`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

from .._kernel_records import copy_into, own_kernel, struct_class
from ..barriers import gain_kernel, safe_gain_kernel
from ..errors import ConfigurationError
from .equations import (
    ADAPTATION_FORMS,
    adaptation_integrand_kernel,
    check_sampled_options,
    control_torque_kernel,
    filter_input_kernel,
    filter_output_kernel,
    filter_rate_kernel,
    initial_rho_kernel,
    parameter_estimate_kernel,
    stieltjes_estimate_kernel,
    stieltjes_integrand_kernel,
    stieltjes_update_kernel,
)
from .discretize import FILTER_METHODS, cached_weights_kernel, weighted_step_kernel

if TYPE_CHECKING:
    from .blf import BLFController

__all__ = [
    "CoreSpec",
    "Params",
    "Signals",
    "State",
    "core_signals",
    "core_step",
    "pack_core",
    "why_no_core",
]

STIELTJES, STIELTJES_TRAPEZOID, DERIVATIVE = (ADAPTATION_FORMS.index(a) for a in
                                               ("stieltjes", "stieltjes_trapezoid", "derivative"))


#: The gains of :class:`BLFController` and the sampled-data options (a settings struct).
Params = struct_class("Params", __name__, [
    ("k", float, ("n",)), ("Gamma", float, ("p", "p")), ("gamma_diagonal", int, ()), ("theta_hat0", float, ("p",)),
    ("barrier", int, ()), ("adaptation", int, ()), ("filter", int, ()), ("strict", int, ()),
], settings=True)

#: State of the sampled-data controller after a sample (see :func:`core_step`), a state struct:
#: ``acc`` is ``sigma`` (Stieltjes forms) or ``rho`` (derivative form), ``h`` the integrand of the
#: last sample, ``g`` the integrand being computed (scratch), ``f_*`` the filter weights' cache.
State = struct_class("State", __name__, [
    ("t", float, ()), ("e", float, ("n",)), ("w", float, ("n",)), ("u", float, ("n",)),
    ("Y_d", float, ("n", "p")), ("acc", float, ("p",)), ("h", float, ("p",)), ("g", float, ("p",)),
    ("theta_hat", float, ("p",)), ("tau", float, ("n",)), ("e_f", float, ("n",)),
    ("K_e", float, ("n",)), ("crossings", int, ()), ("ready", int, ()),
    ("f_T", float, (2,)), ("f_W", float, (2, "n", 3)), ("f_fill", int, (1,)),
], settings=False)


#: One evaluation of the continuous-time controller (see :func:`core_signals`), a state struct.
Signals = struct_class("Signals", __name__, [
    ("tau", float, ("n",)), ("dw", float, ("n",)), ("drho", float, ("p",)), ("e_f", float, ("n",)),
    ("K_e", float, ("n",)), ("theta_hat", float, ("p",)),
], settings=False)


class CoreSpec:
    """The packed parameters of one controller: ``params`` (a :data:`Params` struct) and
    ``barrier`` (the barrier's :data:`~blfcontrol.barriers.BARRIER_PARAMS`, one per joint)."""

    def __init__(self, params: object, barrier: np.ndarray) -> None:
        self.params, self.barrier = params, barrier


def why_no_core(ctrl: object) -> str | None:
    """``None`` if :func:`pack_core` can pack ``ctrl``; otherwise why not (for the path choice)."""
    if own_kernel(ctrl) is None:  # the class's own: a subclass may change the equations
        return f"controller {type(ctrl).__name__} has no compiled form"
    if own_kernel(ctrl.barrier) is None:
        return f"barrier {type(ctrl.barrier).__name__} has no compiled form (Barrier.kernel is None)"
    from ..barriers import BARRIER_KERNELS

    if own_kernel(ctrl.barrier) not in BARRIER_KERNELS:  # an unknown id would run another barrier's formula
        return (f"barrier {type(ctrl.barrier).__name__} declares kernel = {own_kernel(ctrl.barrier)!r}, which is not "
                f"a compiled barrier form (those are {', '.join(map(str, BARRIER_KERNELS))})")
    return None


def pack_core(ctrl: BLFController, *, adaptation: str = "derivative", filter_method: str = "foh",
              strict: bool = False) -> CoreSpec:
    """The named parameters of ``ctrl`` for :func:`core_signals` and :func:`core_step`."""
    why = why_no_core(ctrl)
    if why is not None:
        raise ConfigurationError(why)
    check_sampled_options(adaptation, filter_method)
    G = np.asarray(ctrl.Gamma, float)
    params = Params.make(
        n=ctrl.n, p=ctrl.p, k=ctrl.k, Gamma=G, theta_hat0=ctrl.theta_hat0,
        gamma_diagonal=bool(np.array_equal(G, np.diag(np.diag(G)))),  # then theta_hat costs O(p)
        barrier=own_kernel(ctrl.barrier), adaptation=ADAPTATION_FORMS.index(adaptation),
        filter=FILTER_METHODS.index(filter_method), strict=int(bool(strict)))
    return CoreSpec(params, ctrl.barrier.kernel_params())


@njit(cache=True, inline="always")
def core_signals(e, w, rho, Y_d, dY_d, prm, bprm, sig, rates=True):  # noqa: ANN001, ANN201
    """:meth:`BLFController.compute` at the error ``e``, state ``x = [w, rho]`` and desired
    regressor ``Y_d`` (with ``dY_d/dt``), into the :data:`Signals` ``sig``: Eqs. (Keln)/(Ketr) (the exact
    gain: a continuous run stops before the bound), (ef), (hattheta), (tau), and with ``rates``
    the state's rates, (wdot) and the integrand of ``rho`` (the logged signals do not need
    them, nor ``dY_d``)."""
    n = e.shape[0]
    kind = prm.barrier
    for i in range(n):
        sig.K_e[i] = gain_kernel(kind, bprm[i], e[i])
        sig.e_f[i] = filter_output_kernel(e[i], w[i], prm.k[i])
    parameter_estimate_kernel(prm.theta_hat0, prm.Gamma, rho, Y_d, e, sig.theta_hat, prm.gamma_diagonal)
    control_torque_kernel(Y_d, sig.theta_hat, sig.K_e, e, sig.e_f, prm.k, sig.tau)
    if rates:
        for i in range(n):
            sig.dw[i] = filter_rate_kernel(e[i], sig.e_f[i], sig.K_e[i], prm.k[i])
        adaptation_integrand_kernel(Y_d, dY_d, e, sig.e_f, sig.drho)


@njit(cache=True, inline="always")
def core_step(t, e, Y_d, dY_d, prm, bprm, st, first, zeros):  # noqa: ANN001, ANN201
    """One sample of :class:`BLFRealtime` at time ``t`` with the measured error ``e``: the reset
    sample when ``first`` (``w = k e``, ``e_f = 0``, ``theta_hat = theta_hat(0)``), else a step of
    ``T = t - st.t``. Updates the :data:`State` ``st`` in place (torque in ``st.tau``). ``dY_d`` is read
    only by the derivative form; ``zeros`` is an ``(n,)`` array of zeros (scratch).

    Filter, Eq. (wdot): :func:`~blfcontrol.controllers.discretize.weighted_step_kernel` (weights from
    :func:`~blfcontrol.controllers.discretize.cached_weights_kernel`) of the input
    :func:`~blfcontrol.controllers.blf.filter_input`. Adaptation, Eq. (hattheta): the Stieltjes sum
    ``sigma += T/2 (h_j + h_{j+1}) + Y_w^T (e_{j+1} - e_j)``, ``h = Y_d^T (e_f + e)``, with
    ``Y_w = Y_d(t_j)`` (left point) or the mean of both ends (trapezoid); or ``rho`` by the
    trapezoidal rule of its integrand (derivative form). Gain: the safe gain (held at 0.999 of the
    bound beyond it).
    """
    n, p = Y_d.shape
    T = 0.0 if first else t - st.t[0]
    kind = prm.barrier
    if first:
        st.f_T[:] = np.nan  # the filter weights' cache: empty
        r = 0
    else:
        r = cached_weights_kernel(prm.filter, prm.k, T, st.f_T, st.f_W, st.f_fill)
    W = st.f_W[r]
    for i in range(n):
        k = prm.k[i]
        Ke = safe_gain_kernel(kind, bprm[i], e[i])
        u = filter_input_kernel(e[i], Ke, k)
        st.w[i] = k * e[i] if first else weighted_step_kernel(prm.filter, W[i, 0], W[i, 1], W[i, 2], k + 1.0, T,
                                                              st.w[i], st.u[i], u)
        st.u[i] = u
        st.K_e[i] = Ke
        st.e_f[i] = filter_output_kernel(e[i], st.w[i], k)
    adapt = prm.adaptation
    if adapt == DERIVATIVE:  # rho by the trapezoidal rule of its integrand
        adaptation_integrand_kernel(Y_d, dY_d, e, st.e_f, st.g)
        if first:
            initial_rho_kernel(Y_d, e, st.acc)
        else:
            for c in range(p):
                st.acc[c] += 0.5 * T * (st.h[c] + st.g[c])
    else:  # sigma, the Stieltjes form
        stieltjes_integrand_kernel(Y_d, e, st.e_f, st.g)
        if first:
            st.acc[:] = 0.0
        else:
            stieltjes_update_kernel(st.acc, T, st.h, st.g, st.Y_d, Y_d, e, st.e, adapt == STIELTJES_TRAPEZOID)
    copy_into(st.h, st.g)
    if adapt == DERIVATIVE:  # theta_hat(0) + Gamma (rho + Y_d^T e)
        parameter_estimate_kernel(prm.theta_hat0, prm.Gamma, st.acc, Y_d, e, st.theta_hat, prm.gamma_diagonal)
    else:  # theta_hat(0) + Gamma sigma
        stieltjes_estimate_kernel(prm.theta_hat0, prm.Gamma, st.acc, st.theta_hat, prm.gamma_diagonal)
    control_torque_kernel(Y_d, st.theta_hat, st.K_e, e, st.e_f, prm.k, st.tau)
    for i in range(n):
        st.e[i] = e[i]
        for c in range(p):
            st.Y_d[i, c] = Y_d[i, c]
    st.t[0] = t
    st.ready[0] = 1
