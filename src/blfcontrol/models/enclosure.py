"""Rigorous enclosures of a robot model's inertia matrix over boxes of postures.

``M(q)`` for every ``q`` in a box ``[q_lo, q_hi]`` is enclosed by evaluating the model's own
compiled kernel (:func:`~blfcontrol.models.tree.mass_matrix_kernel`, or the two-link arm's
:func:`~blfcontrol.models.two_link.mass_entries`) in affine arithmetic (:class:`Affine`) whose
numbers are *balls*: python-flint's ``arb`` (midpoint, radius), whose every operation, ``sin``
and ``cos`` included, returns a ball that contains every result of its operands' points,
rounding included. The kernel is not written again: its Python
source (Numba's ``py_func``) is run with ``math`` and ``np.empty`` bound to ball versions, so the
enclosure follows the equations the tests hold to Pinocchio. The model's parameters (the packed
doubles) are the model, and are taken as exact.

A box's affine matrix then bounds the smallest eigenvalue of every ``M(q)`` in it
(:func:`lambda_min_lower`; the largest as that of ``-M``). Where the affine form's remainders are
too wide (a long chain multiplies its radii), :func:`taylor_mass_matrix` gives the same kind of
forms from ``M``'s value and first derivatives at the box's centre and its second derivatives'
bounds over the box (Taylor's theorem), and :func:`lambda_min_lower` with ``vertices`` bounds it
from the box's vertices in the angles with the largest terms (positive definite matrices form a
convex cone). This is what
:func:`blfcontrol.conditions.proven_inertia_bounds` branches and bounds over the region
Theorem 1 needs. Written here because no library encloses a rigid-body algorithm over a box:
Pinocchio and MuJoCo evaluate points, and interval libraries evaluate the expressions they are given.
"""

from __future__ import annotations

import math
import types
from functools import cache
from typing import Any

import numpy as np

__all__ = ["Affine", "Jet", "affine_mass_matrix", "ball_mass_matrix", "gravity_jacobian_jets", "have_balls",
           "lambda_min_lower", "mass_matrix_jets", "box_constants", "ZETAS", "smear", "centres", "taylor_mass_matrix",
           "second_derivative_bounds"]


def have_balls() -> bool:
    """Whether python-flint (the ball arithmetic) is installed."""
    try:
        import flint  # noqa: F401
    except ImportError:
        return False
    return True


@cache
def _arb() -> type:
    """python-flint's ball type."""
    return _flint().arb


def _flint() -> Any:  # noqa: ANN401
    try:
        import flint
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        from ..errors import ConfigurationError

        raise ConfigurationError("proven bounds need python-flint (ball arithmetic): pip install python-flint") from exc
    return flint


class Affine:
    """An affine form ``c + sum_k a_k eps_k + [-e, e]`` over the box's normalized angles
    ``eps_k = (q_k - mid_k) / rad_k`` in ``[-1, 1]`` (affine arithmetic): ``c``, ``a_k`` balls,
    ``e >= 0`` a ball bounding what is not linear. Each operation returns a form that contains
    its operands' every value (products and ``cos``/``sin`` put their second-order terms in ``e``:
    Taylor's remainder, ``|cos''|, |sin''| <= 1``). Unlike plain balls it keeps what the entries
    of ``M(q)`` share through the joint angles (``cos q_k`` and ``sin q_k`` vary together), so an
    entry's width over a box of width ``w`` is its first-order variation plus ``O(w^2)``; a ball
    evaluation widens by ``O(w)`` times the length of the kinematic chain (measured on the Panda
    at ``w = 0.1`` rad: entries 1.5 kg m^2 wide, against its ``lambda_min = 0.006``)."""

    __slots__ = ("_r", "a", "c", "e")

    def __init__(self, c: Any, a: list, e: Any) -> None:  # noqa: ANN401
        # a double's arithmetic rounds without enclosing its error: the centre and remainder are
        # balls (a double made one, exactly); so are the coefficients of every form an operation
        # makes from balls, except those exactly zero (an angle the entry does not reach yet), which
        # every operation keeps exact. The box's angles are made of balls; lambda_min_lower makes
        # balls of the coefficients of any form it is given (Affine.balls).
        if type(c) is float:
            c = _arb()(c)
        if type(e) is float:
            e = _arb()(e)
        self.c, self.a, self.e, self._r = c, a, e, None

    def balls(self) -> Affine:
        """The same form with its nonzero double coefficients made balls (exactly)."""
        arb = _arb()
        return Affine(self.c, [arb(x) if type(x) is float and x != 0.0 else x for x in self.a], self.e)

    @staticmethod
    def _lift(x: Any, like: Affine) -> Affine:  # noqa: ANN401
        return x if isinstance(x, Affine) else Affine(x, [0.0] * len(like.a), 0.0)

    def radius(self) -> Any:  # noqa: ANN401
        """A ball bounding ``|sum_k a_k eps_k| + e``."""
        if self._r is None:  # (computed once: products need their operands' radii)
            self._r = sum((abs(v) for v in self.a), self.e)
        return self._r

    def ball(self) -> Any:  # noqa: ANN401
        """The ball that contains every value of the form."""
        arb = _flint().arb
        r = _up(self.radius())
        c = self.c if isinstance(self.c, arb) else arb(self.c)
        return c + arb(0.0, r)

    def __add__(self, o: Any) -> Affine:  # noqa: ANN401
        if type(o) is float and o == 0.0:  # exact (the kernels add many zeros of the model's axes and offsets)
            return self
        o = self._lift(o, self)
        return Affine(self.c + o.c, [x + y for x, y in zip(self.a, o.a)], self.e + o.e)

    __radd__ = __add__

    def __neg__(self) -> Affine:
        return Affine(-self.c, [-x for x in self.a], self.e)

    def __sub__(self, o: Any) -> Affine:  # noqa: ANN401
        return self + (-self._lift(o, self))

    def __rsub__(self, o: Any) -> Affine:  # noqa: ANN401
        return self._lift(o, self) - self

    def __mul__(self, o: Any) -> Affine:  # noqa: ANN401
        if not isinstance(o, Affine):  # a number (exact double or ball)
            if type(o) is float and o == 0.0:  # exactly zero (a model's zero axis component, offset)
                return 0.0
            return Affine(self.c * o, [x * o for x in self.a], self.e * abs(o))
        # (c + L + E)(c' + L' + E') = c c' + c L' + c' L + [L L' + L E' + E L' + E E' + c E' + c' E]
        e = abs(self.c) * o.e + abs(o.c) * self.e + self.radius() * o.radius()
        return Affine(self.c * o.c, [self.c * y + o.c * x for x, y in zip(self.a, o.a)], e)

    __rmul__ = __mul__

    def _taylor(self, f0: Any, f1: Any) -> Affine:  # noqa: ANN401
        """``f(c + d) = f(c) + f'(c) d + R``, ``|R| <= R_d^2 / 2`` for ``f = cos, sin`` (``|f''| <= 1``)."""
        rd = self.radius()
        return Affine(f0, [f1 * x for x in self.a], abs(f1) * self.e + rd * rd * 0.5)


