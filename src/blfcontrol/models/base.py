"""The robot-dynamics protocol of Eq. (model) and Property 5.

A :class:`RobotModel` describes an ``n``-joint revolute manipulator

    M(q) ddq + V_m(q, dq) dq + G(q) + F_d dq = tau,                       Eq. (model)

together with a linear parameterisation ``Y(q, dq, ddq) theta`` of its left-hand side,
Eq. (prop5). The same object serves as the plant (with its true ``theta``) and, through
:meth:`RobotModel.regressor`, as the controller's model structure (which never sees ``theta``).

Shapes: ``q, dq, ddq: (n,)``; ``mass_matrix: (n, n)``; ``regressor: (n, p)``; ``theta: (p,)``.
Along a run, :meth:`RobotModel.mass_matrix_rows` and :meth:`RobotModel.regressor_rows` take
``(N, n)`` rows and give ``(N, n, n)`` and ``(N, n, p)`` (one row at a time unless the model's
own forms broadcast over leading axes, as the two-link arm's do: :func:`matrix_of`).
Units: rad, rad/s, rad/s^2, N*m.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["RobotModel", "matrix_of"]


def matrix_of(rows: list[list[object]], shape: tuple[int, ...]) -> FloatArray:
    """The matrix whose entries are ``rows`` (numbers, or arrays of ``shape``: the leading axes of
    a run's rows), shape ``shape + (len(rows), len(rows[0]))``; each entry written once by the
    model, whether it is evaluated at one instant (``shape == ()``) or at every row."""
    if shape == ():
        return np.array(rows, dtype=float)
    out = np.empty((*shape, len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            out[..., i, j] = v
    return out


class RobotModel(ABC):
    """Abstract robot model: dynamics terms of Eq. (model) and the regressor of Eq. (prop5)."""

    #: Id of the model's compiled form in :mod:`blfcontrol.models.kernels` (``None``: NumPy or
    #: C++ only; runs with it take the reference path).
    kernel: ClassVar[int | None] = None

    def kernel_params(self) -> FloatArray:
        """What the compiled form reads (``mprm`` in :mod:`blfcontrol.models.kernels`): by
        default the parameters ``theta``; a payload change replaces them."""
        return np.asarray(self.theta, dtype=float)

    def position_limits(self) -> tuple[FloatArray, FloatArray]:
        """Joint position limits ``(q_min, q_max)`` in rad, ``(n,)`` each; ``-inf``/``inf`` where
        a joint has none (the default: the model states no limits)."""
        return np.full(self.n, -np.inf), np.full(self.n, np.inf)

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @property
    @abstractmethod
    def p(self) -> int:
        """Number of parameters in ``theta``."""

    @property
    @abstractmethod
    def theta(self) -> FloatArray:
        """True parameter vector ``theta``, shape ``(p,)``, of Eq. (prop5)."""

    @property
    @abstractmethod
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the entries of ``theta`` (for tables and figures)."""

    @abstractmethod
    def with_theta(self, theta: FloatArray) -> RobotModel:
        """Return the same robot with parameter vector ``theta`` (e.g. after a payload change)."""

    @abstractmethod
    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """Inertia matrix ``M(q)``, shape ``(n, n)``; Property 1, Eq. (prop1)."""

    @abstractmethod
    def coriolis(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """Centripetal-Coriolis matrix ``V_m(q, dq)``, shape ``(n, n)``, of Eq. (model).

        It satisfies Property 2, Eq. (prop2): ``dM/dt - 2 V_m`` is skew-symmetric, and
        Property 3, Eq. (prop3): ``V_m(q, a) b = V_m(q, b) a``.
        """

    @abstractmethod
    def gravity(self, q: FloatArray) -> FloatArray:
        """Gravity torque ``G(q)``, shape ``(n,)``."""

    @abstractmethod
    def friction(self, dq: FloatArray) -> FloatArray:
        """Viscous friction torque ``F_d dq``, shape ``(n,)``."""

    @abstractmethod
    def regressor(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """Regression matrix ``Y(q, dq, ddq)``, shape ``(n, p)``, Eq. (prop5)."""

    def mass_matrix_rows(self, q: FloatArray) -> FloatArray:
        """:meth:`mass_matrix` at every row of ``q (N, n)``: ``(N, n, n)`` (one row at a time here;
        a model whose form broadcasts over leading axes overrides this with it)."""
        return np.array([self.mass_matrix(row) for row in q]).reshape(q.shape[0], self.n, self.n)

    def regressor_rows(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """:meth:`regressor` at every row of ``(N, n)`` inputs: ``(N, n, p)`` (one row at a time
        here; a model whose form broadcasts over leading axes overrides this with it)."""
        return np.array([self.regressor(a, b, c) for a, b, c in zip(q, dq, ddq)]).reshape(q.shape[0], self.n, self.p)

    def regressor_dot(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray, dddq: FloatArray
    ) -> FloatArray:
        """Time derivative of ``Y(q(t), dq(t), ddq(t))`` along a motion, shape ``(n, p)``.

        The velocity-free update law, Eq. (hattheta), needs ``dY_d/dt``, which follows from the
        desired trajectory's first three derivatives. This default takes a fourth-order central
        difference of the directional derivative (step 1e-4 in the curve parameter, truncation
        error about 1e-16 relative); closed-form models override it with the exact expression.
        """
        h = 1e-4

        def y(s: float) -> FloatArray:
            return self.regressor(q + s * dq, dq + s * ddq, ddq + s * dddq)

        return (8.0 * (y(h) - y(-h)) - (y(2 * h) - y(-2 * h))) / (12.0 * h)

    def inverse_dynamics(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """Left-hand side of Eq. (model): ``M ddq + V_m dq + G + F_d dq``, shape ``(n,)``."""
        return (
            self.mass_matrix(q) @ ddq
            + self.coriolis(q, dq) @ dq
            + self.gravity(q)
            + self.friction(dq)
        )

    def forward_dynamics(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        """Joint acceleration from Eq. (model): ``M^-1 (tau - V_m dq - G - F_d dq)``."""
        rhs = tau - self.coriolis(q, dq) @ dq - self.gravity(q) - self.friction(dq)
        return np.linalg.solve(self.mass_matrix(q), rhs)
