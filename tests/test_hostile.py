"""Hostile inputs: one test per finding of a hostile probe, each saying what the probe did and what
must happen instead. A new probe's findings are added here, under the class they belong to.

Classes: data loss (a user's file deleted or overwritten), torn (a set of files left half
written), silent-wrong (a result that says something other than what ran), hangs (cost growing
faster than the work), tracebacks (an error that is not the package's one line).
"""

from __future__ import annotations

import json
import re
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.report import MANIFEST, check_output_folder, output_folder


def run_cli(*args: str, **kw) -> subprocess.CompletedProcess[str]:  # noqa: ANN003
    return subprocess.run([sys.executable, "-m", "blfcontrol.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` and its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def tiny_sweep(tmp: Path) -> Path:
    """A sweep file of two short sampled runs of the paper's arm."""
    base = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    (tmp / "base.toml").write_text(base.replace("duration_s = 60.0", "duration_s = 0.05"))
    f = tmp / "sweep.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nruns = 2\nseed = 1\nlate_after_s = 0.025\n')
    return f


def a_run_folder(out: Path) -> Path:
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 1}')
    return out


# --- data loss: blfcontrol replaces or deletes only what it wrote (its manifest says what) -------------

def test_a_run_into_a_sweeps_folder_is_refused_and_the_sweep_kept(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    bc.sweep(tiny_sweep(tmp_path), out, workers=1)
    before = snapshot(out)
    assert {"runs.jsonl", "sweep.json", "runs.csv", MANIFEST} <= set(before)
    for kind in ("run", "compare"):
        with pytest.raises(bc.ConfigurationError, match="holds a sweep's output"):
            check_output_folder(out, kind)
    res = run_cli("run", "paper", "--duration", "0.05", "--out", str(out), "--quiet")
    assert res.returncode == 2 and "holds a sweep's output" in res.stderr, res.stderr
    assert snapshot(out) == before
    runs = json.loads((out / "summary.json").read_text())["runs"]
    bc.sweep(tiny_sweep(tmp_path), out, workers=1)  # the sweep itself resumes there (nothing left to run)
    assert json.loads((out / "summary.json").read_text())["runs"] == runs >= 1


def test_a_users_file_beside_an_output_is_never_deleted(tmp_path: Path) -> None:
    out = a_run_folder(tmp_path / "out")
    (out / "thesis.tex").write_text("three years of work")
    with pytest.raises(bc.ConfigurationError, match=r"did not write there \(thesis.tex\)"):
        check_output_folder(out)
    res = run_cli("run", "paper", "--duration", "0.05", "--out", str(out), "--quiet")
    assert res.returncode == 2 and "thesis.tex" in res.stderr, res.stderr
    assert (out / "thesis.tex").read_text() == "three years of work"
    # a folder with a summary.json but no manifest (the user's, or an older version's output)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("{}")
    (mine / "thesis.tex").write_text("x")
    with pytest.raises(bc.ConfigurationError, match="earlier blfcontrol version"):
        check_output_folder(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["summary.json", "thesis.tex"]


def test_a_killed_writers_probe_and_manifest_temporaries_do_not_block_the_folder(tmp_path: Path) -> None:
    out = a_run_folder(tmp_path / "out")
    (out / ".blfcontrol-probe-abc123xy").mkdir()  # SIGKILLed between the probe's mkdir and rmdir
    (out / f"{MANIFEST}.k2j4h5g6.tmp").write_text("{")  # ... or while its manifest was written
    with output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 2}')
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "summary.json"]


def test_a_compare_sub_folder_is_said_to_be_one(tmp_path: Path) -> None:
    with output_folder(tmp_path / "cmp", "compare") as tmp:
        (tmp / "a_BLF").mkdir()
        (tmp / "a_BLF" / "summary.json").write_text("{}")
        (tmp / "compare.json").write_text("[]")
    with pytest.raises(bc.ConfigurationError, match="is part of a compare's output in"):
        check_output_folder(tmp_path / "cmp" / "a_BLF")


def test_a_file_put_in_the_folder_while_the_output_is_written_stops_the_replacement(tmp_path: Path) -> None:
    out = a_run_folder(tmp_path / "out")
    with pytest.raises(bc.ConfigurationError, match="notes.txt"), output_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"run": 2}')
        (out / "notes.txt").write_text("written meanwhile")
    assert (out / "notes.txt").read_text() == "written meanwhile"
    assert json.loads((out / "summary.json").read_text()) == {"run": 1}  # the old set, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the staging folder removed