class Jet:
    """A number with its first (and, to ``order`` 2, second) partial derivatives in the joint
    angles: ``v``, ``d = {j: df/dq_j}``, ``h = {(j, l): d2f/dq_j dq_l}`` (``j <= l``), each an
    :class:`Affine` form over a box (or a double), kept sparse (a joint's rotation depends on its
    own angle only). Running a kernel on jets of affine forms (forward-mode differentiation in
    affine arithmetic on balls) encloses the kernel's derivatives for every posture of the box:
    each component is a polynomial in the operands' components (and ``cos``, ``sin`` of the
    angles), which the forms enclose. ``(f g)_j = f g_j + g f_j`` and
    ``(f g)_jl = f g_jl + g f_jl + f_j g_l + f_l g_j``; ``cos``, ``sin`` by the chain rule."""

    __slots__ = ("d", "h", "order", "v")

    def __init__(self, v: Any, d: dict, h: dict, order: int) -> None:  # noqa: ANN401
        self.v, self.d, self.h, self.order = v, d, h, order

    @staticmethod
    def variable(value: Any, j: int, order: int) -> Jet:  # noqa: ANN401
        """The joint angle ``q_j`` at ``value``: ``dq_j/dq_j = 1``."""
        return Jet(value, {j: 1.0}, {}, order)

    def _scaled(self, c: Any) -> Jet:  # noqa: ANN401
        return Jet(self.v * c, {j: x * c for j, x in self.d.items()}, {jl: x * c for jl, x in self.h.items()},
                   self.order)

    def __add__(self, o: Any) -> Jet:  # noqa: ANN401
        if not isinstance(o, Jet):
            if type(o) is float and o == 0.0:  # exact (the kernels add many zeros)
                return self
            return Jet(self.v + o, self.d, self.h, self.order)
        d, h = dict(self.d), dict(self.h)
        for j, x in o.d.items():
            d[j] = d[j] + x if j in d else x
        for jl, x in o.h.items():
            h[jl] = h[jl] + x if jl in h else x
        return Jet(self.v + o.v, d, h, self.order)

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return self._scaled(-1.0)

    def __sub__(self, o: Any) -> Jet:  # noqa: ANN401
        return self + (-o)

    def __rsub__(self, o: Any) -> Jet:  # noqa: ANN401
        return (-self) + o

    def __mul__(self, o: Any) -> Any:  # noqa: ANN401
        if not isinstance(o, Jet):
            if type(o) is float and o == 0.0:  # exactly zero (a model's zero axis component, offset)
                return 0.0
            return self._scaled(o)
        d = {j: x * o.v for j, x in self.d.items()}
        for j, y in o.d.items():
            d[j] = d[j] + self.v * y if j in d else self.v * y
        h: dict = {}
        if self.order > 1:
            for jl, x in self.h.items():
                h[jl] = x * o.v
            for jl, y in o.h.items():
                h[jl] = h[jl] + self.v * y if jl in h else self.v * y
            for j, x in self.d.items():
                for l, y in o.d.items():  # f_j g_l + f_l g_j: each ordered pair once, the diagonal's twice
                    key = (j, l) if j <= l else (l, j)
                    t = x * y if j != l else (x * y) * 2.0
                    h[key] = h[key] + t if key in h else t
        return Jet(self.v * o.v, d, h, self.order)

    __rmul__ = __mul__

    def _chain(self, f0: Any, f1: Any, f2: Any) -> Jet:  # noqa: ANN401
        """``f(self)`` from ``f, f', f''`` at ``self.v``: ``f' x_j`` and ``f' x_jl + f'' x_j x_l``."""
        h: dict = {}
        if self.order > 1:
            h = {jl: f1 * x for jl, x in self.h.items()}
            items = list(self.d.items())
            for a, (j, x) in enumerate(items):
                for l, y in items[a:]:
                    key = (j, l) if j <= l else (l, j)
                    t = f2 * x * y
                    h[key] = h[key] + t if key in h else t
        return Jet(f0, {j: f1 * x for j, x in self.d.items()}, h, self.order)


def _up(x: Any) -> float:  # noqa: ANN401
    """A double at or above the ball ``x``'s upper end."""
    arb = _flint().arb
    up = x.upper() if isinstance(x, arb) else x
    return float(np.nextafter(float(up), np.inf))


