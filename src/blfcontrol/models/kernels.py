"""Compiled forms of the robot models, behind one dispatch by ``RobotModel.kernel``.

A model with a compiled form sets the class attribute ``kernel`` to its id here, writes its
kernels in its own module (``regressor``, ``regressor_dot``, ``forward_dynamics``,
``mass_matrix``; see :mod:`blfcontrol.models.two_link`) and gives the packed parameters they read
with ``kernel_params()`` (``mprm`` below: the two-link arm's ``theta``; a URDF arm's packed tree,
:mod:`blfcontrol.models.tree`). Models without one still run everywhere: their runs take the
reference path, and their real-time step gets ``Y_d`` from the model and runs the rest compiled.

Adding a compiled model: its kernels in its module, one id and one branch per function here.

The compiled loops take the model as :func:`loop_model` gives it: ``None`` for the two-link arm,
the id for a tree. ``None`` is a type of its own to Numba, so the ``kind is None`` branches below
are decided when a loop is compiled, not when it runs: a two-link run compiles none of the
rigid-body tree's code (measured: ~20 s of the continuous run's first compile, ~30 s of the
sampled run's), and a URDF run none of the two-link arm's.

The arguments reach the tree's kernels as plain arrays (``x[:]``, ``Y[:, 0:]``): a record's field
has a type of its own shape, and without this every record size would compile the whole
rigid-body code again.
"""

from __future__ import annotations

from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import njit

from . import tree, two_link

__all__ = ["TWO_LINK", "URDF", "forward_dynamics", "loop_model", "mass_matrix", "regressor", "regressor_dot"]

TWO_LINK = 0
URDF = 1
#: Every model id the compiled loops know.
MODEL_KERNELS = (TWO_LINK, URDF)
assert two_link.TwoLinkArm.kernel == TWO_LINK


def loop_model(kind: int | None) -> int | None:
    """The model argument of the compiled loops for a model of kernel id ``kind``
    (``RobotModel.kernel``): ``None`` for the two-link arm, ``kind`` for a tree (see the module
    text). A model without a compiled form (``kind`` ``None``) is ``None`` too: the loops that
    take one (the real-time step) do not compute its ``Y_d``, so what they compile is the least."""
    return None if kind is None or kind == TWO_LINK else int(kind)


@njit(cache=True, inline="always")
def regressor(kind, mprm, q, dq, ddq, Y):  # noqa: ANN001, ANN201
    """``Y(q, dq, ddq)`` of Eq. (prop5) into ``Y (n, p)``."""
    if kind is None:  # the two-link arm (see loop_model)
        two_link.regressor_kernel(q, dq, ddq, Y)
    else:
        tree.regressor_kernel(mprm[:], q[:], dq[:], ddq[:], Y[:, 0:])


@njit(cache=True, inline="always")
def regressor_dot(kind, mprm, q, dq, ddq, dddq, D):  # noqa: ANN001, ANN201
    """``dY/dt`` along a motion with jerk ``dddq`` into ``D (n, p)``."""
    if kind is None:  # the two-link arm (see loop_model)
        two_link.regressor_dot_kernel(q, dq, ddq, dddq, D)
    else:
        tree.regressor_dot_kernel(mprm[:], q[:], dq[:], ddq[:], dddq[:], D[:, 0:])


@njit(cache=True, inline="always")
def forward_dynamics(kind, mprm, q, dq, tau, ddq):  # noqa: ANN001, ANN201
    """``ddq`` of Eq. (model) for the model parameters ``mprm`` and torque ``tau``."""
    if kind is None:  # the two-link arm (see loop_model)
        two_link.forward_dynamics_kernel(mprm, q, dq, tau, ddq)
    else:
        tree.forward_dynamics_kernel(mprm[:], q[:], dq[:], tau[:], ddq[:])


@njit(cache=True, inline="always")
def mass_matrix(kind, mprm, q, M):  # noqa: ANN001, ANN201
    """``M(q)`` of Eq. (model) into ``M (n, n)``."""
    if kind is None:  # the two-link arm (see loop_model)
        two_link.mass_matrix_kernel(mprm, q, M)
    else:
        tree.mass_matrix_kernel(mprm[:], q[:], M[:, 0:])
