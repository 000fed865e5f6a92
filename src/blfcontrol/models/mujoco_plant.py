"""An independent plant: the same arm simulated by MuJoCo.

The MJCF model is generated from the Pinocchio description of the arm -- the mass, centre of mass
and inertia of every body, the joint axes and placements, the joint damping -- with one torque
actuator per joint (``ctrlrange`` = the torque limits), geometry for the eye only (no contacts). MuJoCo then
integrates it with its own algorithms at a fixed step (RK4 by default). The controller, at its
sampling rate, sees only MuJoCo's joint positions.

The MJCF is written from the model rather than imported from the URDF because MuJoCo's URDF import
has no actuators, fails on ``package://`` mesh paths and makes joint limits soft constraints.

**The user's own MJCF** (``MujocoPlant(arm, mjcf=...)``, ``[simulation] mjcf``) plays the real arm:
the controller's model still comes from the URDF; the plant's inertias, armature, damping,
frictionloss, joint ranges and motor limits are the MJCF's. On load the two are matched by joint
name and what cannot be right is refused with one clear error (joints that do not map, joints that
are not hinges, actuators that are not torque motors, axes that disagree at random postures, a
different gravity). The bundled ``panda_independent`` (:data:`BUNDLED_MJCF`) is such a file,
written by hand for the Panda.
"""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_scalar, vector
from ..errors import ConfigurationError, SimulationError
from .urdf import PinocchioArm, joint_axis

FloatArray = NDArray[np.float64]

__all__ = ["BUNDLED_MJCF", "JointMap", "MujocoPlant", "bundled_mjcf", "c_step", "check_kinematics", "map_joints", "mjcf_from_arm"]


def _fmt(x: ArrayLike) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(np.asarray(x, dtype=float)))


def mjcf_from_arm(arm: PinocchioArm, *, torque_limit: ArrayLike | None = None, timestep: float = 5e-4,
                  integrator: str = "RK4") -> str:
    """MJCF text of ``arm``: bodies, hinge joints with damping, torque motors; no contacts.

    Each body carries visual geoms for ``mujoco.viewer`` (a capsule from its joint to each child's
    joint, a sphere at the centre of mass of a body without children): ``contype = conaffinity =
    0`` (they touch nothing) and every body's ``<inertial>`` is given, so MuJoCo takes no mass or
    inertia from them (the dynamics are the URDF's, as without them). The URDF's meshes are not
    used (their files are the robot's description package's)."""
    import pinocchio as pin

    model = arm.model
    n = arm.n
    lim = np.full(n, np.inf) if torque_limit is None else vector("torque limit", torque_limit, n, positive=True)
    children: dict[int, list[int]] = {}
    for i in range(1, model.njoints):
        children.setdefault(int(model.parents[i]), []).append(i)
    # the geoms' radius: 2 % of the arm's reach (its joints' offsets end to end), 5 mm to 5 cm
    reach = sum(float(np.linalg.norm(model.jointPlacements[i].translation)) for i in range(1, model.njoints))
    radius = float(np.clip(0.02 * reach, 0.005, 0.05))
    look = 'contype="0" conaffinity="0" group="1" rgba="0.55 0.6 0.7 1"'

    def geoms(i: int, pad: str) -> list[str]:
        out = []
        for c in children.get(i, []):
            to = np.asarray(model.jointPlacements[c].translation, dtype=float)
            if np.linalg.norm(to) > 1e-6:  # (two joints at one point: no segment between them)
                out.append(f'{pad}  <geom type="capsule" size="{radius!r}" fromto="0 0 0 {_fmt(to)}" {look}/>')
        if not children.get(i):
            out.append(f'{pad}  <geom type="sphere" size="{1.5 * radius!r}" pos="{_fmt(model.inertias[i].lever)}" '
                       f'{look}/>')
        return out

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
            *geoms(i, pad),
        ]
        for c in children.get(i, []):
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    g = np.asarray(model.gravity.linear)
    worldbody = [f'    <geom type="cylinder" size="{2 * radius!r} {radius!r}" pos="0 0 {-radius!r}" {look}/>',  # a base
                 *geoms(0, "  ")]  # (the world has children: capsules to the roots' joints)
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


#: Bundled MJCF descriptions, by name (``mjcf = "panda_independent"`` in a scenario file).
BUNDLED_MJCF: dict[str, str] = {"panda_independent": "panda_independent.xml"}

