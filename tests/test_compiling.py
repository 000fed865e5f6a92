"""Compiling ahead: a real-time controller compiles before it is returned, never in step(); the
cache that compile_ahead builds is what a later process's run loads; the compiled loops compile
only the run's model."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from numba.core import event

import blfcontrol as bc
from blfcontrol.compiling import watching


def test_no_step_compiles_once_realtime_has_returned() -> None:
    """After realtime() returns, reset() and step() compile nothing: not for the usual float64
    array, nor for a read-only one, a strided view or a list (each a Numba type of its own, which
    step() converts to the type compiled ahead)."""
    sc = bc.load_scenario("paper_sampled")
    ctrl = bc.realtime(sc.build_controller(), torque_limit=sc.torque_limit())
    q0, _ = sc.initial_state()
    with event.install_recorder("numba:compile") as rec:
        ctrl.reset(0.0, q0)
        taus = []
        for k in range(1, 50):
            t = k * 1e-3
            taus.append(ctrl.step(t, sc.trajectory(t).q - 0.01))
        q = sc.trajectory(0.05).q - 0.01
        read_only = q.copy()
        read_only.flags.writeable = False
        taus.append(ctrl.step(0.05, read_only))
        taus.append(ctrl.step(0.051, np.repeat(q, 2)[::2]))  # a strided view: not C-contiguous
        taus.append(ctrl.step(0.052, list(q)))
    assert [ev.data["dispatcher"].py_func.__qualname__ for _, ev in rec.buffer] == []
    assert np.all(np.isfinite(taus))  # the steps ran (a torque each), they did not only return


def test_the_warm_up_leaves_the_controller_as_new() -> None:
    """The warm-up runs on a copy of the controller's record: a controller made with it gives the
    same torques, bit for bit, as a NumPy one (BLFRealtime) whose steps agree to rounding."""
    sc = bc.load_scenario("paper_sampled")
    fast = bc.realtime(sc.build_controller())
    ref = bc.realtime(sc.build_controller(), fast=False)
    q0, _ = sc.initial_state()
    fast.reset(0.0, q0)
    ref.reset(0.0, q0)
    for k in range(1, 200):
        t = k * 1e-3
        q = sc.trajectory(t).q - 0.02 * np.cos(t)
        # rounding: the compiled core and NumPy evaluate the same sums in other orders (~1e-15
        # relative on torques of a few N*m); a state disturbed by the warm-up differs by far more
        np.testing.assert_allclose(fast.step(t, q), ref.step(t, q), rtol=1e-9, atol=1e-9)


def test_compile_ahead_builds_the_cache_a_later_process_loads() -> None:
    """A process that ran compile_ahead for a scenario leaves a later process nothing to compile
    for that scenario's run and its real-time controller (Numba's numba:compile events are
    compiles only: a load from the cache is none)."""
    first = subprocess.run(
        [sys.executable, "-c", "from blfcontrol.compiling import compile_ahead; print(compile_ahead(['paper_sampled']))"],
        capture_output=True, text=True, check=True)
    assert "paper_sampled" in first.stdout
    later = subprocess.run([sys.executable, "-c", (
        "import blfcontrol as bc\n"
        "from numba.core import event\n"
        "sc = bc.load_scenario('paper_sampled').replace(duration=0.05)\n"
        "with event.install_recorder('numba:compile') as rec:\n"
        "    r = bc.simulate(sc)\n"
        "    bc.realtime(sc.build_controller())\n"
        "print(r.meta['path'], len(rec.buffer))\n")], capture_output=True, text=True, check=True)
    assert later.stdout.split() == ["fast", "0"], later.stdout + later.stderr


def test_watching_reports_a_compile_when_it_starts() -> None:
    """watching() calls on_start once, at the first compile, and measures the compiling time."""
    from numba import njit

    @njit
    def fresh(x):  # noqa: ANN001, ANN202 -- a function no cache holds: compiling it is certain
        return x + 1.0

    starts: list[int] = []
    with watching(lambda: starts.append(1)) as spent:
        assert fresh(1.0) == 2.0
        assert fresh(2.0) == 3.0  # the same signature: no second compile
    assert starts == [1] and spent[0] > 0.0
    with watching(lambda: starts.append(2)) as spent:
        fresh(3.0)
    assert starts == [1] and spent[0] == 0.0


def test_a_two_link_model_compiles_no_tree_code() -> None:
    """The model kernels and RK4 for the two-link arm (the model argument None, as
    models.kernels.loop_model gives it), compiled in a new process with an empty cache, compile
    none of the rigid-body tree's kernels: the tree's branch is pruned when they are compiled."""
    import os
    import tempfile

    code = (
        "import numpy as np\n"
        "from numba.core import event\n"
        "import blfcontrol as bc\n"
        "from blfcontrol import integrators\n"
        "from blfcontrol.models import kernels as mk\n"
        "th, q, Y = np.asarray(bc.TwoLinkArm().theta), np.ones(2), np.empty((2, 5))\n"
        "with event.install_recorder('numba:compile') as rec:\n"
        "    mk.regressor(mk.loop_model(bc.TwoLinkArm.kernel), th, q, q, q, Y)\n"
        "    integrators.rk4_hold_kernel(None, th, q.copy(), q.copy(), q, 1e-3, 2, np.empty((10, 2)))\n"
        "print(sorted({ev.data['dispatcher'].py_func.__module__ for _, ev in rec.buffer}))\n")
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env=dict(os.environ, NUMBA_CACHE_DIR=cache))
    modules = out.stdout.strip()
    assert "blfcontrol.models.kernels" in modules, modules  # it compiled here (the cache was empty)
    assert "blfcontrol.models.tree" not in modules, modules


def test_the_loops_are_given_the_two_link_arm_as_none(monkeypatch) -> None:  # noqa: ANN001
    """simulate() hands the sampled loop and the continuous integrator ``None`` for the two-link
    arm (what the test above compiles)."""
    import blfcontrol.fast.continuous as fc
    import blfcontrol.fast.sampled as fs

    seen: dict[str, object] = {}
    for module, name, position in ((fs, "run_chunk", 3), (fc, "integrate", 9)):
        compiled = getattr(module, name)

        def spy(*args, _compiled=compiled, _name=name, _position=position):  # noqa: ANN002, ANN202
            seen.setdefault(_name, args[_position])
            return _compiled(*args)

        monkeypatch.setattr(module, name, spy)
    bc.simulate(bc.load_scenario("paper_sampled").replace(duration=0.002))
    bc.simulate(bc.paper_scenario().replace(duration=0.01, solver=bc.SolverOptions(method="DOP853")))  # the compiled pair's
    assert seen == {"run_chunk": None, "integrate": None}


def test_a_cold_run_takes_the_reference_path_and_the_next_one_compiles(monkeypatch) -> None:  # noqa: ANN001
    """Under the default cold-run policy, a run whose compiled code is not built takes the
    reference path, says why in meta, and agrees with the compiled run (both converged far below
    1e-9 rad: LSODA at rtol 1e-9 against Radau at 1e-12 moved 2.7e-10 rad); the process's next
    such run compiles. Not built is made certain by refusing every compile (a built loop loads
    without any), and a run that is built takes the compiled path under the same policy."""
    from blfcontrol import cold_run as compiling

    sc = bc.paper_scenario().replace(duration=2.0, solver=bc.SolverOptions(method="LSODA"))
    built = bc.simulate(sc)  # the suite's policy compiles: the compiled code is built from here on
    assert built.meta["path"] == "fast"
    monkeypatch.setenv(compiling.COLD_RUN_ENV, "reference")
    monkeypatch.setitem(compiling._state, "reference_runs", 0)  # noqa: SLF001 -- a fresh process's count
    again = bc.simulate(sc)  # built: loaded, nothing to refuse
    assert again.meta["path"] == "fast" and compiling._state["reference_runs"] == 0  # noqa: SLF001
    np.testing.assert_array_equal(again.q, built.q)

    def refuse(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 -- as a compile of the loop would be
        raise compiling.NotBuilt("integrate")

    import blfcontrol.fast.continuous as fc

    monkeypatch.setattr(fc, "_lsoda", refuse)
    cold = bc.simulate(sc)
    assert cold.meta["path"] == "reference" and cold.meta["path_reason"] == compiling.NOT_BUILT
    assert compiling._state["reference_runs"] == 1  # noqa: SLF001
    np.testing.assert_allclose(cold.q, built.q, rtol=0, atol=1e-9)
    assert not compiling.reference_first(sc)  # the next run compiles
    monkeypatch.setitem(compiling._state, "reference_runs", 0)  # noqa: SLF001
    assert compiling.reference_first(sc)
    long = sc.replace(duration=3600.0)  # an hour: the reference path would take longer than a compile
    assert compiling.reference_estimate(long) > compiling.COMPILE_ESTIMATE_S and not compiling.reference_first(long)
    with compiling.compiling_allowed():
        assert not compiling.reference_first(sc)
    monkeypatch.setenv(compiling.COLD_RUN_ENV, "compile")
    assert not compiling.reference_first(sc)
    monkeypatch.setenv(compiling.COLD_RUN_ENV, "later")
    import pytest

    with pytest.raises(bc.ConfigurationError, match="BLFCONTROL_COLD_RUN='later' is not one of reference, compile"):
        compiling.reference_first(sc)


def test_refusing_to_compile_stops_a_compile_before_it_starts_and_only_in_its_thread() -> None:
    """refusing_to_compile raises NotBuilt when a compile would start (the function is then not
    compiled: it compiles normally afterwards), lets a loaded or compiled function run, and
    refuses nothing in another thread; watching() sees no compile in a refused one."""
    import threading

    import pytest
    from numba import njit

    from blfcontrol.cold_run import NotBuilt, refusing_to_compile

    @njit
    def fresh(x):  # noqa: ANN001, ANN202 -- no cache holds it: calling it compiles
        return x * 3.0

    starts: list[int] = []
    with watching(lambda: starts.append(1)) as spent, refusing_to_compile(), pytest.raises(NotBuilt):
        fresh(1.0)
    assert starts == [] and spent[0] == 0.0 and not fresh.signatures
    other: list[float] = []
    with refusing_to_compile():
        worker = threading.Thread(target=lambda: other.append(fresh(2.0)))
        worker.start()
        worker.join()
        assert other == [6.0]  # compiled in the other thread
        assert fresh(1.0) == 3.0  # compiled now: a call, no compile


def test_a_background_build_holds_the_lock_from_the_start(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    """build_in_background takes the build's lock before it returns and hands it to the process
    it starts: a second start is refused at once, and wait_for_background_build returns when
    the process has ended (here a stand-in that only sleeps)."""
    import os
    import time as _time

    from blfcontrol import cold_run as compiling

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))  # a lock of this test's own
    real_popen = subprocess.Popen
    started: list[list[str]] = []

    def sleeper(cmd, **kw):  # noqa: ANN001, ANN003, ANN202 -- the build's process, minus the build
        started.append(cmd)
        return real_popen([sys.executable, "-c", "import time; time.sleep(1.0)"], **kw)

    monkeypatch.setattr(subprocess, "Popen", sleeper)
    t0 = _time.perf_counter()
    assert compiling.build_in_background(["paper"]) is True
    assert compiling.build_in_background(["paper"]) is False  # the first one's lock is held
    assert started[0][-3:] == ["compile", "--background", "paper"] and len(started) == 1
    waited = compiling.wait_for_background_build()
    assert _time.perf_counter() - t0 >= 0.9 and waited > 0.0  # it waited for the sleeper's end
    assert compiling.build_in_background(["paper"]) is True  # free again
    compiling.wait_for_background_build()
    assert os.environ["NUMBA_CACHE_DIR"].endswith("cache")


def _installed_from_a_wheel() -> bool:
    """Whether this blfcontrol was installed from a built wheel (not an editable install or a
    source tree on the path): only a wheel's build compiles the paper's loops into it."""
    import json
    from importlib import metadata
    from pathlib import Path

    try:
        dist = metadata.distribution("blfcontrol")
    except metadata.PackageNotFoundError:
        return False
    direct = dist.read_text("direct_url.json")
    if direct and json.loads(direct).get("dir_info", {}).get("editable"):
        return False
    return Path(bc.__file__).resolve().is_relative_to(Path(dist.locate_file("")).resolve())


def test_the_installed_wheel_carries_the_paper_cache() -> None:
    """A wheel's build (setup.py) compiles the paper's loops into it: the installed files the
    wheel recorded include Numba cache files, and a new process that refuses every compile
    (BLFCONTROL_COLD_RUN=reference, no NUMBA_CACHE_DIR) still runs the paper on the compiled
    path, so that cache is one Numba loads here. The suite runs against the wheel in CI."""
    import os

    import pytest

    if not _installed_from_a_wheel():
        pytest.skip("blfcontrol is not installed from a wheel here (an editable install or a source tree)")
    if os.environ.get("BLFCONTROL_BUILD_CACHE") == "0":
        pytest.skip("BLFCONTROL_BUILD_CACHE=0: the wheel was built without its cache")
    from importlib import metadata

    recorded = [str(f) for f in metadata.distribution("blfcontrol").files or []]
    assert any(f.endswith(".nbi") for f in recorded), "the wheel carries no Numba cache"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BLFCONTROL_COLD_RUN"] = "reference"
    out = subprocess.run([sys.executable, "-c", (
        "import blfcontrol as bc\n"
        "r = bc.simulate(bc.paper_scenario().replace(duration=0.5))\n"
        "print(r.meta['path'], r.meta['path_reason'])\n")], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.split() == ["fast", "None"], out.stdout + out.stderr


def test_build_cache_refuses_a_cache_folder_of_the_users(monkeypatch) -> None:  # noqa: ANN001
    """build_cache fills the package's own cache: with NUMBA_CACHE_DIR set Numba would write
    elsewhere, and the wheel would carry nothing; it says so before compiling."""
    import pytest

    from blfcontrol.compiling import build_cache

    monkeypatch.setenv("NUMBA_CACHE_DIR", "/nonexistent/cache")
    with pytest.raises(RuntimeError, match="unset NUMBA_CACHE_DIR"):
        build_cache()


def test_a_second_arm_size_compiles_nothing() -> None:
    """The compiled loops' records are structs of arrays (typed by the arrays' element types and
    dimensions, not their sizes): after a UR5 (n = 6, p = 42) a Panda (n = 7, p = 49) compiles
    nothing, sampled, continuous (the explicit pairs and LSODA) or in realtime() (each new arm size
    compiled every loop again, ~50 s, when the records were NumPy structured records of sized
    fields)."""
    ur5 = bc.load_scenario("ur5").replace(duration=0.003)
    panda = bc.load_scenario("panda").replace(duration=0.003)
    assert (ur5.n, ur5.robot.p) != (panda.n, panda.robot.p)

    def runs(sc: bc.Scenario) -> list:
        out = [bc.simulate(sc, fast=True)]
        for method in ("DOP853", "LSODA"):
            out.append(bc.simulate(sc.replace(mode="continuous", solver=bc.SolverOptions(method=method)), fast=True))
        rt = sc.build_controller().realtime()
        rt.reset(0.0, sc.initial_state()[0])
        rt.step(1e-3, sc.initial_state()[0])
        return [*out, rt]

    runs(ur5)
    with event.install_recorder("numba:compile") as rec:
        *results, rt = runs(panda)
    assert all(r.meta["path"] == "fast" for r in results) and type(rt).__name__ == "CompiledRealtime"
    assert [ev.data["dispatcher"].py_func.__qualname__ for _, ev in rec.buffer] == []
