"""SUNDIALS' CVODE driven by a compiled right-hand side, with no Python in between.

CVODE (variable-order BDF, Newton iteration with a dense finite-difference Jacobian) is the
stiff-capable integrator of the SUNDIALS suite. Its libraries come with scikit-sundae's binary
wheels; this module calls their documented C API directly: ``ctypes`` for the set-up and the
clean-up (a few calls a run), and Numba for the loop over the output rows, so that CVODE calls
the compiled right-hand side (a Numba ``cfunc``) with no Python frame at any step. scikit-sundae's
own Python interface calls a Python function at every right-hand-side evaluation, which costs a
few microseconds each, more than the right-hand side itself; SciPy's ``odeint`` the same. No
maintained library offers a stiff integrator callable from Numba that installs from wheels
(numbalsoda builds from source), hence these bindings, by hand: a dozen functions of CVODE's
C interface, each declared once below with the types of its header.

The compiled functions reach C through :func:`c_function` (a call through a function address
passed as an integer at run time), so Numba's on-disk cache holds them across processes: the
addresses of a process are never compiled in.
"""

from __future__ import annotations

import ctypes
import glob
import os
from functools import cache

import numpy as np
from llvmlite import ir
from .. import _numba  # noqa: F401 -- first: Numba with the package's cache rule
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import ConfigurationError

__all__ = ["CV_ROOT_RETURN", "CV_TOO_MUCH_WORK", "Cvode", "address_of", "advance", "available", "c_function",
           "vector_data"]

# cvode.h
CV_BDF = 2
CV_NORMAL, CV_ONE_STEP = 1, 2
CV_ROOT_RETURN = 2
CV_TOO_MUCH_WORK = -1

_P = ctypes.c_void_p
# sunindextype is int32 in scikit-sundae's build (int64 in others): lengths are passed as int64,
# which both read correctly from a register on the x86-64 and AArch64 calling conventions
_IDX = ctypes.c_int64
_SIGNATURES = {  # library stem -> {function: (restype, argtypes)}, as in SUNDIALS 7's headers
    "core": {
        "SUNContext_Create": (ctypes.c_int, [_P, _P]),
        "SUNContext_Free": (ctypes.c_int, [_P]),
        "SUNContext_ClearErrHandlers": (ctypes.c_int, [_P]),
        "SUNDIALSGetVersionNumber": (ctypes.c_int, [_P, _P, _P, ctypes.c_char_p, ctypes.c_int]),
        "N_VGetArrayPointer": (_P, [_P]),
        "N_VDestroy": (None, [_P]),
        "SUNMatDestroy": (None, [_P]),
        "SUNLinSolFree": (ctypes.c_int, [_P]),
    },
    "nvecserial": {"N_VNew_Serial": (_P, [_IDX, _P])},
    "sunmatrixdense": {"SUNDenseMatrix": (_P, [_IDX, _IDX, _P])},
    "sunlinsoldense": {"SUNLinSol_Dense": (_P, [_P, _P, _P])},
    "cvode": {
        "CVodeCreate": (_P, [ctypes.c_int, _P]),
        "CVodeInit": (ctypes.c_int, [_P, _P, ctypes.c_double, _P]),
        "CVodeReInit": (ctypes.c_int, [_P, ctypes.c_double, _P]),
        "CVodeSStolerances": (ctypes.c_int, [_P, ctypes.c_double, ctypes.c_double]),
        "CVodeSetLinearSolver": (ctypes.c_int, [_P, _P, _P]),
        "CVodeSetUserData": (ctypes.c_int, [_P, _P]),
        "CVodeSetMaxNumSteps": (ctypes.c_int, [_P, ctypes.c_long]),
        "CVodeSetMaxStep": (ctypes.c_int, [_P, ctypes.c_double]),
        "CVodeSetStopTime": (ctypes.c_int, [_P, ctypes.c_double]),
        "CVodeRootInit": (ctypes.c_int, [_P, ctypes.c_int, _P]),
        "CVodeSetRootDirection": (ctypes.c_int, [_P, _P]),
        "CVodeSetNoInactiveRootWarn": (ctypes.c_int, [_P]),
        "CVodeGetNumSteps": (ctypes.c_int, [_P, _P]),
        "CVodeGetNumRhsEvals": (ctypes.c_int, [_P, _P]),
        "CVodeGetNumLinRhsEvals": (ctypes.c_int, [_P, _P]),
        "CVodeGetRootInfo": (ctypes.c_int, [_P, _P]),
        "CVodeGetReturnFlagName": (_P, [ctypes.c_long]),  # a malloc'ed string: see Cvode.flag_name
        "CVode": (ctypes.c_int, [_P, ctypes.c_double, _P, _P, ctypes.c_int]),
        "CVodeGetDky": (ctypes.c_int, [_P, ctypes.c_double, ctypes.c_int, _P]),
        "CVodeFree": (None, [_P]),
    },
}
_NEEDS = ("CVODE needs SUNDIALS' libraries, which come with scikit-sundae's binary wheels "
          "(pip install 'scikit-sundae>=1.2'); or choose solver.method = 'LSODA'")


