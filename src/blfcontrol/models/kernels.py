"""Compiled forms of the robot models, behind one dispatch by ``RobotModel.kernel``.

A model with a compiled form sets the class attribute ``kernel`` to its id here and writes its
kernels in its own module (``regressor``, ``regressor_dot``, ``forward_dynamics``,
``mass_matrix``; see :mod:`blfcontrol.models.two_link`). Models without one (a URDF arm, whose
dynamics are Pinocchio's C++) still run everywhere: their runs take the reference path, and their
real-time step gets ``Y_d`` from the model and runs the rest compiled.

Adding a compiled model: its kernels in its module, one id and one branch per function here.
"""

from __future__ import annotations

from numba import njit

from . import two_link

__all__ = ["TWO_LINK", "forward_dynamics", "mass_matrix", "regressor", "regressor_dot"]

TWO_LINK = 0
assert two_link.TwoLinkArm.kernel == TWO_LINK


@njit(cache=True, inline="always")
def regressor(kind, q, dq, ddq, Y):  # noqa: ANN001, ANN201
    """``Y(q, dq, ddq)`` of Eq. (prop5) into ``Y (n, p)``."""
    two_link.regressor_kernel(q, dq, ddq, Y)


@njit(cache=True, inline="always")
def regressor_dot(kind, q, dq, ddq, dddq, D):  # noqa: ANN001, ANN201
    """``dY/dt`` along a motion with jerk ``dddq`` into ``D (n, p)``."""
    two_link.regressor_dot_kernel(q, dq, ddq, dddq, D)


@njit(cache=True, inline="always")
def forward_dynamics(kind, theta, q, dq, tau, ddq):  # noqa: ANN001, ANN201
    """``ddq`` of Eq. (model) for the parameters ``theta`` and torque ``tau``."""
    two_link.forward_dynamics_kernel(theta, q, dq, tau, ddq)


@njit(cache=True, inline="always")
def mass_matrix(kind, theta, q, M):  # noqa: ANN001, ANN201
    """``M(q)`` of Eq. (model) into ``M (n, n)``."""
    two_link.mass_matrix_kernel(theta, q, M)
