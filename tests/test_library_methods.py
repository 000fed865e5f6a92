"""The compiled continuous-time path with the library methods fed the compiled right-hand side:
LSODA (ODEPACK through SciPy's ``odeint``) and CVODE (SUNDIALS' BDF, called from compiled code):
accuracy against a tight Radau run, and every feature of the explicit compiled path (saturation,
disturbances and payload changes as breakpoints, the bound event, stall detection, Ctrl-C keeping
the partial result)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.records import BOUND_EVENT_MARGIN

LSODA = bc.SolverOptions(method="LSODA")  # the project's tolerances, rtol 1e-9, atol 1e-11
CVODE = bc.SolverOptions(method="CVODE")
METHODS = pytest.mark.parametrize("opts", [LSODA, CVODE], ids=["LSODA", "CVODE"])


@pytest.fixture(scope="module")
def radau_paper() -> bc.SimResult:
    """The paper's first 4 s (the transient) by Radau at rtol 1e-11."""
    sc = bc.paper_scenario().replace(duration=4.0, solver=bc.SolverOptions(method="Radau", rtol=1e-11, atol=1e-13))
    return bc.simulate(sc)


def test_lsoda_compiled_and_reference_agree_with_a_tight_radau_run(radau_paper: bc.SimResult) -> None:
    """Both LSODA paths (compiled odeint, reference solve_ivp) within 1e-6 rad of Radau 1e-11 on
    e; each is a different driver of the same ODEPACK method at rtol 1e-9, so they are within its
    global error (measured ~1e-9 rad) of the tight run, far inside the 1e-6 rad criterion."""
    sc = bc.paper_scenario().replace(duration=4.0, solver=LSODA)
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    assert fast.meta["path"] == "fast" and ref.meta["path"] == "reference"
    for r in (fast, ref):
        assert r.meta["status"] == "completed"
        np.testing.assert_array_equal(r.t, radau_paper.t)
        assert np.max(np.abs(r.e - radau_paper.e)) < 1e-6
    assert np.max(np.abs(fast.e - radau_paper.e)) < 1e-7  # what the project's tolerances deliver here
    # the right-hand-side calls are LSODA's own (a few per step), far fewer than DOP853's
    dop = bc.simulate(sc.replace(solver=bc.SolverOptions(method="DOP853")))
    assert fast.meta["solver"]["nfev"] < 0.25 * dop.meta["solver"]["nfev"]


def test_cvode_agrees_with_a_tight_radau_run_and_with_lsoda(radau_paper: bc.SimResult) -> None:
    """CVODE (BDF, rtol 1e-9) within 1e-7 rad of Radau at rtol 1e-11 on e over the transient, as
    LSODA is (its global error at these tolerances, measured ~1e-9 rad), with fewer
    right-hand-side calls than LSODA (its Jacobian's included). CVODE has no reference-path
    driver: asking for one is a clear error, not a silent other method."""
    sc = bc.paper_scenario().replace(duration=4.0, solver=CVODE)
    r = bc.simulate(sc)
    assert r.meta["path"] == "fast" and r.meta["status"] == "completed"
    np.testing.assert_array_equal(r.t, radau_paper.t)
    assert np.max(np.abs(r.e - radau_paper.e)) < 1e-7
    lsoda = bc.simulate(sc.replace(solver=LSODA))
    assert r.meta["solver"]["nfev"] < lsoda.meta["solver"]["nfev"]
    with pytest.raises(bc.ConfigurationError, match="CVODE' runs on the compiled path only.*LSODA"):
        bc.simulate(sc, fast=False)


