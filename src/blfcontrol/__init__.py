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

import os as _os
import sys as _sys

# Launched as the command-line tool: a Ctrl-C while the dependencies import is noted here, since
# an interrupt can come out of an import as another error (NumPy's C initialisation gives an
# ImportError, a class body's __set_name__ a RuntimeError).
_CLI = _os.path.basename(_sys.argv[0]) in ("blfcontrol", "-m")
_INTERRUPTED: list[int] = []
if _CLI:
    import signal as _signal

    def _on_interrupt(signum: int, frame: object) -> None:
        _INTERRUPTED.append(signum)
        raise KeyboardInterrupt

    try:
        _PREVIOUS_HANDLER = _signal.signal(_signal.SIGINT, _on_interrupt)
    except ValueError:  # not the main thread
        _CLI = False

try:
    from . import _cache  # noqa: F401 -- first: it refreshes the compiled-kernel cache (see there)
    from ._version import __version__
    from .analysis import check_claims, summarize
    from .actuators import IdealActuator, TorqueSaturation
    from .barriers import AsymmetricLogBarrier, Barrier, ConstantGain, LogBarrier, ScaledTanBarrier, TanBarrier
    from .controllers import (
        BLFController,
        BLFRealtime,
        DCALController,
        FullStateController,
        OutputFeedbackController,
        PDController,
        RealtimeController,
    )
    from .disturbances import PayloadChange, TorqueDisturbance
    from .errors import (
        BlfControlError,
        BoundViolationError,
        ConfigurationError,
        GainConditionWarning,
        MeasurementError,
        SimulationError,
    )
    from .sensors import Encoder, EncoderFault
    from .models import PAPER_THETA, RobotModel, TwoLinkArm
    from .results import SimResult, load_result
    from .scenario import BLFSpec, DCALSpec, PDSpec, Scenario, SolverOptions
    from .scenario_file import dump_scenario, load_scenario, load_scenarios
    from .scenarios import paper_scenario
    from .paths import SaturatedRealtime, realtime
    from .simulate import simulate
    from .sweeping import load_sweep, run_sweep, sweep
    from .trajectories import DesiredMotion, SepticWaypoints, SmoothStartSinusoid, Trajectory, paper_trajectory
except (KeyboardInterrupt, Exception) as _exc:  # an interrupt can come out as another error
    # Ctrl-C while the command-line tool is still importing its dependencies: end as an
    # interrupted command does (exit 130, one line), not with a traceback of the import machinery.
    # Imported from Python (a session, a script), the interrupt is the caller's as usual.
    if _CLI and (isinstance(_exc, KeyboardInterrupt) or _INTERRUPTED):
        _sys.stderr.write("aborted (interrupted while starting)\n")
        raise SystemExit(130) from None
    raise
finally:
    if _CLI:
        _signal.signal(_signal.SIGINT, _PREVIOUS_HANDLER)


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
    "GainConditionWarning",
    "IdealActuator",
    "LogBarrier",
    "MeasurementError",
    "OutputFeedbackController",
    "PDController",
    "PDSpec",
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
