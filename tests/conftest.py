"""Shared fixtures: the paper's scenario and short runs reused across tests."""

from __future__ import annotations

import json
import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

# The suite's runs compile what they need at once, as before the cold-run policy (its own tests
# in test_compiling.py set it): which path a test's first run takes must not depend on whether
# this machine's cache was warm. Set before the package is imported; subprocesses inherit it.
os.environ.setdefault("BLFCONTROL_COLD_RUN", "compile")

# The tests of Ctrl-C send real SIGINTs, to this process and to the commands it starts. A suite
# started with SIGINT ignored (a background job of a non-interactive shell: POSIX shells start
# those so, and Python then leaves it ignored; so do the commands it starts, which inherit it)
# would test nothing of them and fail (9 tests, seen): Python's own handler is put back, which
# the commands' processes then get as the default action at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import blfcontrol as bc  # noqa: E402
from blfcontrol.cli import cli  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _work_in_a_folder_of_the_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Run the suite in a folder of its own: what a run leaves in the working folder (MuJoCo
    wrote MUJOCO_LOG.TXT there before the plant took its warnings) stays out of the
    checkout. Every test names its files by absolute paths."""
    before = Path.cwd()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    try:
        yield
    finally:
        os.chdir(before)


def simulate_with_sigint(sc: bc.Scenario, after_s: float = 1.0) -> bc.SimResult:
    """``bc.simulate(sc)`` with a real SIGINT sent to this process ``after_s`` seconds in."""
    timer = threading.Timer(after_s, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        return bc.simulate(sc)
    finally:
        timer.cancel()


@pytest.fixture()
def sigint_run() -> Callable[..., bc.SimResult]:
    """:func:`simulate_with_sigint`, for tests of Ctrl-C mid-run."""
    return simulate_with_sigint


@pytest.fixture(scope="session")
def paper() -> bc.Scenario:
    return bc.paper_scenario()


@pytest.fixture(scope="session")
def short_run(paper: bc.Scenario) -> bc.SimResult:
    """8 s of the paper's setting without saturation (so Eq. (dotVlBound3) holds exactly),
    tight tolerances and a 1 ms grid: the transient, where every term is large, is included."""
    sc = paper.replace(
        duration=8.0,
        actuator=bc.IdealActuator(),
        solver=bc.SolverOptions(rtol=1e-11, atol=1e-13),
    )
    return bc.simulate(sc)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict[str, np.ndarray], Path]:
    """``blfcontrol run paper`` as a user runs it: its summary, its result arrays, its folder."""
    out = tmp_path_factory.mktemp("paper")
    res = CliRunner().invoke(cli, ["run", "paper", "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "result.npz", allow_pickle=False) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    return summary, arrays, out
