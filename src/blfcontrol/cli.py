"""Command-line interface. It parses arguments and calls the library; nothing more.

Each command imports what it uses, inside its function: ``blfcontrol --help``, ``scenarios`` and
``sweeps`` import neither NumPy nor the simulation (Numba, SciPy) nor matplotlib, and ``run`` /
``compare`` with ``--no-figure`` do not import matplotlib.
"""

from __future__ import annotations

import copy
import errno
import math
import os
import signal
import sys
import warnings
from contextlib import contextmanager, suppress
from collections.abc import Iterator
from pathlib import Path
from typing import Any

try:
    import click
except KeyboardInterrupt:  # Ctrl-C while starting (see the package's __init__)
    sys.stderr.write("aborted (interrupted while starting)\n")
    raise SystemExit(130) from None

from ._version import __version__
from .errors import BlfControlError

OUT_HELP = "Folder for the outputs (created if missing)."
EXPORT_CHOICES = ["csv", "parquet"]
EXPORT_HELP = ("Also write the time series as result.csv or result.parquet (repeat for both; Parquet needs "
               "pyarrow: pip install 'blfcontrol[parquet]'). result.npz is always written. Columns: t_s, q1_rad, "
               "e1_rad, tau1_Nm, theta_hat1_p1, ... (see SimResult.columns).")
NO_FIGURE_HELP = ("Write no {} (nor import matplotlib), the other files all the same: drawing is most of a "
                  "warm run's time.")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="blfcontrol")
@click.option("--debug", is_flag=True, help="Show the full traceback on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Joint-position-constrained adaptive output-feedback control of robot manipulators.

    SCENARIO is a scenario file (.toml) or the name of a bundled scenario
    (see 'blfcontrol scenarios').
    """
    ctx.obj = {"debug": debug}


from .progress import ProgressLines as _ProgressLines  # noqa: E402 -- plain progress lines, as sweeping writes them


@contextmanager
def _progress(label: str, quiet: bool) -> Iterator:  # noqa: ANN401
    """A callback ``update(fraction)`` showing a run's progress on stderr: click's bar on a
    terminal, plain lines otherwise, nothing with --quiet."""
    if quiet:
        yield None
        return
    if not _is_terminal():
        lines = _ProgressLines(label, 1000, None)
        lines.start(0)  # at once: what started (a log or a pipe shows it before the first 5 s)
        yield lambda frac: lines(int(frac * 1000))
        return
    with click.progressbar(length=1000, label=label, file=sys.stderr) as bar:
        done = [0]

        def update(frac: float) -> None:
            k = int(frac * 1000)
            bar.update(k - done[0])
            done[0] = k

        yield update


def _is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a closed or replaced stream
        return False


class _WrittenThenInterrupted(Exception):  # noqa: N818 -- not an error: the outputs are whole
    """A Ctrl-C or SIGTERM that came while the outputs were being written, delivered after them."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextmanager
def _finish_writing():  # noqa: ANN202
    """Hold Ctrl-C (and SIGTERM) off while the outputs are written: an interrupt then lands after
    the write, which is finished or rolled back as a whole, never left half done. One that came
    during a write that finished ends the command as interrupted, saying the outputs are whole."""
    from ._interrupts import HeldInterrupts

    held = HeldInterrupts()
    written = False
    with held:  # (not the main thread: signals go elsewhere, nothing to hold off)
        yield
        written = True
    if held.pending and written:  # (a write that failed raises its own error, which goes on)
        raise _WrittenThenInterrupted(held.pending[0])


#: Set when SIGTERM stopped a run (the exit code is then 143, not Ctrl-C's 130).
_TERMINATED: list[bool] = []


#: Said when a run starts compiling (code the wheel did not carry, or after editing the package).
COMPILING_NOTE = ("note: compiling (once for this arm and setting, or after editing the package: a few seconds for the reference "
                  "path's kernels, 15-40 s a compiled path on 2 cores; later runs load it from the cache; "
                  "'blfcontrol compile' does it ahead)")


def _say_compiling() -> None:
    """The note that a compile has started, at once (a bar on a terminal: on a line of its own)."""
    click.echo(("\n" if _is_terminal() else "") + COMPILING_NOTE, err=True)


def _simulate(sc, quiet: bool):  # noqa: ANN001, ANN202
    from .compiling import watching
    from .simulate import simulate

    if sc.plant == "mujoco":
        _note_plant_limits(sc)
    terminated = _TERMINATED

    def on_term(signum: int, frame: object) -> None:  # SIGTERM stops the run as Ctrl-C does
        terminated.append(True)
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        old = None
    try:
        with _progress(f"simulating {sc.name} / {sc.controller.label} ({sc.duration:g} s, {sc.mode})", quiet) as cb, \
                watching(None if quiet else _say_compiling) as compiled:
            try:
                result = simulate(sc, progress=cb)
            except KeyboardInterrupt as exc:  # after the integration: the run is whole, write it
                result = getattr(exc, "result", None)
                if result is None:
                    raise
                result.meta["interrupted_after_the_run"] = "SIGTERM" if terminated else "Ctrl-C"
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    if compiled[0] >= 1.0 and not quiet:  # the first run's wall time is mostly this: say how much
        click.echo(f"note: {compiled[0]:.0f} s of this run was compiling", err=True)
    if terminated:
        result.meta["status"] = str(result.meta.get("status", "")).replace("(Ctrl-C)", "(SIGTERM)")
    from .cold_run import NOT_BUILT

    if result.meta.get("path") == "reference" and result.meta.get("path_reason") != NOT_BUILT:
        # say so: it can be a hundred times slower (a run whose code is not built: _build_later)
        click.echo(f"note: {sc.name} / {sc.controller.label} ran on the reference (NumPy) path: "
                   f"{result.meta.get('path_reason')}", err=True)
    return result


def _build_later(results: list, scenarios: list[str], root: Path | None, quiet: bool) -> None:  # noqa: ANN001
    """After a command whose runs took the reference path because their compiled code was not
    built (:data:`~blfcontrol.simulate.NOT_BUILT`): build it in a process of its own, for the
    next runs, and say so."""
    from .cold_run import NOT_BUILT, build_in_background

    if not any(r.meta.get("path_reason") == NOT_BUILT for r in results):
        return
    started = build_in_background(scenarios, root)
    if not quiet:
        click.echo("note: the compiled code of this run was not built yet, so it ran on the reference path; "
                   + ("it is being built in the background (15-40 s of one core) for later runs" if started else
                      "another process is building it") + " ('blfcontrol compile' builds it in the foreground)",
                   err=True)


SET_HELP = ("Set a key of the scenario file as the file would (repeatable): KEY its dotted path, VALUE a TOML "
            "value or a bare word, in the file's units: --set bound.Delta_deg=4 --set controller.barrier=tan "
            "--set 'controller.k=[100, 30]'.")


def _set_option(f):  # noqa: ANN001, ANN202
    return click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=SET_HELP)(f)


