"""The command line as a user runs it: real processes, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

import blfcontrol as bc


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "blfcontrol.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_short_run_writes_outputs(tmp_path: Path) -> None:
    out = tmp_path / "nested" / "out"
    res = run_cli("run", "paper", "--out", str(out), "--duration", "2")
    assert res.returncode == 0, res.stderr
    assert "max |e| [deg]" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] == 2.0
    # a run shorter than the paper's 30 s window is judged over its second half, without the claims
    assert summary["late_max_abs_error_deg"] is not None and summary["late_after_s"] == 1.0 and "paper_claims" not in summary
    loaded = bc.load_result(out / "result.npz")
    assert loaded.t[-1] == 2.0 and loaded.parameter_names == ("p1", "p2", "p3", "fd1", "fd2")
    assert loaded.meta["scenario"] == "paper"
    assert not list(out.glob("*.tmp"))  # atomic writes leave no temporaries


#: Run in a fresh interpreter: the command line in-process, then which heavy modules it imported.
_IMPORTS_OF = """
import json, sys
from blfcontrol.cli import main
try:
    main(sys.argv[1:])
except SystemExit as exc:
    assert not exc.code, exc.code
heavy = ("matplotlib", "PIL", "numpy", "numba", "scipy", "dask", "distributed", "pandas", "pyarrow", "mujoco",
         "pinocchio")
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules} & set(heavy))))
"""


def imports_of(*args: str) -> tuple[list[str], str]:
    """The heavy top-level packages ``blfcontrol ARGS`` imports (run in a fresh process), and what
    it printed before the list."""
    res = subprocess.run([sys.executable, "-c", _IMPORTS_OF, *args], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    *printed, last = res.stdout.strip().splitlines()
    return json.loads(last), "\n".join(printed)


def test_no_figure_writes_the_rest_without_matplotlib_then_a_run_with_it_works(tmp_path: Path) -> None:
    """--no-figure: every output but figure.png (compare: but compare.png and the runs' figures),
    and matplotlib is never imported; a later run with the figure into the same folder writes it.
    Nor does the paper's run import the cluster, table or other-plant libraries."""
    out = tmp_path / "out"
    heavy, printed = imports_of("run", "paper", "--duration", "1", "--out", str(out), "--no-figure")
    assert "matplotlib" not in heavy and "PIL" not in heavy
    assert not {"dask", "distributed", "pandas", "pyarrow", "mujoco", "pinocchio"} & set(heavy), heavy
    assert "numpy" in heavy  # the control: the list is of what that process imported
    names = {p.name for p in out.iterdir()}
    assert names == {"summary.json", "result.npz", "crossings.json", "scenario.toml", "blfcontrol-output.json"}, names
    assert "figure.png" not in printed and "summary.json, result.npz" in printed
    assert bc.load_result(out / "result.npz").t[-1] == 1.0
    res = run_cli("run", "paper", "--duration", "1", "--out", str(out), "--quiet")  # the same folder, with it
    assert res.returncode == 0, res.stderr
    assert {p.name for p in out.iterdir()} == names | {"figure.png"}
    with Image.open(out / "figure.png") as img:
        assert img.format == "PNG" and img.size[0] > 1000
    import tomli_w
    import tomllib

    d = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "barrier_vs_nobarrier.toml").read_text())
    d["duration_s"] = 1.0
    (tmp_path / "c.toml").write_text(tomli_w.dumps(d))
    cmp = tmp_path / "cmp"
    heavy, _ = imports_of("compare", str(tmp_path / "c.toml"), "--out", str(cmp), "--no-figure", "--quiet")
    assert "matplotlib" not in heavy
    rows = json.loads((cmp / "compare.json").read_text())
    assert len(rows) == 2 and not (cmp / "compare.png").exists()
    runs = [p for p in cmp.iterdir() if p.is_dir()]
    assert len(runs) == 2 and all((p / "summary.json").is_file() and not (p / "figure.png").exists() for p in runs)