def test_a_sweep_refuses_a_users_folder_and_a_runs_folder(tmp_path: Path) -> None:
    user = tmp_path / "user"
    user.mkdir()
    (user / "runs.csv").write_text("my,own,table\n")
    run_folder = a_run_folder(tmp_path / "run")
    before = {f: snapshot(f) for f in (user, run_folder)}
    spec = tiny_sweep(tmp_path)
    with pytest.raises(bc.ConfigurationError, match="did not write"):
        bc.sweep(spec, user, workers=1)
    with pytest.raises(bc.ConfigurationError, match="holds a run's output"):
        bc.sweep(spec, run_folder, workers=1)
    res = run_cli("sweep", str(spec), "--out", str(user), "--quiet")
    assert res.returncode == 2 and "runs.csv" in res.stderr, res.stderr
    assert {f: snapshot(f) for f in (user, run_folder)} == before


def test_symlink_working_folder_and_unwritable_out_are_refused_before_the_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    with pytest.raises(bc.ConfigurationError, match="symbolic link"):
        check_output_folder(link)
    assert link.is_symlink()
    monkeypatch.chdir(target)
    for here in (".", str(tmp_path)):
        with pytest.raises(bc.ConfigurationError, match="the folder you are working in"):
            check_output_folder(here)
    if os.geteuid() != 0:  # root writes into a read-only folder all the same
        ro = a_run_folder(tmp_path / "ro")
        ro.chmod(0o555)
        try:
            with pytest.raises(bc.ConfigurationError, match="cannot write in"):
                check_output_folder(ro)
        finally:
            ro.chmod(0o755)


# --- torn: one output's staging is never another's leftover --------------------------------------------

def test_writing_res_leaves_the_live_staging_of_res_v2_alone(tmp_path: Path) -> None:
    with output_folder(tmp_path / "res.v2") as tmp_v2:
        (tmp_v2 / "result.npz").write_bytes(b"v2")
        with output_folder(tmp_path / "res") as tmp_res:  # cleans up what a killed writer of res left
            (tmp_res / "result.npz").write_bytes(b"res")
        assert (tmp_v2 / "result.npz").read_bytes() == b"v2"
    assert (tmp_path / "res.v2" / "result.npz").read_bytes() == b"v2"
    assert (tmp_path / "res" / "result.npz").read_bytes() == b"res"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "res.v2"]


# --- silent-wrong: every row and every run says what ran ------------------------------------------------

def _sweep_file(tmp: Path, body: str) -> Path:
    tiny_sweep(tmp)
    f = tmp / "s.toml"
    f.write_text('[sweep]\nbase = "base.toml"\nruns = 2\n' + body)
    return f