def _figure_format_option(f):  # noqa: ANN001, ANN202
    return click.option("--figure-format", "figure_formats", type=click.Choice(("png", "pdf", "svg")), multiple=True,
                        help="The figure's file formats (repeatable; default png): pdf and svg are vector figures "
                             "for a paper.")(f)


def _overrides(sets: tuple[str, ...], **more: Any) -> dict[str, Any] | None:  # noqa: ANN401
    """The file keys of ``--set KEY=VALUE`` (VALUE read as TOML, a bare word as a string), then
    ``more`` (those not None): what :func:`~blfcontrol.scenario_file.load_scenarios` sets before
    it reads the file, so its errors are a file's (the key's path, the value, the fix)."""
    import tomllib

    out: dict[str, Any] = {}
    for item in sets:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key or not all(part.strip() for part in key.split(".")):
            raise click.BadParameter(f"{item!r}: give KEY=VALUE, KEY a scenario-file key by its dotted path "
                                     "(bound.Delta_deg=4, controller.k=[100, 30])", param_hint="--set")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError as exc:
            if text.strip()[:1] in ("[", "{", '"', "'"):  # meant as a list, table or string: say what is wrong
                raise click.BadParameter(f"{item!r}: {text.strip()!r} is not a TOML value ({exc})",
                                         param_hint="--set") from None
            value = text.strip()  # a bare word is a string (controller.barrier=tan); a wrong one the file's error
        out[key] = value
    out.update({k: v for k, v in more.items() if v is not None})
    return out or None


