"""Controllers: the paper's barrier-Lyapunov output-feedback controller, baselines, interfaces."""

from .base import (
    ControllerOutput,
    FullStateController,
    OutputFeedbackController,
    RealtimeController,
    RealtimeFullStateController,
    RegressorModel,
)
from .baselines import DCALController, PDController
from .blf import BLFController
from .blf_realtime import BLFRealtime

__all__ = [
    "BLFController",
    "BLFRealtime",
    "ControllerOutput",
    "DCALController",
    "FullStateController",
    "OutputFeedbackController",
    "PDController",
    "RealtimeController",
    "RealtimeFullStateController",
    "RegressorModel",
]