@pytest.mark.parametrize(("body", "match"), [
    ('[[sweep.grid]]\nkey = "simulation.seed"\nvalues = [7, 8, 9]\n', "sets each run's seed itself"),
    ('[[sweep.random]]\nkey = "simulation.seed"\nkind = "uniform"\nlow = 0\nhigh = 9\n', "sets each run's seed itself"),
    ('[[sweep.grid]]\nkey = "controller.K"\nvalues = [1.0]\n[[sweep.grid]]\nkey = "controller.K"\nvalues = [2.0]\n',
     r"sweep.grid\[1\].key.*sets what sweep.grid\[0\]"),
    ('[[sweep.grid]]\nkey = "controller.k"\nvalues = [[80.0, 20.0]]\n'
     '[[sweep.random]]\nkey = "controller.k"\nkind = "uniform"\nlow = 10\nhigh = 90\nsize = 2\n',
     r"sweep.random\[0\].key.*sets what sweep.grid\[0\]"),
    ('[[sweep.grid]]\nkey = "bound.Delta_deg"\nvalues = [6.0]\n[[sweep.grid]]\nkey = "bound.Delta_rad"\nvalues = [0.1]\n',
     "'bound.Delta_rad' sets what"),
    ('[[sweep.grid]]\nkey = "initial.error_deg"\nvalues = [1.0]\n'
     '[[sweep.random]]\nkey = "initial.error"\nkind = "fraction_of_bound"\nlow = -0.5\nhigh = 0.5\n', "sets what"),
    ('[[sweep.random]]\nkey = "controller.K"\nkind = "uniform"\nlow = -1.7e308\nhigh = 1.7e308\n', "finite range"),
    ('[[sweep.random]]\nkey = "controller.K"\nkind = "uniform"\nlow = 1\nhigh = 2\nsize = 2000000000\n', "from 1 to"),
])
def test_a_sweep_whose_rows_would_not_say_what_ran_is_refused(tmp_path: Path, body: str, match: str) -> None:
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.load_sweep(_sweep_file(tmp_path, body))


@pytest.mark.parametrize(("edit", "match"), [
    (lambda row: {**row, "peak_bound_ratio": "NaN"}, "peak_bound_ratio = 'NaN' is not a number"),
    (lambda row: {**row, "crossings": "0"}, "crossings = '0' is not int"),
    (lambda row: {**row, "constraint_held": 1}, "constraint_held = 1 is not bool"),
    (lambda row: {k: v for k, v in row.items() if k != "status"}, "with a status"),
    (lambda row: {k: v for k, v in row.items() if k != "wall_s"}, "'wall_s' is missing"),
    (lambda row: {**row, "extra": 1}, "'extra' is not a field"),
])
def test_a_hand_edited_journal_row_is_refused_field_by_field(tmp_path: Path, edit, match: str) -> None:  # noqa: ANN001
    out = tmp_path / "sw"
    spec = tiny_sweep(tmp_path)
    bc.sweep(spec, out, workers=1)
    journal = out / "runs.jsonl"
    rows = [json.loads(line) for line in journal.read_text().splitlines()]
    journal.write_text("".join(json.dumps(r) + "\n" for r in [edit(rows[0]), *rows[1:]]))
    with pytest.raises(bc.ConfigurationError, match=match):
        bc.sweep(spec, out, workers=1)


def test_a_resume_after_the_bases_urdf_was_edited_is_refused(tmp_path: Path) -> None:
    from blfcontrol.models.urdf import BUNDLED_ARMS, example_robot_data_path

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(example_robot_data_path(BUNDLED_ARMS["ur5"]["urdf"]).read_text())
    base = (Path(bc.__file__).parent / "scenarios" / "ur5.toml").read_text()
    assert 'model = "ur5"' in base, "the bundled ur5 scenario changed: update this test"
    (tmp_path / "base.toml").write_text(base.replace('model = "ur5"', 'model = "urdf"\nurdf = "arm.urdf"'))
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nbase = "base.toml"\n')
    sw = bc.load_sweep(spec)
    info_files = bc.sweeping.input_digests(sw)
    assert list(info_files) == ["arm.urdf"]  # relative to the base: a project moved whole resumes
    out = tmp_path / "sw"
    out.mkdir()
    bc.sweeping._claim(out, sw, resuming=False)  # what a sweep's first run writes (sweep.json)
    bc.sweeping._claim(out, sw, resuming=True)  # unchanged: resumes
    import shutil

    moved = tmp_path.parent / (tmp_path.name + "_moved")  # the project moved whole: resumes too
    shutil.copytree(tmp_path, moved)
    bc.sweeping._claim(moved / "sw", bc.load_sweep(moved / "s.toml"), resuming=True)
    urdf.write_text(urdf.read_text().replace('<mass value="', '<mass value="1', 1))  # the arm edited
    with pytest.raises(bc.ConfigurationError, match="arm.urdf changed since this sweep's first runs"):
        bc.sweeping._claim(out, bc.load_sweep(spec), resuming=True)