@cli.command()
@click.argument("scenario", metavar="SCENARIO")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True, help=OUT_HELP)
@click.option("--duration", type=float, default=None, help="Override the simulated time [s].")
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Refuse scenario files, and paths named in them, outside this folder.")
@click.option("--export", "export", type=click.Choice(EXPORT_CHOICES), multiple=True, help=EXPORT_HELP)
@click.option("--quiet", is_flag=True, help="No progress (bar or lines) and no table.")
@click.option("--no-figure", "no_figure", is_flag=True, help=NO_FIGURE_HELP.format("figure.png"))
@_set_option
@_figure_format_option
def run(scenario: str, out: Path, duration: float | None, root: Path | None, export: tuple[str, ...],
        quiet: bool, no_figure: bool, sets: tuple[str, ...], figure_formats: tuple[str, ...]) -> None:
    """Simulate SCENARIO and write figure.png, summary.json, result.npz, crossings.json and
    scenario.toml (the resolved scenario, to repeat the run) into --out; with --export, also
    result.csv and/or result.parquet; with --no-figure, no figure.png."""
    from .report import FigureProcess, check_exports, check_output_folder, format_summary, output_folder, write_report

    # the figure drawn in a process of its own, started first: it imports matplotlib and warms it
    # up while this process reads the scenario, tests its gains and simulates (see FigureProcess)
    with FigureProcess.start(enabled=not no_figure) as figures:
        from .scenario_file import load_scenario

        # --duration as if the file said it: what the file derives from its duration (the bound
        # of from_joint_limits over the whole run) is derived over the run's
        sc = load_scenario(scenario, root=root, overrides=_overrides(sets, duration_s=duration))
        check_output_folder(out)  # before the simulation, not after it
        check_exports(export)  # a missing pyarrow is said now, not after the run
        _warn_before_run(sc)
        from .scenarios import is_paper_setting

        is_paper = is_paper_setting(sc)  # the paper's setting (its claims are checked), whatever the name
        # the paper judges the error after 30 s; a shorter run is judged over its second half
        late = 30.0 if sc.duration > 30.0 else 0.5 * sc.duration
        result = _simulate(sc, quiet)
        with _finish_writing(), output_folder(out) as tmp:
            summary = write_report(result, tmp, scenario=sc, late_after=late,
                                   late_band_deg=0.05 if is_paper else None, claims=is_paper and late == 30.0,
                                   exports=export, figure=not no_figure, figure_formats=figure_formats or ("png",),
                                   figure_process=figures)
    _build_later([result], [scenario], root, quiet)
    if not quiet:
        click.echo(format_summary(summary, late_after=late))
        extra = "".join(f", result.{fmt}" for fmt in dict.fromkeys(export))
        files = ["summary.json", f"result.npz{extra}", "crossings.json", "scenario.toml"]
        figures = [f"figure.{fmt}" for fmt in dict.fromkeys(figure_formats or ("png",))]
        click.echo(f"wrote {out}/" + ", ".join(files if no_figure else [*figures, *files]))
    late_signal = result.meta.get("interrupted_after_the_run")
    if late_signal:  # the run had finished: it is written whole, and the command ends as interrupted
        _exiting_interrupted()
        click.echo(f"interrupted ({late_signal}) after the run had finished: its results are written", err=True)
        sys.exit(143 if late_signal == "SIGTERM" else 130)
    if summary["status"] != "completed":
        status = summary["status"]
        if "interrupted" in status:
            _exiting_interrupted()
        click.echo(f"run {status}", err=True)
        sys.exit(130 if status.endswith("interrupted (Ctrl-C)") else 143 if status.endswith("(SIGTERM)") else 4)
    if not summary["constraint_held"]:
        sys.exit(3)


@cli.command()
@click.argument("scenarios", metavar="SCENARIO...", nargs=-1, required=True)
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True, help=OUT_HELP)
@click.option("--transient", type=float, default=None,
              help="RMS figures are taken over t >= this [s] (default: min(30 s, half the run)).")
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Refuse scenario files, and paths named in them, outside this folder.")
@click.option("--export", "export", type=click.Choice(EXPORT_CHOICES), multiple=True, help=EXPORT_HELP)
@click.option("--quiet", is_flag=True, help="No progress (bar or lines) and no table.")
@click.option("--no-figure", "no_figure", is_flag=True,
              help=NO_FIGURE_HELP.format("compare.png and no figure.png in the run folders"))
@_set_option
@_figure_format_option
def compare(scenarios: tuple[str, ...], out: Path, transient: float | None, root: Path | None,
            export: tuple[str, ...], quiet: bool, no_figure: bool, sets: tuple[str, ...],
            figure_formats: tuple[str, ...]) -> None:
    """Run every controller of every SCENARIO and compare them: compare.png, compare.json, and
    one sub-folder of run outputs per controller (with --no-figure, no compare.png and no
    figure.png in them)."""
    from .analysis import compare_metrics
    from .results import run_labels
    from .report import (check_exports, check_output_folder, format_compare, output_folder, write_figure,
                         write_json, write_report)
    from .scenario_file import load_scenarios

    overrides = _overrides(sets)  # every SCENARIO's file gets them
    runs = [sc for name in scenarios for sc in load_scenarios(name, root=root, overrides=overrides)]
    if transient is not None:  # each run's RMS is over [transient, its end]: a non-empty stretch of it
        shortest = min(runs, key=lambda sc: sc.duration)
        if not (math.isfinite(transient) and 0.0 <= transient < shortest.duration):
            raise click.BadParameter(f"{transient:g} s: give a time from 0 to below the shortest run's duration "
                                     f"({shortest.duration:g} s, {shortest.name})", param_hint="--transient")
    check_output_folder(out, "compare")  # before the simulations, not after them
    check_exports(export)
    for sc in runs:
        _warn_before_run(sc)
    results = []
    rows = []
    for sc in runs:
        r = _simulate(sc, quiet)
        if r.meta.get("interrupted_after_the_run"):  # a compare is written whole or not at all
            raise KeyboardInterrupt
        tr = transient if transient is not None else min(30.0, 0.5 * sc.duration)
        rows.append(compare_metrics(r, transient_s=tr))
        results.append(r)
    with _finish_writing(), output_folder(out, "compare") as tmp:
        used: set[str] = set()
        for k, (sc, r) in enumerate(zip(runs, results)):
            slug = "".join(ch if ch.isalnum() else "_" for ch in f"{sc.name}_{sc.controller.label}").strip("_")
            slug = slug or f"run_{k + 1}"  # a name and label of no letter: a folder all the same
            while slug in used:
                slug += "_"
            used.add(slug)
            write_report(r, tmp / slug, scenario=sc, exports=export, figure=not no_figure,
                         figure_formats=figure_formats or ("png",))
        if not no_figure:
            from .plotting import compare_figsize, offscreen_figure, plot_compare

            fig = plot_compare(results, offscreen_figure(compare_figsize(results)),
                               title=" vs ".join(dict.fromkeys(r.meta["scenario"] for r in results)))
            write_figure(fig, tmp / "compare", figure_formats or ("png",))
        write_json(tmp / "compare.json", rows)
    _build_later(results, list(scenarios), root, quiet)
    if not quiet:
        click.echo(format_compare(rows, run_labels(results)))
        figures = "".join(f"compare.{fmt}, " for fmt in dict.fromkeys(figure_formats or ("png",)))
        click.echo(f"wrote {out}/{'' if no_figure else figures}compare.json and one folder per run")


