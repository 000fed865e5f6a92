"""Scenarios: everything one closed-loop run needs, as one immutable value.

A :class:`Scenario` is a description; :meth:`Scenario.build_controller` turns it into the objects
that run. Change one thing with :meth:`Scenario.replace`, e.g.
``paper_scenario().replace(duration=10.0)``. Units are SI (rad, s, N*m) throughout.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import finite_scalar, vector
from .actuators import IdealActuator, TorqueSaturation
from .barriers import Barrier, LogBarrier, TanBarrier, check_inside_bound
from .controllers.blf import BLFController
from .errors import ConfigurationError
from .models.base import RobotModel
from .trajectories import Trajectory

FloatArray = NDArray[np.float64]

__all__ = ["BLFSpec", "Scenario", "SolverOptions"]

_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class SolverOptions:
    """Options of :func:`scipy.integrate.solve_ivp` for the continuous-time closed loop.

    The defaults are tight enough that halving both tolerances changes the paper run's max ``|e|``
    by far less than 1e-6 rad (measured: the whole error time series moves by about 4e-11 rad
    against a run at rtol = 5e-11; the tests check the halving criterion).
    """

    method: str = "DOP853"
    rtol: float = 1e-9
    atol: float = 1e-11
    max_step: float = np.inf

    def __post_init__(self) -> None:
        if self.method not in _METHODS:
            raise ConfigurationError(
                f"solver method {self.method!r} is not one of {', '.join(_METHODS)}"
            )
        for name in ("rtol", "atol"):
            v = finite_scalar(f"solver {name}", getattr(self, name), positive=True)
            object.__setattr__(self, name, v)
        if self.rtol < 1e-13:
            raise ConfigurationError(
                f"solver rtol = {self.rtol:g} is below what double precision can deliver; use >= 1e-13"
            )
        ms = float(self.max_step)
        if not ms > 0:
            raise ConfigurationError(f"solver max_step must be > 0, got {self.max_step}")
        object.__setattr__(self, "max_step", ms)


@dataclass(frozen=True)
class BLFSpec:
    """Gains of the paper's controller, :class:`~blfcontrol.controllers.BLFController`.

    Parameters
    ----------
    barrier : {"log", "tan"}
        ``"log"``: Eq. (Keln) with gains ``K``; ``"tan"``: the Remark's Eq. (Ketr) (``K`` unused).
    K : float or array_like, shape (n,)
        ``K_i`` of Eq. (Keln) (the simulation section of the paper calls them ``k_e``).
    k : float or array_like, shape (n,)
        ``k`` of Eqs. (ef), (wdot), (tau).
    Gamma : array_like, shape (p,) or (p, p)
        Adaptation gain of Eq. (hattheta).
    theta_hat0 : array_like, shape (p,), optional
        Initial estimate; zeros when omitted.
    """

    barrier: Literal["log", "tan"] = "log"
    K: ArrayLike = 2.0
    k: ArrayLike = (80.0, 20.0)
    Gamma: ArrayLike = (50.0, 0.5, 1.0, 80.0, 2.5)
    theta_hat0: ArrayLike | None = None

    def __post_init__(self) -> None:
        if self.barrier not in ("log", "tan"):
            raise ConfigurationError(f"barrier must be 'log' or 'tan', got {self.barrier!r}")

    def make_barrier(self, Delta: FloatArray) -> Barrier:
        """The barrier of this spec for the bound ``Delta``."""
        if self.barrier == "log":
            return LogBarrier(Delta=Delta, K=self.K)
        return TanBarrier(Delta=Delta)

    def build(self, model: RobotModel, trajectory: Trajectory, Delta: FloatArray) -> BLFController:
        """The controller for ``model``'s structure, ``trajectory`` and bound ``Delta``."""
        return BLFController(
            model=model,
            trajectory=trajectory,
            barrier=self.make_barrier(Delta),
            k=self.k,
            Gamma=self.Gamma,
            theta_hat0=self.theta_hat0,
        )

    def replace(self, **changes: Any) -> BLFSpec:
        """A copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run.

    Parameters
    ----------
    robot : RobotModel
        The plant, with its true ``theta`` (the controller sees only its structure).
    trajectory : Trajectory
        Desired motion ``q_d``.
    Delta : float or array_like, shape (n,)
        Bound on ``|e_i|`` in rad, Eq. (obj).
    controller : BLFSpec
        Controller kind and gains.
    e0 : float or array_like, shape (n,)
        Initial tracking error ``e(0) = q_d(0) - q(0)`` in rad.
    dq0 : float or array_like, shape (n,)
        Initial joint velocity in rad/s.
    actuator : TorqueSaturation or IdealActuator
        Between controller and plant.
    duration : float
        Simulated time in s.
    output_dt : float
        Spacing of the result's time grid in s (the solver's own steps are adaptive).
    solver : SolverOptions
        Integrator options.
    name : str
        Label for reports.
    """

    robot: RobotModel
    trajectory: Trajectory
    Delta: ArrayLike
    controller: BLFSpec = field(default_factory=BLFSpec)
    e0: ArrayLike = 0.0
    dq0: ArrayLike = 0.0
    actuator: TorqueSaturation | IdealActuator = field(default_factory=IdealActuator)
    duration: float = 10.0
    output_dt: float = 1e-3
    solver: SolverOptions = field(default_factory=SolverOptions)
    name: str = "scenario"

    def __post_init__(self) -> None:
        if not isinstance(self.robot, RobotModel):
            raise ConfigurationError(f"robot must be a RobotModel, got {type(self.robot).__name__}")
        if not isinstance(self.trajectory, Trajectory):
            raise ConfigurationError(
                f"trajectory must be a Trajectory, got {type(self.trajectory).__name__}"
            )
        n = self.robot.n
        if self.trajectory.n != n:
            raise ConfigurationError(
                f"the trajectory has {self.trajectory.n} joints but the robot has {n}"
            )
        object.__setattr__(self, "Delta", vector("Delta", self.Delta, n, positive=True))
        object.__setattr__(self, "e0", vector("e0", self.e0, n))
        object.__setattr__(self, "dq0", vector("dq0", self.dq0, n))
        check_inside_bound(np.asarray(self.e0), np.asarray(self.Delta))
        dur = finite_scalar("duration", self.duration, positive=True)
        dt = finite_scalar("output_dt", self.output_dt, positive=True)
        if dt > dur:
            raise ConfigurationError(
                f"output_dt = {dt:g} s is longer than duration = {dur:g} s; choose output_dt <= duration"
            )
        object.__setattr__(self, "duration", dur)
        object.__setattr__(self, "output_dt", dt)
        if isinstance(self.actuator, TorqueSaturation):
            self.actuator.limit_for(n)  # raises on a wrong number of limits
        elif not isinstance(self.actuator, IdealActuator):
            raise ConfigurationError(
                f"actuator must be TorqueSaturation or IdealActuator, got {type(self.actuator).__name__}"
            )
        if not isinstance(self.controller, BLFSpec):
            raise ConfigurationError(
                f"controller must be a BLFSpec, got {type(self.controller).__name__}"
            )
        if not isinstance(self.solver, SolverOptions):
            raise ConfigurationError(
                f"solver must be a SolverOptions, got {type(self.solver).__name__}"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    def replace(self, **changes: Any) -> Scenario:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def build_controller(self) -> BLFController:
        """The controller object of this scenario."""
        return self.controller.build(self.robot, self.trajectory, np.asarray(self.Delta))

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        """Plant state ``(q(0), dq(0))`` with ``q(0) = q_d(0) - e0``."""
        return self.trajectory(0.0).q - np.asarray(self.e0), np.asarray(self.dq0).copy()

    def torque_limit(self) -> FloatArray:
        """Per-joint torque limit (inf without saturation)."""
        return self.actuator.limit_for(self.n)
