"""The compiled form of the velocity laws (prescribed performance, funnel control) with their
velocity source, for the compiled sampled loop (:mod:`blfcontrol.fast.sampled`).

One sample of :class:`~blfcontrol.controllers.velocity.DirtyDerivativeRealtime` (or
:class:`~blfcontrol.controllers.velocity.StateFeedbackRealtime`) is :func:`law_step`: the dirty
derivative's exact step with the last reading held (the twin of
:func:`~blfcontrol.controllers.velocity.dirty_derivative_step`), then the law's torque, the twin
of ``PPCLaw.torque`` (:func:`~blfcontrol.controllers.ppc.ppc_torque_kernel`) or ``FunnelLaw.torque``
(:func:`~blfcontrol.controllers.funnel.funnel_torque_kernel`). The tests hold the compiled run to
the NumPy one (``tests/test_rivals.py``). A new velocity law with a compiled form adds its kernel
in its module, an id here and a branch of :func:`law_step`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

from .._kernel_records import struct_class
from .funnel import FunnelLaw, funnel_torque_kernel
from .guarantees import width_kernel
from .ppc import PPCLaw, ppc_torque_kernel
from .velocity import DirtyDerivativeFeedback, StateFeedback

__all__ = ["LawParams", "LawState", "law_can_start", "law_step", "pack_law", "why_no_law_core"]

#: Ids of the compiled laws and of the velocity sources.
PPC, FUNNEL = 1, 2
DIRTY_DERIVATIVE, STATE = 0, 1

#: A velocity law's gains and funnels as the loop reads them (a settings struct): ``g1, g2`` the
#: two gains, ``f0, fi, fr`` the error funnel (start, end, rate), ``vf0, vfi, vfr`` the velocity
#: funnel, ``omega`` the dirty derivative's bandwidth.
LawParams = struct_class("LawParams", __name__, [
    ("law", int, ()), ("source", int, ()), ("omega", float, ()),
    ("g1", float, ("n",)), ("g2", float, ("n",)), ("f0", float, ("n",)), ("fi", float, ("n",)),
    ("fr", float, ("n",)), ("vf0", float, ("n",)), ("vfi", float, ("n",)), ("vfr", float, ("n",)),
], settings=True)

#: Its state between samples: the filter state ``z``, the last reading and its time, the velocity
#: the law was given and the torque it commanded (a state struct).
LawState = struct_class("LawState", __name__, [
    ("t", float, ()), ("z", float, ("n",)), ("q_prev", float, ("n",)), ("v", float, ("n",)),
    ("tau", float, ("n",)),
], settings=False)


def why_no_law_core(ctrl: Any) -> str | None:
    """``None`` if :func:`pack_law` packs ``ctrl``; otherwise why not."""
    law = getattr(ctrl, "law", None)
    if type(ctrl) not in (DirtyDerivativeFeedback, StateFeedback) or type(law) not in (PPCLaw, FunnelLaw):
        return f"controller {type(ctrl).__name__} has no compiled form"
    return None


def pack_law(ctrl: Any) -> Any:
    """The :data:`LawParams` of a velocity-law controller (see :func:`why_no_law_core`)."""
    why = why_no_law_core(ctrl)
    if why is not None:
        from ..errors import ConfigurationError

        raise ConfigurationError(why)
    law = ctrl.law
    if type(law) is PPCLaw:
        kind, g1, g2, f, v = PPC, law.k_1, law.k_2, law.rho_1, law.rho_2
    else:
        kind, g1, g2, f, v = FUNNEL, law.varsigma_0, law.varsigma_1, law.psi_0, law.psi_1
    state = type(ctrl) is StateFeedback
    return LawParams.make(n=law.n, law=kind, source=STATE if state else DIRTY_DERIVATIVE,
                          omega=1.0 if state else float(ctrl.bandwidth), g1=g1, g2=g2, f0=f.rho_0, fi=f.rho_inf,
                          fr=f.rate, vf0=v.rho_0, vfi=v.rho_inf, vfr=v.rate)


@njit(cache=True, inline="always")
def law_can_start(lp, t, e, v, dq_d):  # noqa: ANN001, ANN201
    """Whether the law can start at ``t`` (``check_start``: inside both funnels)."""
    for i in range(e.shape[0]):
        if not abs(e[i]) < width_kernel(lp.f0[i], lp.fi[i], lp.fr[i], t):
            return False
    if lp.law == PPC:  # the velocity error v - alpha_1, alpha_1 = -k_1 T(-e / rho_1)
        for i in range(e.shape[0]):
            rho_1 = width_kernel(lp.f0[i], lp.fi[i], lp.fr[i], t)
            alpha = -lp.g1[i] * 2.0 * math.atanh(-e[i] / rho_1)
            if not abs(v[i] - alpha) < width_kernel(lp.vf0[i], lp.vfi[i], lp.vfr[i], t):
                return False
    else:  # the error rate v - dq_d
        for i in range(e.shape[0]):
            if not abs(v[i] - dq_d[i]) < width_kernel(lp.vf0[i], lp.vfi[i], lp.vfr[i], t):
                return False
    return True


@njit(cache=True, inline="always")
def law_velocity(lp, ls, t, y, dq, first):  # noqa: ANN001, ANN201
    """The velocity the law is given at ``t`` into ``ls.v``: the dirty derivative of the readings
    ``y`` (its state propagated from the last reading, held; ``first``: the start, ``v = 0``) or
    the plant's ``dq``. Updates ``ls.z``, ``ls.q_prev``, ``ls.t``."""
    n = y.shape[0]
    if lp.source == STATE:
        for i in range(n):
            ls.v[i] = dq[i]
    else:
        if first:
            for i in range(n):
                ls.z[i] = y[i]  # v_hat(0) = 0: the arm at rest (DirtyDerivativeFeedback.v0)
        else:
            a = math.exp(-lp.omega * (t - ls.t[0]))
            for i in range(n):
                ls.z[i] = ls.q_prev[i] + (ls.z[i] - ls.q_prev[i]) * a
        for i in range(n):
            ls.v[i] = lp.omega * (y[i] - ls.z[i])
    for i in range(n):
        ls.q_prev[i] = y[i]
    ls.t[0] = t


@njit(cache=True, inline="always")
def law_step(lp, ls, t, e, dq_d):  # noqa: ANN001, ANN201
    """The law's torque at ``t`` into ``ls.tau``, with ``e = q_d - y`` and the velocity of
    :func:`law_velocity` (``ls.v``)."""
    if lp.law == PPC:
        ppc_torque_kernel(lp, t, e, ls.v, ls.tau)
    else:
        funnel_torque_kernel(lp, t, e, ls.v, dq_d, ls.tau)


def law_state(n: int) -> Any:
    """A fresh :data:`LawState` for ``n`` joints."""
    ls = LawState.zeros(n=n)
    ls.tau = np.zeros(n)
    return ls
