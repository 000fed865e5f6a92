"""Robot arms from URDF through Pinocchio, with a base-parameter regressor.

:class:`PinocchioArm` computes the terms of Eq. (model) with Pinocchio's rigid-body algorithms
(``crba`` for ``M``, ``computeCoriolisMatrix`` for ``V_m`` -- Pinocchio's Coriolis matrix satisfies
Property 2 -- ``computeGeneralizedGravity`` for ``G``, ``aba`` for forward dynamics) plus viscous
friction ``F_d dq`` per joint.

**The regressor of Property 5.** Pinocchio's ``computeJointTorqueRegressor`` gives ``Y_phys``
(``n x 10 N``) with the stacked ``inertias[i].toDynamicParameters()`` as parameters; we append
``diag(dq)`` for the friction coefficients. Many of those ``10 N + n`` columns are structurally
zero or linearly dependent, so adapting them all would waste gain and excitation. They are
reduced numerically to **base parameters**: the physical regressor is stacked over random states,
``W P = Q R`` (QR with column pivoting), the rank ``r`` is read from ``|R_jj|``, and the first ``r``
pivoted columns are kept. The dependent columns satisfy ``W_d = W_b beta`` with
``beta = R_11^-1 R_12``, so

    Y_phys theta_phys = Y_b theta_b,     theta_b = theta_phys[b] + beta theta_phys[d] = base_map theta_phys.

Written by hand on top of NumPy/SciPy (``scipy.linalg.qr(pivoting=True)``) because Pinocchio has no
base-parameter reduction; the tests check ``Y_b theta_b`` against ``rnea + F_d dq`` to 1e-9.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import qr

from .._validate import vector
from ..errors import ConfigurationError
from .base import RobotModel

FloatArray = NDArray[np.float64]

__all__ = [
    "BUNDLED_ARMS",
    "PinocchioArm",
    "bundled_arm",
    "example_robot_data_path",
    "joint_axis",
    "two_link_urdf",
]

#: Pinocchio joint types accepted (one revolute degree of freedom each).
REVOLUTE_JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def joint_axis(joint: Any) -> FloatArray:
    """Unit rotation axis of a revolute Pinocchio joint, in its own frame."""
    name = joint.shortname()
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    return np.eye(3)["XYZ".index(name[-1])]


def _pin() -> Any:
    try:
        import pinocchio
    except ImportError:  # pragma: no cover - pin is a dependency
        raise ConfigurationError(
            "URDF robots need Pinocchio: pip install pin (the PyPI name 'pinocchio' is another package)"
        ) from None
    return pinocchio


@dataclass(frozen=True)
class _BaseReduction:
    columns: NDArray[np.int64]  # kept physical columns (base parameters), in pivot order
    base_map: FloatArray  # (r, P): theta_b = base_map @ theta_phys


def _reduce(regressor_phys, n: int, P: int, q_range: FloatArray, seed: int) -> _BaseReduction:  # noqa: ANN001
    rng = np.random.default_rng(seed)
    samples = max(40, 3 * P // n + 10)
    rows = []
    for _ in range(samples):
        q = rng.uniform(-1.0, 1.0, n) * q_range
        dq, ddq = rng.uniform(-2.0, 2.0, (2, n))
        rows.append(regressor_phys(q, dq, ddq))
    W = np.vstack(rows)
    scale = np.linalg.norm(W, axis=0)
    scale[scale == 0] = 1.0
    _, R, piv = qr(W / scale, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    tol = d[0] * max(W.shape) * np.finfo(float).eps * 1e3
    r = int(np.sum(d > tol))
    R11, R12 = R[:r, :r], R[:r, r:]
    beta_scaled = np.linalg.solve(R11, R12)  # in scaled columns
    b, dep = piv[:r], piv[r:]
    beta = beta_scaled * scale[dep][None, :] / scale[b][:, None]
    K = np.zeros((r, P))
    K[np.arange(r), b] = 1.0
    K[:, dep] = beta
    # tiny entries of beta are rounding of exact zeros: clean them so base_map stays readable
    K[np.abs(K) < 1e-10] = 0.0
    return _BaseReduction(columns=b, base_map=K)


class PinocchioArm(RobotModel):
    """An ``n``-joint arm from a URDF file, through Pinocchio.

    Parameters
    ----------
    urdf : str or Path
        The robot description. Meshes are not loaded (dynamics only).
    locked_joints : sequence of str
        Joints to remove (held at ``locked_positions`` or 0), e.g. a gripper's fingers.
    damping : float or array_like, optional
        Viscous friction ``F_d`` per remaining joint (N*m*s/rad); by default the URDF's
        ``<dynamics damping>`` values.
    torque_limit : array_like, optional
        Per-joint limits; by default the URDF's effort limits (see :attr:`effort_limit`).
    name : str
        Label.
    gravity : bool
        Keep the URDF's gravity (default) or switch it off.
    seed : int
        Seed of the random states used for the base-parameter reduction (deterministic).
    """

    def __init__(
        self,
        urdf: str | os.PathLike[str],
        *,
        locked_joints: Sequence[str] = (),
        locked_positions: Sequence[float] | None = None,
        damping: ArrayLike | None = None,
        name: str = "",
        gravity: bool = True,
        seed: int = 0,
        _physical: FloatArray | None = None,
    ) -> None:
        pin = _pin()
        path = Path(urdf)
        if not path.is_file():
            raise ConfigurationError(f"URDF file {str(path)!r} does not exist")
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ConfigurationError(f"cannot parse URDF {str(path)!r}: {exc}") from None
        locked = list(locked_joints)
        if locked:
            ids = []
            for jn in locked:
                if not full.existJointName(jn):
                    names = [full.names[i] for i in range(1, full.njoints)]
                    raise ConfigurationError(
                        f"locked joint {jn!r} is not in {path.name}; its joints are {', '.join(names)}"
                    )
                ids.append(full.getJointId(jn))
            qref = pin.neutral(full)
            if locked_positions is not None:
                if len(locked_positions) != len(locked):
                    raise ConfigurationError("locked_positions must give one value per locked joint")
                for jid, val in zip(ids, locked_positions):
                    qref[full.joints[jid].idx_q] = float(val)
            model = pin.buildReducedModel(full, ids, qref)
        else:
            model = full
        for i in range(1, model.njoints):
            j = model.joints[i]
            if j.shortname() not in REVOLUTE_JOINTS:
                raise ConfigurationError(
                    f"joint {model.names[i]!r} is a {j.shortname()}: only revolute joints are supported "
                    "(the paper's model, Eq. (model), is for revolute manipulators); lock it"
                )
        if not gravity:
            model.gravity.linear[:] = 0.0
        if np.any(np.asarray(model.armature) != 0):
            raise ConfigurationError("URDF armature/rotor inertia is not supported by the regressor")
        self._pin = pin
        self.model = model
        self.data = model.createData()
        self.urdf_path = path
        self.locked_joints = tuple(locked)
        self.name = name or path.stem
        self.joint_names = tuple(model.names[i] for i in range(1, model.njoints))
        n = model.nv
        self._n = n
        Fd = np.asarray(model.damping, dtype=float).copy() if damping is None else vector("damping", damping, n, nonnegative=True)
        self.damping = np.array(Fd, dtype=float)
        self.effort_limit = np.asarray(model.effortLimit, dtype=float).copy()
        self.gravity_on = bool(gravity)
        self.seed = seed
        theta_phys = np.concatenate(
            [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)] + [self.damping]
        ) if _physical is None else np.asarray(_physical, dtype=float)
        self.theta_physical = theta_phys
        lim = np.asarray(model.upperPositionLimit) - np.asarray(model.lowerPositionLimit)
        q_range = np.where(np.isfinite(lim) & (lim > 0) & (lim < 20), 0.5 * lim, np.pi)
        self._reduction = _reduce(self.regressor_physical, n, theta_phys.size, q_range, seed)
        self._theta = self._reduction.base_map @ theta_phys
        cols = self._reduction.columns
        n_pin = 10 * n
        self._pin_pos = np.flatnonzero(cols < n_pin)  # base columns taken from Pinocchio's regressor
        self._pin_cols = cols[self._pin_pos]
        fr = np.flatnonzero(cols >= n_pin)  # base columns that are friction coefficients
        self._fric_pos, self._fric_joint = fr, cols[fr] - n_pin
        self._names = tuple(f"b{i + 1}" for i in range(self._theta.size))

    # -- protocol ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self._n

    @property
    def p(self) -> int:
        return int(self._theta.size)

    @property
    def theta(self) -> FloatArray:
        return self._theta

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def base_map(self) -> FloatArray:
        """``(p, 10 n + n)`` matrix with ``theta_b = base_map @ theta_physical``."""
        return self._reduction.base_map

    @property
    def base_columns(self) -> NDArray[np.int64]:
        """Physical-regressor columns kept as base parameters."""
        return self._reduction.columns

    def with_theta(self, theta: ArrayLike) -> RobotModel:
        raise ConfigurationError(
            "a URDF arm's parameters are base parameters, which do not determine the link inertias; "
            "change the URDF (or use with_physical_parameters) for a payload change"
        )

    def with_physical_parameters(self, theta_physical: ArrayLike) -> PinocchioArm:
        """The same arm with other physical parameters (``10`` per link, then ``n`` frictions)."""
        th = vector("theta_physical", theta_physical, self.theta_physical.size, broadcast=False)
        arm = PinocchioArm(self.urdf_path, locked_joints=self.locked_joints, damping=th[-self.n:],
                           name=self.name, gravity=self.gravity_on, seed=self.seed, _physical=th)
        for i in range(1, arm.model.njoints):
            arm.model.inertias[i] = self._pin.Inertia.FromDynamicParameters(th[10 * (i - 1): 10 * i])
        arm.data = arm.model.createData()
        return arm

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        M = self._pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        return np.array(self._pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float), np.asarray(dq, float)))

    def gravity(self, q: FloatArray) -> FloatArray:
        return np.array(self._pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)))

    def friction(self, dq: FloatArray) -> FloatArray:
        return self.damping * dq

    def regressor_physical(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """``[Y_pin(q, dq, ddq), diag(dq)]``, shape ``(n, 10 n + n)``: physical parameters."""
        Y = self._pin.computeJointTorqueRegressor(
            self.model, self.data, np.asarray(q, float), np.asarray(dq, float), np.asarray(ddq, float))
        return np.hstack([Y, np.diag(dq)])

    def regressor(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """Base-parameter regressor ``Y_b``, shape ``(n, p)``, Eq. (prop5).

        The columns of ``regressor_physical`` kept as base parameters, gathered without building
        the full physical regressor (it is called at every controller sample).
        """
        dq = np.asarray(dq, float)
        Y = self._pin.computeJointTorqueRegressor(self.model, self.data, np.asarray(q, float), dq,
                                                  np.asarray(ddq, float))
        out = np.zeros((self._n, self._theta.size))
        out[:, self._pin_pos] = Y[:, self._pin_cols]
        out[self._fric_joint, self._fric_pos] = dq[self._fric_joint]
        return out

    def position_limits(self) -> tuple[FloatArray, FloatArray]:
        """The URDF's joint position limits (``<limit lower upper>``), rad; infinite where none."""
        lo = np.array(self.model.lowerPositionLimit, dtype=float)[: self.n]
        up = np.array(self.model.upperPositionLimit, dtype=float)[: self.n]
        # a URDF without limits gives Pinocchio's +-max-float: no limit
        big = np.abs(lo) > 1e10
        lo[big] = -np.inf
        up[np.abs(up) > 1e10] = np.inf
        return lo, up

    def regressor_parts(self):  # noqa: ANN201
        """What :meth:`regressor` is made of, for a compiled caller: ``(raw, gather)`` with
        ``raw(q, dq, ddq)`` Pinocchio's joint-torque regressor and ``gather`` the int64 array
        ``[len(pos), len(fpos), pos, cols, fpos, fjoint]`` of :func:`gather_regressor_kernel`."""
        pin, model, data = self._pin, self.model, self.data

        def raw(q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
            return pin.computeJointTorqueRegressor(model, data, q, dq, ddq)

        gather = np.concatenate([[self._pin_pos.size, self._fric_pos.size], self._pin_pos, self._pin_cols,
                                 self._fric_pos, self._fric_joint]).astype(np.int64)
        return raw, gather

    def inverse_dynamics(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        return np.array(self._pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(dq, float),
                                       np.asarray(ddq, float))) + self.damping * dq

    def forward_dynamics(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        return np.array(self._pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(dq, float),
                                      np.asarray(tau, float) - self.damping * dq))

    def __repr__(self) -> str:
        return f"PinocchioArm({self.name!r}, n={self.n}, p={self.p})"


def two_link_urdf() -> Path:
    """The bundled URDF of the paper's two-link arm (matches :class:`~blfcontrol.TwoLinkArm`)."""
    return Path(__file__).parent / "data" / "two_link.urdf"


def example_robot_data_path(relative: str) -> Path:
    """A file of the ``example-robot-data`` package, e.g. ``"ur_description/urdf/ur5_robot.urdf"``."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise ConfigurationError(
            "the bundled arms need the example-robot-data package: pip install example-robot-data"
        ) from None
    for f in files:
        if str(f).replace("\\", "/").endswith("robots/" + relative):
            return Path(str(f.locate()))
    raise ConfigurationError(f"example-robot-data has no file robots/{relative}")


#: Bundled arms: URDF in example-robot-data, joints to lock, and the arm's real torque limits.
BUNDLED_ARMS: dict[str, dict[str, Any]] = {
    "ur5": {"urdf": "ur_description/urdf/ur5_robot.urdf", "locked": (),
            "torque_limit": (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)},
    "panda": {"urdf": "panda_description/urdf/panda.urdf",
              "locked": ("panda_finger_joint1", "panda_finger_joint2"),
              "torque_limit": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)},
}


def bundled_arm(name: str, **kwargs: Any) -> PinocchioArm:
    """The UR5 (6 joints) or the Franka Panda (7 arm joints, fingers locked), by name."""
    if name not in BUNDLED_ARMS:
        raise ConfigurationError(f"unknown arm {name!r}: bundled arms are {', '.join(BUNDLED_ARMS)}")
    spec = BUNDLED_ARMS[name]
    return PinocchioArm(example_robot_data_path(spec["urdf"]), locked_joints=spec["locked"], name=name, **kwargs)


@njit(cache=True)
def gather_regressor_kernel(Yraw, dq, gather, Y):  # noqa: ANN001, ANN201
    """Compiled twin of the gather in :meth:`PinocchioArm.regressor`: ``Y[:, pos] = Yraw[:, cols]``
    and the friction columns ``Y[fjoint, fpos] = dq[fjoint]`` (``gather`` of
    :meth:`PinocchioArm.regressor_parts`)."""
    n, p = Y.shape
    nc, nf = gather[0], gather[1]
    for i in range(n):
        for j in range(p):
            Y[i, j] = 0.0
    for j in range(nc):
        pos, col = gather[2 + j], gather[2 + nc + j]
        for i in range(n):
            Y[i, pos] = Yraw[i, col]
    for j in range(nf):
        pos, joint = gather[2 + 2 * nc + j], gather[2 + 2 * nc + nf + j]
        Y[joint, pos] = dq[joint]
