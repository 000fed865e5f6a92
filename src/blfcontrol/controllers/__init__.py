"""Controllers: the paper's barrier-Lyapunov output-feedback controller and its interfaces."""

from .base import ControllerOutput, FullStateController, OutputFeedbackController, RegressorModel
from .blf import BLFController

__all__ = [
    "BLFController",
    "ControllerOutput",
    "FullStateController",
    "OutputFeedbackController",
    "RegressorModel",
]