def test_duration_given_on_the_command_line_is_derived_as_in_the_file(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    """``bound.from_joint_limits`` derives the sides over the run: with ``--duration 20`` over a
    file of 0.5 s, the sides are those of the file saying 20 s (the probe's joint reached past
    its limit while the summary said the constraint held)."""
    import re

    base = (Path(bc.__file__).parent / "scenarios" / "panda.toml").read_text()
    text = base.replace("[bound]\n", "[bound]\nfrom_joint_limits = true\n", 1)
    text = text.replace("amplitude_rad = [0.4, 0.3,", "amplitude_rad = [0.4, 0.95,")  # joint 2 near its limit
    short, long_ = tmp_path / "short.toml", tmp_path / "long.toml"
    short.write_text(re.sub(r"duration_s = [0-9.]+", "duration_s = 0.5", text))
    long_.write_text(re.sub(r"duration_s = [0-9.]+", "duration_s = 20.0", text))
    derived = bc.load_scenario(short, overrides={"duration_s": 20.0})
    assert derived.duration == 20.0
    assert derived.bounds[1][1] < bc.load_scenario(short).bounds[1][1]  # the override matters here
    assert np.array_equal(derived.bounds, bc.load_scenario(long_).bounds)
    seen = []

    class Stop(Exception):
        pass

    def capture(sc, quiet):  # noqa: ANN001, ANN202, ARG001
        seen.append(sc)
        raise Stop

    monkeypatch.setattr(bc.cli, "_simulate", capture)
    with pytest.raises(Stop):
        bc.cli.main(["run", str(short), "--duration", "20", "--out", str(tmp_path / "o"), "--quiet"])
    assert np.array_equal(seen[0].bounds, derived.bounds)


# --- hangs: the work grows at most as fast as the sizes ------------------------------------------------

def python_lines(fn) -> int:  # noqa: ANN001
    """The Python lines executed by ``fn()`` (every frame): the work a Python loop does, counted
    rather than timed. Compiled code is not counted (it does not run Python)."""
    count = [0]

    def tracer(frame, event, arg):  # noqa: ANN001, ANN202, ARG001
        if event == "line":
            count[0] += 1
        return tracer

    sys.settrace(tracer)
    try:
        fn()
    finally:
        sys.settrace(None)
    return count[0]


def _pulse_train(pulses: int, fast: bool) -> bc.Scenario:  # noqa: FBT001
    duration = 0.2
    width = duration / (2 * pulses)
    dist = tuple(bc.TorqueDisturbance(joints=(1 + k % 2,), torque=[0.1], start=2 * k * width, end=(2 * k + 1) * width)
                 for k in range(pulses))
    dist += tuple(bc.PayloadChange(time=duration * (k + 0.5) / 20, theta=bc.TwoLinkArm().theta * 1.01) for k in range(20))
    sc = bc.paper_scenario().replace(duration=duration, disturbances=dist)
    return sc if fast else sc.replace(mode="sampled", rate_hz=1000.0)


@pytest.mark.parametrize("path", ["compiled continuous", "reference sampled"])
def test_a_run_is_linear_in_its_torque_pulses(path: str) -> None:
    """10x the pulses, at most 10x the work (the Python lines of the whole run): the probe's
    continuous runs were quadratic (1600 pulses: 13 s for 0.2 s; 10 000: not done in 200 s)."""
    fast = path == "compiled continuous"
    bc.simulate(_pulse_train(30, fast), fast=fast or False)  # compile (or load) first: compiling is Python too
    small = python_lines(lambda: bc.simulate(_pulse_train(30, fast), fast=fast or False))
    large = python_lines(lambda: bc.simulate(_pulse_train(300, fast), fast=fast or False))
    assert large <= 10 * small, (small, large)


def test_the_sweep_summary_is_linear_in_the_runs(tmp_path: Path) -> None:
    """The summary of 10x the rows, at most 10x the work: its failed-run list compared every row
    with every other (32 000 rows: 41 s; 10^6 rows allowed: hours)."""
    spec = bc.load_sweep(tiny_sweep(tmp_path))

    class Row(dict):
        """A row whose comparisons are Python, so that the line count sees them too."""

        def __eq__(self, other: object) -> bool:
            return dict.__eq__(self, other)

        __hash__ = None  # type: ignore[assignment]

    def rows(k: int) -> list[dict]:
        return [Row({"run": i, "seed": i, "status": "failed: x" if i % 2 else "completed", "peak_bound_ratio": 0.5,
                 "crossings": 0, "constraint_held": True, "late_error_deg": 0.1, "peak_torque_Nm": 1.0,
                 "wall_s": 0.01, "bound_ratio_1": 0.5, "bound_ratio_2": 0.4}) for i in range(k)]

    small = python_lines(lambda: bc.sweeping.sweep_summary(spec, rows(300)))
    large = python_lines(lambda: bc.sweeping.sweep_summary(spec, rows(3000)))
    assert large <= 10 * small, (small, large)
    bc.sweeping._write_summary(tmp_path, spec, rows(30))
    assert json.loads((tmp_path / "summary.json").read_text())["runs_failed"][:3] == [1, 3, 5]


# --- tracebacks and silent-wrong API inputs: one error of the package's, naming what is wrong ------------

def test_api_arguments_of_the_wrong_type_get_the_packages_error() -> None:
    sc = bc.paper_scenario().replace(duration=0.05)
    ctrl = sc.build_controller()
    cases = [
        (lambda: bc.simulate("paper"), r"simulate\(\) takes a Scenario, got str .*load_scenario\('paper'\)"),
        (lambda: bc.simulate(sc, fast="no"), "fast must be None, True or False, got 'no'"),  # ran as fast=True
        (lambda: bc.load_scenario(5), "named by a file path or a bundled name"),
        (lambda: bc.realtime(ctrl, torque_limit=[1, 2, 3]), r"torque_limit must be a number or one per joint \(2\)"),
        (lambda: bc.realtime(object()), "realtime\\(\\) takes an output-feedback controller"),
        (lambda: bc.realtime(ctrl, fast="yes"), "fast must be None, True or False"),
    ]
    for call, match in cases:
        with pytest.raises(bc.ConfigurationError, match=match):
            call()


@pytest.mark.parametrize("fast", [True, False])
def test_a_step_at_an_unusable_time_is_refused_and_changes_nothing(fast: bool) -> None:  # noqa: FBT001
    """step(inf), step(nan), step(1e300) returned NaN torque and broke every later step; now each is
    refused, and the next step is what it would have been without them."""
    sc = bc.paper_scenario()
    q0 = sc.trajectory(0.0).q - sc.e0
    rt, twin = bc.realtime(sc.build_controller(), fast=fast), bc.realtime(sc.build_controller(), fast=fast)
    for c in (rt, twin):
        c.reset(0.0, q0)
        c.step(0.001, q0)
    for bad in (np.inf, -np.inf, np.nan, 1e300, 2.0**32):
        with pytest.raises(bc.ConfigurationError, match="step time t"):
            rt.step(bad, q0)
    np.testing.assert_array_equal(rt.step(0.002, q0), twin.step(0.002, q0))
    with pytest.raises(bc.ConfigurationError, match="reset time t0"):
        rt.reset(np.inf, q0)


def test_user_barriers_that_break_the_contract_are_refused_or_run_on_the_reference() -> None:
    sc = bc.paper_scenario().replace(duration=0.05)

    class UnknownKernel(bc.LogBarrier):
        kernel = 17  # an id no compiled form has: it ran another barrier's formula

    class ScalarGain(bc.LogBarrier):
        def gain(self, e):  # noqa: ANN001, ANN202
            return 1.0  # one number for every joint: broadcast silently before

    unknown = sc.replace(controller=sc.controller.replace(barrier=UnknownKernel(Delta=sc.Delta, K=2.0)))
    r = bc.simulate(unknown)
    assert r.meta["path"] == "reference" and "kernel = 17" in r.meta["path_reason"]
    with pytest.raises(bc.ConfigurationError, match="kernel = 17"):
        bc.simulate(unknown, fast=True)
    with pytest.raises(bc.ConfigurationError, match="one positive, finite gain per joint"):
        sc.replace(controller=sc.controller.replace(barrier=ScalarGain(Delta=sc.Delta, K=2.0))).build_controller()


@pytest.mark.parametrize("fast", [None, False])
@pytest.mark.parametrize("mode", ["continuous", "sampled", "LSODA"])
def test_a_huge_disturbance_stops_the_run_as_non_finite_on_every_path(fast, mode: str) -> None:  # noqa: ANN001
    """A 1e300 N*m pulse: ZeroDivisionError in the compiled integrator, TypeError on the reference;
    now the run stops where the state leaves the reals and keeps what came before. With LSODA
    (mode "LSODA": continuous) the reference path retried a NaN derivative without end and the
    compiled one said "illegal input" (its norms of a 1e300 derivative overflow)."""
    pulse = bc.TorqueDisturbance(joints=(1,), torque=[1e300], start=0.05, end=0.1)
    sc = bc.paper_scenario().replace(duration=0.2, mode="sampled" if mode == "sampled" else "continuous",
                                     disturbances=(pulse,))
    if mode == "LSODA":
        sc = sc.replace(solver=bc.SolverOptions(method="LSODA"))
    r = bc.simulate(sc, fast=fast)
    assert not r.completed and "non-finite" in r.status
    assert 0.04 < r.t[-1] <= 0.06 and np.isfinite(r.q).all()


def test_files_that_ask_for_too_much_are_refused_before_allocating(tmp_path: Path) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 20000 + "]" * 20000 + "\n")
    for load in (bc.load_scenario, bc.load_sweep):
        with pytest.raises(bc.ConfigurationError, match="nested too deeply"):
            load(deep)
    # a result archive whose header declares 10^11 rows
    r = bc.simulate(bc.paper_scenario().replace(duration=0.05))
    good = r.save(tmp_path / "good.npz")
    arrays = dict(np.load(good, allow_pickle=False))
    import zipfile

    crafted = tmp_path / "crafted.npz"
    with zipfile.ZipFile(crafted, "w") as zf:
        for name, a in arrays.items():
            data = bytearray()
            header = {"descr": np.lib.format.dtype_to_descr(a.dtype), "fortran_order": False,
                      "shape": (10**11, *a.shape[1:]) if name == "q" else a.shape}
            import io

            buf = io.BytesIO()
            np.lib.format.write_array_header_1_0(buf, header)
            data += buf.getvalue() + a.tobytes()
            zf.writestr(f"{name}.npy", bytes(data))
    with pytest.raises(bc.ConfigurationError, match=r"declares shape \(100000000000, 2\)"):
        bc.load_result(crafted)


