"""A robot of your own: subclass ``blfcontrol.RobotModel``.

Here a single pendulum with a payload, in a vertical plane: ``I ddq + m g l sin q + f_d dq = tau``,
linear in ``theta = [I, m g l, f_d]`` with the regressor ``Y = [ddq, sin q, dq]`` (Property 5,
Eq. (prop5)). A model gives the terms of Eq. (model) (``mass_matrix``, ``coriolis``, ``gravity``,
``friction``), the ``regressor`` ``Y(q, dq, ddq)``, its true ``theta`` with names, and
``with_theta`` (a payload change swaps ``theta``). ``regressor_dot`` (for ``dY_d/dt``) has a
numerical default; a closed form is better where it is easy, as here.

The same object is the plant (with its true ``theta``) and, through ``regressor``, the
controller's model structure, which never sees ``theta``. Without a compiled form it runs on the
reference path; ``realtime()`` still gives the compiled controller core, ``Y_d`` computed in Python.

    python examples/custom_robot.py                    # 10 s, 1 kHz, the bound 3 deg
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

import blfcontrol as bc


@dataclass(frozen=True)
class Pendulum(bc.RobotModel):
    """One revolute joint, ``theta = [I (kg m^2), m g l (N m), f_d (N m s)]``."""

    params: tuple[float, float, float] = (0.05, 1.2, 0.1)

    n = 1  # type: ignore[assignment]  # a constant satisfies the abstract property
    p = 3  # type: ignore[assignment]

    @property
    def theta(self) -> np.ndarray:
        return np.asarray(self.params, dtype=float)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return ("I", "mgl", "fd")

    def with_theta(self, theta: np.ndarray) -> "Pendulum":
        return Pendulum(tuple(float(x) for x in theta))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.array([[self.params[0]]])

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return np.zeros((1, 1))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return self.params[1] * np.sin(q)

    def friction(self, dq: np.ndarray) -> np.ndarray:
        return self.params[2] * np.asarray(dq, dtype=float)

    def regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        return np.array([[ddq[0], np.sin(q[0]), dq[0]]])

    def regressor_dot(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, dddq: np.ndarray) -> np.ndarray:
        return np.array([[dddq[0], np.cos(q[0]) * dq[0], ddq[0]]])


def property5_gap(robot: bc.RobotModel, rng: np.random.Generator) -> float:
    """Largest |Y(q, dq, ddq) theta - (M ddq + V_m dq + G + F_d dq)| over random states."""
    gaps = []
    for _ in range(20):
        q, dq, ddq = (rng.uniform(-2, 2, robot.n) for _ in range(3))
        gaps.append(np.max(np.abs(robot.regressor(q, dq, ddq) @ robot.theta - robot.inverse_dynamics(q, dq, ddq))))
    return float(max(gaps))


def make_scenario(duration: float) -> bc.Scenario:
    robot = Pendulum()
    return bc.Scenario(
        robot=robot,
        trajectory=bc.SmoothStartSinusoid(amplitude=[0.8], frequency=1.5),
        Delta=np.deg2rad([3.0]),
        e0=np.deg2rad([1.0]),                   # e(0) = q_d(0) - q(0), inside the bound
        controller=bc.BLFSpec(K=[0.5], k=[20.0], Gamma=[0.5, 5.0, 0.5], theta_hat0=0.5 * robot.theta),
        actuator=bc.TorqueSaturation(5.0),
        mode="sampled", rate_hz=1000.0, duration=duration, name="pendulum",
    )


def main(argv: list[str] | None = None) -> bc.SimResult:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    args = ap.parse_args(argv)
    sc = make_scenario(args.duration)
    print(f"Property 5, Y theta against the dynamics: largest gap {property5_gap(sc.robot, np.random.default_rng(0)):.1e} N m")
    result = bc.simulate(sc)
    s = bc.summarize(result, late_after=0.5 * args.duration)
    print(f"path: {result.meta['path']} ({result.meta.get('path_reason')})")
    print(f"peak |e|/Delta = {s['bound_ratio'][0]:.3f}, crossings: {s['n_crossings']}, "
          f"late max |e| = {s['late_max_abs_error_deg'][0]:.3g} deg, "
          f"theta_hat(T) = {np.round(result.theta_hat[-1], 3).tolist()} (true {sc.robot.theta.tolist()})")
    return result


if __name__ == "__main__":
    main()