def _proof_progress(name: str, budget: float) -> Any:  # noqa: ANN401
    """A progress callback for check's proofs (m1, m2, then the zetas, each with its own time): one
    line on a terminal's stderr, redrawn at most twice a second and cleared when the report prints
    (none when stderr is not a terminal)."""
    import time

    if not sys.stderr.isatty():
        return None
    starts: dict[str, float] = {}
    last = [0.0]

    def progress(enclosures: int, what: str = "m1, m2") -> None:
        now = time.perf_counter()
        elapsed = now - starts.setdefault(what, now)
        if now - last[0] >= 0.5:
            last[0] = now
            click.echo(f"\rproving {what} over {name}'s reachable region: {enclosures} box enclosures, "
                       f"{elapsed:.0f} s of at most {budget:g} s\033[K", err=True, nl=False)

    return progress


def _bad(param: Any, message: str) -> None:  # noqa: ANN401
    raise click.BadParameter(message, param=param)


@cli.command()
@click.argument("scenario", metavar="SCENARIO")
@_set_option
@click.option("--proof-time", "proof_time", type=click.FloatRange(min=0.0), default=30.0, show_default=True,
              callback=lambda ctx, param, v: v if v == v else _bad(param, "must be seconds >= 0 (inf: no limit), not nan"),
              metavar="SECONDS", help="Time for each proof over the reachable region (branch and bound): of the "
                                      "inertia bounds m1, m2, then of the zetas of Eq. (k) (0: estimate them by "
                                      "sampling only).")
def check(scenario: str, sets: tuple[str, ...], proof_time: float) -> None:
    """Report Theorem 1's gain conditions for SCENARIO (met, not met, proven, estimated,
    unchecked), per joint whether the bound guarantees the robot's position limits, and for a
    MuJoCo plant what the plant is (its MJCF checked against the URDF, its torque limits)."""
    from .conditions import format_conditions, format_joint_limits, gain_conditions, joint_limit_report
    from .scenario_file import load_scenarios

    for sc in load_scenarios(scenario, overrides=_overrides(sets)):
        progress = _proof_progress(sc.name, proof_time)
        report = gain_conditions(sc, proof_time_s=proof_time, progress=progress)
        if progress is not None:
            click.echo("\r\033[K", err=True, nl=False)  # the progress line, cleared
        click.echo(format_conditions(report))
        click.echo(format_joint_limits(joint_limit_report(sc)))
        if sc.plant == "mujoco":
            click.echo(_format_plant(sc))


def _warn_before_run(sc, what: str = "") -> None:  # noqa: ANN001
    """Warn, before simulating, when the loop linearized about q_d is unstable
    (:func:`blfcontrol.stability.before_run`): gains or a rate that cannot work."""
    from .stability import before_run

    msg = before_run(sc)
    if msg:
        click.echo(f"warning: {what}{msg}", err=True)


def _note_plant_limits(sc) -> None:  # noqa: ANN001
    """Say when the MuJoCo plant's own torque limits are tighter than the scenario's actuator:
    MuJoCo then applies less than the logged torque."""
    from .plants import make_plant

    from .actuators import tighter_limits

    d = make_plant(sc).plant.describe()
    tight = tighter_limits(d["torque_limit_Nm"], sc.torque_limit())
    if tight:
        click.echo("note: the plant's own torque limits are tighter than the actuator's on joint(s) "
                   + ", ".join(f"{i + 1} ({d['torque_limit_Nm'][i]:g} N m, {d['torque_limit_source'][i]})" for i in tight)
                   + ": MuJoCo applies at most those, less than the logged tau; set [actuator] torque_limit_Nm to "
                   "them", err=True)


