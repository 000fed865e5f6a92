"""blfcontrol: joint-position-constrained adaptive output-feedback tracking control.

The controller of Gul, Zergeroglu and Tatlicioglu, *Position Constrained, Adaptive Control of
Robotic Manipulators without Velocity Measurements*: a barrier Lyapunov function keeps every
joint's tracking error inside a user-given bound, a filter replaces the unmeasured velocity, and a
desired-compensation adaptive term learns the unknown dynamic parameters.

Quick use::

    import blfcontrol
    result = blfcontrol.simulate(blfcontrol.paper_scenario())
"""

from __future__ import annotations

import importlib as _importlib
import sys as _sys
import types as _types

from . import _cache  # noqa: F401 -- first: it refreshes the compiled-kernel cache (see there)
from ._version import __version__

# The public names and the modules that define them. They are imported when first used (PEP 562),
# so that ``blfcontrol --help`` or ``import blfcontrol.scenario_file`` does not import SciPy's
# integrators, Numba and matplotlib (about 1 s) for a command that uses none of them.
_PUBLIC = {
    "check_claims": "analysis", "summarize": "analysis",
    "IdealActuator": "actuators", "TorqueSaturation": "actuators",
    "AsymmetricLogBarrier": "barriers", "Barrier": "barriers", "ConstantGain": "barriers",
    "LogBarrier": "barriers", "ScaledTanBarrier": "barriers", "TanBarrier": "barriers",
    "BLFController": "controllers", "BLFRealtime": "controllers", "DCALController": "controllers",
    "FullStateController": "controllers", "OutputFeedbackController": "controllers",
    "PDController": "controllers", "RealtimeController": "controllers",
    "PPCSpec": "controllers.ppc", "FunnelSpec": "controllers.funnel",
    "PayloadChange": "disturbances", "TorqueDisturbance": "disturbances",
    "BlfControlError": "errors", "BoundViolationError": "errors", "ConfigurationError": "errors",
    "GainConditionWarning": "errors", "MeasurementError": "errors", "SimulationError": "errors",
    "Encoder": "sensors", "EncoderFault": "sensors",
    "PAPER_THETA": "models", "RobotModel": "models", "TwoLinkArm": "models",
    "SimResult": "results", "load_result": "results",
    "BLFSpec": "scenario", "DCALSpec": "scenario", "PDSpec": "scenario", "Scenario": "scenario",
    "SolverOptions": "scenario",
    "dump_scenario": "scenario_file", "load_scenario": "scenario_file", "load_scenarios": "scenario_file",
    "paper_scenario": "scenarios",
    "SaturatedRealtime": "paths", "realtime": "paths",
    "simulate": "simulate",
    "load_sweep": "sweeping", "run_sweep": "sweeping", "sweep": "sweeping",
    "DesiredMotion": "trajectories", "SepticWaypoints": "trajectories", "SmoothStartSinusoid": "trajectories",
    "Trajectory": "trajectories", "paper_trajectory": "trajectories",
}


def __getattr__(name: str) -> object:
    """A public name, imported from its module on first use; or a submodule (``bc.sweeping``,
    ``bc.plotting``), imported on first use as an eager package would have had it."""
    module = _PUBLIC.get(name)
    if module is None:
        if not name.startswith("__"):
            try:
                return _importlib.import_module(f".{name}", __name__)
            except ModuleNotFoundError as exc:
                if exc.name != f"{__name__}.{name}":  # the submodule exists but needs what is missing
                    raise
        raise AttributeError(f"module 'blfcontrol' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))


class _Package(_types.ModuleType):
    """The package's module. ``blfcontrol.simulate`` is the function :func:`simulate.simulate`, as
    an eager ``from .simulate import simulate`` would leave it; importing the submodule
    ``blfcontrol.simulate`` (which binds it on the package) keeps it so."""

    def __setattr__(self, name: str, value: object) -> None:
        if name == "simulate" and isinstance(value, _types.ModuleType):
            value = value.simulate
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package


__all__ = [
    "PAPER_THETA",
    "AsymmetricLogBarrier",
    "BLFController",
    "BLFRealtime",
    "BLFSpec",
    "Barrier",
    "BlfControlError",
    "BoundViolationError",
    "ConfigurationError",
    "ConstantGain",
    "DCALController",
    "DCALSpec",
    "DesiredMotion",
    "Encoder",
    "EncoderFault",
    "FullStateController",
    "FunnelSpec",
    "GainConditionWarning",
    "IdealActuator",
    "LogBarrier",
    "MeasurementError",
    "OutputFeedbackController",
    "PDController",
    "PDSpec",
    "PPCSpec",
    "PayloadChange",
    "RealtimeController",
    "RobotModel",
    "ScaledTanBarrier",
    "SaturatedRealtime",
    "Scenario",
    "SimResult",
    "SepticWaypoints",
    "SimulationError",
    "SmoothStartSinusoid",
    "SolverOptions",
    "TanBarrier",
    "TorqueDisturbance",
    "TorqueSaturation",
    "Trajectory",
    "TwoLinkArm",
    "__version__",
    "check_claims",
    "dump_scenario",
    "load_result",
    "load_scenario",
    "load_scenarios",
    "load_sweep",
    "paper_scenario",
    "paper_trajectory",
    "realtime",
    "run_sweep",
    "simulate",
    "summarize",
    "sweep",
]