class _BallMath:
    """``math`` for the kernels' source: ``cos``, ``sin`` of a ball are balls (rigorous)."""

    def __init__(self, arb: type) -> None:
        self._arb = arb

    def cos(self, x: Any) -> Any:  # noqa: ANN401
        if isinstance(x, Jet):
            return x._chain(self.cos(x.v), -self.sin(x.v), -self.cos(x.v))
        if isinstance(x, Affine):
            c = x.c if isinstance(x.c, self._arb) else self._arb(x.c)
            return x._taylor(c.cos(), -c.sin())
        return x.cos() if isinstance(x, self._arb) else math.cos(x)

    def sin(self, x: Any) -> Any:  # noqa: ANN401
        if isinstance(x, Jet):
            return x._chain(self.sin(x.v), self.cos(x.v), -self.sin(x.v))
        if isinstance(x, Affine):
            c = x.c if isinstance(x.c, self._arb) else self._arb(x.c)
            return x._taylor(c.sin(), c.cos())
        return x.sin() if isinstance(x, self._arb) else math.sin(x)

    def tanh(self, x: Any) -> Any:  # noqa: ANN401 -- the regressor's Coulomb column, at rest (dq = 0 exactly)
        if type(x) is float:
            return math.tanh(x)
        raise TypeError("the ball form of the kernels has tanh of exact doubles only (the regressor at rest)")

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401 -- a function the mass matrix does not call
        raise AttributeError(f"the ball form of the kernels has no math.{name}")


class _BallNumpy:
    """``np`` for the kernels' source: scratch arrays of objects (balls), the rest NumPy's."""

    @staticmethod
    def empty(shape: Any, dtype: Any = None) -> np.ndarray:  # noqa: ANN401, ARG004
        return np.empty(shape, dtype=object)

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401
        return getattr(np, name)


@cache
def _ball_kernel(module_name: str, name: str) -> Any:  # noqa: ANN401
    """The compiled kernel ``name`` of ``module_name`` as plain Python running on balls: its
    ``py_func`` and those of the compiled functions it calls, in a copy of the module's globals
    where ``math`` and ``np`` are the ball versions."""
    import importlib

    arb = _flint().arb
    module = importlib.import_module(module_name)
    g = dict(vars(module))
    for key, obj in vars(module).items():
        py = getattr(obj, "py_func", None)  # a compiled function's source; with NUMBA_DISABLE_JIT=1 the
        if not isinstance(py, types.FunctionType):  # decorators return the plain function itself
            py = obj if isinstance(obj, types.FunctionType) and obj.__module__ == module_name else None
        if py is not None:
            g[key] = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    g["math"], g["np"] = _BallMath(arb), _BallNumpy()
    return g[name]


def _mass_kernel(robot: Any, q: np.ndarray) -> np.ndarray:  # noqa: ANN401
    """``M(q)`` as an object array, the model's own kernel run on the numbers ``q`` (affine forms,
    jets, balls or doubles)."""
    n = q.size
    M = np.empty((n, n), dtype=object)
    from .two_link import TwoLinkArm

    if isinstance(robot, TwoLinkArm):  # mass_entries is plain Python (its compiled twin the same source)
        from .two_link import mass_entries

        p1, p2, p3 = (float(v) for v in robot.theta[:3])
        m11, m12, m22 = mass_entries(p1, p2, p3, _BallMath(_flint().arb).cos(q[1]))
        M[0, 0], M[0, 1], M[1, 0], M[1, 1] = m11, m12, m12, m22
    else:
        _check_kernel(robot)
        _ball_kernel("blfcontrol.models.tree", "mass_matrix_kernel")(_packed(robot), q, M)
    return M


def _check_kernel(robot: Any) -> None:  # noqa: ANN401
    if getattr(robot, "kernel", None) is None or not hasattr(robot, "kernel_params"):
        from ..errors import ConfigurationError

        raise ConfigurationError(f"{type(robot).__name__} has no compiled mass matrix to enclose")


def _packed(robot: Any) -> np.ndarray:  # noqa: ANN401
    """The model's packed doubles as Python floats (exact; a float times a ball is a ball)."""
    return np.array([float(v) for v in robot.kernel_params()], dtype=object)


def _box_numbers(q_lo: np.ndarray, q_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mid, rad)`` doubles with ``[mid - rad, mid + rad]`` holding ``[q_lo, q_hi]`` whatever the
    rounding of ``mid`` (one ulp of each end, outward)."""
    q_lo, q_hi = np.asarray(q_lo, float), np.asarray(q_hi, float)
    mid = 0.5 * (q_lo + q_hi)
    return mid, np.maximum(np.nextafter(q_hi, np.inf) - mid, mid - np.nextafter(q_lo, -np.inf))


def affine_mass_matrix(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray) -> np.ndarray:  # noqa: ANN401
    """An ``(n, n)`` object array of :class:`Affine` forms containing ``M(q)`` for every ``q``
    with ``q_lo <= q <= q_hi`` (``eps_k`` shared by all entries): a URDF arm's (its compiled
    kernel, armature included) or the two-link arm's (Eq. (prop1)'s matrix, ``mass_entries``)."""
    _flint()
    mid, rad = _box_numbers(q_lo, q_hi)
    n = mid.size
    # q_k = mid_k + rad_k eps_k, exactly (both doubles)
    q = np.array([Affine(float(m), [_arb()(float(r)) if j == k else 0.0 for j in range(n)], 0.0)
                  for k, (m, r) in enumerate(zip(mid, rad))], dtype=object)
    return _widened(_mass_kernel(robot, q), n)


def _double(x: Any) -> float:  # noqa: ANN401
    """A ball's midpoint, or a double, as a double."""
    return float(x.mid()) if hasattr(x, "mid") else float(x)


def centres(A: np.ndarray) -> np.ndarray:
    """The doubles at the centres of affine forms ``A`` (their ``c``)."""
    return np.vectorize(lambda v: _double(v.c), otypes=[float])(A)


def _widened(X: np.ndarray, n: int) -> np.ndarray:
    """``X`` (affine forms over ``n`` angles, and exact doubles: an entry no angle reaches, such as
    the last body's own inertia) as affine forms, each widened by ``1e-12`` of the array's largest
    entry. The packed parameters are Pinocchio's model rounded (tree_params' products, ~1e-16
    relative): so widened, the enclosure holds for Pinocchio's model as well (the kernels agree
    with it to 1e-12, tests/test_kernels.py)."""
    arb = _flint().arb
    X = np.vectorize(lambda v: v if isinstance(v, Affine) else Affine(v if isinstance(v, arb) else float(v), [0.0] * n,
                                                                       0.0), otypes=[object])(X)
    slack = 1e-12 * max([abs(_double(v.c)) for v in X.ravel()] + [0.0])
    for v in X.ravel():
        v.e, v._r = v.e + slack, None
    return X