def test_the_lists_of_bundled_files_import_nothing_heavy() -> None:
    """``blfcontrol scenarios`` and ``sweeps`` list the file names without the scenario or sweep
    machinery (no NumPy, Numba, SciPy or matplotlib: a fraction of a second), and list what the
    library finds."""
    from blfcontrol.scenario_file import bundled_scenarios
    from blfcontrol.sweeping import bundled_sweeps

    for args, names in ((("scenarios",), bundled_scenarios()), (("sweeps",), bundled_sweeps())):
        heavy, printed = imports_of(*args)
        assert heavy == [], (args, heavy)
        assert printed.splitlines() == names and names, args


def test_unknown_scenario_is_one_line(tmp_path: Path) -> None:
    res = run_cli("run", "no-such-scenario", "--out", str(tmp_path))
    assert res.returncode == 2
    assert "unknown scenario 'no-such-scenario'" in res.stderr
    assert "Traceback" not in res.stderr


def test_bad_duration_is_one_line_and_debug_shows_traceback(tmp_path: Path) -> None:
    res = run_cli("run", "paper", "--out", str(tmp_path), "--duration", "-3")
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "duration must be > 0, got -3.0" in lines[0], lines
    res = run_cli("--debug", "run", "paper", "--out", str(tmp_path), "--duration", "-3")
    assert res.returncode != 0 and "Traceback" in res.stderr


def test_out_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("keep me")
    res = run_cli("run", "paper", "--out", str(f), "--duration", "1")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f.read_text() == "keep me"


def test_version() -> None:
    res = run_cli("--version")
    assert res.returncode == 0 and bc.__version__ in res.stdout


def test_result_roundtrip(short_run: bc.SimResult, tmp_path: Path) -> None:
    p = short_run.save(tmp_path / "r.npz")
    back = bc.load_result(p)
    for name, arr in short_run.arrays().items():
        np.testing.assert_array_equal(getattr(back, name), arr, err_msg=name)
    assert back.meta == json.loads(json.dumps(short_run.meta))


def test_result_files_are_stored_and_compressed_ones_of_earlier_versions_still_load(
        short_run: bc.SimResult, tmp_path: Path) -> None:
    """result.npz is written without compression (deflate saved 16 % of the paper's 12 MB for 14x
    the time); a file the earlier versions wrote (the same arrays and record, compressed) loads
    into the same result."""
    import zipfile

    p = short_run.save(tmp_path / "new.npz")
    with zipfile.ZipFile(p) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    old = tmp_path / "old.npz"  # what SimResult.save wrote before: np.savez_compressed, same members
    info = json.dumps({"parameter_names": list(short_run.parameter_names), "meta": short_run.meta})
    np.savez_compressed(old, **short_run.arrays(), info=np.array(info))
    with zipfile.ZipFile(old) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    a, b = bc.load_result(p), bc.load_result(old)
    for name in short_run.arrays():
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(getattr(b, name), getattr(short_run, name), err_msg=name)
    assert a.parameter_names == b.parameter_names == short_run.parameter_names and a.meta == b.meta


def test_load_result_rejects_other_files(tmp_path: Path) -> None:
    import pytest

    with pytest.raises(bc.ConfigurationError, match="does not exist"):
        bc.load_result(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.arange(3))
    with pytest.raises(bc.ConfigurationError, match="not a blfcontrol result"):
        bc.load_result(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(bc.ConfigurationError, match="cannot read"):
        bc.load_result(tmp_path / "junk.npz")


def test_run_file_writes_scenario_and_crossings_and_repeats_exactly(tmp_path: Path) -> None:
    src = tmp_path / "my.toml"
    import tomli_w
    import tomllib

    d = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "paper_encoder16.toml").read_text())
    d["duration_s"] = 0.5
    src.write_text(tomli_w.dumps(d))
    out1, out2 = tmp_path / "a", tmp_path / "b"
    assert run_cli("run", str(src), "--out", str(out1), "--quiet").returncode == 0
    for f in ("figure.png", "summary.json", "result.npz", "crossings.json", "scenario.toml"):
        assert (out1 / f).is_file(), f
    assert json.loads((out1 / "crossings.json").read_text()) == []
    # the written scenario repeats the run exactly
    assert run_cli("run", str(out1 / "scenario.toml"), "--out", str(out2), "--quiet").returncode == 0
    a, b = bc.load_result(out1 / "result.npz"), bc.load_result(out2 / "result.npz")
    for name, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, getattr(b, name), err_msg=name)
    summary = json.loads((out1 / "summary.json").read_text())
    assert summary["package_version"] == bc.__version__ and summary["seed"] == 1