def test_size_limit_errors_name_the_key_to_change() -> None:
    from blfcontrol.scenario_file import scenario_from_dict

    base = bc.scenario_file.read_toml(Path(bc.__file__).parent / "scenarios" / "paper.toml")
    cases = [({"duration_s": 1e6, "simulation": {"output_dt_s": 1e-6}}, "simulation.output_dt_s"),
             ({"solver": {"method": "LSODA", "max_step_s": 1.1e-7}}, "solver.max_step_s")]
    for change, key in cases:
        data = json.loads(json.dumps(base))
        for k, v in change.items():
            data[k] = {**data.get(k, {}), **v} if isinstance(v, dict) else v
        with pytest.raises(bc.ConfigurationError, match=rf": {re.escape(key)}: ") as err:
            scenario_from_dict(data)
        assert "controller" not in str(err.value).split(":")[1]
    real = bc.scenario_file.read_toml(Path(bc.__file__).parent / "scenarios" / "panda_real.toml")
    real["simulation"]["mode"] = "continuous"  # a plant error: it was filed under controller:
    with pytest.raises(bc.ConfigurationError, match=r": simulation.plant: plant = 'mujoco' needs mode = 'sampled'"):
        scenario_from_dict(real)


def test_a_bound_whose_delta_contradicts_its_sides_is_refused() -> None:
    """With both sides given they are the bound, each within Delta: a side past Delta contradicts
    it (it was ignored silently); sides inside Delta are a tightened bound, as from_joint_limits
    writes it, and such a file reads back (a review found the written form refused)."""
    from blfcontrol.scenario_file import scenario_from_dict, scenario_to_dict

    data = bc.scenario_file.read_toml(Path(bc.__file__).parent / "scenarios" / "paper.toml")
    data["bound"] = {"Delta_deg": [3.0, 7.0], "Delta_lower_deg": [4.0, 4.0], "Delta_upper_deg": [4.0, 4.0]}
    with pytest.raises(bc.ConfigurationError, match="bound.Delta_deg: is smaller than Delta_lower or Delta_upper on joint 1"):
        scenario_from_dict(data)
    data["bound"] = {"Delta_deg": [7.0, 7.0, 7.0], "Delta_lower_deg": 5.0, "Delta_upper_deg": 7.0}
    with pytest.raises(bc.ConfigurationError, match="Delta"):  # a wrong length: the package's error, not NumPy's
        scenario_from_dict(data)
    data["bound"] = {"Delta_deg": [7.0, 7.0], "Delta_lower_deg": [3.5, 7.0], "Delta_upper_deg": [7.0, 3.5]}
    (sc,) = scenario_from_dict(data)
    odd = sc.replace(Delta_lower=np.deg2rad([3.0, 4.0]), Delta_upper=np.deg2rad([4.0, 3.0]))  # inside Delta = 7 deg
    (back,) = scenario_from_dict(scenario_to_dict(odd))
    np.testing.assert_array_equal(back.bounds, odd.bounds)
    np.testing.assert_array_equal(back.Delta, odd.Delta)


