"""The registries of component kinds: a scenario file's name of a kind -> the class that is it.
Adding a kind of controller, barrier, trajectory or robot model is its class (its module) plus
one line here.

Each registered class describes itself; :mod:`blfcontrol.scenario_file` is generic over them:

* a **controller** kind's spec (see :class:`~blfcontrol.scenario.BLFSpec`,
  :class:`~blfcontrol.controllers.ppc.PPCSpec`): ``kind`` (its name, as registered),
  ``from_table(t, ctx)`` and ``to_table()`` (its ``[controller]`` table; ``t`` is the reader of
  :mod:`blfcontrol.scenario_file`: ``t.numbers(key, default)``, ``t.angle(base)``,
  ``t.string(key, default, choices=...)``, ``t.fail(key, message)``, so an error names the file's
  key; ``ctx`` holds the scenario's ``theta_hat0``, ``robot``, ``trajectory``, ``horizon`` and
  ``gamma()``), ``label``, ``describe()`` (figure titles), ``build(model, trajectory, Delta, lower,
  upper)`` and ``replace(**changes)``; optionally ``check_initial(e0, lower, upper)`` and
  ``realtime_options()``. The controller it builds says what it guarantees (``guarantee``, see
  :mod:`~blfcontrol.controllers.guarantees`) and whether Eq. (Vl) applies (``has_lyapunov``);
* a **barrier** (``controller.barrier``): a :class:`~blfcontrol.barriers.Barrier` with
  ``for_bound(Delta, K, lower, upper)`` (the barrier for the scenario's bound), ``label`` (the
  default controller label) and ``title`` (in figure titles);
* a **trajectory** (``[trajectory] type``): a :class:`~blfcontrol.trajectories.Trajectory` with
  ``from_table(t, n)`` and ``to_table()``;
* a **robot model** (``[robot] model``): a :class:`~blfcontrol.models.base.RobotModel` with
  ``from_table(t, ctx, model)`` (``ctx.file(t, key, path)``: a file the table names, relative to
  the scenario file and inside the allowed root) and ``to_table()`` (``model`` included: one class
  may be several models).

Results, figures, ``check`` and sweeps ask the objects, never their classes.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from .errors import ConfigurationError

__all__ = [
    "BARRIER_KINDS",
    "CONTROLLER_KINDS",
    "ROBOT_KINDS",
    "TRAJECTORY_KINDS",
    "as_given",
    "barrier_kind",
    "controller_kind",
    "field_defaults",
    "is_controller_spec",
    "registered_name",
    "robot_kind",
    "trajectory_kind",
]

#: ``controller.type`` -> (module, class) of its spec; imported when first asked for.
CONTROLLER_KINDS: dict[str, tuple[str, str]] = {
    "blf": ("blfcontrol.scenario", "BLFSpec"),
    "dcal": ("blfcontrol.scenario", "DCALSpec"),
    "pd": ("blfcontrol.scenario", "PDSpec"),
    "ppc": ("blfcontrol.controllers.ppc", "PPCSpec"),
    "funnel": ("blfcontrol.controllers.funnel", "FunnelSpec"),
}

#: ``controller.barrier`` (of a ``"blf"`` controller) -> its barrier class.
BARRIER_KINDS: dict[str, tuple[str, str]] = {
    "log": ("blfcontrol.barriers", "LogBarrier"),
    "tan": ("blfcontrol.barriers", "TanBarrier"),
    "tan_scaled": ("blfcontrol.barriers", "ScaledTanBarrier"),
    "none": ("blfcontrol.barriers", "ConstantGain"),
}

#: ``[robot] model`` -> its robot class (one class may serve several names: the bundled arms are URDF arms).
ROBOT_KINDS: dict[str, tuple[str, str]] = {
    "two_link": ("blfcontrol.models.two_link", "TwoLinkArm"),
    "ur5": ("blfcontrol.models.urdf", "PinocchioArm"),
    "panda": ("blfcontrol.models.urdf", "PinocchioArm"),
    "urdf": ("blfcontrol.models.urdf", "PinocchioArm"),
}

#: ``[trajectory] type`` -> its trajectory class.
TRAJECTORY_KINDS: dict[str, tuple[str, str]] = {
    "smooth_sine": ("blfcontrol.trajectories", "SmoothStartSinusoid"),
    "septic": ("blfcontrol.trajectories", "SepticWaypoints"),
}


def _kind(registry: dict[str, tuple[str, str]], what: str, name: str) -> type:
    try:
        module, cls = registry[name]
    except (KeyError, TypeError):
        raise ConfigurationError(f"unknown {what} {name!r}; one of {', '.join(map(repr, registry))}") from None
    return getattr(importlib.import_module(module), cls)


def controller_kind(name: str) -> type:
    """The spec class of the controller kind ``name``."""
    return _kind(CONTROLLER_KINDS, "controller type", name)


def barrier_kind(name: str) -> type:
    """The barrier class named ``name`` in files."""
    return _kind(BARRIER_KINDS, "barrier", name)


def robot_kind(name: str) -> type:
    """The robot class of the ``[robot] model`` named ``name``."""
    return _kind(ROBOT_KINDS, "robot model", name)


def trajectory_kind(name: str) -> type:
    """The trajectory class named ``name`` in files."""
    return _kind(TRAJECTORY_KINDS, "trajectory", name)


def registered_name(registry: dict[str, tuple[str, str]], obj: Any) -> str | None:
    """The name under which ``obj``'s exact class is registered (a subclass, with equations of its
    own, has none: writing it as its base would make a file that runs something else)."""
    import sys

    for name, (module, cls) in registry.items():
        m = sys.modules.get(module)  # (a class of a module not imported yet cannot be obj's: nothing imported here)
        if m is not None and type(obj) is getattr(m, cls, None):
            return name
    return None


def is_controller_spec(obj: Any) -> bool:
    """Whether ``obj`` is a spec of a registered kind or of a subclass of one (a subclass runs,
    but has no file form: :func:`registered_name` finds none for it)."""
    kind = getattr(type(obj), "kind", None)
    return isinstance(kind, str) and kind in CONTROLLER_KINDS and isinstance(obj, controller_kind(kind))


def field_defaults(cls: type) -> dict[str, Any]:
    """The defaults of a spec dataclass's fields (the one place they are declared)."""
    return {f.name: f.default for f in dataclasses.fields(cls)}


def as_given(x: Any) -> float | list[float]:
    """A gain in a file's form: a scalar stays a scalar (it applies to every joint), a vector a list."""
    import numpy as np

    return float(x) if np.ndim(x) == 0 else [float(v) for v in np.asarray(x, dtype=float).ravel()]