def _format_plant(sc) -> str:  # noqa: ANN001
    import numpy as np

    from .actuators import tighter_limits
    from .conditions import joint_limit_report
    from .plants import make_plant

    plant = make_plant(sc).plant
    d = plant.describe()
    lines = [f"plant: MuJoCo, {'MJCF ' + str(sc.mjcf) if sc.mjcf else 'MJCF generated from the URDF'}, "
             f"step {d['timestep_s']:g} s ({d['integrator']})"]
    if sc.mjcf is not None:
        dist, ang = plant.kinematic_error
        lines.append(f"  kinematics: joint axes within {dist * 1e3:.2g} mm and {np.degrees(ang):.2g} deg of the URDF's "
                     "at 8 postures")
    tight = tighter_limits(d["torque_limit_Nm"], sc.torque_limit())
    ranges = np.array(plant.joint_ranges()).T  # (q_min, q_max) of the MJCF
    report = joint_limit_report(sc, (ranges[0], ranges[1]))["joints"]
    names = sc.robot.joint_names if hasattr(sc.robot, "joint_names") else [f"joint {i + 1}" for i in range(sc.n)]
    for i, name in enumerate(names):
        extra = " (tighter than the actuator's: MuJoCo applies less than the logged tau)" if i in tight else ""
        lines.append(f"  {name}: torque limit {d['torque_limit_Nm'][i]:g} N m ({d['torque_limit_source'][i]}){extra}, "
                     f"armature {d['armature'][i]:g}, damping {d['damping'][i]:g}, frictionloss {d['frictionloss'][i]:g}")
        j = report[i]
        if j["status"] != "no limits":
            miss = max(-j["lower_margin_deg"], -j["upper_margin_deg"], 0.0)
            verdict = ("q_d -+ Delta stays inside" if j["status"] == "guaranteed" else
                       f"q_d -+ Delta leaves it by {miss:.4g} deg: the plant's joint limit will act")
            lines.append(f"    MJCF range {j['q_min_deg']:.4g} .. {j['q_max_deg']:.4g} deg: {verdict}")
    return "\n".join(lines)


@cli.command()
@click.argument("sweep_file", metavar="SWEEP")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True, help=OUT_HELP)
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed cluster at ADDRESS (default: local processes).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local processes (default: all cores).")
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Refuse sweep and scenario files, and paths named in them, outside this folder.")
@click.option("--export", "export", type=click.Choice(["parquet"]), multiple=True,
              help="Also write the rows as runs.parquet (needs pyarrow: pip install 'blfcontrol[parquet]'); "
                   "runs.csv is always written.")
@click.option("--quiet", is_flag=True, help="No progress (bar or lines) and no summary line.")
@click.option("--no-figure", "no_figure", is_flag=True, help="Write no summary.png (nor import matplotlib).")
def sweep(sweep_file: str, out: Path, scheduler: str | None, workers: int | None, root: Path | None,
          export: tuple[str, ...], quiet: bool, no_figure: bool) -> None:
    """Run a sweep (SWEEP.toml, or a bundled sweep's name, see 'blfcontrol sweeps'): runs.csv,
    summary.json, summary.png. The format: docs/sweep-files.md.

    Started again with the same command, it resumes: runs that finished are not rerun. Progress
    goes to stderr: a bar on a terminal, else a line every few seconds."""
    from .sweeping import finished_runs, load_sweep, resolve_sweep_path, worker_count

    spec = load_sweep(resolve_sweep_path(sweep_file), root=root)
    _warn_before_run(_base_of(spec), "the sweep's base ")
    if workers is not None and scheduler is None and worker_count(workers, spec.total) < workers:
        click.echo(f"note: --workers {workers} reduced to {worker_count(workers, spec.total)} "
                   f"({spec.total} runs, {os.cpu_count()} cores): more processes would only cost memory", err=True)
    try:
        rows = _sweep_rows(spec, out, scheduler, workers, export, quiet, figure=not no_figure)
    except KeyboardInterrupt:  # Ctrl-C: the finished runs are in the journal, and the sweep resumes from them
        _exiting_interrupted()
        kept = finished_runs(out, spec.total)
        where = f"kept in {out / 'runs.jsonl'}" if kept else "none kept"
        click.echo(f"interrupted: {kept} of {spec.total} runs finished, {where}; run the same command again to "
                   f"{'resume' if kept else 'start'}", err=True)
        sys.exit(130)
    if not quiet:
        ok = [r for r in rows if not str(r["status"]).startswith("failed")]
        crossed = sum(1 for r in ok if r["crossings"] > 0)
        peak = max((r["peak_bound_ratio"] for r in ok), default=float("nan"))
        click.echo(f"{len(rows)} runs: {crossed} crossed the bound ({100 * crossed / max(len(ok), 1):.1f} %), "
                   f"largest peak |e|/Delta = {peak:.4f}"
                   + (f"; {len(rows) - len(ok)} failed (see the status column)" if len(ok) < len(rows) else ""))
        click.echo(f"wrote {out}/runs.csv, {'runs.parquet, ' if export else ''}summary.json"
                   + ("" if no_figure else ", summary.png"))


def _sweep_rows(spec, out: Path, scheduler: str | None, workers: int | None, export: tuple[str, ...],  # noqa: ANN001, ANN202, PLR0913
                quiet: bool, *, figure: bool = True):
    """The sweep's rows, its progress on stderr: a bar on a terminal, plain lines otherwise,
    nothing with --quiet."""
    from .sweeping import sweep as sweep_rows

    if quiet:
        return sweep_rows(spec, out, scheduler=scheduler, workers=workers, progress=None, exports=export,
                          figure=figure)
    if not _is_terminal():  # plain lines, as from Python
        return sweep_rows(spec, out, scheduler=scheduler, workers=workers, progress="lines", exports=export,
                          figure=figure)
    with click.progressbar(length=spec.total, label=f"sweep {spec.name} ({spec.total} runs)",
                           file=sys.stderr, show_pos=True) as bar:
        seen = [0]

        def progress(done: int, total: int) -> None:  # noqa: ARG001
            bar.update(done - seen[0])
            seen[0] = done

        return sweep_rows(spec, out, scheduler=scheduler, workers=workers, progress=progress, exports=export,
                          figure=figure)