def test_cvode_runs_an_urdf_arm_as_lsoda_does() -> None:
    """The UR5 (a tree model, another record size: its own compiled right-hand side) by CVODE and
    by LSODA: within 1e-7 rad on e (two integrators at rtol 1e-9, each within ~1e-8 rad of the
    solution over 1 s)."""
    sc = bc.load_scenario("ur5").replace(mode="continuous", duration=1.0)
    a, b = bc.simulate(sc.replace(solver=CVODE)), bc.simulate(sc.replace(solver=LSODA))
    assert a.meta["path"] == "fast" and a.meta["status"] == b.meta["status"] == "completed"
    assert np.max(np.abs(a.e - b.e)) < 1e-7


@METHODS
def test_disturbances_and_payload_changes_are_breakpoints(opts: bc.SolverOptions) -> None:
    """A torque pulse and a payload change: LSODA (one odeint call per segment) or CVODE (a
    restart at each switching time, its stop time) and compiled DOP853 at rtol 1e-11 agree to
    1e-7 rad (both converged; the switching times are exact for both)."""
    base = bc.paper_scenario().replace(duration=4.0, disturbances=(
        bc.TorqueDisturbance(joints=(1,), torque=[3.0], start=1.0, end=1.5),
        bc.PayloadChange(time=2.5, theta=[3.9, 0.25, 0.3, 5.3, 1.1])))
    a = bc.simulate(base.replace(solver=opts))
    b = bc.simulate(base.replace(solver=bc.SolverOptions(method="DOP853", rtol=1e-11, atol=1e-13)))
    assert a.meta["status"] == b.meta["status"] == "completed"
    assert np.max(np.abs(a.e - b.e)) < 1e-7
    assert np.max(np.abs(a.tau - b.tau)) < 1e-5  # N m: the torque amplifies e by the gains (~1e2)


@METHODS
def test_the_bound_event_stops_where_the_explicit_path_stops(opts: bc.SolverOptions) -> None:
    """A tight bound with a weak actuator: the barrier cannot hold it, the run stops at the event
    a relative 1e-6 inside the bound; LSODA's bisection and CVODE's root finding find the time the
    explicit path's does, to the accuracy of the two integrations (1e-6 s here)."""
    sc = bc.paper_scenario().replace(duration=3.0, Delta=np.deg2rad(3.0), e0=np.deg2rad(2.9),
                                     actuator=bc.TorqueSaturation(limit=1.0))
    a = bc.simulate(sc.replace(solver=opts))
    b = bc.simulate(sc.replace(solver=bc.SolverOptions(method="DOP853")))
    assert "reached" in a.meta["status"] and "reached" in b.meta["status"], (a.meta["status"], b.meta["status"])
    assert a.meta["crossings"][0]["joint"] == b.meta["crossings"][0]["joint"]
    assert abs(a.t[-1] - b.t[-1]) < 1e-6
    j = a.meta["crossings"][0]["joint"] - 1
    # the stop state is on the event bound, to the bisection's few ulps (CVODE's root: ~100 ulps)
    # in t times |de/dt| (~1 rad/s)
    assert abs(abs(a.e[-1, j]) - sc.Delta[j] * (1 - BOUND_EVENT_MARGIN)) < 1e-12


@METHODS
def test_a_crawling_run_ends_as_stalled(opts: bc.SolverOptions) -> None:
    """With a stall rate no step of this run reaches (1 s), the run is stopped as stalled after the
    configured number of steps, with the partial result."""
    sc = bc.paper_scenario().replace(duration=5.0, solver=bc.SolverOptions(method=opts.method, stall_step=1.0,
                                                                            stall_steps=50))
    r = bc.simulate(sc)
    assert "stalled" in r.meta["status"], r.meta["status"]
    assert 0 < r.t[-1] < 5.0