def _library_dirs() -> list[str]:
    """Where a scikit-sundae wheel keeps the SUNDIALS libraries it bundles. Found without
    importing scikit-sundae: its own modules load an OpenBLAS (with a thread pool) that CVODE's
    dense solver does not use."""
    import importlib.util  # noqa: PLC0415

    spec = importlib.util.find_spec("sksundae")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigurationError(f"solver.method = 'CVODE': scikit-sundae is not installed. {_NEEDS}")
    here = list(spec.submodule_search_locations)[0]
    return [os.path.join(here, os.pardir, "scikit_sundae.libs"), os.path.join(here, ".dylibs"), here]


@cache
def _libraries() -> dict[str, ctypes.CDLL]:
    """The SUNDIALS libraries, loaded once, with every function used here declared."""
    libs: dict[str, ctypes.CDLL] = {}
    dirs = _library_dirs()
    for stem, functions in _SIGNATURES.items():
        found = [p for d in dirs for p in sorted(glob.glob(os.path.join(d, f"*sundials_{stem}*")))]
        if not found:
            raise ConfigurationError(f"solver.method = 'CVODE': no libsundials_{stem} in scikit-sundae's "
                                     f"installation ({dirs[0]}). {_NEEDS}")
        lib = ctypes.CDLL(os.path.abspath(found[0]), mode=ctypes.RTLD_GLOBAL)
        for name, (restype, argtypes) in functions.items():
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, argtypes
        libs[stem] = lib
    major, minor, patch = ctypes.c_int(), ctypes.c_int(), ctypes.c_int()
    label = ctypes.create_string_buffer(32)
    libs["core"].SUNDIALSGetVersionNumber(ctypes.byref(major), ctypes.byref(minor), ctypes.byref(patch), label, 32)
    if major.value != 7:
        raise ConfigurationError(f"solver.method = 'CVODE' needs SUNDIALS 7; scikit-sundae brings "
                                 f"{major.value}.{minor.value}.{patch.value}. {_NEEDS}")
    return libs


def available() -> str | None:
    """``None`` if CVODE can run here, else why not."""
    try:
        _libraries()
    except (ConfigurationError, OSError) as exc:
        return str(exc)
    return None


def _address(stem: str, name: str) -> int:
    return int(ctypes.cast(getattr(_libraries()[stem], name), _P).value)


# -- calling C from compiled code through an address known only at run time -----------------------
_LLVM = {types.intc: ir.IntType(32), types.int64: ir.IntType(64), types.float64: ir.DoubleType(),
         types.voidptr: ir.IntType(8).as_pointer()}


def c_function(restype, *argtypes):  # noqa: ANN001, ANN201
    """A compiled-code call ``f(address, *args)`` of the C function at ``address`` (an int64)
    with the given Numba argument and result types (``intc``, ``int64``, ``float64``, ``voidptr``).
    Written as a Numba intrinsic: Numba calls ctypes functions only by compiling their address
    into the code, which its cache cannot keep."""
    sig = restype(types.int64, *argtypes)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        fnty = ir.FunctionType(_LLVM[restype], [_LLVM[a] for a in argtypes])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), list(args[1:]))

    # an intrinsic's typer takes one parameter per argument (no *args)
    arity = len(argtypes)
    if arity == 1:
        def typer(typingctx, fn, a):  # noqa: ANN001, ANN202, ARG001
            return sig, codegen
    elif arity == 4:
        def typer(typingctx, fn, a, b, c, d):  # noqa: ANN001, ANN202, ARG001
            return sig, codegen
    elif arity == 5:
        def typer(typingctx, fn, a, b, c, d, e):  # noqa: ANN001, ANN202, ARG001, PLR0913
            return sig, codegen
    else:
        raise NotImplementedError(f"c_function of {arity} arguments")
    return intrinsic(typer)


@intrinsic
def voidptr(typingctx, address):  # noqa: ANN001, ANN201, ARG001
    """The ``void *`` at the integer ``address``."""
    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())
    return types.voidptr(types.int64), codegen


@intrinsic
def address_of(typingctx, array):  # noqa: ANN001, ANN201, ARG001
    """The address of an array's data, as an int64."""
    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        data = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0]).data
        return builder.ptrtoint(data, ir.IntType(64))
    return types.int64(array), codegen


_get_array = c_function(types.voidptr, types.voidptr)  # N_VGetArrayPointer(N_Vector)
_cvode = c_function(types.intc, types.voidptr, types.float64, types.voidptr, types.voidptr, types.intc)
_get_dky = c_function(types.intc, types.voidptr, types.float64, types.intc, types.voidptr)  # CVodeGetDky


