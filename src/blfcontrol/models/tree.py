"""Compiled rigid-body dynamics of a revolute kinematic tree: the twin of
:class:`~blfcontrol.models.urdf.PinocchioArm`'s Pinocchio calls.

Pinocchio (the oracle, C++) is reached from Python at a few microseconds a call; a sampled loop
needs eight forward-dynamics calls a sample (RK4, two sub-steps), which alone would cost more
than the whole compiled loop. So the three algorithms the loops need are written here in Numba,
in Featherstone's spatial-vector form with Pinocchio's conventions (motion ``[v; omega]``, force
``[f; n]``, every body's quantities in its joint's frame):

- :func:`forward_dynamics_kernel`: the articulated-body algorithm (ABA), armature on the joint
  inertia ``D_i``, viscous and Coulomb friction on the torque;
- :func:`mass_matrix_kernel`: the composite-rigid-body algorithm (CRBA) plus the armature;
- :func:`regressor_kernel`: the joint-torque regressor of Pinocchio's
  ``computeJointTorqueRegressor`` (dynamic parameters ``[m, m c, I_xx, I_xy, I_yy, I_xz, I_yz,
  I_zz]`` of each body, inertia at the joint origin), gathered to the base parameters, with the
  friction and armature columns.

The tree is packed once into a flat float array by :func:`tree_params` (layout there). The tests
hold every kernel to Pinocchio to 1e-12 on random states of the bundled arms
(``tests/test_kernels.py``). Nothing else of the dynamics is written by hand.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

if TYPE_CHECKING:
    from .urdf import PinocchioArm

__all__ = ["forward_dynamics_kernel", "joint_axis", "mass_matrix_kernel", "regressor_dot_kernel", "regressor_kernel",
           "tree_params"]

#: Header of the packed tree: n, Coulomb eps, gravity (3), link columns, extra columns, p.
HEADER = 8
#: Per joint: parent index (-1: the root), placement rotation (9, row-major) and translation (3),
#: unit axis (3), spatial inertia (36, row-major).
JOINT = 52
#: Kinds of the extra (non-link) regressor columns: viscous ``dq``, armature ``ddq``, Coulomb.
VISCOUS, ARMATURE, COULOMB = 0, 1, 2


def joint_axis(joint: Any) -> np.ndarray:
    """Unit rotation axis of a revolute Pinocchio joint, in its own frame."""
    name = joint.shortname()
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    return np.eye(3)["XYZ".index(name[-1])]


def spatial_inertia(mass: float, lever: np.ndarray, inertia_c: np.ndarray) -> np.ndarray:
    """6x6 spatial inertia about the body frame's origin, ``[v; omega]`` order."""
    c = np.asarray(lever, float)
    cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    I6 = np.zeros((6, 6))
    I6[:3, :3] = mass * np.eye(3)
    I6[:3, 3:] = -mass * cx
    I6[3:, :3] = mass * cx
    I6[3:, 3:] = np.asarray(inertia_c, float) - mass * cx @ cx
    return I6


def tree_params(arm: PinocchioArm) -> np.ndarray:
    """The packed tree of ``arm`` (flat float64)::

        [n, eps, g (3), nc, nx, p,
         per joint (JOINT each): parent, R (9), t (3), axis (3), I (36),
         armature (n), damping (n), Coulomb (n),
         base columns: pos (nc), col (nc), extra pos (nx), joint (nx), kind (nx)]

    ``pos``/``col``: base column ``pos`` is link column ``col`` of the physical regressor; the
    extra base column ``pos`` is ``dq``, ``ddq`` or ``tanh(dq / eps)`` of ``joint`` (``kind``).
    """
    model = arm.model
    n = arm.n
    link_pos, link_cols, x_pos, x_joint, x_kind = arm.base_layout()
    head = [float(n), float(arm.coulomb_eps), *np.asarray(model.gravity.linear, float), float(link_pos.size),
            float(x_pos.size), float(arm.p)]
    joints = []
    for i in range(1, model.njoints):
        M = model.jointPlacements[i]
        Y = model.inertias[i]
        I6 = spatial_inertia(float(Y.mass), np.asarray(Y.lever), np.asarray(Y.inertia))
        joints += [float(model.parents[i] - 1), *np.asarray(M.rotation, float).ravel(),
                   *np.asarray(M.translation, float), *joint_axis(model.joints[i]), *I6.ravel()]
    return np.concatenate([head, joints, arm.armature, arm.damping, arm.coulomb,
                           link_pos, link_cols, x_pos, x_joint, x_kind]).astype(np.float64)