#: How far a joint axis of the MJCF may lie from the URDF's (m, distance between the two axis
#: lines) and turn from it (rad), at random postures: what two descriptions written from the same
#: drawings to four significant digits satisfy.
AXIS_DISTANCE_TOL = 1e-3
AXIS_ANGLE_TOL = 1e-3


def bundled_mjcf(name: str) -> Path:
    """The path of a bundled MJCF (:data:`BUNDLED_MJCF`)."""
    if name not in BUNDLED_MJCF:
        raise ConfigurationError(f"unknown bundled MJCF {name!r}: bundled are {', '.join(BUNDLED_MJCF)}")
    return Path(__file__).parent / "data" / BUNDLED_MJCF[name]


@dataclass(frozen=True)
class JointMap:
    """Where the URDF model's joint ``i`` is in the MuJoCo model, and how torque reaches it."""

    qpos: NDArray[np.int64]  #: ``qpos`` address of joint ``i``
    dof: NDArray[np.int64]  #: ``qvel`` / ``qfrc_applied`` address
    actuator: NDArray[np.int64]  #: the motor driving joint ``i`` (-1: none, torque applied directly)
    scale: FloatArray  #: joint torque per unit of ``ctrl`` (gear x gain)
    torque_limit: FloatArray  #: the MJCF's own limit on the joint torque (inf: none)
    limit_source: tuple[str, ...]  #: what sets it, per joint


def _mj_name(mj: Any, model: Any, obj: Any, i: int) -> str:
    return mj.mj_id2name(model, obj, i) or f"#{i}"


