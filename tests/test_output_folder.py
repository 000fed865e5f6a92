"""The output folder as one transaction: the old complete set or the new one, never a mix."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import blfcontrol as bc
from blfcontrol.report import check_output_folder, output_folder


def run_cli(*args: str, **kw) -> subprocess.CompletedProcess[str]:  # noqa: ANN003
    return subprocess.run([sys.executable, "-m", "blfcontrol.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_rerun_replaces_the_whole_folder_and_leaves_nothing_beside_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run_cli("run", "paper", "--duration", "1", "--out", str(out), "--quiet", "--export", "csv").returncode == 0
    assert "result.csv" in listing(out)  # a file of the first run that the second does not write
    assert run_cli("run", "paper", "--duration", "2", "--out", str(out), "--quiet").returncode == 0
    assert json.loads((out / "summary.json").read_text())["duration_s"] == 2.0
    assert "result.csv" not in listing(out)  # the new complete set, nothing of the old one
    manifest = json.loads((out / "blfcontrol-output.json").read_text())
    assert manifest["kind"] == "run" and sorted(manifest["files"]) == sorted(set(listing(out)) - {"blfcontrol-output.json"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no lock, temporary or old folder left
    umask = os.umask(0)
    os.umask(umask)
    for f in out.iterdir():  # the user's normal permissions, not mkstemp's 0600
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~umask


def test_a_failed_write_leaves_the_previous_set(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 1}')
        (tmp / "result.npz").write_bytes(b"one")
    before = listing(out)

    class Boom(Exception):
        pass

    with pytest.raises(Boom), output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 2}')
        raise Boom  # a disk-full error, a crash of the writer, ...
    assert listing(out) == before
    with pytest.raises(KeyboardInterrupt), output_folder(out) as tmp:
        (tmp / "result.npz").write_bytes(b"two")
        raise KeyboardInterrupt
    assert listing(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_second_writer_is_refused_while_the_first_writes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text("{}")
        with pytest.raises(bc.ConfigurationError, match="being written by another blfcontrol process"):
            with output_folder(out):
                pass
        # and from another process, on the command line: one line, exit 2, nothing written
        res = run_cli("run", "paper", "--duration", "0.5", "--out", str(out), "--quiet")
        assert res.returncode == 2 and "being written by another" in res.stderr
    assert json.loads((out / "summary.json").read_text()) == {}


def test_bad_out_is_refused_before_the_simulation(tmp_path: Path) -> None:
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("not to be replaced")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out, match in ((foreign, "holds files blfcontrol did not write"), (a_file, "is a file"), (Path("/dev/null"), "not a folder")):
        with pytest.raises(bc.ConfigurationError, match=match):
            check_output_folder(out)
        w0 = time.perf_counter()
        res = run_cli("run", "paper", "--out", str(out), "--quiet")  # 60 s of simulation if it ran first
        assert res.returncode == 2 and match in res.stderr
        assert time.perf_counter() - w0 < 30.0  # refused at once, not after the run (generous: CI start-up)
    assert (foreign / "thesis.tex").read_text() == "not to be replaced" and a_file.read_text() == "x"


def test_a_writer_killed_mid_write_leaves_the_old_set_and_no_trace_after_the_next_run(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 1}')
    # a writer SIGKILLed while writing: its staging folder and lock file stay behind
    code = ("import os, pathlib, sys\n"
            "from blfcontrol.report import output_folder\n"
            f"with output_folder(pathlib.Path({str(out)!r})) as tmp:\n"
            "    (tmp / 'summary.json').write_text('{\"run\": 2}')\n"
            "    os.kill(os.getpid(), 9)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == -9
    assert json.loads((out / "summary.json").read_text()) == {"run": 1}  # the old complete set
    assert len(list(tmp_path.glob(".out.staging-*.tmp"))) == 1  # what the killed writer left
    with output_folder(out) as tmp:  # the lock of a dead process is free; its leftovers are removed
        (tmp / "summary.json").write_text('{"run": 3}')
    assert json.loads((out / "summary.json").read_text()) == {"run": 3}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_load_result_refuses_damaged_and_foreign_files(tmp_path: Path) -> None:
    """A truncated, foreign or inconsistent .npz gives one ConfigurationError, never a traceback."""
    import numpy as np

    r = bc.simulate(bc.paper_scenario().replace(duration=0.05))
    good = r.save(tmp_path / "good.npz")
    assert bc.load_result(good).t.size == r.t.size
    data = good.read_bytes()
    cases = {
        "truncated": data[: len(data) // 2],
        "empty": b"",
        "text": b"not an archive at all",
    }
    for name, blob in cases.items():
        (tmp_path / f"{name}.npz").write_bytes(blob)
    np.save(tmp_path / "bare.npy", np.zeros(3))
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    arrays = {k: np.array(v) for k, v in np.load(good, allow_pickle=False).items()}
    np.savez(tmp_path / "short_q.npz", **{**arrays, "q": arrays["q"][:-1]})
    np.savez(tmp_path / "strings.npz", **{**arrays, "t": np.array(["a"] * arrays["t"].size)})
    expect = {"truncated": "damaged", "empty": "damaged", "text": "damaged", "bare": "bare array",
              "foreign": "missing arrays", "short_q": "q has shape", "strings": "not numbers"}
    for name, match in expect.items():
        f = tmp_path / (f"{name}.npy" if name == "bare" else f"{name}.npz")
        with pytest.raises(bc.ConfigurationError, match=match):
            bc.load_result(f)


def _complete_set(out: Path) -> float:
    """The duration of the complete result set in ``out``; fails on a missing, damaged or mixed set."""
    names = {"figure.png", "summary.json", "result.npz", "crossings.json", "scenario.toml"}
    assert names <= set(p.name for p in out.iterdir()), sorted(p.name for p in out.iterdir())
    summary = json.loads((out / "summary.json").read_text())
    result = bc.load_result(out / "result.npz")
    # one run's files: the summary's duration is the result's, and the scenario file's
    assert summary["duration_s"] == pytest.approx(float(result.t[-1] - result.t[0]), abs=1e-12)
    assert f"duration_s = {summary['simulated_duration_s']}" in (out / "scenario.toml").read_text()
    return float(summary["simulated_duration_s"])


def test_sigkill_at_random_moments_leaves_the_old_or_the_new_set(tmp_path: Path) -> None:
    """A fault campaign: runs into one folder, each SIGKILLed at a random moment (during start-up,
    the simulation or the write); after each the folder holds one complete set, the previous one
    or the new one, never a mix; a last clean run leaves nothing beside the folder."""
    import random

    out = tmp_path / "out"
    assert run_cli("run", "paper", "--duration", "0.5", "--out", str(out), "--quiet").returncode == 0
    have = {0.5}
    rng = random.Random(7)
    for k in range(5):
        duration = 1.0 + k
        proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "run", "paper", "--duration", str(duration),
                                 "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 4.0))
        proc.kill()
        proc.wait()
        held = _complete_set(out)
        assert held in have | {duration}, (held, have, duration)
        have = {held}
    assert run_cli("run", "paper", "--duration", "0.7", "--out", str(out), "--quiet").returncode == 0
    assert _complete_set(out) == 0.7
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def _wait_until_importing_numpy(pid: int, timeout: float = 60.0) -> None:
    """Return once process ``pid`` has loaded NumPy's compiled core: it is then inside the
    package's imports (blfcontrol imports NumPy, SciPy, Numba, Pinocchio, ... in ~1 s)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:  # the command line first: between fork and exec the child still maps the parent's NumPy
            if (b"blfcontrol" in Path(f"/proc/{pid}/cmdline").read_bytes()
                    and "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text()):
                return
        except OSError:
            pass
        time.sleep(0.002)
    raise AssertionError("the process never loaded NumPy")


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the imports")
def test_ctrl_c_while_starting_ends_as_interrupted_without_a_traceback(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "run", "paper", "--duration", "0.5",
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_until_importing_numpy(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and ("aborted" in err or "interrupted" in err), err


def test_sigint_at_random_moments_leaves_the_old_or_the_new_set(tmp_path: Path) -> None:
    """The Ctrl-C twin of the SIGKILL campaign: each interrupted run ends without a traceback
    and leaves one complete set, the previous one or its own partial result (status
    "interrupted"), never a mix."""
    import random

    out = tmp_path / "out"
    assert run_cli("run", "paper", "--duration", "0.5", "--out", str(out), "--quiet").returncode == 0
    rng = random.Random(3)
    previous = _complete_set(out)
    for k in range(2):
        duration = 600.0 + k  # long enough that most interrupts land inside the simulation
        proc = subprocess.Popen([sys.executable, "-m", "blfcontrol.cli", "run", "paper", "--duration", str(duration),
                                 "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        time.sleep(rng.uniform(0.2, 3.0))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode in (0, 130, -signal.SIGINT), err  # -SIGINT: see the sweep campaign's test
        assert "Traceback" not in err, err
        held = _complete_set(out)
        status = json.loads((out / "summary.json").read_text())["status"]
        own = held == duration or (held < duration and "interrupted" in status)
        assert held == previous or own, (held, previous, status)  # the old set, or this run's whole set
        previous = held
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
