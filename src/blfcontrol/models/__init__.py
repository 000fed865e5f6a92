"""Robot models: the :class:`RobotModel` protocol and the bundled robots."""

from .base import RobotModel
from .two_link import PAPER_THETA, TwoLinkArm

__all__ = ["PAPER_THETA", "RobotModel", "TwoLinkArm"]