# -- spatial algebra (block form: a joint's transform is its rotation E and translation t) ---------
@njit(cache=True, inline="always")
def _rotation(mprm, i, qi, E):  # noqa: ANN001, ANN201
    """``E = (R_placement R_axis(qi))^T``: parent coordinates to joint ``i``'s (Rodrigues)."""
    o = HEADER + JOINT * i
    ax, ay, az = mprm[o + 13], mprm[o + 14], mprm[o + 15]
    c, s = math.cos(qi), math.sin(qi)
    C = 1.0 - c
    r00, r01, r02 = c + C * ax * ax, C * ax * ay - s * az, C * ax * az + s * ay
    r10, r11, r12 = C * ay * ax + s * az, c + C * ay * ay, C * ay * az - s * ax
    r20, r21, r22 = C * az * ax - s * ay, C * az * ay + s * ax, c + C * az * az
    for r in range(3):
        p0, p1, p2 = mprm[o + 1 + 3 * r], mprm[o + 2 + 3 * r], mprm[o + 3 + 3 * r]
        E[0, r] = p0 * r00 + p1 * r10 + p2 * r20
        E[1, r] = p0 * r01 + p1 * r11 + p2 * r21
        E[2, r] = p0 * r02 + p1 * r12 + p2 * r22


@njit(cache=True, inline="always")
def _motion_to_child(mprm, i, E, m, out):  # noqa: ANN001, ANN201
    """``X_i m``: a motion ``[v; w]`` from the parent's frame to joint ``i``'s: ``[E (v - t x w); E w]``."""
    o = HEADER + JOINT * i
    t0, t1, t2 = mprm[o + 10], mprm[o + 11], mprm[o + 12]
    d0 = m[0] - (t1 * m[5] - t2 * m[4])
    d1 = m[1] - (t2 * m[3] - t0 * m[5])
    d2 = m[2] - (t0 * m[4] - t1 * m[3])
    w0, w1, w2 = m[3], m[4], m[5]
    for r in range(3):
        out[r] = E[r, 0] * d0 + E[r, 1] * d1 + E[r, 2] * d2
        out[3 + r] = E[r, 0] * w0 + E[r, 1] * w1 + E[r, 2] * w2


@njit(cache=True, inline="always")
def _force_to_parent(mprm, i, E, f, out):  # noqa: ANN001, ANN201
    """``X_i^T f``: a force ``[f; n]`` from joint ``i``'s frame to its parent's: ``[E^T f; E^T n + t x E^T f]``."""
    o = HEADER + JOINT * i
    t0, t1, t2 = mprm[o + 10], mprm[o + 11], mprm[o + 12]
    f0 = E[0, 0] * f[0] + E[1, 0] * f[1] + E[2, 0] * f[2]
    f1 = E[0, 1] * f[0] + E[1, 1] * f[1] + E[2, 1] * f[2]
    f2 = E[0, 2] * f[0] + E[1, 2] * f[1] + E[2, 2] * f[2]
    out[0], out[1], out[2] = f0, f1, f2
    for r in range(3):
        out[3 + r] = E[0, r] * f[3] + E[1, r] * f[4] + E[2, r] * f[5]
    out[3] += t1 * f2 - t2 * f1
    out[4] += t2 * f0 - t0 * f2
    out[5] += t0 * f1 - t1 * f0


@njit(cache=True, inline="always")
def _rotate_block(E, I, ro, co, T, R):  # noqa: ANN001, ANN201
    """``R = E^T I[ro:ro+3, co:co+3] E`` (``T`` scratch)."""
    for r in range(3):
        i0, i1, i2 = I[ro + r, co], I[ro + r, co + 1], I[ro + r, co + 2]
        for k in range(3):
            T[r, k] = i0 * E[0, k] + i1 * E[1, k] + i2 * E[2, k]
    for r in range(3):
        e0, e1, e2 = E[0, r], E[1, r], E[2, r]
        for k in range(3):
            R[r, k] = e0 * T[0, k] + e1 * T[1, k] + e2 * T[2, k]