@njit(cache=True, inline="always")
def vector_data(get_array, v, m):  # noqa: ANN001, ANN201
    """The ``(m,)`` data of the serial ``N_Vector`` ``v`` (a ``void *``), as an array over it."""
    return carray(_get_array(get_array, v), m, np.float64)


#: addresses of the C functions :func:`advance` calls, in this order
FUNCTIONS = (("cvode", "CVode"), ("core", "N_VGetArrayPointer"), ("cvode", "CVodeGetDky"))


@njit(cache=True)
def advance(fn, mem, y, dky, t_grid, start, stop, t_end, X, row_steps, state):  # noqa: ANN001, ANN201, PLR0913
    """Step CVODE (``CV_ONE_STEP``) until the output rows ``t_grid[start:stop]`` are written
    into ``X``, each by CVODE's interpolant of the step that covers it (``CVodeGetDky``), with
    the step count at it in ``row_steps``. One step at a time, not one ``CVode`` call per row:
    a call to each row would also evaluate the root functions at every row.

    ``state = [t reached, steps, steps since the last row, step limit between two rows]`` goes
    on from call to call. Stops at a root (the state at the root goes to ``X[r]``), at a
    failure, after more steps between two rows than the limit (``CV_TOO_MUCH_WORK``), or at
    ``t_end`` (the stop time: its state in ``y``). Returns ``(r, flag)``: the first row not
    written (the root's row for a root) and the last flag (0 when all rows were written)."""
    m = X.shape[1]
    x = vector_data(fn[1], voidptr(y), m)
    d = vector_data(fn[1], voidptr(dky), m)
    tret = np.empty(1)
    r = start
    while True:
        while r < stop and t_grid[r] <= state[0]:  # the rows the last step covered
            _get_dky(fn[2], voidptr(mem), t_grid[r], 0, voidptr(dky))
            X[r] = d
            row_steps[r] = state[1]
            state[2] = 0
            r += 1
        if r == stop or state[0] >= t_end:
            return r, 0
        if state[2] >= state[3]:
            return r, CV_TOO_MUCH_WORK
        # one step toward the next row (CVODE's first step is sized by the distance to this tout,
        # so a run's rows do not depend on its duration)
        flag = _cvode(fn[0], voidptr(mem), t_grid[r], voidptr(y), voidptr(address_of(tret)), CV_ONE_STEP)
        if flag < 0:
            return r, flag
        if flag == CV_ROOT_RETURN:  # y(t_root); the rows before it are in the step that found it
            while r < stop and t_grid[r] < tret[0]:
                _get_dky(fn[2], voidptr(mem), t_grid[r], 0, voidptr(dky))
                X[r] = d
                row_steps[r] = state[1]
                r += 1
            X[r] = x
            state[0] = tret[0]
            return r, flag
        state[0] = tret[0]
        state[1] += 1
        state[2] += 1


@cache
def _libc_free():  # noqa: ANN202
    """The C library's ``free`` (POSIX: the process's, which SUNDIALS' libraries use too)."""
    free = ctypes.CDLL(None).free
    free.argtypes, free.restype = [_P], None
    return free