def test_run_reports_a_crossing_with_exit_code_3(tmp_path: Path) -> None:
    import tomli_w
    import tomllib

    d = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text())
    d["duration_s"] = 3.0
    d["actuator"]["torque_limit_Nm"] = [0.5, 0.5]
    (tmp_path / "weak.toml").write_text(tomli_w.dumps(d))
    res = run_cli("run", str(tmp_path / "weak.toml"), "--out", str(tmp_path / "o"))
    assert res.returncode == 3
    assert "crossings of the bound" in res.stdout and "constraint held: NO" in res.stdout
    cr = json.loads((tmp_path / "o" / "crossings.json").read_text())
    assert cr and {"joint", "t", "t_end", "peak_deg"} <= set(cr[0])


def test_bad_scenario_file_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text('name = "x"\nduration_s = 1.0\n[bound]\nDelta = 7\n')
    res = run_cli("run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "bad.toml" in lines[0]
    assert not (tmp_path / "o").exists()  # nothing written for a run that never started


def test_a_warning_is_one_line(tmp_path: Path) -> None:
    """A gain below Theorem 1's condition is said as the other messages are: one ``warning:``
    line on stderr, not Python's form (a source file of the package and its line of code)."""
    import tomli_w
    import tomllib

    d = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "paper.toml").read_text())
    d.setdefault("controller", {})["K"] = [0.01, 0.01]
    (tmp_path / "lowk.toml").write_text(tomli_w.dumps(d))
    res = run_cli("check", str(tmp_path / "lowk.toml"))
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == ["warning: min K_i = 0.01 < max Delta_i^2 = 0.01493: Theorem 1's condition min K_i >= max "
                     "Delta_i^2 is not met, so its guarantee does not apply; raise K or tighten Delta"], res.stderr
    assert "[NOT MET]   min K_i >= max Delta_i^2" in res.stdout


def test_compare_table_tells_apart_two_scenarios_with_the_same_controller() -> None:
    """Two scenarios with the same controller label (panda_real_rigid against panda_real, both
    "BLF (log)") were two table rows of the same name; the rows carry the figure's legend labels."""
    from blfcontrol.analysis import compare_metrics
    from blfcontrol.plotting import run_labels
    from blfcontrol.report import format_compare

    base = bc.paper_scenario().replace(duration=0.2)
    results = [bc.simulate(base.replace(name=name)) for name in ("rigid", "real")]
    rows = [compare_metrics(r, transient_s=0.1) for r in results]
    assert rows[0]["label"] == rows[1]["label"]  # the case
    table = format_compare(rows, run_labels(results)).splitlines()
    for title in ("max |e| / Delta", "rms e [deg]", "peak |tau| [N*m]", "rms tau [N*m]", "crossings of the bound"):
        k = table.index(title)  # each block: a row per run, under the figure's legend label
        assert table[k + 1].startswith("  rigid: ") and table[k + 2].startswith("  real: "), table
    default = format_compare(rows).splitlines()
    assert default[default.index("max |e| / Delta") + 1].startswith("  " + rows[0]["label"])  # the controller's
    assert max(map(len, table)) < 80  # two joints