@njit(cache=True, inline="always")
def _inertia_to_parent(mprm, i, E, I, out, W):  # noqa: ANN001, ANN201
    """``out += X_i^T I X_i`` for a symmetric 6x6 ``I = [[A, B], [B^T, C]]`` (``W (5, 3, 3)``
    scratch): with ``A1 = E^T A E`` (and ``B1``, ``C1``) and ``P = B1 - A1 [t]x`` it is
    ``[[A1, P], [P^T, C1 - B1^T [t]x + [t]x P]]``."""
    o = HEADER + JOINT * i
    t0, t1, t2 = mprm[o + 10], mprm[o + 11], mprm[o + 12]
    A1, B1, C1, P, T = W[0], W[1], W[2], W[3], W[4]
    _rotate_block(E, I, 0, 0, T, A1)
    _rotate_block(E, I, 0, 3, T, B1)
    _rotate_block(E, I, 3, 3, T, C1)
    for r in range(3):  # P = B1 - A1 [t]x; row r of A1 [t]x is (A1[r] x t)... written out
        a0, a1, a2 = A1[r, 0], A1[r, 1], A1[r, 2]
        P[r, 0] = B1[r, 0] - (a1 * t2 - a2 * t1)
        P[r, 1] = B1[r, 1] - (a2 * t0 - a0 * t2)
        P[r, 2] = B1[r, 2] - (a0 * t1 - a1 * t0)
    for r in range(3):
        for k in range(3):
            out[r, k] += A1[r, k]
            out[r, 3 + k] += P[r, k]
            out[3 + k, r] += P[r, k]
    for k in range(3):
        # column k of [t]x P is t x P[:, k]; row k of B1^T [t]x is B1[:, k] x t... both written out
        p0, p1, p2 = P[0, k], P[1, k], P[2, k]
        tp0, tp1, tp2 = t1 * p2 - t2 * p1, t2 * p0 - t0 * p2, t0 * p1 - t1 * p0
        out[3, 3 + k] += C1[0, k] + tp0
        out[4, 3 + k] += C1[1, k] + tp1
        out[5, 3 + k] += C1[2, k] + tp2
        b0, b1, b2 = B1[0, k], B1[1, k], B1[2, k]
        out[3 + k, 3] -= b1 * t2 - b2 * t1
        out[3 + k, 4] -= b2 * t0 - b0 * t2
        out[3 + k, 5] -= b0 * t1 - b1 * t0


@njit(cache=True, inline="always")
def _cross_motion(v, m, out):  # noqa: ANN001, ANN201
    """``v x m`` for motion vectors ``[lin; ang]``."""
    out[0] = v[4] * m[2] - v[5] * m[1] + v[1] * m[5] - v[2] * m[4]
    out[1] = v[5] * m[0] - v[3] * m[2] + v[2] * m[3] - v[0] * m[5]
    out[2] = v[3] * m[1] - v[4] * m[0] + v[0] * m[4] - v[1] * m[3]
    out[3] = v[4] * m[5] - v[5] * m[4]
    out[4] = v[5] * m[3] - v[3] * m[5]
    out[5] = v[3] * m[4] - v[4] * m[3]


@njit(cache=True, inline="always")
def _cross_force(v, f, out):  # noqa: ANN001, ANN201
    """``v x* f`` for a motion ``v`` and a force ``f = [f; n]``."""
    out[0] = v[4] * f[2] - v[5] * f[1]
    out[1] = v[5] * f[0] - v[3] * f[2]
    out[2] = v[3] * f[1] - v[4] * f[0]
    out[3] = v[4] * f[5] - v[5] * f[4] + v[1] * f[2] - v[2] * f[1]
    out[4] = v[5] * f[3] - v[3] * f[5] + v[2] * f[0] - v[0] * f[2]
    out[5] = v[3] * f[4] - v[4] * f[3] + v[0] * f[1] - v[1] * f[0]