@METHODS
def test_a_crawl_far_inside_the_bound_is_a_stall_not_the_bound_event(opts: bc.SolverOptions) -> None:
    """Rows 10 s apart and a stall rate of 1 s: LSODA runs out of steps (``mxstep``) before the
    first row, with |e| far inside its bound. That is a stall: the run used to bisect the failed
    row for a bound event and report "reached the bound" at |e_1| = 2.05 deg of 7."""
    sc = bc.paper_scenario().replace(duration=20.0, output_dt=10.0, solver=bc.SolverOptions(
        method=opts.method, stall_step=1.0, stall_steps=50))
    r = bc.simulate(sc)
    assert "stalled" in r.meta["status"], r.meta["status"]
    assert not r.meta["crossings"]
    assert np.all(np.abs(r.e) < 0.5 * sc.Delta)


def test_a_bound_event_after_a_switch_off_the_grid_is_bisected_from_the_switch() -> None:
    """A 100 N m pulse from 0.25 s drives e_1 to the bound; with rows 0.5 s apart the switch lies
    between rows 0 and 1, and LSODA's bisection started from row 0 with the pulse already on
    (stop at 0.124 s, before the pulse began). It stops where the 10 ms grid and DOP853 do, to
    the two integrations' accuracy."""
    sc = bc.paper_scenario().replace(duration=1.0, disturbances=(
        bc.TorqueDisturbance(joints=(1,), torque=[100.0], start=0.25),))
    coarse = bc.simulate(sc.replace(output_dt=0.5, solver=LSODA))  # 0.5 s rows: odeint_at adds output times
    fine = bc.simulate(sc.replace(output_dt=0.01, solver=bc.SolverOptions(method="DOP853")))
    assert "reached" in coarse.meta["status"] and "reached" in fine.meta["status"]
    assert abs(coarse.t[-1] - fine.t[-1]) < 1e-6


def test_a_failed_odeint_call_is_read_only_where_lsoda_wrote() -> None:
    """``odeint`` leaves its info arrays uninitialized after the call that failed;
    :func:`~blfcontrol.fast.continuous.failed_call` finds that call from the entries before it.
    Checked on a real failure (y' = y^2, y(0) = 1 blows up at t = 1, so the call to t = 1.0 is the
    one that fails) and with the entries after it overwritten by values that would mislead a
    maximum (1e300, NaN, times already passed)."""
    import warnings

    from scipy.integrate import odeint

    from blfcontrol.fast.continuous import failed_call

    times = np.linspace(0.0, 2.0, 21)  # times[10] == 1.0 exactly
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Y, info = odeint(lambda y, t: y * y, [1.0], times, full_output=True, mxstep=5000)
    assert info["message"] != "Integration successful."
    j, t = failed_call(times, info)
    assert j == 10
    assert 0.9 <= t < 1.0  # LSODA got past the last time it reached, short of the singularity
    np.testing.assert_allclose(Y[1:j, 0], 1.0 / (1.0 - times[1:j]), rtol=1e-5)  # odeint's default tolerances
    for junk in (1e300, np.nan, 0.5):
        info["tcur"][j:] = junk
        assert failed_call(times, info) == (j, t)
    # the same through odeint_at with intervals of at most 0.01 (as a coarse grid's rows are split):
    # the entries at the requested times, read the same way
    from blfcontrol.fast.continuous import odeint_at

    Y2, info2 = odeint_at(lambda y, t: y * y, [1.0], times, 0.01, mxstep=5000)
    j2, t2 = failed_call(times, info2)
    assert j2 == 10 and 0.9 <= t2 < 1.0
    np.testing.assert_allclose(Y2[1:j2, 0], 1.0 / (1.0 - times[1:j2]), rtol=1e-5)
    Y3, info3 = odeint_at(lambda y, t: -y, [1.0], times, 0.01)  # no failure: the rows at `times`
    assert info3["message"] == "Integration successful." and Y3.shape == (21, 1) and info3["nst"].size == 20
    np.testing.assert_allclose(Y3[:, 0], np.exp(-times), rtol=1e-5)
    # intervals of 1e6 s cut into 1 ms pieces would be 2e9 output times (16 GB): the pieces grow
    # instead, to a call's rows, with the steps they allow
    Y4, info4 = odeint_at(lambda y, t: -1e-6 * y, [1.0], np.array([0.0, 1e6, 2e6]), 1e-3, mxstep=11000)
    assert info4["message"] == "Integration successful."
    np.testing.assert_allclose(Y4[:, 0], np.exp(-1e-6 * np.array([0.0, 1e6, 2e6])), rtol=1e-5)
    # a requested time 1 ulp after the start: LSODA refuses it and writes no entry at all
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, info = odeint(lambda y, t: -y, [1.0], [0.3, 0.1 * 3, 0.5], full_output=True)
    assert info["message"].startswith("Illegal input")
    assert failed_call(np.array([0.3, 0.1 * 3, 0.5]), info) == (1, 0.3)