def test_a_run_that_compiles_says_so_when_the_compile_starts(tmp_path: Path, monkeypatch, capsys) -> None:  # noqa: ANN001
    """A run that has to compile says so when the compile starts (not after it: the progress bar
    stood at 0 % for a minute), and a run that compiles nothing says nothing of it."""
    from numba import njit

    from blfcontrol.cli import COMPILING_NOTE, main

    simulate_module = sys.modules["blfcontrol.simulate"]  # the module (bc.simulate is its function)
    real = simulate_module.simulate
    said_before_the_run: list[bool] = []

    def compiling_simulate(sc, **kw):  # noqa: ANN001, ANN003, ANN202
        @njit
        def fresh(x: float) -> float:  # a new function: no cache holds it, so it compiles here
            return 2.0 * x

        assert fresh(1.5) == 3.0
        said_before_the_run.append(COMPILING_NOTE in capsys.readouterr().err)
        return real(sc, **kw)

    monkeypatch.setattr(simulate_module, "simulate", compiling_simulate)
    main(["run", "paper", "--out", str(tmp_path / "a"), "--duration", "0.2", "--no-figure", "--quiet"])
    assert said_before_the_run == [False]  # --quiet: no note
    main(["run", "paper", "--out", str(tmp_path / "b"), "--duration", "0.2", "--no-figure"])
    assert said_before_the_run == [False, True]  # said during the compile, before the run went on
    monkeypatch.setattr(simulate_module, "simulate", real)
    capsys.readouterr()
    main(["run", "paper", "--out", str(tmp_path / "c"), "--duration", "0.2", "--no-figure"])
    assert COMPILING_NOTE not in capsys.readouterr().err  # compiled already: nothing to say


def test_compile_builds_the_named_scenarios(capsys) -> None:  # noqa: ANN001
    """``blfcontrol compile paper_sampled`` names what it compiles, and says when it was cached."""
    from blfcontrol.cli import main

    main(["compile", "paper_sampled"])
    main(["compile", "paper_sampled"])
    err = capsys.readouterr().err
    assert err.count("compiling paper_sampled / BLF (log) (sampled) ...") == 2
    assert "already in the cache" in err.split("compiling paper_sampled")[-1]  # the second time
    assert err.strip().endswith("done: later runs of these scenarios load the compiled code from the cache")


def test_compare_and_check(tmp_path: Path) -> None:
    import tomli_w
    import tomllib

    d = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "barrier_vs_nobarrier.toml").read_text())
    d["duration_s"] = 4.0
    (tmp_path / "c.toml").write_text(tomli_w.dumps(d))
    res = run_cli("compare", str(tmp_path / "c.toml"), "--out", str(tmp_path / "cmp"))
    assert res.returncode == 0, res.stderr  # 0 although a run crosses (asserted below): README's exit codes
    rows = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [r["label"] for r in rows] == ["BLF (log barrier)", "no barrier (K/Delta^2)"]
    assert rows[0]["n_crossings"] == 0 and rows[1]["n_crossings"] >= 1
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 20_000
    assert "max |e| / Delta" in res.stdout
    res = run_cli("check", "paper")
    assert res.returncode == 0
    assert "[met]" in res.stdout and "min K_i >= max Delta_i^2" in res.stdout and "[NOT MET]   k = (1/m1)" in res.stdout


def test_set_changes_a_file_key_as_the_file_would(tmp_path: Path) -> None:
    """--set KEY=VALUE sets a scenario-file key before the file is read (TOML values, bare words
    as strings, the file's units); an angle given in the other unit replaces the file's; the
    written scenario.toml is the changed scenario, equal to load_scenario with those overrides."""
    from blfcontrol.scenario_file import load_scenario

    out = tmp_path / "run"
    res = run_cli("run", "paper", "--out", str(out), "--no-figure", "--quiet", "--duration", "0.5",
                  "--set", "bound.Delta_deg=4", "--set", "name=tight", "--set", "controller.k=[100, 30]",
                  "--set", "controller.barrier=tan_scaled")
    assert res.returncode == 0, res.stderr
    written = load_scenario(out / "scenario.toml")
    expected = load_scenario("paper", overrides={"bound.Delta_deg": 4.0, "name": "tight", "controller.k": [100, 30],
                                                 "controller.barrier": "tan_scaled", "duration_s": 0.5})
    assert written.name == "tight" and written.duration == 0.5
    np.testing.assert_array_equal(written.Delta, np.deg2rad([4.0, 4.0]))
    np.testing.assert_array_equal(written.controller.k, [100.0, 30.0])
    assert written.controller.barrier == expected.controller.barrier == "tan_scaled"
    np.testing.assert_array_equal(written.Delta, expected.Delta)
    # the other unit: the paper's file says Delta_deg, the override Delta_rad (not "contradictory")
    res = run_cli("check", "paper", "--set", "bound.Delta_rad=0.07", "--set", "controller.k=200")
    assert res.returncode == 0, res.stderr
    assert "k = 200 >= 1/m1" in res.stdout  # the one k the --set gave every joint


