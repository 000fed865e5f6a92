"""The compiled real-time controller: :class:`~blfcontrol.controllers.blf.BLFRealtime`'s API
(``reset``, ``step``, ``signals``, ``crossings``) with one compiled call a step.

The call computes the desired motion (the trajectory's compiled form, else the caller fills it),
the desired regressor (the model's compiled form, a URDF arm's included; else the model's own
method), the bound check and
:func:`~blfcontrol.controllers.blf_core.core_step`. Which one is used is decided once, when the
controller is made; :func:`blfcontrol.paths.realtime` decides whether it is made at all.
"""

from __future__ import annotations

import math

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

from .._kernel_records import borrowed, own_kernel, pack_structs, struct_class, struct_views
from ..barriers import bound_excess, bound_excess_kernel, crossing_message
from ..controllers.blf_core import DERIVATIVE, Params, State, core_step, pack_core
from .._validate import MAX_TIME_S, controller_time
from ..errors import BoundViolationError, ConfigurationError, MeasurementError, nonfinite_measurement
from ..models import kernels as model_kernels
from ..trajectories import desired_motion_kernel

__all__ = ["CompiledRealtime"]


#: Scratch and settings of one compiled real-time controller, a state struct (``m``: the model's
#: packed parameters; ``trajectory``, ``model``: the compiled forms' ids, -1 for none).
Work = struct_class("Work", __name__, [
    ("trajectory", int, ()), ("model", int, ()),
    ("Q", float, (4, "n")), ("Y", float, ("n", "p")), ("D", float, ("n", "p")),
    ("e", float, ("n",)), ("zeros", float, ("n",)), ("mprm", float, ("m",)),
], settings=False)


@njit(cache=True)  # not inlined: compiled once for both callers below (inlined, it was compiled into each)
def realtime_step(t, q, first, model, tprm, prm, bprm, st, wk):  # noqa: ANN001, ANN201
    """Measurement to torque (``st.tau``). ``wk.trajectory < 0``: ``wk.Q`` is filled by the
    caller; ``wk.model < 0``: ``wk.Y`` (and ``wk.D``) too, else ``Y_d`` is computed here by the
    model ``model`` (as :func:`~blfcontrol.models.kernels.loop_model` gives it: an argument, so
    that a two-link controller compiles none of a tree's code). Returns 0; 1 a measured crossing (recorded, state advanced); -1 a crossing in strict
    mode and -3 a non-finite measurement (both: state untouched)."""
    n = q.shape[0]
    for i in range(n):
        if not math.isfinite(q[i]):
            return -3
    if wk.trajectory[0] >= 0:
        desired_motion_kernel(wk.trajectory[0], tprm, t, wk.Q)
    crossed = False
    for i in range(n):
        wk.e[i] = wk.Q[0, i] - q[i]
        if bound_excess_kernel(wk.e[i], bprm[i].lower, bprm[i].upper) >= 0.0:
            crossed = True
    if crossed and prm.strict and not first:
        return -1
    if wk.model[0] >= 0:
        model_kernels.regressor(model, wk.mprm, wk.Q[0], wk.Q[1], wk.Q[2], wk.Y)
        if prm.adaptation == DERIVATIVE:
            model_kernels.regressor_dot(model, wk.mprm, wk.Q[0], wk.Q[1], wk.Q[2], wk.Q[3], wk.D)
    core_step(t, wk.e, wk.Y, wk.D, prm, bprm, st, first, wk.zeros)
    return 1 if crossed and not first else 0


@njit(cache=True)
def general_step(t, q, first, model, tprm, bprm, fb, ib):  # noqa: ANN001, ANN201
    """:func:`realtime_step`, any sample, on the controller's structs packed in ``fb``, ``ib``
    (:func:`~blfcontrol._kernel_records.pack_structs`: its parameters, state and scratch)."""
    fb, ib = borrowed(fb), borrowed(ib)
    return realtime_step(t, q, first, model, tprm, struct_views(Params, fb, ib, 0), bprm,
                         struct_views(State, fb, ib, 1), struct_views(Work, fb, ib, 2))


