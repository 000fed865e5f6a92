"""An independent plant: the same arm simulated by MuJoCo.

The MJCF model is generated from the Pinocchio description of the arm -- the mass, centre of mass
and inertia of every body, the joint axes and placements, the joint damping -- with one torque
actuator per joint (``ctrlrange`` = the torque limits), no geometry and no contacts. MuJoCo then
integrates it with its own algorithms at a fixed step (RK4 by default). The controller, at its
sampling rate, sees only MuJoCo's joint positions.

The MJCF is written from the model rather than imported from the URDF because MuJoCo's URDF import
has no actuators, fails on ``package://`` mesh paths and makes joint limits soft constraints.
"""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_scalar, vector
from ..errors import ConfigurationError
from .urdf import PinocchioArm, joint_axis

FloatArray = NDArray[np.float64]

__all__ = ["MujocoPlant", "mjcf_from_arm"]


def _fmt(x: ArrayLike) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(np.asarray(x, dtype=float)))


def mjcf_from_arm(arm: PinocchioArm, *, torque_limit: ArrayLike | None = None, timestep: float = 5e-4,
                  integrator: str = "RK4") -> str:
    """MJCF text of ``arm``: bodies, hinge joints with damping, torque motors; no geoms, no contacts."""
    import pinocchio as pin

    model = arm.model
    n = arm.n
    lim = np.full(n, np.inf) if torque_limit is None else vector("torque limit", torque_limit, n, positive=True)
    children: dict[int, list[int]] = {}
    for i in range(1, model.njoints):
        children.setdefault(int(model.parents[i]), []).append(i)

    def body(i: int, depth: int) -> list[str]:
        pad = "  " * depth
        M = model.jointPlacements[i]
        quat = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
        inertia = model.inertias[i]
        I = np.asarray(inertia.inertia)
        name = model.names[i]
        lines = [
            f"{pad}<body name={quoteattr('b_' + name)} pos=\"{_fmt(M.translation)}\" "
            f"quat=\"{_fmt([quat[3], quat[0], quat[1], quat[2]])}\">",
            f"{pad}  <inertial pos=\"{_fmt(inertia.lever)}\" mass=\"{float(inertia.mass)!r}\" "
            f"fullinertia=\"{_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}\"/>",
            f"{pad}  <joint name={quoteattr(name)} type=\"hinge\" axis=\"{_fmt(joint_axis(model.joints[i]))}\" "
            f"damping=\"{float(arm.damping[i - 1])!r}\"/>",
        ]
        for c in children.get(i, []):
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    g = np.asarray(model.gravity.linear)
    worldbody = []
    for c in children.get(0, []):
        worldbody += body(c, 2)
    motors = []
    for i, name in enumerate(arm.joint_names):
        rng = "" if not np.isfinite(lim[i]) else f' ctrllimited="true" ctrlrange="{-float(lim[i])!r} {float(lim[i])!r}"'
        motors.append(f"    <motor name={quoteattr('m_' + name)} joint={quoteattr(name)} gear=\"1\"{rng}/>")
    return "\n".join([
        f"<mujoco model={quoteattr(arm.name)}>",
        '  <compiler angle="radian" autolimits="false"/>',
        f'  <option timestep="{timestep!r}" integrator="{integrator}" gravity="{_fmt(g)}">',
        '    <flag contact="disable" constraint="disable"/>',
        "  </option>",
        "  <worldbody>", *worldbody, "  </worldbody>",
        "  <actuator>", *motors, "  </actuator>",
        "</mujoco>",
    ])


class MujocoPlant:
    """MuJoCo simulation of a :class:`~blfcontrol.models.urdf.PinocchioArm`.

    Parameters
    ----------
    arm : PinocchioArm
        The description the MJCF is generated from.
    torque_limit : array_like, optional
        Actuator ``ctrlrange``.
    timestep : float
        MuJoCo's fixed step in s.
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
        MuJoCo's integrator.
    """

    def __init__(self, arm: PinocchioArm, *, torque_limit: ArrayLike | None = None, timestep: float = 5e-4,
                 integrator: str = "RK4") -> None:
        try:
            import mujoco
        except ImportError:  # pragma: no cover - mujoco is a dependency
            raise ConfigurationError("the MuJoCo plant needs MuJoCo: pip install mujoco") from None
        if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
            raise ConfigurationError(f"MuJoCo integrator {integrator!r} is not one of RK4, Euler, implicit, implicitfast")
        self.timestep = finite_scalar("MuJoCo timestep", timestep, positive=True)
        self.arm = arm
        self.xml = mjcf_from_arm(arm, torque_limit=torque_limit, timestep=self.timestep, integrator=integrator)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ConfigurationError(f"MuJoCo rejected the model generated for {arm.name}: {exc}") from None
        self.data = mujoco.MjData(self.model)
        self._mj = mujoco
        if self.model.nv != arm.n or self.model.nu != arm.n:
            raise ConfigurationError("the MuJoCo model does not have one hinge and one motor per joint")

    @property
    def n(self) -> int:
        return self.arm.n

    def reset(self, q: ArrayLike, dq: ArrayLike) -> None:
        """Set the joint state (and clear controls and applied forces)."""
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        self.data.qvel[:] = dq
        self._mj.mj_forward(self.model, self.data)

    @property
    def q(self) -> FloatArray:
        return self.data.qpos.copy()

    @property
    def dq(self) -> FloatArray:
        return self.data.qvel.copy()

    def step(self, tau: ArrayLike, duration: float, tau_ext: ArrayLike | None = None) -> None:
        """Hold the motor torques ``tau`` (and joint torques ``tau_ext``) for ``duration`` seconds,
        rounded to whole MuJoCo steps (at least one)."""
        self.data.ctrl[:] = tau
        self.data.qfrc_applied[:] = 0.0 if tau_ext is None else tau_ext
        steps = max(1, int(round(duration / self.timestep)))
        self._mj.mj_step(self.model, self.data, nstep=steps)

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """MuJoCo's joint-space inertia matrix at ``q`` (for checks)."""
        d = self._mj.MjData(self.model)
        d.qpos[:] = q
        self._mj.mj_forward(self.model, d)
        M = np.zeros((self.n, self.n))
        self._mj.mj_fullM(self.model, d, M) if _fullm_takes_data(self._mj) else self._mj.mj_fullM(self.model, M, d.qM)
        return M

    def _forward_at(self, q: ArrayLike, dq: ArrayLike) -> Any:
        d = self._mj.MjData(self.model)
        d.qpos[:] = q
        d.qvel[:] = dq
        self._mj.mj_forward(self.model, d)
        return d

    def bias(self, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        """MuJoCo's bias forces ``C(q, dq) dq + G(q)`` (for checks)."""
        return self._forward_at(q, dq).qfrc_bias.copy()

    def passive(self, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        """MuJoCo's passive joint forces (here: ``-F_d dq`` from the damping)."""
        return self._forward_at(q, dq).qfrc_passive.copy()


def _fullm_takes_data(mj: Any) -> bool:
    doc = mj.mj_fullM.__doc__ or ""
    return "d: mujoco._structs.MjData" in doc