@njit(cache=True, inline="always")
def _friction(mprm, n, dq, i):  # noqa: ANN001, ANN201
    """Viscous plus Coulomb friction torque of joint ``i``: ``F_d dq + F_c tanh(dq / eps)``."""
    a0 = HEADER + JOINT * n
    return mprm[a0 + n + i] * dq[i] + mprm[a0 + 2 * n + i] * math.tanh(dq[i] / mprm[1])


@njit(cache=True, inline="always")
def _velocities(mprm, q, dq, ddq, E, v, a, c, with_acc):  # noqa: ANN001, ANN201
    """Forward pass: rotations ``E``, body velocities ``v``, the velocity-product accelerations
    ``c = v x S dq`` and (``with_acc``) the body accelerations ``a`` for ``ddq``, gravity as the
    base's upward acceleration."""
    n = q.shape[0]
    for i in range(n):
        o = HEADER + JOINT * i
        par = int(mprm[o])
        _rotation(mprm, i, q[i], E[i])
        if par >= 0:
            _motion_to_child(mprm, i, E[i], v[par], v[i])
        else:
            for r in range(6):
                v[i, r] = 0.0
        s0, s1, s2 = mprm[o + 13] * dq[i], mprm[o + 14] * dq[i], mprm[o + 15] * dq[i]
        v[i, 3] += s0
        v[i, 4] += s1
        v[i, 5] += s2
        # c = v x [0; s]: lin = v_lin x s, ang = w x s
        c[i, 0] = v[i, 1] * s2 - v[i, 2] * s1
        c[i, 1] = v[i, 2] * s0 - v[i, 0] * s2
        c[i, 2] = v[i, 0] * s1 - v[i, 1] * s0
        c[i, 3] = v[i, 4] * s2 - v[i, 5] * s1
        c[i, 4] = v[i, 5] * s0 - v[i, 3] * s2
        c[i, 5] = v[i, 3] * s1 - v[i, 4] * s0
        if with_acc:
            if par >= 0:
                _motion_to_child(mprm, i, E[i], a[par], a[i])
            else:  # X_i [-g; 0] = [E (-g); 0]
                g0, g1, g2 = -mprm[2], -mprm[3], -mprm[4]
                for r in range(3):
                    a[i, r] = E[i, r, 0] * g0 + E[i, r, 1] * g1 + E[i, r, 2] * g2
                    a[i, 3 + r] = 0.0
            for r in range(6):
                a[i, r] += c[i, r]
            for k in range(3):
                a[i, 3 + k] += mprm[o + 13 + k] * ddq[i]