@njit(cache=True)
def compiled_step(t, q, model, tprm, bprm, fb, ib):  # noqa: ANN001, ANN201
    """:func:`general_step` (not the first sample) when the trajectory and the model have
    compiled forms: what ``step()`` calls once a sample (seven arguments: Numba's unboxing of
    each array it is given is most of a call's cost, hence the packed structs)."""
    fb, ib = borrowed(fb), borrowed(ib)
    return realtime_step(t, q, False, model, tprm, struct_views(Params, fb, ib, 0), bprm,
                         struct_views(State, fb, ib, 1), struct_views(Work, fb, ib, 2))


class CompiledRealtime:
    """Compiled form of :class:`~blfcontrol.controllers.blf.BLFRealtime` for any arm (same API;
    see the module text). Made by :func:`blfcontrol.paths.realtime`."""

    path = "fast"
    path_reason: str | None = None

    def __init__(self, spec, *, adaptation: str, filter_method: str, strict: bool) -> None:  # noqa: ANN001
        self.spec = spec
        n, p = spec.n, spec.p
        self.core = pack_core(spec, adaptation=adaptation, filter_method=filter_method, strict=strict)
        self.adaptation, self.filter_method, self.strict = adaptation, filter_method, bool(strict)
        self._derivative = adaptation == "derivative"
        mk = own_kernel(spec.model)
        mprm = spec.model.kernel_params() if mk is not None else np.zeros(0)
        wk = Work.zeros(n=n, p=p, m=mprm.size)
        wk.mprm = mprm
        # the parameters, the state and the scratch in two buffers (see compiled_step); _st and
        # _wk are views into them
        self._fb, self._ib, (_, self._st, self._wk) = pack_structs([self.core.params, State.zeros(n=n, p=p), wk])
        self._Q, self._Y, self._D = self._wk.Q, self._wk.Y, self._wk.D
        self._tau = self._st.tau
        tk = own_kernel(spec.trajectory)
        self._tprm = spec.trajectory.kernel_params() if tk is not None else np.zeros(0)
        self._model = model_kernels.loop_model(mk)
        self._python_inputs = tk is None or mk is None
        self._tk = tk
        # with no compiled model, Y_d is computed in Python from q_d, so q_d is computed before the kernel
        self._wk.trajectory = -1 if tk is None or mk is None else tk
        self._wk.model = -1 if mk is None else mk
        self._args = (self._model, self._tprm, self.core.barrier, self._fb, self._ib)
        self.lower, self.upper = spec.barrier.lower, spec.barrier.upper
        self.Delta = np.asarray(spec.barrier.Delta, float)
        self.t_last = math.nan
        self.crossings: list[tuple[float, int, float]] = []
        self._n = n
        self._shape = (n,)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from the cache) both compiled calls now, with the argument types of
        the calls that ``reset`` and ``step`` make, on a copy of the state: no ``step()`` after
        this compiles (a first step compiled for ~10 s on a new arm: that long without a torque
        command), and this controller's state is untouched."""
        q = np.ascontiguousarray(self._Q[0], dtype=float)  # any finite (n,) float64 reading
        args = (self._model, self._tprm, self.core.barrier, self._fb.copy(), self._ib.copy())
        general_step(0.0, q, True, *args)
        compiled_step(0.0, q, *args)

    @property
    def n(self) -> int:
        return self._n

    def _call(self, t: float, q, first: bool) -> int:  # noqa: ANN001
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, dtype=float)
        if not (q.flags.c_contiguous and q.flags.writeable):  # the type compiled ahead (see _warm_up)
            q = np.array(q, dtype=float)
        if q.shape != self._shape:
            raise MeasurementError(f"measurement q must have shape ({self._n},), got {q.shape}")
        if self._python_inputs:  # what has no compiled form is computed here, in Python
            Q = self._Q
            wk = self._wk
            if self._tk is not None and wk.trajectory < 0:
                desired_motion_kernel(self._tk, self._tprm, t, Q)
            elif self._tk is None:
                m = self.spec.trajectory(t)
                Q[0], Q[1], Q[2], Q[3] = m.q, m.dq, m.ddq, m.dddq
            if wk.model < 0:
                model = self.spec.model
                self._Y[:] = model.regressor(Q[0], Q[1], Q[2])
                if self._derivative:
                    self._D[:] = model.regressor_dot(Q[0], Q[1], Q[2], Q[3])
        code = general_step(t, q, first, *self._args)
        self._handle(code, t, q)
        return code

    def _handle(self, code: int, t: float, q: np.ndarray) -> None:
        """Raise for a rejected step (state untouched), record a measured crossing."""
        if code == -3:
            j = int(np.flatnonzero(~np.isfinite(q))[0])
            raise MeasurementError(nonfinite_measurement(j + 1, t, q[j]))
        if code != 0:
            e = self._Q[0] - q
            over = bound_excess(e, self.lower, self.upper)
            if code == -1:  # the first joint on or past its bound, as BLFRealtime says
                i = int(np.flatnonzero(over >= 0)[0])
                raise BoundViolationError(crossing_message("measured error", i + 1, e[i], self.lower[i],
                                                           self.upper[i], t))
            for i in np.flatnonzero(over >= 0):
                self.crossings.append((t, int(i) + 1, float(over[i])))

    def reset(self, t0: float, q0) -> None:  # noqa: ANN001
        """Start at ``t0``: ``w = k e(t0)`` (so ``e_f(t0) = 0``), ``theta_hat(t0) = theta_hat(0)``."""
        t0 = controller_time("reset time t0", t0)
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != self._shape:
            raise MeasurementError(f"measurement q must have shape ({self._n},), got {q0.shape}")
        if not np.all(np.isfinite(q0)):
            j = int(np.flatnonzero(~np.isfinite(q0))[0])
            raise MeasurementError(nonfinite_measurement(j + 1, t0, q0[j]))
        self.spec.barrier.check_start(self.spec.trajectory(t0).q - q0)
        self.crossings = []
        self._call(t0, q0, True)
        self.t_last = t0

    def step(self, t: float, q) -> np.ndarray:  # noqa: ANN001
        """Torque command for the measurement ``q`` at time ``t`` (see :class:`BLFRealtime`)."""
        if (not self._python_inputs and type(q) is np.ndarray and q.dtype == np.float64 and q.shape == self._shape
                and q.flags.c_contiguous and q.flags.writeable):  # the type compiled ahead (see _warm_up)
            t = float(t)
            if self.t_last <= t < MAX_TIME_S:  # the common case, in one compiled call
                code = compiled_step(t, q, *self._args)
                if code == 0:
                    self.t_last = t
                    return self._tau.copy()
                self._handle(code, t, q)
                self.t_last = t
                return self._tau.copy()
        if self.t_last != self.t_last:  # NaN: never reset
            raise ConfigurationError("call reset(t0, q0) before step(t, q)")
        t = controller_time("step time t", t)  # the state is untouched by a refused step
        T = t - self.t_last
        if not T >= 0.0:
            raise ConfigurationError(f"step time t = {t:.9g} s is before the previous step's "
                                     f"{self.t_last:.9g} s; time must not decrease")
        t = float(t)
        self._call(t, q, False)
        self.t_last = t
        return self._tau.copy()

    def signals(self) -> dict[str, np.ndarray]:
        """Signals of the last step: ``e``, ``e_f``, ``theta_hat``, ``K_e``, ``tau_cmd`` (copies)."""
        if self.t_last != self.t_last:
            raise ConfigurationError("call reset(t0, q0) first")
        st = self._st
        return {"e": st.e.copy(), "e_f": st.e_f.copy(), "K_e": st.K_e.copy(),
                "theta_hat": st.theta_hat.copy(), "tau_cmd": st.tau.copy()}
