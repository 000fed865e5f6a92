"""Which path runs: the compiled one where every component has a compiled form, else the reference.

The reference path (NumPy, reads like the paper) runs anything. The compiled path
(:mod:`blfcontrol.fast`) is an accelerator of the same components: it applies when each of them
declares a compiled form (``kernel`` on its class: the barrier, the trajectory, the robot model)
and the settings are ones it implements. This module is the only place that decides; the
decision and its reason are recorded in the result (``meta["path"]``, ``meta["path_reason"]``)
and on the real-time controller (``path``, ``path_reason``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._struct import own_kernel
from .controllers.blf_core import why_no_core
from .controllers.blf_realtime import BLFRealtime
from .errors import ConfigurationError
from .integrators import COMPILED_METHODS

if TYPE_CHECKING:
    from .controllers.base import RealtimeController
    from .scenario import Scenario

__all__ = ["realtime", "why_not_compiled"]


def why_not_compiled(scenario: Scenario) -> str | None:
    """``None`` if the compiled path runs ``scenario``; otherwise the reason it does not."""
    if scenario.controller.kind != "blf":
        return f"controller {scenario.controller.label!r} has no compiled form"
    if scenario.mode != "sampled" and scenario.solver.method not in COMPILED_METHODS:
        return (f"solver.method = {scenario.solver.method!r} has no compiled form (compiled: "
                f"{', '.join(COMPILED_METHODS)})")
    why = why_no_core(scenario.build_controller())
    if why is not None:
        return why
    if own_kernel(scenario.robot) is None:
        return f"robot {type(scenario.robot).__name__} has no compiled form (its dynamics are not compiled)"
    if own_kernel(scenario.trajectory) is None:
        return f"trajectory {type(scenario.trajectory).__name__} has no compiled form (Trajectory.kernel is None)"
    return None


def realtime(controller: Any, *, adaptation: str = "stieltjes", filter_method: str = "foh", strict: bool = False,
             fast: bool | None = None) -> RealtimeController:
    """The sampled-data (real-time) form of a :class:`~blfcontrol.controllers.blf.BLFController`.

    By default (``fast=None``) the compiled :class:`~blfcontrol.fast.realtime.CompiledRealtime`
    where the controller has a compiled form (any robot: one whose model is not compiled computes
    ``Y_d`` itself, Pinocchio's C++ for a URDF arm), else the NumPy
    :class:`~blfcontrol.controllers.blf_realtime.BLFRealtime` with the reason in its
    ``path_reason``. ``fast=False``: always the NumPy form; ``fast=True``: the compiled one or a
    :class:`~blfcontrol.errors.ConfigurationError` saying why not.
    """
    from .fast.realtime import CompiledRealtime

    options = dict(adaptation=adaptation, filter_method=filter_method, strict=strict)
    why = why_no_core(controller)
    if fast is False or why is not None:
        if fast and why is not None:
            raise ConfigurationError(f"the fast path does not apply to this controller: {why}")
        rt = BLFRealtime(controller, **options)  # type: ignore[arg-type]
        rt.path_reason = "fast=False" if fast is False else why
        return rt
    return CompiledRealtime(controller, **options)