# -- the algorithms ----------------------------------------------------------------------------------
@njit(cache=True)
def forward_dynamics_kernel(mprm, q, dq, tau, ddq):  # noqa: ANN001, ANN201
    """``ddq`` for the torque ``tau`` (ABA); twin of ``PinocchioArm.forward_dynamics``."""
    n = q.shape[0]
    a0 = HEADER + JOINT * n
    # one allocation a call (this runs eight times a sample), cut into views
    buf = np.empty(n * (9 + 36 + 6 * 5 + 2) + 36 + 45 + 12)
    E = buf[: 9 * n].reshape((n, 3, 3))
    IA = buf[9 * n: 45 * n].reshape((n, 6, 6))
    o1 = 45 * n
    v = buf[o1: o1 + 6 * n].reshape((n, 6))
    c = buf[o1 + 6 * n: o1 + 12 * n].reshape((n, 6))
    pA = buf[o1 + 12 * n: o1 + 18 * n].reshape((n, 6))
    U = buf[o1 + 18 * n: o1 + 24 * n].reshape((n, 6))
    a = buf[o1 + 24 * n: o1 + 30 * n].reshape((n, 6))
    o2 = o1 + 30 * n
    D, u = buf[o2: o2 + n], buf[o2 + n: o2 + 2 * n]
    o3 = o2 + 2 * n
    Ia = buf[o3: o3 + 36].reshape((6, 6))
    W = buf[o3 + 36: o3 + 81].reshape((5, 3, 3))
    tmp, tmp2 = buf[o3 + 81: o3 + 87], buf[o3 + 87: o3 + 93]
    _velocities(mprm, q, dq, dq, E, v, a, c, False)
    for i in range(n):
        o = HEADER + JOINT * i
        for r in range(6):
            for k in range(6):
                IA[i, r, k] = mprm[o + 16 + 6 * r + k]
        for r in range(6):
            acc = 0.0
            for k in range(6):
                acc += IA[i, r, k] * v[i, k]
            tmp[r] = acc
        _cross_force(v[i], tmp, pA[i])
    for i in range(n - 1, -1, -1):
        o = HEADER + JOINT * i
        par = int(mprm[o])
        s0, s1, s2 = mprm[o + 13], mprm[o + 14], mprm[o + 15]
        for r in range(6):
            U[i, r] = IA[i, r, 3] * s0 + IA[i, r, 4] * s1 + IA[i, r, 5] * s2
        Di = mprm[a0 + i] + s0 * U[i, 3] + s1 * U[i, 4] + s2 * U[i, 5]
        ui = tau[i] - _friction(mprm, n, dq, i) - (s0 * pA[i, 3] + s1 * pA[i, 4] + s2 * pA[i, 5])
        D[i], u[i] = Di, ui
        if par >= 0:
            # I^a = I^A - U U^T / D; p^a = p^A + I^a c + U u / D; both to the parent
            inv = 1.0 / Di
            for r in range(6):
                Ur = U[i, r] * inv
                for k in range(6):
                    Ia[r, k] = IA[i, r, k] - Ur * U[i, k]
            for r in range(6):
                acc = pA[i, r] + U[i, r] * ui * inv
                for k in range(6):
                    acc += Ia[r, k] * c[i, k]
                tmp[r] = acc
            _force_to_parent(mprm, i, E[i], tmp, tmp2)
            for r in range(6):
                pA[par, r] += tmp2[r]
            _inertia_to_parent(mprm, i, E[i], Ia, IA[par], W)
    for i in range(n):
        o = HEADER + JOINT * i
        par = int(mprm[o])
        if par >= 0:
            _motion_to_child(mprm, i, E[i], a[par], a[i])
        else:
            g0, g1, g2 = -mprm[2], -mprm[3], -mprm[4]
            for r in range(3):
                a[i, r] = E[i, r, 0] * g0 + E[i, r, 1] * g1 + E[i, r, 2] * g2
                a[i, 3 + r] = 0.0
        acc = u[i]
        for r in range(6):
            a[i, r] += c[i, r]
            acc -= U[i, r] * a[i, r]
        ddq[i] = acc / D[i]
        for k in range(3):
            a[i, 3 + k] += mprm[o + 13 + k] * ddq[i]


@njit(cache=True)
def mass_matrix_kernel(mprm, q, M):  # noqa: ANN001, ANN201
    """``M(q)`` with the armature on its diagonal (CRBA); twin of ``PinocchioArm.mass_matrix``."""
    n = q.shape[0]
    a0 = HEADER + JOINT * n
    buf = np.empty(n * (9 + 36) + 45 + 12)
    E = buf[: 9 * n].reshape((n, 3, 3))
    Ic = buf[9 * n: 45 * n].reshape((n, 6, 6))
    W = buf[45 * n: 45 * n + 45].reshape((5, 3, 3))
    F, G = buf[45 * n + 45: 45 * n + 51], buf[45 * n + 51: 45 * n + 57]
    for i in range(n):
        o = HEADER + JOINT * i
        _rotation(mprm, i, q[i], E[i])
        for r in range(6):
            for k in range(6):
                Ic[i, r, k] = mprm[o + 16 + 6 * r + k]
    for i in range(n - 1, -1, -1):
        par = int(mprm[HEADER + JOINT * i])
        if par >= 0:
            _inertia_to_parent(mprm, i, E[i], Ic[i], Ic[par], W)
    for i in range(n):
        o = HEADER + JOINT * i
        s0, s1, s2 = mprm[o + 13], mprm[o + 14], mprm[o + 15]
        for r in range(6):
            F[r] = Ic[i, r, 3] * s0 + Ic[i, r, 4] * s1 + Ic[i, r, 5] * s2
        M[i, i] = mprm[a0 + i] + s0 * F[3] + s1 * F[4] + s2 * F[5]
        j = i
        while int(mprm[HEADER + JOINT * j]) >= 0:
            _force_to_parent(mprm, j, E[j], F, G)
            F[:] = G
            j = int(mprm[HEADER + JOINT * j])
            oj = HEADER + JOINT * j
            val = mprm[oj + 13] * F[3] + mprm[oj + 14] * F[4] + mprm[oj + 15] * F[5]
            M[i, j] = val
            M[j, i] = val


