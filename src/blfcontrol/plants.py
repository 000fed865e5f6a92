"""The plant of a sampled run, behind one interface (``reset(q, dq)``, ``advance(t, T, tau)``):
the scenario's own model integrated by RK4 (:class:`ModelPlant`), or MuJoCo
(:class:`MujocoPlantStepper`: the MJCF generated from the URDF, or the user's own).

Both loops use them: the reference loop for every plant, the compiled loop for MuJoCo (whose
steps are MuJoCo's C calls between the compiled control samples).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .disturbances import Schedule
from .errors import ConfigurationError
from .integrators import rk4_hold
from .models.base import RobotModel
from .scenario import Scenario

FloatArray = NDArray[np.float64]

__all__ = ["ModelPlant", "MujocoPlantStepper", "make_plant", "mujoco_source"]


def _nan_outside_reals(forward: Callable[[FloatArray, FloatArray, FloatArray], FloatArray]) -> Callable:
    """``forward`` for RK4's stages, NaN at a stage whose state is not finite: a model's scalar
    math raises there (``math.cos(inf)``), while the sampled loop stops on a non-finite state with
    a status, as the compiled loop (whose math gives NaN) does."""

    def f(q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        if not (math.isfinite(q.sum()) and math.isfinite(dq.sum())):
            return np.full(q.shape, np.nan)
        return forward(q, dq, tau)

    return f


class ModelPlant:
    """The scenario's own model as the plant: classical RK4, ``substeps`` steps per sample."""

    def __init__(self, scenario: Scenario) -> None:
        self.sc = scenario
        self.h_max = scenario.sample_period / scenario.substeps
        self.schedule = Schedule(scenario.disturbances, scenario.n)

    def reset(self, q: FloatArray, dq: FloatArray) -> None:
        self.q, self.dq = np.array(q, dtype=float), np.array(dq, dtype=float)

    def advance(self, t: float, T: float, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Integrate over ``[t, t + T]`` with ``tau`` held, split at disturbance switches."""
        sched = self.schedule
        cuts = [t, *sched.between(t, t + T), t + T]
        q, dq = self.q, self.dq
        for a, b in zip(cuts[:-1], cuts[1:]):
            mid = 0.5 * (a + b)
            model = sched.plant_at(self.sc.robot, mid)
            steps = max(1, math.ceil((b - a) / self.h_max - 1e-9))
            # a state that overflows is the run's non-finite stop (the loop checks it after the
            # sample): NumPy's overflow warnings would only repeat it
            with np.errstate(over="ignore", invalid="ignore"):
                q, dq = rk4_hold(_nan_outside_reals(model.forward_dynamics), q, dq, tau + sched.torque_at(mid),
                                 (b - a) / steps, steps)
        self.q, self.dq = q, dq
        return q, dq


class MujocoPlantStepper:
    """MuJoCo as the plant: ``substeps`` MuJoCo steps per sample; disturbances are applied as
    joint forces and switch at MuJoCo-step resolution."""

    def __init__(self, scenario: Scenario) -> None:
        from .models.mujoco_plant import MujocoPlant

        self.sc = scenario
        self.h = scenario.sample_period / scenario.substeps
        lim = scenario.torque_limit()
        self.plant = MujocoPlant(mujoco_source(scenario.robot), mjcf=scenario.mjcf,
                                 torque_limit=np.where(np.isfinite(lim), lim, 1e9), timestep=self.h)
        self._plain = not scenario.disturbances  # no switching: one MuJoCo call a sample
        self.schedule = Schedule(scenario.disturbances, scenario.n)
        self._steps = max(1, int(round(scenario.sample_period / self.h)))

    def reset(self, q: FloatArray, dq: FloatArray) -> None:
        self.plant.reset(q, dq)

    def advance(self, t: float, T: float, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self._plain:
            self.plant.step(tau, T)
            return self.plant.q, self.plant.dq
        sched = self.schedule
        cuts = [t, *sched.between(t, t + T), t + T]
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b - a >= 0.5 * self.h:
                self.plant.step(tau, b - a, sched.torque_at(0.5 * (a + b)))
        return self.plant.q, self.plant.dq

    def describe(self) -> dict[str, Any]:
        """The MuJoCo model's step, integrator and torque limits (for the result)."""
        return self.plant.describe()


def mujoco_source(robot: RobotModel) -> Any:
    """The Pinocchio description MuJoCo's model is generated from, for ``robot``."""
    from .models.two_link import PAPER_THETA, TwoLinkArm
    from .models.urdf import PinocchioArm, two_link_urdf

    if isinstance(robot, PinocchioArm):
        return robot
    if isinstance(robot, TwoLinkArm):
        if not np.array_equal(robot.theta, PAPER_THETA):
            raise ConfigurationError(
                "the MuJoCo two-link arm is built from the bundled URDF, which has the paper's parameters "
                f"{list(PAPER_THETA)}; other parameters need their own URDF (robot.model = 'urdf')"
            )
        return PinocchioArm(two_link_urdf(), name="two_link")
    raise ConfigurationError(f"a {type(robot).__name__} has no MuJoCo model; use a URDF robot")


def make_plant(scenario: Scenario) -> ModelPlant | MujocoPlantStepper:
    """The plant of a sampled run: the scenario's model, or MuJoCo."""
    return MujocoPlantStepper(scenario) if scenario.plant == "mujoco" else ModelPlant(scenario)
