"""Controller interfaces.

**Output feedback is a contract.** An :class:`OutputFeedbackController` receives the time ``t`` and
the measured joint position ``q`` only; the simulator never hands it the velocity. Its internal
state ``x`` (filters, integrals) is a flat vector that goes in and comes out, so a continuous-time
simulator can integrate it together with the plant.

A full-state controller (a baseline that needs ``dq``) derives from :class:`FullStateController`
and receives ``dq`` explicitly, so the difference is visible in its type and signature.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "ControllerOutput",
    "FullStateController",
    "OutputFeedbackController",
    "RealtimeController",
    "RealtimeFullStateController",
    "RegressorModel",
]


class RegressorModel(Protocol):
    """What a model-based controller may know of the robot: the structure, not ``theta``."""

    @property
    def n(self) -> int: ...

    @property
    def p(self) -> int: ...

    @property
    def parameter_names(self) -> tuple[str, ...]: ...

    def regressor(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray: ...

    def regressor_dot(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray, dddq: FloatArray
    ) -> FloatArray: ...


class ControllerOutput(NamedTuple):
    """Commanded torque ``tau: (n,)`` and controller-state derivative ``dx: (n_states,)``."""

    tau: FloatArray
    dx: FloatArray


class _ControllerBase(ABC):
    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @property
    @abstractmethod
    def n_states(self) -> int:
        """Length of the controller's state vector."""

    @abstractmethod
    def initial_state(self, t0: float, q0: FloatArray) -> FloatArray:
        """Controller state at ``t0`` given the first measurement ``q0``."""

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the adapted parameters (empty for a non-adaptive controller)."""
        return ()

    #: What the controller keeps ``e = q_d - q`` inside (a
    #: :mod:`~blfcontrol.controllers.guarantees` bound, constant or time-varying), or ``None``: it
    #: promises no bound. Results, figures and the bound event of a continuous run ask this.
    guarantee: Any = None
    #: Whether Eq. (Vl), the paper's Lyapunov function, is computed along its runs.
    has_lyapunov = False

    def idle_signals(self, e: FloatArray) -> dict[str, FloatArray]:
        """What the controller shows before it has started (no reading accepted yet): no filter
        output, no command, its initial estimate; ``e`` the true error."""
        n = e.shape[0]
        th0 = getattr(self, "theta_hat0", None)
        if th0 is None:
            th0 = np.zeros(len(self.parameter_names))
        return {"e_f": np.zeros(n), "K_e": np.zeros(n), "theta_hat": np.asarray(th0, float), "tau_cmd": np.zeros(n)}


class OutputFeedbackController(_ControllerBase):
    """A controller that sees ``(t, q)`` only."""

    @abstractmethod
    def evaluate(self, t: float, q: FloatArray, x: FloatArray) -> ControllerOutput:
        """Commanded torque and state derivative at time ``t``, measurement ``q``, state ``x``."""

    @abstractmethod
    def signals(self, t: float, q: FloatArray, x: FloatArray) -> dict[str, FloatArray]:
        """Internal signals for logging: at least ``e``, ``e_f``, ``theta_hat``, ``K_e``."""


class FullStateController(_ControllerBase):
    """A controller that needs the joint velocity ``dq`` (baselines only)."""

    @abstractmethod
    def evaluate(self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray) -> ControllerOutput:
        """Commanded torque and state derivative from the full state ``(q, dq)``."""

    @abstractmethod
    def signals(
        self, t: float, q: FloatArray, dq: FloatArray, x: FloatArray
    ) -> dict[str, FloatArray]:
        """Internal signals for logging."""


class RealtimeController(ABC):
    """A controller for a fixed-rate loop: ``reset(t0, q0)`` once, then ``tau = step(t, q)`` per sample.

    It holds its own state and never needs the velocity. ``step()`` returns the *commanded*
    torque, unsaturated (clip it to the actuator's limits, or make the controller with
    ``blfcontrol.realtime(..., torque_limit=...)``). ``signals()`` returns the internal signals
    of the last step (copies); the error is ``e = q_d - q``. See :func:`blfcontrol.paths.realtime`.
    """

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @abstractmethod
    def reset(self, t0: float, q0: FloatArray) -> None:
        """Start at time ``t0`` with the first measurement ``q0``."""

    @abstractmethod
    def step(self, t: float, q: FloatArray) -> FloatArray:
        """Torque command [N*m, unsaturated] for the measurement ``q`` [rad] taken at time ``t``
        [s] (``t`` non-decreasing)."""

    @abstractmethod
    def signals(self) -> dict[str, FloatArray]:
        """Signals of the last step: ``e = q_d - q`` [rad], ``e_f`` [rad], ``theta_hat``, ``K_e``,
        ``tau_cmd`` [N*m, unsaturated]."""


class RealtimeFullStateController(ABC):
    """Real-time form of a :class:`FullStateController`: it is handed ``dq`` at every step."""

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @abstractmethod
    def reset(self, t0: float, q0: FloatArray, dq0: FloatArray) -> None:
        """Start at ``t0`` with the first measurement ``(q0, dq0)``."""

    @abstractmethod
    def step(self, t: float, q: FloatArray, dq: FloatArray) -> FloatArray:
        """Torque command for the full state ``(q, dq)`` at time ``t``."""

    @abstractmethod
    def signals(self) -> dict[str, FloatArray]:
        """Signals of the last step."""