@cli.command("sweeps")
def list_sweeps() -> None:
    """List the bundled sweeps (run one with 'blfcontrol sweep NAME --out DIR')."""
    from .bundled import BUNDLED_SWEEPS, bundled_names  # the file names: nothing of the sweeps' machinery

    for name in bundled_names(BUNDLED_SWEEPS):
        click.echo(name)


@cli.command()
@click.argument("source", metavar="SCENARIO_OR_SWEEP")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the tune (created if missing; an earlier tune of the same problem resumes).")
@click.option("--trials", type=click.IntRange(1, 100_000), default=40, show_default=True,
              help="Trials (gain sets) to evaluate, the start gains first.")
@click.option("--batch", type=click.IntRange(1, 1000), default=8, show_default=True,
              help="Trials run together as one sweep (the sweep engine's workers share them).")
@click.option("--margin", type=click.FloatRange(0.0, 1.0, min_open=True), default=0.8, show_default=True,
              help="Every run must keep max |e_i|/Delta_i at or below this.")
@click.option("--space", type=click.Choice(["scales", "per_joint"]), default="scales", show_default=True,
              help="What the search varies: three factors (on k, K, Gamma) or one per joint on k and on K.")
@click.option("--weight", "weights", multiple=True, metavar="TERM=W",
              help="A weight of the cost (repeatable): late, torque, variation, saturated; default late=1 "
                   "torque=0.1 variation=0.01 saturated=1.")
@click.option("--duration", type=float, default=None, help="Simulate this long [s] in every condition.")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="The optimizer's seed.")
@click.option("--scheduler", default=None, help="Run the simulations on the Dask cluster at this address.")
@click.option("--workers", type=click.IntRange(1), default=None, help="Local worker processes (default: all cores).")
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Refuse scenario files, and paths named in them, outside this folder.")
@click.option("--no-figure", "no_figure", is_flag=True, help="Write no tune.png.")
@click.option("--quiet", is_flag=True, help="No progress lines and no report.")
def tune(source: str, out: Path, trials: int, batch: int, margin: float, space: str, weights: tuple[str, ...],  # noqa: PLR0913
         duration: float | None, seed: int, scheduler: str | None, workers: int | None, root: Path | None,
         no_figure: bool, quiet: bool) -> None:
    """Tune the paper's controller's gains for SCENARIO (its run with four starts drawn in
    +-0.5 Delta) or for a SWEEP file's conditions (its base is the scenario; its grid and draws
    what varies): minimize the cost with the bound held with --margin in every run. Writes
    tuned.toml (a complete scenario with the best gains), trials.csv, tune.json, tune.png.
    Started again with the same command, it resumes. docs/gains.md explains it."""
    from .tuning import CostWeights, format_tune, tune as run_tune, tune_spec

    w: dict[str, float] = {}
    for item in weights:
        key, sep, value = item.partition("=")
        if not sep or key not in CostWeights.__dataclass_fields__:
            raise click.BadParameter(f"{item!r}: give TERM=W with TERM one of "
                                     f"{', '.join(CostWeights.__dataclass_fields__)}", param_hint="--weight")
        try:
            w[key] = float(value)
        except ValueError:
            raise click.BadParameter(f"{item!r}: {value!r} is not a number", param_hint="--weight") from None
    spec = tune_spec(source, root=root, duration=duration, trials=trials, batch=batch, margin=margin,
                     weights=CostWeights(**w), space=space, seed=seed)
    _warn_before_run(_base_of(spec.conditions), "the start gains: ")
    if not quiet:
        c = spec.conditions
        click.echo(f"tune {c.name}: {trials} trials of {c.total} runs each ({c.total * trials} simulations of "
                   f"{c.base.get('duration_s', 10.0):g} s) into {out}", err=True)
    try:
        res = run_tune(spec, out, scheduler=scheduler, workers=workers, figure=not no_figure,
                       progress=None if quiet else (lambda line: click.echo(line, err=True)))
    except KeyboardInterrupt:  # the trials told are in the study's journal, the batch in flight in its sweep's
        from .tuning import finished_trials

        _exiting_interrupted()
        click.echo(f"interrupted: {finished_trials(out)} of {trials} trials finished, kept in {out / 'study.journal'}; "
                   "run the same command again to resume", err=True)
        sys.exit(130)
    if not quiet:
        click.echo(format_tune(res))
    if res.best is None:
        sys.exit(3)


def _base_of(spec):  # noqa: ANN001, ANN202
    from .scenario_file import scenario_from_dict

    return scenario_from_dict(copy.deepcopy(spec.base), source=spec.source, base_dir=spec.base_dir, root=spec.root)[0]