@njit(cache=True, inline="always")
def _body_regressor(v, a, A):  # noqa: ANN001, ANN201
    """``A (6, 10)`` with ``I a + v x* (I v) = A phi`` for the dynamic parameters
    ``phi = [m, h, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (``h = m c``, ``I`` at the origin)."""
    vl0, vl1, vl2, w0, w1, w2 = v[0], v[1], v[2], v[3], v[4], v[5]
    al0, al1, al2, aw0, aw1, aw2 = a[0], a[1], a[2], a[3], a[4], a[5]
    for r in range(6):
        for k in range(10):
            A[r, k] = 0.0
    # m: [a_lin + w x v_lin; 0]
    A[0, 0] = al0 + w1 * vl2 - w2 * vl1
    A[1, 0] = al1 + w2 * vl0 - w0 * vl2
    A[2, 0] = al2 + w0 * vl1 - w1 * vl0
    # h = e_k: lin = a_w x e_k - w x (e_k x w); ang = e_k x a_lin + w x (e_k x v_lin) - v_lin x (e_k x w)
    for k in range(3):
        e0, e1, e2 = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
        u0, u1, u2 = e1 * w2 - e2 * w1, e2 * w0 - e0 * w2, e0 * w1 - e1 * w0  # e x w
        A[0, 1 + k] = (aw1 * e2 - aw2 * e1) - (w1 * u2 - w2 * u1)
        A[1, 1 + k] = (aw2 * e0 - aw0 * e2) - (w2 * u0 - w0 * u2)
        A[2, 1 + k] = (aw0 * e1 - aw1 * e0) - (w0 * u1 - w1 * u0)
        x0, x1, x2 = e1 * vl2 - e2 * vl1, e2 * vl0 - e0 * vl2, e0 * vl1 - e1 * vl0  # e x v_lin
        A[3, 1 + k] = (e1 * al2 - e2 * al1) + (w1 * x2 - w2 * x1) - (vl1 * u2 - vl2 * u1)
        A[4, 1 + k] = (e2 * al0 - e0 * al2) + (w2 * x0 - w0 * x2) - (vl2 * u0 - vl0 * u2)
        A[5, 1 + k] = (e0 * al1 - e1 * al0) + (w0 * x1 - w1 * x0) - (vl0 * u1 - vl1 * u0)
    # inertia entries S: ang = S a_w + w x (S w), S the symmetric basis of xx, xy, yy, xz, yz, zz
    for k in range(6):
        if k == 0:
            sa0, sa1, sa2, sw0, sw1, sw2 = aw0, 0.0, 0.0, w0, 0.0, 0.0
        elif k == 1:
            sa0, sa1, sa2, sw0, sw1, sw2 = aw1, aw0, 0.0, w1, w0, 0.0
        elif k == 2:
            sa0, sa1, sa2, sw0, sw1, sw2 = 0.0, aw1, 0.0, 0.0, w1, 0.0
        elif k == 3:
            sa0, sa1, sa2, sw0, sw1, sw2 = aw2, 0.0, aw0, w2, 0.0, w0
        elif k == 4:
            sa0, sa1, sa2, sw0, sw1, sw2 = 0.0, aw2, aw1, 0.0, w2, w1
        else:
            sa0, sa1, sa2, sw0, sw1, sw2 = 0.0, 0.0, aw2, 0.0, 0.0, w2
        A[3, 4 + k] = sa0 + w1 * sw2 - w2 * sw1
        A[4, 4 + k] = sa1 + w2 * sw0 - w0 * sw2
        A[5, 4 + k] = sa2 + w0 * sw1 - w1 * sw0