def ball_mass_matrix(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray) -> np.ndarray:  # noqa: ANN401
    """:func:`affine_mass_matrix` as balls (each entry on its own)."""
    return _balls(affine_mass_matrix(robot, q_lo, q_hi))


def _jet_angles(q_lo: np.ndarray, q_hi: np.ndarray | None, order: int) -> tuple[np.ndarray, bool]:
    """The joint angles as jets: of affine forms of the box, or of the doubles ``q_lo`` (a point)."""
    if q_hi is None:
        return np.array([Jet.variable(float(v), k, order) for k, v in enumerate(np.asarray(q_lo, float))],
                        dtype=object), False
    mid, rad = _box_numbers(q_lo, q_hi)
    n = mid.size
    return np.array([Jet.variable(Affine(float(m), [_arb()(float(r)) if j == k else 0.0 for j in range(n)], 0.0), k, order)
                     for k, (m, r) in enumerate(zip(mid, rad))], dtype=object), True


def _jet_parts(X: np.ndarray, n: int, order: int, box: bool, balls: bool = False) -> tuple[np.ndarray, ...]:
    """``X`` (an object array of jets and exact doubles) as its value, first derivatives ``[j, ...]``
    and (``order`` 2) second ``[j, l, ...]``: arrays of affine forms (``box``), each widened by
    ``1e-12`` of its array's largest entry (the packed parameters are Pinocchio's model rounded, as in
    :func:`affine_mass_matrix`), of balls as they are (``balls``: jets of balls at a point), or of
    doubles at a point."""
    zero = _flint().arb(0.0) if box or balls else 0.0

    def part(get: Any) -> np.ndarray:  # noqa: ANN401
        return np.vectorize(lambda v: get(v) if isinstance(v, Jet) else None, otypes=[object])(X)

    val = np.vectorize(lambda v: v.v if isinstance(v, Jet) else v, otypes=[object])(X)
    d = np.array([part(lambda v, j=j: v.d.get(j, zero)) for j in range(n)])
    out = [val, d]
    if order > 1:
        out.append(np.array([[part(lambda v, key=(min(j, l), max(j, l)): v.h.get(key, zero)) for l in range(n)]
                             for j in range(n)]))
    fixed = []
    for a in out:
        a = np.where(np.equal(a, None), zero, a)
        fixed.append(_widened(a, n) if box else a if balls else a.astype(float))
    return tuple(fixed)


def mass_matrix_jets(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray | None = None,  # noqa: ANN401
                     order: int = 1) -> tuple[np.ndarray, ...]:
    """``M``, ``dM[j] = dM/dq_j`` and (``order`` 2) ``d2M[j, l] = d2M/dq_j dq_l``: affine forms that
    contain them for every ``q`` with ``q_lo <= q <= q_hi`` (the model's own kernel run on
    :class:`Jet` numbers of affine forms), or, without ``q_hi``, their values at ``q_lo`` (doubles, the
    same kernel and forward-mode derivatives, exact to rounding)."""
    q, box = _jet_angles(q_lo, q_hi, order)
    return _jet_parts(_mass_kernel(robot, q), q.size, order, box)


def second_derivative_bounds(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray) -> np.ndarray:  # noqa: ANN401
    """``S[j, l, i, k] >= |d2M_ik / dq_j dq_l|`` (doubles, rounded up) for every ``q`` of the box
    (:func:`mass_matrix_jets` to order 2): they hold for every box inside it too."""
    H = mass_matrix_jets(robot, q_lo, q_hi, order=2)[2]
    return np.vectorize(lambda v: _up(abs(v.ball())), otypes=[float])(H)