def map_joints(arm: PinocchioArm, model: Any, where: str) -> JointMap:
    """Match the MJCF's joints and motors to ``arm``'s by name, and refuse what cannot be right:
    missing or extra joints, joints that are not hinges, actuators that are not torque motors on
    one joint, negative or non-finite armature, damping or frictionloss."""
    import mujoco as mj

    names = [_mj_name(mj, model, mj.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    missing = [jn for jn in arm.joint_names if jn not in names]
    extra = [jn for jn in names if jn not in arm.joint_names]
    if missing:
        raise ConfigurationError(
            f"{where}: the joints {', '.join(missing)} of the controller's model ({arm.urdf_path.name}) are not in "
            f"the MJCF (its joints: {', '.join(names) or 'none'}); name the MJCF's joints as the URDF does")
    if extra:
        raise ConfigurationError(
            f"{where}: the MJCF has joints the controller's model lacks: {', '.join(extra)}; remove them, or add "
            "them to the URDF model (a locked URDF joint must not move in the plant either)")
    jid = np.array([names.index(jn) for jn in arm.joint_names])
    hinge = int(mj.mjtJoint.mjJNT_HINGE)
    for i, j in enumerate(jid):
        if int(model.jnt_type[j]) != hinge:
            kind = mj.mjtJoint(int(model.jnt_type[j])).name.removeprefix("mjJNT_").lower()
            raise ConfigurationError(f"{where}: joint {arm.joint_names[i]!r} is a {kind} joint; the controller's "
                                     "model has a revolute joint there (MJCF type=\"hinge\")")
    dof = model.jnt_dofadr[jid].astype(np.int64)
    for what, values in (("armature", model.dof_armature), ("damping", model.dof_damping),
                         ("frictionloss", model.dof_frictionloss)):
        for i, d in enumerate(dof):
            v = float(values[d])
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(f"{where}: joint {arm.joint_names[i]!r} has {what} = {v!r}; it must be "
                                         "finite and >= 0")
    act = np.full(arm.n, -1, np.int64)
    scale = np.ones(arm.n)
    limit = np.full(arm.n, np.inf)
    source = ["none"] * arm.n
    for a in range(model.nu):
        aname = _mj_name(mj, model, mj.mjtObj.mjOBJ_ACTUATOR, a)
        trn = int(model.actuator_trntype[a])
        target = int(model.actuator_trnid[a, 0])
        if trn != int(mj.mjtTrn.mjTRN_JOINT) or target not in jid:
            raise ConfigurationError(f"{where}: actuator {aname!r} does not drive one of the arm's joints "
                                     "directly (transmission must be a joint)")
        if (int(model.actuator_dyntype[a]) != int(mj.mjtDyn.mjDYN_NONE)
                or int(model.actuator_gaintype[a]) != int(mj.mjtGain.mjGAIN_FIXED)
                or int(model.actuator_biastype[a]) != int(mj.mjtBias.mjBIAS_NONE)):
            raise ConfigurationError(
                f"{where}: actuator {aname!r} is not a torque motor (it has activation dynamics, a non-fixed gain "
                "or a bias, e.g. a position servo); the controller commands joint torque: use <motor>")
        i = int(np.flatnonzero(jid == target)[0])
        if act[i] >= 0:
            raise ConfigurationError(f"{where}: joint {arm.joint_names[i]!r} has two actuators; give it one motor")
        g = float(model.actuator_gear[a, 0]) * float(model.actuator_gainprm[a, 0])
        if not (math.isfinite(g) and g != 0):
            raise ConfigurationError(f"{where}: actuator {aname!r} has gear x gain = {g!r}; it must be non-zero")
        act[i], scale[i] = a, g
        bounds = []
        if bool(model.actuator_ctrllimited[a]):
            lo, hi = (float(x) * g for x in model.actuator_ctrlrange[a])
            bounds.append((min(abs(lo), abs(hi)), f"motor {aname} ctrlrange"))
        if bool(model.actuator_forcelimited[a]):
            lo, hi = (float(x) * float(model.actuator_gear[a, 0]) for x in model.actuator_forcerange[a])
            bounds.append((min(abs(lo), abs(hi)), f"motor {aname} forcerange"))
        if bounds:
            limit[i], source[i] = min(bounds)
    if model.nu and np.any(act < 0):
        lacking = [arm.joint_names[i] for i in np.flatnonzero(act < 0)]
        raise ConfigurationError(f"{where}: the joints {', '.join(lacking)} have no motor while others do; give "
                                 "every joint one <motor>, or none (torque then applied directly)")
    for i, j in enumerate(jid):
        if bool(model.jnt_actfrclimited[j]):
            cap = float(np.min(np.abs(model.jnt_actfrcrange[j])))
            if cap < limit[i]:
                limit[i], source[i] = cap, f"joint {arm.joint_names[i]} actuatorfrcrange"
    return JointMap(qpos=model.jnt_qposadr[jid].astype(np.int64), dof=dof, actuator=act, scale=scale,
                    torque_limit=limit, limit_source=tuple(source))


def check_kinematics(arm: PinocchioArm, model: Any, jmap: JointMap, where: str, *, postures: int = 8,
                     seed: int = 0) -> tuple[float, float]:
    """Compare the joint axes of the MJCF and the URDF in the world at random postures (within the
    URDF's limits): the distance between the two axis lines (so a joint placed elsewhere on the
    same axis agrees) and the angle between them; refuse beyond :data:`AXIS_DISTANCE_TOL`,
    :data:`AXIS_ANGLE_TOL`, and a gravity that differs. Returns the largest ``(distance, angle)``."""
    import mujoco as mj
    import pinocchio as pin

    g_mj, g_pin = np.asarray(model.opt.gravity, float), np.asarray(arm.model.gravity.linear, float)
    if model.opt.disableflags & int(mj.mjtDisableBit.mjDSBL_GRAVITY):
        g_mj = np.zeros(3)  # <flag gravity="disable"/>
    if not np.allclose(g_mj, g_pin, rtol=0, atol=1e-9):
        raise ConfigurationError(f"{where}: gravity {g_mj.tolist()} differs from the controller model's "
                                 f"{g_pin.tolist()} (set <option gravity> or the robot's gravity to agree)")
    for i in range(arm.n):  # a joint's ref moves its zero: no joint axis after the last one would show it
        ref = float(model.qpos0[jmap.qpos[i]])
        if ref != 0.0:
            raise ConfigurationError(
                f"{where}: joint {arm.joint_names[i]!r} has ref = {ref:.4g} rad in the MJCF: its zero is not the URDF's "
                "(at qpos = q the MJCF's joint is turned by q - ref); remove the ref attribute")
    rng = np.random.default_rng(seed)
    lo, up = arm.position_limits()
    lo, up = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(up), up, np.pi)
    data = mj.MjData(model)
    pdata = arm.model.createData()
    dist = np.zeros((postures, arm.n))
    ang = np.zeros((postures, arm.n))
    qs = np.zeros((postures, arm.n))
    for k in range(postures):
        q = np.zeros(arm.n) if k == 0 else rng.uniform(lo, up)
        qs[k] = q
        data.qpos[jmap.qpos] = q
        mj.mj_kinematics(model, data)
        pin.forwardKinematics(arm.model, pdata, q)
        for i in range(arm.n):
            M = pdata.oMi[i + 1]
            u_pin = np.asarray(M.rotation) @ joint_axis(arm.model.joints[i + 1])
            p_pin = np.asarray(M.translation)
            jnt = int(np.flatnonzero(model.jnt_dofadr == jmap.dof[i])[0])
            u_mj, p_mj = np.asarray(data.xaxis[jnt]), np.asarray(data.xanchor[jnt])
            ang[k, i] = float(np.arccos(np.clip(u_pin @ u_mj / np.linalg.norm(u_mj), -1.0, 1.0)))
            dist[k, i] = float(np.linalg.norm(np.cross(p_mj - p_pin, u_pin)))
    bad = (dist > AXIS_DISTANCE_TOL) | (ang > AXIS_ANGLE_TOL)
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=0))[0])  # the first joint along the chain: look there
        k = int(np.argmax(dist[:, i] / AXIS_DISTANCE_TOL + ang[:, i] / AXIS_ANGLE_TOL))
        later = int(bad.any(axis=0)[i + 1:].sum())
        raise ConfigurationError(
            f"{where}: the kinematics disagree with {arm.urdf_path.name}: at the posture q = "
            f"{np.round(qs[k], 3).tolist()} rad joint {arm.joint_names[i]!r}'s axis is {dist[k, i] * 1e3:.3g} mm from "
            f"the URDF's and turned by {np.degrees(ang[k, i]):.3g} deg (allowed: {AXIS_DISTANCE_TOL * 1e3:g} mm, "
            f"{np.degrees(AXIS_ANGLE_TOL):.3g} deg)" + (f"; {later} joint(s) after it disagree too" if later else "")
            + "; check the bodies' pos/quat and the joints' axis before it")
    worst_d, worst_a = float(dist.max()), float(ang.max())
    return worst_d, worst_a