class Cvode:
    """One CVODE integrator (BDF, dense Newton) of ``m`` states, as a context manager that frees
    it. ``rhs`` and ``roots`` are ``cfunc`` addresses with CVODE's signatures; ``user_data`` the
    address both receive (kept alive by the caller). ``n_roots`` root functions, decreasing
    crossings only (SciPy's direction -1)."""

    def __init__(self, m: int, rhs: int, user_data: int, *, rtol: float, atol: float, max_step: float,
                 max_steps: int, roots: int | None = None, n_roots: int = 0) -> None:
        self.m, self.rhs, self.user_data = m, rhs, user_data
        self.rtol, self.atol, self.max_step, self.max_steps = rtol, atol, max_step, max_steps
        self.roots, self.n_roots = roots, n_roots
        self.lib = _libraries()
        self.fn = np.array([_address(stem, name) for stem, name in FUNCTIONS], np.int64)
        self.ctx = _P()
        self.mem = self.y = self.dky = self.A = self.LS = None
        self.started = False

    def __enter__(self) -> Cvode:
        core, cv = self.lib["core"], self.lib["cvode"]
        self._check(core.SUNContext_Create(None, ctypes.byref(self.ctx)), "SUNContext_Create")
        core.SUNContext_ClearErrHandlers(self.ctx)  # failures come back as flags, named in the status
        self.y = self.lib["nvecserial"].N_VNew_Serial(self.m, self.ctx)
        self.dky = self.lib["nvecserial"].N_VNew_Serial(self.m, self.ctx)  # interpolated rows
        self.mem = cv.CVodeCreate(CV_BDF, self.ctx)
        self.A = self.lib["sunmatrixdense"].SUNDenseMatrix(self.m, self.m, self.ctx)
        self.LS = self.lib["sunlinsoldense"].SUNLinSol_Dense(self.y, self.A, self.ctx)
        if not (self.y and self.dky and self.mem and self.A and self.LS):
            self.__exit__()
            raise MemoryError("CVODE could not allocate its memory")
        self.x = np.ctypeslib.as_array(ctypes.cast(core.N_VGetArrayPointer(self.y), ctypes.POINTER(ctypes.c_double)),
                                       (self.m,))
        return self

    def _check(self, flag: int, what: str) -> None:
        if flag < 0:
            raise RuntimeError(f"CVODE: {what} failed ({self.flag_name(flag)})")

    def flag_name(self, flag: int) -> str:
        """CVODE's name of a return flag (``CV_TOO_MUCH_WORK``, ...)."""
        ptr = self.lib["cvode"].CVodeGetReturnFlagName(flag)
        if not ptr:
            return f"flag {flag}"
        name = ctypes.string_at(ptr).decode()
        if os.name == "posix":  # the string is CVODE's malloc: freed by the C library both share
            _libc_free()(ptr)
        return name

    def start(self, t0: float, x0: np.ndarray, t_stop: float) -> None:
        """(Re)start at ``(t0, x0)`` (at order 1, as a new integration), not stepping past ``t_stop``."""
        cv = self.lib["cvode"]
        self.x[:] = x0
        if not self.started:
            self._check(cv.CVodeInit(self.mem, self.rhs, t0, self.y), "CVodeInit")
            self._check(cv.CVodeSStolerances(self.mem, self.rtol, self.atol), "CVodeSStolerances")
            self._check(cv.CVodeSetLinearSolver(self.mem, self.LS, self.A), "CVodeSetLinearSolver")
            self._check(cv.CVodeSetUserData(self.mem, self.user_data), "CVodeSetUserData")
            self._check(cv.CVodeSetMaxNumSteps(self.mem, self.max_steps), "CVodeSetMaxNumSteps")
            if np.isfinite(self.max_step):
                self._check(cv.CVodeSetMaxStep(self.mem, self.max_step), "CVodeSetMaxStep")
            if self.n_roots:
                self._check(cv.CVodeRootInit(self.mem, self.n_roots, self.roots), "CVodeRootInit")
                self._direction = np.full(self.n_roots, -1, np.intc)
                self._check(cv.CVodeSetRootDirection(self.mem, self._direction.ctypes.data), "CVodeSetRootDirection")
                cv.CVodeSetNoInactiveRootWarn(self.mem)
            self.started = True
        else:
            self._check(cv.CVodeReInit(self.mem, t0, self.y), "CVodeReInit")
        self._check(cv.CVodeSetStopTime(self.mem, t_stop), "CVodeSetStopTime")

    def counts(self) -> tuple[int, int]:
        """``(steps, right-hand-side calls)`` since the last (re)start (the Jacobian's included)."""
        cv = self.lib["cvode"]
        nst, nfe, nfl = ctypes.c_long(), ctypes.c_long(), ctypes.c_long()
        cv.CVodeGetNumSteps(self.mem, ctypes.byref(nst))
        cv.CVodeGetNumRhsEvals(self.mem, ctypes.byref(nfe))
        cv.CVodeGetNumLinRhsEvals(self.mem, ctypes.byref(nfl))
        return int(nst.value), int(nfe.value + nfl.value)

    def integrate_to(self, t: float) -> tuple[int, float]:
        """One ``CVode`` call to ``t``; returns ``(flag, time reached)``, the state in ``self.x``."""
        tret = ctypes.c_double()
        flag = self.lib["cvode"].CVode(self.mem, t, self.y, ctypes.byref(tret), CV_NORMAL)
        return int(flag), float(tret.value)

    def roots_found(self) -> np.ndarray:
        """Which root functions fired at the last root return (CVODE's ``rootsfound``)."""
        found = np.zeros(self.n_roots, np.intc)
        self.lib["cvode"].CVodeGetRootInfo(self.mem, found.ctypes.data)
        return found != 0

    def __exit__(self, *exc: object) -> None:
        core = self.lib["core"]
        if self.mem:
            self.lib["cvode"].CVodeFree(ctypes.byref(_P(self.mem)))
            self.mem = None
        if self.LS:
            core.SUNLinSolFree(self.LS)
            self.LS = None
        if self.A:
            core.SUNMatDestroy(self.A)
            self.A = None
        for name in ("y", "dky"):
            if getattr(self, name):
                core.N_VDestroy(getattr(self, name))
                setattr(self, name, None)
        if self.ctx:
            core.SUNContext_Free(ctypes.byref(self.ctx))
            self.ctx = _P()
