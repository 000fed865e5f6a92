"""What a run does whose compiled code is not built yet (one the wheel's build did not compile, see
``setup.py``; the first after editing the package): the cold-run policy.

A compile of a compiled path takes 15-40 s on a 2-core machine; the reference path answers many
runs in less (the paper's sampled minute in ~15 s, a URDF arm's two seconds in ~2 s). So, by
default (:data:`COLD_RUN_ENV`), the first such run of a process takes the reference path when its
estimate (:func:`reference_estimate`) is below :data:`COMPILE_ESTIMATE_S`: the compiled path is
tried inside :func:`refusing_to_compile`, which stops it at the moment a compile would start (a
load from Numba's cache is none); the next such run of the process compiles. The command line then
builds the compiled code in a process of its own (:func:`build_in_background`), one build at a time
a cache (:func:`build_lock`), for later runs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["COLD_RUN_ENV", "COMPILE_ESTIMATE_S", "NOT_BUILT", "REFUSING", "NotBuilt", "build_in_background",
           "build_lock", "cold_run_policy", "compiling_allowed", "reference_estimate", "reference_first",
           "refusing_to_compile", "took_reference", "wait_for_background_build"]

#: Environment variable choosing what a run does whose compiled code is not built yet (not in
#: Numba's cache): ``reference`` (the default) runs the first such run of a process on the
#: reference path where that answers before a compile (15-40 s) would be over
#: (:func:`reference_first`), and compiles on the next one; ``compile`` compiles at once (what a
#: sweep's or a test session's many runs want).
COLD_RUN_ENV = "BLFCONTROL_COLD_RUN"
_COLD_RUN_VALUES = ("reference", "compile")
#: ``meta["path_reason"]`` of a run that took the reference path because the compiled path's
#: code was not built yet (:data:`COLD_RUN_ENV`).
NOT_BUILT = ("the compiled code of this run is not built yet: this process's first such run takes the reference "
             "path (the next one compiles; `blfcontrol compile` builds it ahead)")
_state = {"reference_runs": 0, "forced": 0}
#: The threads inside :func:`refusing_to_compile` (:func:`blfcontrol.compiling.watching` sees no
#: compile in them: none happens).
REFUSING: set[int] = set()


class NotBuilt(BaseException):  # noqa: N818 -- a signal, not an error: the run goes on elsewhere
    """Raised inside :func:`refusing_to_compile` when a compile would start (a BaseException, so
    that no ``except Exception`` of the compiled path takes it for a failure of its own)."""


def cold_run_policy() -> str:
    """:data:`COLD_RUN_ENV`'s value (``reference`` unless set), checked."""
    import os

    from .errors import ConfigurationError

    value = os.environ.get(COLD_RUN_ENV, "reference").strip().lower() or "reference"
    if value not in _COLD_RUN_VALUES:
        raise ConfigurationError(f"{COLD_RUN_ENV}={value!r} is not one of {', '.join(_COLD_RUN_VALUES)}")
    return value


#: What building a compiled path costs, about [s] (2-core VM: 17-41 s a path; the low end, so that
#: the reference path is chosen only where it clearly answers first).
COMPILE_ESTIMATE_S = 15.0


def reference_estimate(scenario: Any) -> float:  # noqa: ANN401
    """About how long ``scenario``'s run takes on the reference path [s] (2-core VM; measured: the
    paper's 60 s 1.9 s with LSODA, 28 s with DOP853; its sampled 60 000 samples 14-20 s): a
    sampled run 0.25 ms a plant step, a continuous one 35 ms a simulated second with a
    stiff-capable method and ten times that with an explicit pair; both grow with the joints."""
    joints = max(1.0, scenario.n / 2.0)
    if scenario.mode == "sampled":
        return scenario.n_samples * scenario.substeps * 2.5e-4 * joints
    stiff = scenario.solver.method in ("LSODA", "BDF", "Radau")
    return float(scenario.duration) * (0.035 if stiff else 0.35) * joints


def reference_first(scenario: Any) -> bool:  # noqa: ANN401
    """Whether ``scenario``'s run should take the reference path if its compiled code is not
    built: the policy says ``reference``, no such run has taken it in this process yet, no caller
    asked for the compile (:func:`compiling_allowed`), and the reference path answers before a
    compile would be over (:func:`reference_estimate` below :data:`COMPILE_ESTIMATE_S`)."""
    return (not _state["forced"] and _state["reference_runs"] == 0 and cold_run_policy() == "reference"
            and reference_estimate(scenario) < COMPILE_ESTIMATE_S)


def took_reference() -> None:
    """Record that a run took the reference path because its compiled code was not built."""
    _state["reference_runs"] += 1


@contextmanager
def compiling_allowed() -> Iterator[None]:
    """Inside the block, runs compile what they need (the cold-run policy does not apply)."""
    _state["forced"] += 1
    try:
        yield
    finally:
        _state["forced"] -= 1


@contextmanager
def refusing_to_compile() -> Iterator[None]:
    """Raise :class:`NotBuilt` in this thread as soon as Numba would start a compile in it (a
    load from the cache is no compile): the caller then runs the reference path instead."""
    from numba.core import event

    me = threading.get_ident()

    class _Refuse(event.Listener):
        def on_start(self, ev: Any) -> None:  # noqa: ANN401
            if threading.get_ident() == me:
                raise NotBuilt(getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__qualname__", "?"))

        def on_end(self, ev: Any) -> None:  # noqa: ANN401
            pass

    REFUSING.add(me)
    try:
        with event.install_listener("numba:compile", _Refuse()):
            yield
    finally:
        REFUSING.discard(me)


def _lock_path() -> Any:  # noqa: ANN401
    """The file a background build holds locked: one per Numba cache (``NUMBA_CACHE_DIR``, else
    the package's own folders), in the temporary folder."""
    import hashlib
    import os
    import tempfile
    from pathlib import Path

    where = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).resolve().parent)
    return Path(tempfile.gettempdir()) / f"blfcontrol-build-{hashlib.sha256(where.encode()).hexdigest()[:16]}.lock"


def build_in_background(scenarios: list[str], root: Any = None) -> bool:  # noqa: ANN401
    """Start ``blfcontrol compile --background SCENARIO...`` as a process of its own that outlives
    the caller and builds the compiled code of ``scenarios`` for later runs. The build's lock
    (:func:`_lock_path`) is taken here and handed to the process (a lock on the open file, which
    the process inherits), so that a run started right after this one already sees the build;
    ``False`` (nothing started) when another build of the same cache holds it."""
    import fcntl
    import os
    import subprocess
    import sys

    with open(_lock_path(), "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        cmd = [sys.executable, "-m", "blfcontrol", "compile", "--background", *scenarios]
        if root is not None:
            cmd += ["--root", str(root)]
        subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, pass_fds=(fh.fileno(),),
                         env=dict(os.environ, **{COLD_RUN_ENV: "compile"}))
    return True  # closing our copy leaves the lock with the process


@contextmanager
def build_lock(*, wait: bool) -> Iterator[bool]:
    """Hold the background build's lock (:func:`_lock_path`) inside the block; yields whether
    it was taken (``wait=False``: ``False`` at once when another process holds it)."""
    import fcntl

    with open(_lock_path(), "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def wait_for_background_build() -> float:
    """Wait until no background build of this cache runs; the seconds waited."""
    t0 = time.perf_counter()
    with build_lock(wait=True):
        pass
    return time.perf_counter() - t0