def test_a_new_process_loads_the_library_methods_compiled_code_from_the_cache() -> None:
    """The right-hand side and root functions of LSODA and CVODE are compiled once and then read
    from Numba's on-disk cache by every later process (a CLI call, a sweep's worker): a closure
    that captured a compiled function had a cache key that changed with the process, and each
    process compiled them again (~3 s for LSODA, ~1.3 s for CVODE) and added ~250 KB to the cache."""
    import subprocess

    from blfcontrol.fast import sundials

    methods = ["LSODA"] + (["CVODE"] if sundials.available() is None else [])
    for method in methods:  # compiled (or loaded) here, so on disk for the new process
        bc.simulate(bc.paper_scenario().replace(duration=0.01, solver=bc.SolverOptions(method=method)))
    code = (
        "import blfcontrol as bc, blfcontrol.fast.continuous as fc\n"
        "made = {}\n"
        "real = fc._compiled_functions\n"
        "fc._compiled_functions = lambda *a: made.setdefault(a, real(*a))\n"
        f"for m in {methods!r}:\n"
        "    bc.simulate(bc.paper_scenario().replace(duration=0.01, solver=bc.SolverOptions(method=m)))\n"
        "for cv_rhs, cv_roots, lsoda_rhs in made.values():\n"
        "    print(cv_rhs.cache_hits, cv_roots.cache_hits, sum(lsoda_rhs.stats.cache_hits.values()),\n"
        "          sum(lsoda_rhs.stats.cache_misses.values()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    # one set of records' dtypes (the two-link arm's), so one set of compiled functions for both methods
    assert out.stdout.split() == ["1", "1", "1", "0"], out.stdout + out.stderr


def test_odeint_at_splits_only_intervals_longer_than_sub(monkeypatch: pytest.MonkeyPatch) -> None:
    """A grid's intervals differ by ulps (the paper's 1 ms grid: 26 628 of its 60 000 intervals
    are a few ulps longer than the first): those are not split (each split doubled odeint's
    calls, and filling the added times took 0.15 s of Python per run); an interval truly longer
    than ``sub`` is, into equal parts no longer than ``sub``."""
    import blfcontrol.fast.continuous as fc
    from blfcontrol.records import output_grid

    asked = []
    real = fc.odeint

    def recording(f, y0, t, **kw):  # noqa: ANN001, ANN003, ANN202
        asked.append(np.array(t))
        return real(f, y0, t, **kw)

    monkeypatch.setattr(fc, "odeint", recording)
    times = output_grid(0.0, 6.0, 1e-3)
    assert np.diff(times).max() > times[1] - times[0]  # the case: some intervals longer by rounding
    Y, _ = fc.odeint_at(lambda y, t: -y, [1.0], times, float(times[1] - times[0]))
    assert asked[-1].size == times.size  # no time added
    np.testing.assert_allclose(Y[:, 0], np.exp(-times), rtol=1e-6)  # odeint's default tolerances
    Y, _ = fc.odeint_at(lambda y, t: -y, [1.0], np.array([0.0, 0.25, 1.0]), 0.1)
    # 0.25 s in 3 equal parts, 0.75 s in 8: the fewest with none longer than 0.1 s
    expected = np.concatenate([0.25 * np.arange(3) / 3, 0.25 + 0.75 * np.arange(9) / 8])
    np.testing.assert_allclose(asked[-1], expected, rtol=0, atol=1e-15)  # a few ulps of the times
    assert Y.shape == (3, 1)
    np.testing.assert_allclose(Y[:, 0], np.exp(-np.array([0.0, 0.25, 1.0])), rtol=1e-6)


@METHODS
def test_ctrl_c_keeps_the_rows_so_far(opts: bc.SolverOptions, sigint_run) -> None:
    """SIGINT in the middle of the integration: the partial result, status interrupted; the rows
    are those of an uninterrupted run."""
    sc = bc.paper_scenario().replace(duration=3000.0, solver=opts)
    if opts.method == "CVODE":  # ~20x faster: a longer run with fewer rows, so 1 s falls in its integration
        sc = sc.replace(duration=40000.0, output_dt=0.02)
    bc.simulate(sc.replace(duration=0.1))  # loaded
    r = sigint_run(sc, 1.0)
    assert "interrupted" in r.meta["status"], r.meta["status"]
    assert 0 < r.t[-1] < sc.duration
    whole = bc.simulate(sc.replace(duration=float(r.t[-1])))
    # the same steps' rows, except near the end: the shorter run ends at its own duration (LSODA's
    # tcrit, CVODE's stop time), so its last steps differ. Before that the rows come from the same
    # steps (1e-11: far below the solver's tolerance, rounding of the dense output only); the last
    # rows differ by the integration's own error, within its tolerance (rtol 1e-9 on states of
    # order 1; one such row of 1.9e-11 was seen at t = 12 600 s)
    end = r.t.size - 20
    np.testing.assert_allclose(r.e[:end], whole.e[:end], rtol=0, atol=1e-11)
    np.testing.assert_allclose(r.e[end:], whole.e[end:r.t.size], rtol=0, atol=1e-9)


def test_cvode_without_the_sundials_libraries_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # noqa: ANN001
    """Where scikit-sundae's libraries are missing, a CVODE run says what is missing and what to
    do (install it, or choose LSODA) before anything runs."""
    from blfcontrol.fast import sundials

    monkeypatch.setattr(sundials, "_library_dirs", lambda: [str(tmp_path)])
    sundials._libraries.cache_clear()
    try:
        assert "scikit-sundae" in sundials.available()
        with pytest.raises(bc.ConfigurationError, match="no libsundials_core.*pip install 'scikit-sundae.*LSODA"):
            bc.simulate(bc.paper_scenario().replace(duration=0.1, solver=CVODE))
    finally:
        sundials._libraries.cache_clear()


def test_cvode_names_its_return_flags() -> None:
    """The names in a failed CVODE run's status are CVODE's own (cvode.h), read from the string
    CVODE allocates (and freed: many calls leave the process's memory where it was)."""
    from blfcontrol.fast import sundials

    if not sys.platform.startswith("linux"):
        pytest.skip("measured with Linux's maxrss (KiB)")
    import resource
    cv = sundials.Cvode(2, 0, 0, rtol=1e-6, atol=1e-9, max_step=np.inf, max_steps=10)  # no C objects made yet
    assert cv.flag_name(sundials.CV_TOO_MUCH_WORK) == "CV_TOO_MUCH_WORK"
    assert cv.flag_name(-4) == "CV_CONV_FAILURE"
    assert cv.flag_name(-10) == "CV_REPTD_RHSFUNC_ERR"
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(500_000):
        cv.flag_name(-3)
    # a 24-byte string not freed keeps a 32-byte chunk of malloc's: 500 000 of them are ~15 MiB
    # (measured: 13 MiB of maxrss); freed, each call reuses the last one's (measured: none).
    # maxrss is in KiB on Linux.
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 5 * 1024