class MujocoPlant:
    """MuJoCo simulation of a :class:`~blfcontrol.models.urdf.PinocchioArm`.

    Parameters
    ----------
    arm : PinocchioArm
        The controller's model: the MJCF is generated from it, or a given MJCF is checked against it.
    mjcf : str or Path, optional
        The plant's own description (see the module text): its inertias, armature, damping,
        frictionloss, joint ranges and motor limits are the plant's. Joints are matched to the
        URDF's by name; what cannot be right is refused (:func:`map_joints`,
        :func:`check_kinematics`).
    torque_limit : array_like, optional
        Actuator ``ctrlrange`` of a generated MJCF.
    timestep : float
        MuJoCo's fixed step in s (a given MJCF's own step is replaced by it).
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
        MuJoCo's integrator of a generated MJCF (a given MJCF keeps its own).
    """

    def __init__(self, arm: PinocchioArm, *, mjcf: str | os.PathLike[str] | None = None,
                 torque_limit: ArrayLike | None = None, timestep: float = 5e-4, integrator: str = "RK4") -> None:
        try:
            import mujoco
        except ImportError:  # pragma: no cover - mujoco is a dependency
            raise ConfigurationError("the MuJoCo plant needs MuJoCo: pip install mujoco") from None
        if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
            raise ConfigurationError(f"MuJoCo integrator {integrator!r} is not one of RK4, Euler, implicit, implicitfast")
        self.timestep = finite_scalar("MuJoCo timestep", timestep, positive=True)
        self.arm = arm
        self._mj = mujoco
        keep_mujoco_warnings(mujoco)
        self._warnings_mark = _WARNINGS.total
        self.mjcf = None if mjcf is None else Path(mjcf)
        if self.mjcf is None:
            self.xml = mjcf_from_arm(arm, torque_limit=torque_limit, timestep=self.timestep, integrator=integrator)
            try:
                self.model = mujoco.MjModel.from_xml_string(self.xml)
            except ValueError as exc:
                raise ConfigurationError(f"MuJoCo rejected the model generated for {arm.name}: {exc}") from None
            where = f"the MJCF generated for {arm.name}"
        else:
            where = self.mjcf.name
            if not self.mjcf.is_file():
                raise ConfigurationError(f"MJCF file {str(self.mjcf)!r} does not exist")
            try:
                self.model = mujoco.MjModel.from_xml_path(str(self.mjcf))
            except (ValueError, mujoco.FatalError) as exc:
                raise ConfigurationError(f"MuJoCo cannot load {where}: {exc}") from None
            self.xml = None
            self.model.opt.timestep = self.timestep
        self.joint_map = map_joints(arm, self.model, where)
        if self.mjcf is not None:
            self.kinematic_error = check_kinematics(arm, self.model, self.joint_map, where)
        self.where = where
        try:
            self.data = mujoco.MjData(self.model)
            mujoco.mj_forward(self.model, self.data)  # what cannot be simulated at all fails here
        except mujoco.FatalError as exc:
            raise ConfigurationError(f"MuJoCo cannot simulate {where}: {exc}") from None
        #: Whether the model can make contacts: their number varies during a run, and so MuJoCo's
        #: memory use; such a model is stepped from Python, where a MuJoCo error is an exception
        #: (through the C API from compiled code it would end the process)
        self.contact_free = bool(self.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)) or not np.any(
            (self.model.geom_contype != 0) | (self.model.geom_conaffinity != 0))
        jm = self.joint_map
        self._qpos, self._dof = jm.qpos, jm.dof
        self._direct = bool(np.all(jm.actuator < 0))
        self._act = jm.actuator
        self._scale = jm.scale
        self._identity = (np.array_equal(jm.qpos, np.arange(arm.n)) and np.array_equal(jm.dof, np.arange(arm.n))
                          and self.model.nq == self.model.nv == arm.n and np.array_equal(jm.actuator, np.arange(arm.n))
                          and np.all(jm.scale == 1.0))

    @property
    def n(self) -> int:
        return self.arm.n

    def joint_ranges(self) -> list[tuple[float, float]]:
        """Each joint's range in the MJCF (rad; infinite where the joint is not limited)."""
        out = []
        for d in self._dof:
            j = int(np.flatnonzero(self.model.jnt_dofadr == d)[0])
            limited = bool(self.model.jnt_limited[j])
            lo, up = (float(x) for x in self.model.jnt_range[j])
            out.append((lo, up) if limited else (-np.inf, np.inf))
        return out

    def warnings(self) -> dict[str, int]:
        """MuJoCo's warnings since the last reset (e.g. ``BADQACC``: it reset a diverging
        simulation), by name, those that occurred."""
        out = {}
        for name, w in self._mj.mjtWarning.__members__.items():
            if name == "mjNWARNING":
                continue
            count = int(self.data.warning[int(w)].number)
            if count:
                out[name.removeprefix("mjWARN_")] = count
        return out

    def warning_messages(self) -> list[str]:
        """MuJoCo's warning texts since the last reset (at most the last
        :data:`KEPT_WARNINGS`; ``[]`` when a handler of the user's own took them)."""
        since = _WARNINGS.total - self._warnings_mark
        return list(_WARNINGS.recent)[-since:] if since > 0 else []

    def describe(self) -> dict[str, Any]:
        """What the plant is, for the result's metadata."""
        name = mujoco_integrator_name(self._mj, self.model)
        return {"mjcf": str(self.mjcf) if self.mjcf is not None else None, "timestep_s": float(self.model.opt.timestep),
                "integrator": name, "torque_limit_Nm": [float(x) for x in self.joint_map.torque_limit],
                "torque_limit_source": list(self.joint_map.limit_source),
                "armature": [float(x) for x in self.model.dof_armature[self._dof]],
                "damping": [float(x) for x in self.model.dof_damping[self._dof]],
                "frictionloss": [float(x) for x in self.model.dof_frictionloss[self._dof]],
                "warnings": self.warnings(), "warning_messages": self.warning_messages()}

    def reset(self, q: ArrayLike, dq: ArrayLike) -> None:
        """Set the joint state (and clear controls and applied forces)."""
        self._mj.mj_resetData(self.model, self.data)
        self._warnings_mark = _WARNINGS.total
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._dof] = dq
        try:
            self._mj.mj_forward(self.model, self.data)
        except self._mj.FatalError as exc:
            raise SimulationError(f"MuJoCo stopped on {self.where}: {exc}") from None

    @property
    def q(self) -> FloatArray:
        return self.data.qpos[self._qpos]

    @property
    def dq(self) -> FloatArray:
        return self.data.qvel[self._dof]

    def step(self, tau: ArrayLike, duration: float, tau_ext: ArrayLike | None = None) -> None:
        """Hold the joint torques ``tau`` (through the motors, or applied directly when the model
        has none) and ``tau_ext`` for ``duration`` seconds, rounded to whole MuJoCo steps (at
        least one)."""
        d = self.data
        if self._identity:
            d.ctrl[:] = tau
            d.qfrc_applied[:] = 0.0 if tau_ext is None else tau_ext
        else:
            tau = np.asarray(tau, float)
            d.qfrc_applied[:] = 0.0
            if self._direct:
                d.qfrc_applied[self._dof] = tau
            else:
                d.ctrl[self._act] = tau / self._scale
            if tau_ext is not None:
                d.qfrc_applied[self._dof] += tau_ext
        steps = max(1, int(round(duration / self.timestep)))
        try:
            self._mj.mj_step(self.model, d, nstep=steps)
        except self._mj.FatalError as exc:
            raise SimulationError(f"MuJoCo stopped on {self.where}: {exc}") from None

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """MuJoCo's joint-space inertia matrix at ``q`` (for checks), in the URDF's joint order."""
        d = self._mj.MjData(self.model)
        d.qpos[self._qpos] = q
        self._mj.mj_forward(self.model, d)
        M = np.zeros((self.model.nv, self.model.nv))
        self._mj.mj_fullM(self.model, d, M) if _fullm_takes_data(self._mj) else self._mj.mj_fullM(self.model, M, d.qM)
        return M[np.ix_(self._dof, self._dof)]

    def _forward_at(self, q: ArrayLike, dq: ArrayLike) -> Any:
        d = self._mj.MjData(self.model)
        d.qpos[self._qpos] = q
        d.qvel[self._dof] = dq
        self._mj.mj_forward(self.model, d)
        return d

    def bias(self, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        """MuJoCo's bias forces ``C(q, dq) dq + G(q)`` (for checks)."""
        return self._forward_at(q, dq).qfrc_bias[self._dof].copy()

    def passive(self, q: ArrayLike, dq: ArrayLike) -> FloatArray:
        """MuJoCo's passive joint forces (here: ``-F_d dq`` from the damping)."""
        return self._forward_at(q, dq).qfrc_passive[self._dof].copy()


#: How many of MuJoCo's latest warning texts a process keeps (:func:`keep_mujoco_warnings`).
KEPT_WARNINGS = 50


class _Warnings:
    """MuJoCo's warning texts of this process: the latest :data:`KEPT_WARNINGS`, and how many."""

    def __init__(self) -> None:
        self.recent: deque[str] = deque(maxlen=KEPT_WARNINGS)
        self.total = 0

    def __call__(self, message: str) -> None:  # called by MuJoCo (C), also from the compiled loop
        self.recent.append(str(message))
        self.total += 1


_WARNINGS = _Warnings()


def keep_mujoco_warnings(mj: Any) -> None:
    """Take MuJoCo's warnings (``mju_user_warning``) into this process's record, which the plant's
    :meth:`MujocoPlant.describe` reports (and so the run's summary), instead of MuJoCo's default:
    print them and append them to ``MUJOCO_LOG.TXT`` in whatever folder the process is in. A
    handler the user installed before stays in place (then the plant reports the counts only)."""
    if mj.get_mju_user_warning() is None:
        mj.set_mju_user_warning(_WARNINGS)


_C_STEP: list[Any] = []


def c_step() -> Any:
    """MuJoCo's ``mj_step(const mjModel*, mjData*)`` from its shared library, as a ctypes
    function a compiled loop can call (with ``MjModel._address``, ``MjData._address``), or
    ``None`` where the library or the addresses are not to be had (the loop then steps MuJoCo
    from Python). Through its stable C API because the Python bindings cost a few microseconds a
    call, which a 1 kHz loop pays twice a sample."""
    if not _C_STEP:
        fn = None
        try:
            import ctypes

            import mujoco

            libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) + sorted(
                Path(mujoco.__file__).parent.glob("libmujoco*.dylib")) + sorted(
                Path(mujoco.__file__).parent.glob("mujoco*.dll"))
            if libs and hasattr(mujoco.MjModel, "_address") and hasattr(mujoco.MjData, "_address"):
                fn = ctypes.CDLL(str(libs[0])).mj_step
                fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
                fn.restype = None
        except (ImportError, OSError, AttributeError):  # pragma: no cover - depends on the wheel
            fn = None
        _C_STEP.append(fn)
    return _C_STEP[0]


def mujoco_integrator_name(mj: Any, model: Any) -> str:
    """The name of the model's integrator (``RK4``, ``implicitfast``, ...)."""
    names = {int(mj.mjtIntegrator.mjINT_EULER): "Euler", int(mj.mjtIntegrator.mjINT_RK4): "RK4",
             int(mj.mjtIntegrator.mjINT_IMPLICIT): "implicit", int(mj.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}
    return names.get(int(model.opt.integrator), str(int(model.opt.integrator)))


def _fullm_takes_data(mj: Any) -> bool:
    doc = mj.mj_fullM.__doc__ or ""
    return "d: mujoco._structs.MjData" in doc