@njit(cache=True)
def physical_regressor_kernel(mprm, q, dq, ddq, W):  # noqa: ANN001, ANN201
    """Pinocchio's joint-torque regressor (``n x 10 n``, link parameters only) into ``W``.

    Column block ``j`` of row ``i`` is ``S_i^T X_{i<-j}^* A_j = (X_{j<-i} S_i)^T A_j``: joint
    ``i``'s axis carried down to each body ``j`` it moves, dotted with the body regressor."""
    n = q.shape[0]
    buf = np.empty(n * (9 + 18 + 6 + 60) + 6)
    E = buf[: 9 * n].reshape((n, 3, 3))
    v = buf[9 * n: 15 * n].reshape((n, 6))
    a = buf[15 * n: 21 * n].reshape((n, 6))
    c = buf[21 * n: 27 * n].reshape((n, 6))
    sv = buf[27 * n: 33 * n].reshape((n, 6))
    A = buf[33 * n: 93 * n].reshape((n, 6, 10))
    inside = np.zeros(n, np.bool_)
    _velocities(mprm, q, dq, ddq, E, v, a, c, True)
    for j in range(n):
        _body_regressor(v[j], a[j], A[j])
    for i in range(n):
        for j in range(10 * n):
            W[i, j] = 0.0
    for i in range(n):
        o = HEADER + JOINT * i
        for r in range(3):
            sv[i, r] = 0.0
            sv[i, 3 + r] = mprm[o + 13 + r]
        inside[:] = False
        inside[i] = True
        for j in range(i, n):
            if j > i:
                par = int(mprm[HEADER + JOINT * j])
                if par < i or not inside[par]:
                    continue
                inside[j] = True
                _motion_to_child(mprm, j, E[j], sv[par], sv[j])
            for k in range(10):
                acc = 0.0
                for r in range(6):
                    acc += sv[j, r] * A[j, r, k]
                W[i, 10 * j + k] = acc


@njit(cache=True)
def regressor_kernel(mprm, q, dq, ddq, Y):  # noqa: ANN001, ANN201
    """Base-parameter regressor ``Y_b (n, p)``; twin of ``PinocchioArm.regressor``."""
    n = q.shape[0]
    nc, nx = int(mprm[5]), int(mprm[6])
    W = np.empty((n, 10 * n))
    physical_regressor_kernel(mprm, q, dq, ddq, W)
    g0 = HEADER + JOINT * n + 3 * n
    for i in range(n):
        for j in range(Y.shape[1]):
            Y[i, j] = 0.0
    for m in range(nc):
        pos, col = int(mprm[g0 + m]), int(mprm[g0 + nc + m])
        for i in range(n):
            Y[i, pos] = W[i, col]
    x0 = g0 + 2 * nc
    for m in range(nx):
        pos, joint, kind = int(mprm[x0 + m]), int(mprm[x0 + nx + m]), int(mprm[x0 + 2 * nx + m])
        if kind == VISCOUS:
            Y[joint, pos] = dq[joint]
        elif kind == ARMATURE:
            Y[joint, pos] = ddq[joint]
        else:
            Y[joint, pos] = math.tanh(dq[joint] / mprm[1])


@njit(cache=True)
def regressor_dot_kernel(mprm, q, dq, ddq, dddq, D):  # noqa: ANN001, ANN201
    """``dY_b/dt`` along a motion with jerk ``dddq``: the fourth-order central difference of
    :meth:`~blfcontrol.models.base.RobotModel.regressor_dot` (same step), on the kernel above."""
    h = 1e-4
    n, p = D.shape
    Y = np.empty((n, p))
    qs, vs, acc = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        for j in range(p):
            D[i, j] = 0.0
    for s, w in ((h, 8.0), (-h, -8.0), (2 * h, -1.0), (-2 * h, 1.0)):
        for i in range(n):
            qs[i] = q[i] + s * dq[i]
            vs[i] = dq[i] + s * ddq[i]
            acc[i] = ddq[i] + s * dddq[i]
        regressor_kernel(mprm, qs, vs, acc, Y)
        for i in range(n):
            for j in range(p):
                D[i, j] += w * Y[i, j]
    for i in range(n):
        for j in range(p):
            D[i, j] /= 12.0 * h