@cli.command("compile")
@click.argument("scenarios", metavar="[SCENARIO...]", nargs=-1)
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Refuse scenario files, and paths named in them, outside this folder.")
@click.option("--background", is_flag=True, hidden=True,
              help="As started by a run whose compiled code was not built: quiet, and only one at a time a cache.")
def compile_cmd(scenarios: tuple[str, ...], root: Path | None, background: bool) -> None:
    """Build the compiled code's cache for SCENARIO... (default: paper, paper_sampled) ahead of
    time: their runs and their real-time controllers, so that no later run and no real-time
    step() waits for a compile. Each compiled path is built once; a later call loads it."""
    from .compiling import DEFAULT_SCENARIOS, compile_ahead
    from .scenario_file import load_scenarios

    if background:  # started by a run (compiling.build_in_background), which handed it the build's lock
        for name in scenarios:
            compile_ahead(load_scenarios(name, root=root))
        return
    runs = [sc for name in (scenarios or DEFAULT_SCENARIOS) for sc in load_scenarios(name, root=root)]
    click.echo(f"compiling the compiled paths of {len(runs)} scenario(s); the first build takes 25-40 s a "
               "path on 2 cores", err=True)
    for sc in runs:
        click.echo(f"compiling {sc.name} / {sc.controller.label} ({sc.mode}) ...", err=True)
        ((_, seconds),) = compile_ahead([sc])
        click.echo(f"  compiled in {seconds:.1f} s" if seconds >= 0.05 else "  already in the cache", err=True)
    click.echo("done: later runs of these scenarios load the compiled code from the cache", err=True)


@cli.command("scenarios")
def list_scenarios() -> None:
    """List the bundled scenarios."""
    from .bundled import bundled_names  # the file names: nothing of the scenario machinery is imported

    for name in bundled_names():
        click.echo(name)


@cli.command("show")
@click.argument("name", metavar="NAME")
def show(name: str) -> None:
    """Print the bundled scenario or sweep file NAME (as 'blfcontrol scenarios' and 'blfcontrol
    sweeps' list them), to read or to copy: blfcontrol show paper > my.toml."""
    from .bundled import BUNDLED_DIR, BUNDLED_SWEEPS, bundled_names

    found = [folder / f"{name}.toml" for folder in (BUNDLED_DIR, BUNDLED_SWEEPS) if name in bundled_names(folder)]
    if not found:
        raise click.BadParameter(
            f"{name!r} is no bundled scenario or sweep; the scenarios are {', '.join(bundled_names())}; the sweeps "
            f"{', '.join(bundled_names(BUNDLED_SWEEPS))}", param_hint="NAME")
    if len(found) > 1:  # a scenario and a sweep of one name: both, each under its own heading
        for path in found:
            click.echo(f"# ---- {path.parent.name[:-1]} {name}: {path.name} ----")
            click.echo(path.read_text(encoding="utf-8"), nl=False)
        return
    click.echo(found[0].read_text(encoding="utf-8"), nl=False)


#: Set once the command ends as interrupted (its message said so): see _quiet_unraisable_interrupts.
_EXITING_INTERRUPTED = False


def _quiet_unraisable_interrupts() -> None:
    """A Ctrl-C that lands inside a callback from C (the compiler's object cache, a ctypes
    callback) cannot propagate; Python would print it as an "Exception ignored" traceback and go
    on. Instead the interrupt is delivered again, to land in ordinary code after the callback, so
    the command ends as interrupted; every other unraisable error is printed as usual."""
    default = sys.unraisablehook

    def hook(unraisable) -> None:  # noqa: ANN001
        exc = unraisable.exc_value
        if _EXITING_INTERRUPTED and isinstance(exc, OSError) and exc.errno == errno.EBADF:
            # Python 3.11's process pool, stopped early (a sweep's workers, interrupted), wakes its
            # manager thread at exit through a pipe the early shutdown may have closed meanwhile
            # (a race in concurrent.futures.process._python_exit): noise after the command's own
            # "interrupted" message, nothing of the sweep's (its journal is complete)
            return
        if isinstance(exc, KeyboardInterrupt):
            # again only while Python's own handler is in place (not while it shuts down, when a
            # raised signal would kill the process without a word)
            if not sys.is_finalizing() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                try:
                    signal.raise_signal(signal.SIGINT)
                except KeyboardInterrupt:  # in the main thread the handler ran here, inside the hook,
                    # where it cannot propagate either ("Exception ignored in sys.unraisablehook"):
                    # deliver it once more from a thread, so that it lands after the hook returns
                    import threading

                    threading.Timer(0.05, signal.raise_signal, (signal.SIGINT,)).start()
        else:
            default(unraisable)

    sys.unraisablehook = hook


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001, ARG001, PLR0913
    """A warning as the command's other messages: one line, ``warning: ...``, on stderr (Python's
    own form names a source file of the package and repeats its line of code); one raised outside
    the package (a library it calls) keeps its category's name, which says whose it is."""
    ours = os.path.abspath(str(filename)).startswith(os.path.dirname(os.path.abspath(__file__)) + os.sep)
    click.echo(f"warning: {message}" if ours else f"warning: {category.__name__}: {message}", err=True)


