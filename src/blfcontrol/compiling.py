"""The compiled paths' first compile: watched while it happens, or done ahead of time.

Numba compiles the compiled loops on their first call (tens of seconds on a 2-core machine) and
keeps them in its on-disk cache; later processes load them in well under a second. The paper's
are compiled while the wheel is built (:func:`build_cache`, run by ``setup.py``), so an installed
package carries them; others compile on first use, and all of them after an edit of the package. :func:`watching` tells a caller when such a compile starts (the
command line says so at once rather than showing a progress bar stuck at 0 %) and how long it
took; :func:`compile_ahead` builds the cache for the scenarios a user is about to run
(``blfcontrol compile``), so that no later run, and no ``step()`` of a real-time controller,
waits for it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

from . import cold_run

__all__ = ["DEFAULT_SCENARIOS", "build_cache", "compile_ahead", "watching"]

#: What ``blfcontrol compile`` builds without arguments: the paper's continuous and sampled runs,
#: the UR5's sampled run (a URDF arm: the rigid-body tree's kernels) and their real-time
#: controllers. The compiled code is typed by the kinds of a run's parts, not by the arm's size,
#: so this covers every URDF arm's sampled run (and :func:`build_cache` its continuous run too).
DEFAULT_SCENARIOS = ("paper", "paper_sampled", "ur5")


@contextmanager
def watching(on_start: Callable[[], None] | None = None) -> Iterator[list[float]]:
    """``[seconds]`` Numba spent compiling inside the block (first start to last end of its
    ``numba:compile`` events; a load from the cache is no event), filled in on leaving.
    ``on_start()`` is called once, when the first compile starts (in the thread that compiles)."""
    from numba.core import event

    spent = [0.0]
    times: list[float] = []

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:  # noqa: ANN401
            if threading.get_ident() in cold_run.REFUSING:  # refused (cold_run.refusing_to_compile): no compile
                return
            if not times and on_start is not None:
                on_start()
            times.append(time.perf_counter())

        def on_end(self, ev: Any) -> None:  # noqa: ANN401
            if threading.get_ident() not in cold_run.REFUSING:
                times.append(time.perf_counter())

    with event.install_listener("numba:compile", _Listener()):
        try:
            yield spent
        finally:
            spent[0] = max(times) - min(times) if len(times) > 1 else 0.0


def compile_ahead(scenarios: Iterable[Any] = DEFAULT_SCENARIOS, *,
                  progress: Callable[[str, float], None] | None = None) -> list[tuple[str, float]]:
    """Compile (or load) the compiled code that the runs of ``scenarios`` (names, files or
    :class:`~blfcontrol.scenario.Scenario` values) take, and their real-time controller
    (:func:`~blfcontrol.paths.realtime`), so that their later runs start at once.

    Each scenario is simulated for two samples (a sampled one) or 10 ms (a continuous one): the
    compiled loops are typed by the kinds of the scenario's parts (model, trajectory, barrier,
    solver), not by its duration nor its arm's size, so the short run compiles what the whole one
    calls, and what an arm of any other size calls. A scenario whose run takes the reference path compiles
    nothing. ``progress(label, seconds)`` is called after each one. Returns ``(label, seconds
    compiling)`` for each.
    """
    from .controllers.blf_core import why_no_core
    from .paths import realtime
    from .scenario import Scenario
    from .scenario_file import load_scenarios
    from .simulate import simulate

    done: list[tuple[str, float]] = []
    with cold_run.compiling_allowed():  # building is the point here: no cold run takes the reference path
        for item in scenarios:
            runs = [item] if isinstance(item, Scenario) else load_scenarios(item)
            for sc in runs:
                label = f"{sc.name} / {sc.controller.label} ({sc.mode})"
                short = 2.0 / sc.rate_hz if sc.mode == "sampled" else 0.01
                with watching() as spent:
                    simulate(sc.replace(duration=min(short, sc.duration)))
                    ctrl = sc.build_controller()
                    if why_no_core(ctrl) is None:  # its compiled real-time form: both calls (CompiledRealtime._warm_up)
                        realtime(ctrl)
                done.append((label, spent[0]))
                if progress is not None:
                    progress(label, spent[0])
    return done


def build_cache() -> int:
    """Compile :data:`DEFAULT_SCENARIOS` and a URDF arm's continuous run into the package's own cache (``__pycache__`` beside its
    sources), printing each as it goes; returns the number of cache files there. Run by the build
    of a wheel (``setup.py``), whose package then carries the cache: see its text. Raises
    ``RuntimeError`` when Numba wrote its cache elsewhere (a package folder it cannot write)."""
    import os

    from ._cache import PACKAGE

    if os.environ.get("NUMBA_CACHE_DIR"):
        raise RuntimeError("build_cache writes the package's own cache: unset NUMBA_CACHE_DIR")

    def say(label: str, seconds: float) -> None:
        print(f"  {label}: compiled in {seconds:.1f} s", flush=True)

    from .scenario_file import load_scenario

    two_link = [name for name in DEFAULT_SCENARIOS if name != "ur5"]
    compile_ahead(two_link, progress=say)
    from .errors import ConfigurationError

    try:
        ur5 = load_scenario("ur5")  # a URDF arm's continuous run as well: any URDF arm's, after installing
        compile_ahead(("ur5", ur5.replace(name="ur5_continuous", mode="continuous")), progress=say)
    except ConfigurationError as exc:  # Pinocchio or example-robot-data missing here: the paper's are built
        print(f"  the URDF arms' loops are not compiled here ({exc}); a URDF arm's first run compiles them",
              flush=True)
    files = [f for f in PACKAGE.rglob("__pycache__/*") if f.suffix in (".nbi", ".nbc")]
    if not files:
        raise RuntimeError(f"Numba wrote no cache files under {PACKAGE}")
    print(f"  {len(files)} cache files under {PACKAGE}", flush=True)
    return len(files)