def test_set_errors_are_one_line_naming_the_key(tmp_path: Path) -> None:
    cases = [
        (["--set", "Delta"], "give KEY=VALUE"),
        (["--set", "=4"], "give KEY=VALUE"),
        (["--set", "bound..Delta_deg=4"], "give KEY=VALUE"),
        (["--set", "controller.k=[100, 30"], "is not a TOML value"),
        (["--set", "controller.barrier=tann"], "controller.barrier: 'tann' is not one of"),
        (["--set", "bound.Delta_deg=abc"], "bound.Delta_deg"),
    ]
    for args, said in cases:
        res = run_cli("run", "paper", "--out", str(tmp_path / "x"), *args)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert res.returncode == 2 and len(lines) == 1 and said in lines[0], (args, res.stderr)
        assert not (tmp_path / "x").exists()  # refused before anything was written


def test_show_prints_a_bundled_file_and_names_them_when_unknown() -> None:
    from blfcontrol.bundled import BUNDLED_DIR, BUNDLED_SWEEPS

    res = run_cli("show", "paper")
    assert res.returncode == 0 and res.stdout == (BUNDLED_DIR / "paper.toml").read_text(encoding="utf-8")
    res = run_cli("show", "paper_montecarlo")
    assert res.returncode == 0 and res.stdout == (BUNDLED_SWEEPS / "paper_montecarlo.toml").read_text(encoding="utf-8")
    res = run_cli("show", "nope")
    assert res.returncode == 2 and "no bundled scenario or sweep" in res.stderr and "paper_sampled" in res.stderr


def test_figure_formats_for_a_paper(tmp_path: Path) -> None:
    """--figure-format pdf (and svg) writes vector figures beside (or instead of) the PNG."""
    out = tmp_path / "run"
    res = run_cli("run", "paper", "--out", str(out), "--duration", "0.5", "--quiet",
                  "--figure-format", "pdf", "--figure-format", "svg")
    assert res.returncode == 0, res.stderr
    assert (out / "figure.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (out / "figure.svg").read_bytes()[:2000]
    assert not (out / "figure.png").exists()  # the formats asked for, only
    res = run_cli("run", "paper", "--out", str(tmp_path / "x"), "--figure-format", "jpeg")
    assert res.returncode == 2 and "jpeg" in res.stderr and not (tmp_path / "x").exists()


def test_the_written_scenario_keeps_the_users_units_and_paths_and_repeats_the_run(tmp_path: Path) -> None:
    """scenario.toml is the scenario as given (the file's keys and units, its base and the
    --set overrides merged in, the URDF relative to the output folder, arrays on one line), and
    reading it gives the run's scenario again, to the bit."""
    import shutil

    from blfcontrol.scenario_file import load_scenario, scenario_to_dict

    arm = tmp_path / "arms"
    arm.mkdir()
    shutil.copy(Path(bc.__file__).parent / "models" / "data" / "two_link.urdf", arm / "my_arm.urdf")
    (arm / "base.toml").write_text(
        'name = "mine"\nduration_s = 0.3\n[robot]\nmodel = "urdf"\nurdf = "my_arm.urdf"\ngravity = false\n'
        '[trajectory]\ntype = "smooth_sine"\namplitude_deg = [40.0, 60.0]\n[bound]\nDelta_deg = 7.0\n'
        '[initial]\nerror_deg = 2.0\ntheta_hat_factor = 0.5\n[controller]\nk = [80.0, 20.0]\nGamma = 1.0\n')
    (tmp_path / "tight.toml").write_text('base = "arms/base.toml"\n[bound]\nDelta_deg = 5.0\n')
    out = tmp_path / "results" / "tight"
    res = run_cli("run", str(tmp_path / "tight.toml"), "--out", str(out), "--no-figure", "--quiet",
                  "--set", "controller.K=3.0")
    assert res.returncode == 0, res.stderr
    text = (out / "scenario.toml").read_text()
    assert "Delta_deg = 5.0" in text and "amplitude_deg = [40.0, 60.0]" in text and "K = 3.0" in text
    assert 'urdf = "../../arms/my_arm.urdf"' in text and "base" not in text.split("\n", 2)[2]
    given = load_scenario(tmp_path / "tight.toml", overrides={"controller.K": 3.0})
    again = load_scenario(out / "scenario.toml")
    assert scenario_to_dict(again) == scenario_to_dict(given)


def test_an_interrupt_inside_a_lazy_import_ends_as_an_interrupt(tmp_path, monkeypatch, capsys) -> None:  # noqa: ANN001
    """A Ctrl-C that lands in an extension module's import (the command imports SciPy lazily)
    reaches the CLI as ``ImportError: initialization failed`` raised from the ``KeyboardInterrupt``:
    it ends as an interrupt (exit 130, "aborted", no traceback), with nothing written; an
    ImportError of its own is still raised."""
    import pytest

    from blfcontrol import cli

    def interrupted_import(sc, quiet):  # noqa: ANN001, ANN202
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "_simulate", interrupted_import)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        cli.main(["run", "paper", "--out", str(out), "--duration", "0.2", "--no-figure"])
    assert stop.value.code == 130
    assert capsys.readouterr().err.strip().endswith("aborted")
    assert not out.exists()

    def broken_import(sc, quiet):  # noqa: ANN001, ANN202
        raise ImportError("no module named nowhere")

    monkeypatch.setattr(cli, "_simulate", broken_import)
    with pytest.raises(ImportError, match="nowhere"):
        cli.main(["run", "paper", "--out", str(out), "--duration", "0.2", "--no-figure"])