def main(argv: list[str] | None = None) -> None:
    """Entry point: one readable line on error (exit 2), a traceback only with --debug.

    ``argv`` defaults to ``sys.argv[1:]``; the tests pass it to run the CLI in-process.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in args
    _TERMINATED.clear()  # a fresh command (the tests run several in one process)
    if not debug:
        _quiet_unraisable_interrupts()
    try:
        with warnings.catch_warnings():  # restored after the command (the tests run several in one process)
            if not debug:
                warnings.showwarning = _one_line_warning
            cli.main(args=args, prog_name="blfcontrol", standalone_mode=False)
    except _WrittenThenInterrupted as exc:
        _exiting_interrupted()
        term = exc.signum == signal.SIGTERM
        click.echo(f"interrupted ({'SIGTERM' if term else 'Ctrl-C'}) while the outputs were written; they were "
                   "written whole", err=True)
        sys.exit(143 if term else 130)
    except click.exceptions.Abort:
        _exiting_interrupted()
        click.echo("aborted" + (" (SIGTERM)" if _TERMINATED else ""), err=True)
        sys.exit(143 if _TERMINATED else 130)
    except click.UsageError as exc:
        # one line, like every other error: what is wrong and where the help is
        cmd = exc.ctx.command_path if exc.ctx is not None else "blfcontrol"
        click.echo(f"error: {exc.format_message()} (see '{cmd} --help')", err=True)
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except BlfControlError as exc:
        if debug:
            raise
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except Exception as exc:
        if debug or not _raised_by_an_interrupt(exc):
            raise
        # A Ctrl-C inside an extension module's import (SciPy's, while a command loads it lazily)
        # comes out as "ImportError: initialization failed" from the KeyboardInterrupt: an
        # interrupt all the same, and nothing has been written yet.
        _exiting_interrupted()
        click.echo("aborted" + (" (SIGTERM)" if _TERMINATED else ""), err=True)
        sys.exit(143 if _TERMINATED else 130)
    except OSError as exc:
        if debug:
            raise
        click.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
        sys.exit(2)


def _raised_by_an_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling, or because of, a ``KeyboardInterrupt``."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


#: Set by :func:`entry` (the program, not the tests' in-process calls of :func:`main`).
_PROGRAM: list[bool] = []


def _exiting_interrupted() -> None:
    """The command is about to end as interrupted: in the program, a further Ctrl-C is ignored
    from here on, while the process exits. A second Ctrl-C (or ``timeout -s INT``, which signals
    the process and then its group: twice) landed in Python's shutdown, while a sweep's stopped
    workers were joined, and printed an "Exception ignored" traceback after the command's own
    message. The tests' own process keeps its handler."""
    global _EXITING_INTERRUPTED
    _EXITING_INTERRUPTED = True
    if _PROGRAM:
        with suppress(ValueError):  # not the main thread: nothing to ignore here
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _one_blas_thread() -> None:
    """The program's BLAS (OpenBLAS, NumPy's and SciPy's) on one thread, unless the user set
    ``OPENBLAS_NUM_THREADS``; before NumPy is imported, which reads it once. OpenBLAS' threads
    busy-wait on the other core after each call, and the program's matrices are small (an arm's
    joints) while its parallel work is processes (the figure process, a sweep's workers), which
    those threads slowed: a warm ``run paper_sampled`` took 2.08-2.62 s against 2.39-3.19 s with
    them (five paired runs, 2-core VM), its ``--no-figure`` run 1.24-2.05 s against 1.31-1.82 s."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def entry() -> None:
    """The ``blfcontrol`` program: :func:`main`, with :func:`_exiting_interrupted` in force, then
    :func:`_exit_now`."""
    _PROGRAM.append(True)
    _one_blas_thread()
    try:
        main()
    except SystemExit as exc:
        _exit_now(exc.code)
    _exit_now(0)


def _exit_now(code: object) -> None:
    """End the program with exit status ``code`` (as ``sys.exit(code)``) without the interpreter's
    finalization: after the atexit handlers, tearing down the modules of NumPy, SciPy, Numba and
    the compiled code they loaded took 0.4-0.5 s of every run (measured: 0.49 s after a paper run,
    the atexit handlers 0.001 s), a third of a warm ``run paper --no-figure``. Everything a command
    writes is closed and fsynced by then (:func:`~blfcontrol.results.atomic_write`), and the
    standard streams are flushed here; the atexit handlers (Dask's, multiprocessing's, weakref
    finalizers) still run. Only when nothing else runs (one thread, no child process of
    multiprocessing); otherwise, and where CPython does not offer ``atexit._run_exitfuncs``, the
    interpreter ends as usual."""
    import atexit
    import multiprocessing
    import threading

    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)
    if run_exitfuncs is None or threading.active_count() > 1 or multiprocessing.active_children():
        sys.exit(code)
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # sys.exit("message"): the message to stderr, status 1
        print(code, file=sys.stderr)
        status = 1
    run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head) or stream: nothing more to say
            pass
    os._exit(status)


if __name__ == "__main__":  # pragma: no cover
    entry()
