"""The registry of controller kinds: a scenario's ``controller.type`` -> the spec class that holds
its gains. Adding a kind of controller is its module plus one line here.

A spec class (see :class:`~blfcontrol.scenario.BLFSpec` or
:class:`~blfcontrol.controllers.ppc.PPCSpec`) describes itself:

* ``kind`` (class attribute): its name in scenario files;
* ``from_table(t, ctx)`` (class method): the spec from its ``[controller]`` table ``t`` (the
  reader of :mod:`blfcontrol.scenario_file`: ``t.numbers(key, default)``, ``t.angle(base)``,
  ``t.string(key, default, choices=...)``, ``t.fail(key, message)``; an error names the file's
  key), with ``ctx`` the scenario's ``theta_hat0``, ``robot``, ``trajectory``, ``horizon`` and
  ``gamma()`` (the ``Gamma`` / ``Gamma_normalized`` reader);
* ``to_table()``: the table it is written as (``type`` is added from ``kind``);
* ``label``, ``build(model, trajectory, Delta, lower, upper)`` (the controller object) and
  ``replace(**changes)``; optionally ``check_initial(e0, lower, upper)`` (a start it refuses) and
  ``realtime_options()`` (what its sampled-data form takes).

The controller object built describes what it guarantees: ``guarantee`` (a bound on ``e``, see
:mod:`~blfcontrol.controllers.guarantees`, or ``None``) and ``has_lyapunov`` (Eq. (Vl) is
computed along its runs).
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import ConfigurationError

__all__ = ["CONTROLLER_KINDS", "as_given", "controller_kind", "field_defaults", "is_controller_spec"]

#: ``controller.type`` -> (module, class) of its spec; imported when first asked for.
CONTROLLER_KINDS: dict[str, tuple[str, str]] = {
    "blf": ("blfcontrol.scenario", "BLFSpec"),
    "dcal": ("blfcontrol.scenario", "DCALSpec"),
    "pd": ("blfcontrol.scenario", "PDSpec"),
    "ppc": ("blfcontrol.controllers.ppc", "PPCSpec"),
    "funnel": ("blfcontrol.controllers.funnel", "FunnelSpec"),
}


def controller_kind(name: str) -> type:
    """The spec class of the controller kind ``name``."""
    try:
        module, cls = CONTROLLER_KINDS[name]
    except KeyError:
        raise ConfigurationError(
            f"unknown controller type {name!r}; one of {', '.join(map(repr, CONTROLLER_KINDS))}") from None
    return getattr(importlib.import_module(module), cls)


def is_controller_spec(obj: Any) -> bool:
    """Whether ``obj`` is a spec of a registered kind (its class, not a look-alike)."""
    kind = getattr(type(obj), "kind", None)
    return isinstance(kind, str) and kind in CONTROLLER_KINDS and controller_kind(kind) is type(obj)


def as_given(x: Any) -> float | list[float]:
    """A gain in a file's form: a scalar stays a scalar (it applies to every joint), a vector a list."""
    import numpy as np

    return float(x) if np.ndim(x) == 0 else [float(v) for v in np.asarray(x, dtype=float).ravel()]


def field_defaults(cls: type) -> dict[str, Any]:
    """The defaults of a spec dataclass's fields (the one place they are declared)."""
    import dataclasses

    return {f.name: f.default for f in dataclasses.fields(cls)}