def test_the_program_ends_with_its_status_after_the_atexit_handlers(tmp_path) -> None:  # noqa: ANN001
    """``entry()`` skips the interpreter's finalization (cli._exit_now), not what a program's end
    owes: the exit status of each way a command ends, everything printed (also to a pipe), and
    the atexit handlers run."""
    marker = tmp_path / "atexit-ran"
    prog = ("import atexit, sys\n"
            f"atexit.register(lambda: open({str(marker)!r}, 'w').write('ran'))\n"
            "from blfcontrol.cli import entry\n"
            "sys.argv = ['blfcontrol', *sys.argv[1:]]\n"
            "entry()\n")

    def program(*args: str) -> subprocess.CompletedProcess[str]:
        marker.unlink(missing_ok=True)
        proc = subprocess.run([sys.executable, "-c", prog, *args], capture_output=True, text=True, timeout=600)
        assert marker.read_text() == "ran", proc.stderr
        return proc

    ok = program("scenarios")
    assert ok.returncode == 0 and "paper_sampled" in ok.stdout
    bad = program("run", "no_such_scenario", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and bad.stderr.startswith("error: unknown scenario 'no_such_scenario'")
    usage = program("run")
    assert usage.returncode == 2 and "see 'blfcontrol run --help'" in usage.stderr
    # a run whose bound is crossed ends with status 3, its table and file list printed whole
    crossed = program("run", "paper", "--set", "controller.barrier=none", "--set", "bound.Delta_deg=3",
                      "--duration", "1", "--no-figure",
                      "--out", str(tmp_path / "crossed"))
    assert crossed.returncode == 3, crossed.stderr
    assert "constraint held: NO" in crossed.stdout and crossed.stdout.rstrip().endswith("scenario.toml")


def test_the_program_runs_blas_on_one_thread_unless_the_user_says_otherwise(monkeypatch) -> None:  # noqa: ANN001
    """``blfcontrol`` sets ``OPENBLAS_NUM_THREADS=1`` when the user has not set it, before NumPy is
    imported (importing the command line module imports no NumPy: else the setting would come too
    late), and OpenBLAS then starts no thread of its own."""
    import os

    from blfcontrol.cli import _one_blas_thread

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    _one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    _one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4"  # the user's own
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    probe = ("import os, sys, blfcontrol.cli as c; assert 'numpy' not in sys.modules; c._one_blas_thread(); "
             "import numpy; print(len(os.listdir('/proc/self/task')) if os.path.isdir('/proc/self/task') else 1)")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "1"  # the main thread alone: no BLAS threads