def _centre_jets(robot: Any, mid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN401
    """``M`` and ``dM[j] = dM/dq_j`` at the point ``mid`` (exact doubles) as balls: the model's
    kernel on jets of balls (a tenth of the affine forms' cost: a point has no width to carry)."""
    arb = _flint().arb
    X = _mass_kernel(robot, np.array([Jet.variable(arb(float(m)), k, 1) for k, m in enumerate(mid)], dtype=object))
    M, dM = _jet_parts(X, mid.size, 1, box=False, balls=True)
    return np.vectorize(lambda v: v if isinstance(v, arb) else arb(v), otypes=[object])(M), dM


def taylor_mass_matrix(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray,  # noqa: ANN401
                       second: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``M(q)`` over the box ``[q_lo, q_hi]`` as a second-order Taylor form with Lagrange's
    remainder, in the forms of :func:`affine_mass_matrix` (the same ``eps_k``), and the second
    derivatives' bounds it used. Entry by entry, ``M(c + delta) = M(c) + sum_j dM/dq_j(c) delta_j
    + 1/2 sum_jl d2M/dq_j dq_l(xi) delta_j delta_l`` for some ``xi`` of the box (Taylor's theorem
    along the segment from the centre ``c``), so ``M(c)`` and ``dM/dq_j(c) rad_j`` (balls,
    :func:`_centre_jets`) are the form's centre and coefficients and ``1/2 sum_jl S_jl rad_j
    rad_l`` its remainder, ``S`` bounds of the second derivatives over the box
    (:func:`second_derivative_bounds`), or ``second``: those of a box that contains it (a
    search's halves inherit their parent's, at a fortieth of the cost; the remainder still
    shrinks with ``rad^2``). Widened by ``1e-12`` of the largest entry, as :func:`_widened` does.

    The remainder is the second derivatives' size times ``rad^2``; the affine form's is the
    product of every intermediate quantity's radii along the kinematic chain, which adds up: on a
    first box of the Panda's region (0.14-0.16 rad wide) its base entry's remainder is 0.21 against
    0.039 here, and the box's certified ``lambda_min`` -0.25 against 0.0060 (0.0065 sampled).
    With its own ``S``, about ten times the cost of :func:`affine_mass_matrix` (0.13-0.2 s a box
    of the Panda)."""
    arb = _flint().arb
    mid, rad = _box_numbers(q_lo, q_hi)
    n = mid.size
    S = second_derivative_bounds(robot, q_lo, q_hi) if second is None else second
    M0, dM0 = _centre_jets(robot, mid)
    slack = 1e-12 * max(abs(_double(v)) for v in M0.ravel())
    half = [[arb(float(rad[j])) * float(rad[l]) * 0.5 for l in range(n)] for j in range(n)]
    A = np.empty((n, n), dtype=object)
    for i in range(n):
        for k in range(n):
            rest = sum((half[j][l] * float(S[j, l, i, k]) for j in range(n) for l in range(n)), arb(slack))
            A[i, k] = Affine(M0[i, k], [dM0[j, i, k] * float(rad[j]) for j in range(n)], arb(_up(rest)))
    return A, S


def gravity_jacobian_jets(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray | None = None) -> np.ndarray:  # noqa: ANN401
    """``dG/dq`` (``[i, l] = dG_i/dq_l``) as affine forms containing it over the box (or its doubles at
    ``q_lo``): ``G(q) = Y(q, 0, 0) theta``, the model's regressor kernel at rest (Eq. (prop5)) run
    on :class:`Jet` numbers. The two-link arm moves in a horizontal plane: no gravity, zeros."""
    from .two_link import TwoLinkArm

    n = np.asarray(q_lo).size
    if isinstance(robot, TwoLinkArm):
        return np.zeros((n, n)) if q_hi is None else np.full((n, n), _flint().arb(0.0), dtype=object)
    _check_kernel(robot)
    q, box = _jet_angles(q_lo, q_hi, 1)
    theta = [float(v) for v in robot.theta]
    Y = np.empty((n, len(theta)), dtype=object)
    rest = np.array([0.0] * n, dtype=object)  # exact zeros: every velocity term vanishes
    _ball_kernel("blfcontrol.models.tree", "regressor_kernel")(_packed(robot), q, rest, rest, Y)
    G = np.array([sum((Y[i, c] * theta[c] for c in range(len(theta))), 0.0) for i in range(n)], dtype=object)
    return _jet_parts(G, n, 1, box)[1].T  # [l, i] -> [i, l]


def smear(A: np.ndarray) -> np.ndarray:
    """Per joint ``k``, ``sum |a_k|`` over the affine forms ``A`` (doubles): how much of their width
    over the box joint ``k``'s range makes (first order), the joint a search best halves."""
    forms = [v for v in np.ravel(A) if isinstance(v, Affine)]
    if not forms:
        return np.zeros(0)
    return np.array([sum(abs(_double(v.a[k])) for v in forms)
                     for k in range(len(forms[0].a))])


#: The constants :func:`box_constants` bounds (:class:`blfcontrol.conditions.ModelConstants`' names).
ZETAS = ("zeta_m", "zeta_c1", "zeta_c2", "zeta_g")


def _christoffel(dM: np.ndarray) -> np.ndarray:
    """``C[j] = V_m(q, e_j)`` from ``dM[j] = dM/dq_j`` (Christoffel symbols of the first kind, the
    ``V_m`` of Eq. (prop3), which Pinocchio's Coriolis matrix is): ``C[j, i, k] = (dM[j, i, k] +
    dM[k, i, j] - dM[i, j, k]) / 2``. Works on doubles, balls and derivatives ``dM[l, j, ...]``."""
    return 0.5 * (dM + np.swapaxes(dM, -3, -1) - np.swapaxes(dM, -3, -2))


def _mid_rad(A: np.ndarray) -> tuple[Any, np.ndarray]:  # noqa: ANN401
    """Balls (or affine forms) as their midpoints (balls of the rounding only) and radii (doubles, up)."""
    arb = _flint().arb
    balls = np.vectorize(lambda v: v.ball() if isinstance(v, Affine) else v if isinstance(v, arb) else arb(v),
                         otypes=[object])(A)
    mid = np.vectorize(lambda b: b.mid(), otypes=[object])(balls)
    rad = np.vectorize(lambda b: _up(b.rad()), otypes=[float])(balls)
    return mid, rad


def _norm_upper(A: np.ndarray) -> float:
    """``>= ||X||_2`` (spectral) for every matrix ``X`` the balls (affine forms) ``A`` hold:
    ``||X|| <= ||A_mid|| + ||R||_F`` (``R`` the entries' radii), with ``||A_mid||^2 =
    lambda_max(A_mid^T A_mid)`` bounded by :func:`lambda_min_lower` on balls (rigorous)."""
    arb = _flint().arb
    mid, rad = _mid_rad(A)
    rest = sum((arb(float(r)) * float(r) for r in rad.ravel()), arb(0.0)).sqrt()  # (rounded outward)
    if all(m == 0 for m in mid.ravel()):  # (exact zeros: no eigenvalue to certify)
        return _up(rest)
    S = mid.T @ mid
    lifted = np.vectorize(lambda v: Affine(-v if isinstance(v, arb) else arb(-v), [], arb(0.0)), otypes=[object])(S)
    # balls of rounding only: one shift certifies (B is I to rounding), the others only if it does not
    lam_max = -lambda_min_lower(lifted, shifts=(0.9,))
    if not math.isfinite(lam_max):
        lam_max = -lambda_min_lower(lifted)
    return _up(arb(max(lam_max, 0.0)).sqrt() + rest)


def box_constants(robot: Any, q_lo: np.ndarray, q_hi: np.ndarray | None = None,  # noqa: ANN401
                  names: tuple[str, ...] = ZETAS) -> dict[str, float]:
    """Upper bounds over the box (or, without ``q_hi``, the values at ``q_lo``) of

    * ``zeta_m``: ``sqrt(sum_j ||dM/dq_j||^2)``, which bounds ``||M(q) - M(q_d)|| / ||q - q_d||``
      for ``q, q_d`` whose segment the box holds (Eq. (prop4a): the mean value theorem and
      Cauchy-Schwarz);
    * ``zeta_c1``: ``sqrt(sum_j ||C_j||^2)``, ``C_j = V_m(q, e_j)``, which bounds ``||V_m(q, v)|| /
      ||v||`` (Eq. (prop4b));
    * ``zeta_c2``: ``sqrt(sum_{j, l} ||dC_j/dq_l||^2)``, which bounds ``||V_m(q, v) - V_m(q_d, v)||
      / (||q - q_d|| ||v||)`` (Eq. (prop4c): ``||sum_{j, l} v_j e_l dC_j/dq_l|| <= sum |v_j e_l|
      ||dC_j/dq_l||`` and Cauchy-Schwarz);
    * ``zeta_g``: ``||dG/dq||``, which bounds ``||G(q) - G(q_d)|| / ||q - q_d||`` (Eq. (prop4d)).

    Spectral norms. Over a box the derivatives are the model's own
    kernels run on :class:`Jet` numbers of :class:`Affine` forms, and the norms are bounded with
    ball arithmetic (rigorous), and ``smear`` gives per name each joint's share of the width
    (:func:`smear`); at a point they are doubles (exact to rounding), the value the box's bound
    approaches as the box shrinks."""
    point = q_hi is None
    out: dict[str, float] = {}
    needs_m = [x for x in names if x != "zeta_g"]
    if needs_m:
        order = 2 if "zeta_c2" in names else 1
        parts = mass_matrix_jets(robot, q_lo, q_hi, order=order)
        dM = parts[1]
        if point:
            if "zeta_m" in names:
                out["zeta_m"] = float(np.sqrt(sum(np.linalg.norm(d, 2) ** 2 for d in dM)))
            if "zeta_c1" in names:
                out["zeta_c1"] = float(np.sqrt(sum(np.linalg.norm(c, 2) ** 2 for c in _christoffel(dM))))
            if "zeta_c2" in names:
                out["zeta_c2"] = float(np.sqrt(sum(np.linalg.norm(c, 2) ** 2 for c in
                                                   _christoffel(parts[2]).reshape(-1, *dM.shape[1:]))))
        else:
            spread = out["smear"] = {}
            if "zeta_m" in names:
                out["zeta_m"] = _root_sum_squares([_norm_upper(d) for d in dM])
                spread["zeta_m"] = smear(dM)
            if "zeta_c1" in names:
                C = _christoffel(dM)
                out["zeta_c1"] = _root_sum_squares([_norm_upper(c) for c in C])
                spread["zeta_c1"] = smear(C)
            if "zeta_c2" in names:
                dC = _christoffel(parts[2])
                out["zeta_c2"] = _root_sum_squares([_norm_upper(c) for c in dC.reshape(-1, *dM.shape[1:])])
                spread["zeta_c2"] = smear(dC)
    if "zeta_g" in names:
        dG = gravity_jacobian_jets(robot, q_lo, q_hi)
        if point:
            out["zeta_g"] = float(np.linalg.norm(dG, 2))
        else:
            out["zeta_g"] = _norm_upper(dG)
            out.setdefault("smear", {})["zeta_g"] = smear(dG)
    return out


def _root_sum_squares(values: list[float]) -> float:
    """``sqrt(sum v^2)`` rounded up (ball arithmetic)."""
    arb = _flint().arb
    return _up(sum((arb(v) * arb(v) for v in values), arb(0.0)).sqrt())


def _balls(M: np.ndarray) -> np.ndarray:
    """Affine entries as balls."""
    return np.vectorize(lambda v: v.ball(), otypes=[object])(M)


def _down(x: Any) -> float:  # noqa: ANN401
    """A double at or below the ball ``x``'s lower end."""
    return float(np.nextafter(float(x.lower()), -np.inf))


def _then_if_none(first: list[float], more: Any, found: Any) -> Any:  # noqa: ANN401
    """``first``'s values, then (only if ``found()`` is still false) those ``more()`` makes."""
    yield from first
    if not found():
        yield from more()


def lambda_min_lower(A: np.ndarray, shifts: tuple[float, ...] = (0.0, 0.5, 0.8, 0.95), vertices: int = 0) -> float:
    """A lower bound of ``lambda_min(A(eps))`` for every ``eps`` in the box, ``A`` a symmetric
    matrix of :class:`Affine` forms (``A(eps) = A_0 + sum_k A_k eps_k + E``).

    With ``A0`` the centres' doubles, ``lambda_1 <= ... <= lambda_n`` and ``V`` its eigen-pairs
    (LAPACK; approximations, which the bound does not trust) and a shift ``s < lambda_1``:
    ``X = D V^T`` with ``D = diag(lambda - s)^(-1/2)`` (doubles, exact as they are), and
    ``B(eps) = X (A(eps) - s I) X^T = D (V^T A(eps) V - s V^T V) D``, formed in affine arithmetic
    (``V^T A V`` once for every shift; ``B = I + O(eps)`` up to rounding, each ``eps_k``'s share
    kept apart). If ``B(eps) >= b I`` (``b`` from Gershgorin's discs of ``B``'s balls, or from
    ``lambda_min(B_0)`` minus ``sum_k ||B_k||_F + ||E||_F``) then ``A(eps) - s I >= b (X^T X)^(-1)
    >= (b / ||X||^2) I``, with ``||X||^2 = lambda_max(D V^T V D)`` bounded by Gershgorin (nearly
    diagonal). So ``lambda_min(A(eps)) >= s + b / ||X||^2``: the first-order change of the smallest
    eigenvalue over the box, not of the whole matrix (Weyl's ``||A - A_0||`` would lose the
    Panda's ``lambda_min = 0.006`` to its base's entries, which vary by 0.1 over a 0.1 rad box).
    The largest over ``s = lambda_1 - (1 - shift) |lambda_1|`` is returned; if none of those
    certifies, over ``s = lambda_1 - f W`` (``W`` Weyl's radius of the box, ``sum_k ||A_k||_F +
    ||E||_F``; ``f = 1.05`` certifies whatever the sign of the result); ``-inf`` if none does.
    Then the largest shift an interval Cholesky factorization of ``V^T (A - s I) V`` certifies, if
    larger (:func:`_cholesky_shift`: it feels the coupling of the smallest eigenvalue's direction
    to the others quadratically). With ``vertices > 0``, also the shift certified at every vertex
    of the ``vertices`` angles whose terms are the largest (:func:`_vertex_shift`: their terms
    exact, not widths; ``2^vertices`` factorizations at least)."""
    arb = _flint().arb
    n = A.shape[0]
    A = np.vectorize(lambda f: f.balls(), otypes=[object])(A)  # (products of doubles would round unenclosed)
    A0 = centres(A)
    lam, V = np.linalg.eigh(0.5 * (A0 + A0.T))
    Vf = [[float(V[i, j]) for j in range(n)] for i in range(n)]
    AV = [[sum((A[i, k] * Vf[k][j] for k in range(n)), 0.0) for j in range(n)] for i in range(n)]
    C = [[Affine._lift(sum((AV[k][j] * Vf[k][i] for k in range(n)), 0.0), A[0, 0]) for j in range(n)]
         for i in range(n)]  # V^T A V (a sum of exact zeros, where V has zeros, lifted to a form)
    G = [[sum((arb(Vf[k][i]) * Vf[k][j] for k in range(n)), arb(0.0)) for j in range(n)] for i in range(n)]  # V^T V
    zero = arb(0.0)
    best = -np.inf
    scale = max(abs(float(lam[0])), 1e-300)
    relative = [float(lam[0]) - (1.0 - shift) * scale if lam[0] > 0 else float(lam[0]) - (1.0 - shift + 0.1) * scale
                for shift in shifts]

    def below() -> list[float]:
        """Shifts below lambda_1 by fractions of Weyl's radius of the box (approximately): 1.05 of it
        certifies, so a bound is found however far the smallest eigenvalue falls (below zero too)."""
        w = sum(math.sqrt(sum(_up(abs(v.a[k])) ** 2 for v in A.ravel())) for k in range(len(A[0, 0].a)))
        w += math.sqrt(sum(_up(v.e) ** 2 for v in A.ravel()))
        return [float(lam[0]) - f * w - 1e-12 * scale for f in (0.1, 0.3, 1.05)]

    for s in _then_if_none(relative, below, lambda: best > -np.inf):
        gap = lam - s
        if not np.all(gap > 0):
            continue
        d = [float(v) for v in 1.0 / np.sqrt(gap)]
        B = [[(C[i][j] - G[i][j] * s) * (arb(d[i]) * d[j]) for j in range(n)] for i in range(n)]
        balls = [[B[i][j].ball() for j in range(n)] for i in range(n)]
        b_disc = min(_down(balls[i][i] - sum((abs(balls[i][j]) for j in range(n) if j != i), zero)) for i in range(n))
        # B(eps) is symmetric, its centres' parts need not be (each entry's rounding its own): Gershgorin on
        # the centres' symmetric part, ((c_ij + c_ji) / 2), and ||P_s||_F <= ||P||_F for the rest
        c0 = [[B[i][j].c for j in range(n)] for i in range(n)]
        b0 = min(_down(c0[i][i] - sum((abs(c0[i][j] + c0[j][i]) * 0.5 for j in range(n) if j != i), zero))
                 for i in range(n))
        lin = sum(((sum((B[i][j].a[k] * B[i][j].a[k] for i in range(n) for j in range(n)), zero)).sqrt()
                   for k in range(len(B[0][0].a))), zero)
        rest = (sum((B[i][j].e * B[i][j].e for i in range(n) for j in range(n)), zero)).sqrt()
        b = max(b_disc, b0 - _up(lin + rest))
        if b <= 0:
            continue
        DGD = [[G[i][j] * (arb(d[i]) * d[j]) for j in range(n)] for i in range(n)]
        x2 = max(_up(DGD[i][i] + sum((abs(DGD[i][j]) for j in range(n) if j != i), zero)) for i in range(n))
        best = max(best, _down(arb(s) + arb(b) / arb(x2)))
    best = max(best, _cholesky_shift(C, G, float(lam[0]), best))
    return best if vertices <= 0 else max(best, _vertex_shift(A, float(lam[0]), best, vertices))


def _cholesky_positive(Cb: list, G: list, s: float) -> bool:
    """Whether the interval Cholesky factorization of ``Cb - s G`` (balls; its lower triangle)
    succeeds, every pivot a ball above zero: then, by inclusion, every symmetric matrix whose
    entries the balls hold factors with pivots inside them, so it is positive definite
    (Alefeld and Mayer's theorem for interval Cholesky)."""
    n = len(Cb)
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = Cb[j][j] - G[j][j] * s - sum((L[j][k] * L[j][k] for k in range(j)), 0.0)
        if not d > 0:
            return False
        L[j][j] = d.sqrt()
        for i in range(j + 1, n):
            L[i][j] = (Cb[i][j] - G[i][j] * s - sum((L[i][k] * L[j][k] for k in range(j)), 0.0)) / L[j][j]
    return True


def _cholesky_shift(C: list, G: list, lam1: float, known: float) -> float:
    """The largest shift ``s`` (within 1e-3 of ``lambda_1``'s scale, by bisection) with
    ``V^T (A(eps) - s I) V = C(eps) - s G`` certified positive definite by :func:`_cholesky_positive`
    for every ``eps``: then ``lambda_min(A(eps)) >= s`` (``V`` is nonsingular, or the product
    could not be positive definite). In ``V``'s basis, ordered from the smallest eigenvalue, a
    pivot feels the coupling to the other directions quadratically (``|c_1j|^2 / (lambda_j - s)``)
    where Gershgorin's discs feel it linearly: the Panda's ``lambda_min = 0.006``, coupled to its
    base's entries that vary by 0.2 over a box, is certified on boxes twice as wide. ``known``:
    a shift already certified (``-inf`` if none); returned if no larger one is."""
    Cb = [[C[i][j].ball() for j in range(len(C))] for i in range(len(C))]
    scale = max(abs(lam1), 1e-300)
    hi = lam1
    lo = known if math.isfinite(known) else lam1 - scale
    if not math.isfinite(known):
        if not _cholesky_positive(Cb, G, lo):
            return known
    lo = _bisected(Cb, G, lo, hi, scale)
    return max(lo, known) if (lo != known or _cholesky_positive(Cb, G, lo)) else known


def _bisected(Cb: list, G: list, lo: float, hi: float, scale: float) -> float:
    """From ``lo`` (certified by :func:`_cholesky_positive`, or ``known``) toward ``hi``: the
    largest shift bisection certifies, to ``1e-3 scale`` (at most 12 factorizations)."""
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if _cholesky_positive(Cb, G, mid):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-3 * scale:
            break
    return lo


def _vertex_shift(A: np.ndarray, lam1: float, known: float, vertices: int) -> float:
    """The largest shift ``s`` (within 1e-3 of ``lambda_1``'s scale) for which ``A(eps) - s I`` is
    certified positive definite at every vertex of the box in the ``m = min(vertices, #eps)``
    angles ``J`` with the largest terms (``sum_ij |a_k|``), the other angles' terms, the balls'
    radii and ``e`` taken as widths: then for every ``eps`` of the box. With ``A(eps) = P(eps_J) +
    Y``, ``P`` affine in ``eps_J`` (the terms' midpoints, exact doubles) and ``|Y_ij| <= R_ij`` (the
    widths; ``Y`` symmetric, as ``A`` and ``P``, the lower triangle defining both), ``P(eps_J) + Y -
    s I`` is a convex combination of its values at the vertices, and positive definite matrices
    form a convex cone. Each vertex's interval matrix ``P(v) +- R`` is tested in the eigenbasis
    ``W`` of ``P(v)`` (doubles), ``W^T (P(v) +- R - s I) W`` by :func:`_cholesky_positive`. Where
    ``_cholesky_shift`` takes every term as a width (the Panda's base entries vary by ~0.1 over a
    box, its ``lambda_min`` is 0.006), here only the remainders are. The vertices are tried from
    the one that lowers ``lambda_1`` most at first order; a later vertex costs one factorization
    where it certifies the shift found so far. ``known``: a shift already certified; returned if
    no larger one is."""
    import itertools

    arb = _flint().arb
    n = A.shape[0]
    m_all = len(A[0, 0].a)
    share = [sum(abs(_double(A[i, j].a[k])) for i in range(n) for j in range(i + 1)) for k in range(m_all)]
    J = [k for k in sorted(range(m_all), key=lambda k: -share[k])[: max(0, min(vertices, m_all))] if share[k] > 0]
    if not J:
        return known
    rest = [k for k in range(m_all) if k not in J]
    # per lower-triangle entry: the midpoints of the centre and of J's terms (exact doubles), and the width
    c0 = np.zeros((n, n))
    a0 = np.zeros((len(J), n, n))
    R = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            f = A[i, j]
            c = f.c if isinstance(f.c, arb) else arb(f.c)
            a = [f.a[k] if isinstance(f.a[k], arb) else arb(f.a[k]) for k in J]
            cm, am = float(c.mid()), [float(x.mid()) for x in a]
            # (what the doubles cm, am leave of the balls, whatever the working precision)
            width = (abs(c - cm) + sum((abs(x - y) for x, y in zip(a, am)), arb(0.0))
                     + sum((abs(f.a[k]) for k in rest), arb(0.0)) + f.e)
            c0[i, j] = c0[j, i] = cm
            for t, y in enumerate(am):
                a0[t, i, j] = a0[t, j, i] = y
            R[i][j] = R[j][i] = arb(0.0, _up(width))
    lam, V = np.linalg.eigh(c0)
    first = tuple(-1.0 if a0[t] @ V[:, 0] @ V[:, 0] > 0 else 1.0 for t in range(len(J)))

    def tested(v: tuple[float, ...]) -> tuple[list, list]:
        """``W^T (P(v) +- R) W`` and ``W^T W`` (balls) in the eigenbasis ``W`` of ``P(v)``."""
        P = [[sum((arb(a0[t, i, j]) * v[t] for t in range(len(J))), arb(c0[i, j])) + R[i][j] for j in range(n)]
             for i in range(n)]
        approx = c0 + np.tensordot(np.asarray(v), a0, axes=1)
        _, W = np.linalg.eigh(approx)
        Wf = [[float(W[i, j]) for j in range(n)] for i in range(n)]
        PW = [[sum((P[i][k] * Wf[k][j] for k in range(n)), arb(0.0)) for j in range(n)] for i in range(n)]
        Cb = [[sum((PW[k][j] * Wf[k][i] for k in range(n)), arb(0.0)) for j in range(n)] for i in range(n)]
        Gb = [[sum((arb(Wf[k][i]) * Wf[k][j] for k in range(n)), arb(0.0)) for j in range(n)] for i in range(n)]
        return Cb, Gb

    order = [first] + [v for v in itertools.product((-1.0, 1.0), repeat=len(J)) if v != first]
    scale = max(abs(lam1), 1e-300)
    lo0 = known if math.isfinite(known) else lam1 - scale
    found = lam1  # the smallest vertex's shift so far (lam1: none yet)
    for v in order:
        Cb, Gb = tested(v)
        if found < lam1 and _cholesky_positive(Cb, Gb, found):
            continue  # this vertex certifies what the others did
        if not _cholesky_positive(Cb, Gb, lo0):
            return known
        found = _bisected(Cb, Gb, lo0, found, scale)
    return max(found, known)