# --- misleading: errors and messages say what happened ---------------------------------------------

def test_a_folder_named_like_a_bundled_scenario_does_not_hide_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    assert bc.load_scenario("paper").name == "paper"
    (tmp_path / "mine").mkdir()
    with pytest.raises(bc.ConfigurationError, match="'mine' is a folder, not a scenario file"):
        bc.load_scenario("mine")


@pytest.mark.parametrize("transient", ["60", "1e9", "inf", "nan", "-1"])
def test_compare_refuses_a_transient_outside_the_runs(tmp_path: Path, transient: str) -> None:
    """Past the run (the paper's is 60 s), inf or nan silently used the whole run while the table's
    header said otherwise; now refused before any run."""
    res = run_cli("compare", "paper", "--transient", transient, "--out", str(tmp_path / "c"), "--quiet")
    assert res.returncode == 2 and "--transient" in res.stderr and "shortest run" in res.stderr, res.stderr
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(("sig", "code"), [("SIGTERM", 143), ("SIGINT", 130)])
def test_an_interrupt_while_writing_says_the_outputs_are_whole(tmp_path: Path, monkeypatch, sig: str,  # noqa: ANN001
                                                                code: int) -> None:
    import signal

    from blfcontrol import report

    real = report.write_report

    def write_then_signal(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        os.kill(os.getpid(), getattr(signal, sig))  # held off until the write is done
        return real(*args, **kw)

    monkeypatch.setattr(report, "write_report", write_then_signal)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exit_:
        bc.cli.main(["run", "paper", "--duration", "0.05", "--out", str(out), "--quiet", "--no-figure"])
    assert exit_.value.code == code
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"  # written whole


# --- MuJoCo's inputs confined to --root ---------------------------------------------------------------

def _panda_mjcf_scenario(root: Path, xml: str) -> Path:
    (root / "arm.xml").write_text(xml)
    text = (Path(bc.__file__).parent / "scenarios" / "panda_real.toml").read_text()
    assert 'mjcf = "panda_independent"' in text, "the bundled panda_real scenario changed: update this test"
    (root / "s.toml").write_text(text.replace('mjcf = "panda_independent"', 'mjcf = "arm.xml"'))
    return root / "s.toml"


def test_mujoco_reads_no_file_outside_root_through_nested_includes_or_a_second_compiler(tmp_path: Path) -> None:
    """MuJoCo resolves a nested <include> against the main file's folder, and merges every
    <compiler>: both reached files outside --root past the check."""
    from blfcontrol.models.mujoco_plant import bundled_mjcf

    base = bundled_mjcf("panda_independent").read_text()
    root = tmp_path / "root"
    (root / "sub").mkdir(parents=True)
    (tmp_path / "secret.xml").write_text("<mujoco/>")
    # sub/inner.xml includes "../secret.xml": against sub/ that is root/secret.xml (inside), against
    # the main file's folder (MuJoCo's rule) it is tmp/secret.xml (outside)
    (root / "secret.xml").write_text("<mujoco/>")
    (root / "sub" / "inner.xml").write_text('<mujoco><include file="../secret.xml"/></mujoco>')
    nested = base.replace("<worldbody>", '<include file="sub/inner.xml"/>\n  <worldbody>', 1)
    with pytest.raises(bc.ConfigurationError, match="outside the allowed root"):
        bc.load_scenario(_panda_mjcf_scenario(root, nested), root=root)
    second = base.replace("<worldbody>", f'<compiler meshdir="{tmp_path}"/>\n  <asset><mesh name="m" '
                          'file="secret.stl"/></asset>\n  <worldbody>', 1)
    with pytest.raises(bc.ConfigurationError, match="outside the allowed root"):
        bc.load_scenario(_panda_mjcf_scenario(root, second), root=root)


def test_every_guard_guards_the_product_as_well() -> None:
    """Samples and substeps were each limited (1e10, 1e4), so a run could ask for 1e14 plant steps."""
    sc = bc.paper_scenario().replace(mode="sampled")
    with pytest.raises(bc.ConfigurationError, match=r"1e\+11 plant steps \(samples x substeps\)"):
        sc.replace(duration=1e4, rate_hz=1e6, substeps=10, output_dt=1e-3)
    sc.replace(duration=1e4, rate_hz=1e6, substeps=1, output_dt=1e-3)  # each at its limit: allowed


@pytest.mark.parametrize("name", ["paper", "barrier_vs_nobarrier"])
def test_a_compiled_run_and_its_summary_are_linear_in_the_rows(name: str) -> None:
    """10x the duration (rows, samples, and the no-barrier run's crossings), at most 10x the
    Python work of the run and its summary: the rows are handled by compiled loops and NumPy."""
    sc = bc.load_scenarios(name)[-1]  # the paper's run; the no-barrier controller, which crosses

    def run(duration: float) -> None:
        bc.summarize(bc.simulate(sc.replace(duration=duration)))

    run(2.0)  # compile (or load) first
    small, large = python_lines(lambda: run(2.0)), python_lines(lambda: run(20.0))
    assert large <= 10 * small, (small, large)
