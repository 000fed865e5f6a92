"""Writing a run to disk: ``figure.png``, ``summary.json``, ``result.npz``, and a printed table.

Every file is written atomically (to a temporary file in the same folder, then renamed), so an
interrupted write leaves the previous file or none, never a truncated one; and an output *folder*
is written as one transaction (:func:`output_folder`): into a hidden sibling folder that takes the
place of the old one in one atomic exchange, so a reader, a crash or a second writer sees the old
complete set or the new complete set, never a mix.

A folder is replaced, or a sweep resumed in it, only when blfcontrol can show it wrote everything
in it: its manifest (:data:`MANIFEST`, written last) names the kind of output and its files, and
anything else there (a user's file, a sweep's folder for a run) refuses the write before any work.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import pickle
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from .analysis import check_claims, summarize
from .errors import ConfigurationError
from .results import SimResult, atomic_write, umask

__all__ = [
    "EXPORT_FORMATS",
    "FigureProcess",
    "atomic_write",
    "check_exports",
    "MANIFEST",
    "check_output_folder",
    "draw_run_figure",
    "format_compare",
    "format_summary",
    "held_interrupts",
    "json_safe",
    "output_folder",
    "write_json",
    "write_report",
]

#: The file that makes a folder blfcontrol's output: it names the kind of output and every file
#: blfcontrol wrote there. A run's or a compare's is written last (so a folder that has one is a
#: complete set); a sweep's first, when the sweep takes an empty folder (it fills it run by run).
#: Only a folder whose every entry it lists is ever replaced; see :func:`check_output_folder`.
MANIFEST = "blfcontrol-output.json"

#: What a sweep writes in its folder (patterns, relative to it); a run's and a compare's manifest
#: lists its files one by one instead.
SWEEP_FILES = ("runs.jsonl", "sweep.json", "runs.csv", "runs.parquet", "summary.json", "summary.png",
               "runs/run_*.npz")

_KIND_NAMES = {"run": "a run's output", "compare": "a compare's output", "sweep": "a sweep's output",
               "tune": "a tune's output"}


def _listed(manifest: dict[str, Any]) -> tuple[str, ...]:
    files = manifest.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return ()
    return tuple(files)


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of ``folder`` (``{"kind": ..., "files": [...]}``), or ``None`` if it has none
    or a damaged one. A sweep folder written before manifests existed (``sweep.json`` with its
    fingerprint) counts as a sweep's."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        manifest = None
    if isinstance(manifest, dict) and manifest.get("kind") in _KIND_NAMES and _listed(manifest):
        return manifest
    try:
        legacy = json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError):
        return None
    if isinstance(legacy, dict) and isinstance(legacy.get("fingerprint"), str):
        return {"kind": "sweep", "files": list(SWEEP_FILES)}
    return None


def _entries(folder: Path) -> list[str]:
    """Every file and folder under ``folder``, as paths relative to it (``a/b.png``)."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def _foreign(folder: Path, manifest: dict[str, Any]) -> list[str]:
    """The entries of ``folder`` its manifest does not account for: not a listed file (nor a
    listed file's interrupted atomic write, ``NAME.XXXXXXXX.tmp``), nor a folder holding one."""
    import fnmatch

    listed = _listed(manifest)
    temp = re.compile(r"^(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")  # tempfile's names (see atomic_write)

    def ours(rel: str) -> bool:
        if rel == MANIFEST or any(fnmatch.fnmatchcase(rel, pat) for pat in listed):
            return True
        if re.fullmatch(r"\.blfcontrol-probe-[a-z0-9_]+", rel):  # the write probe of a killed writer
            return True
        m = temp.match(rel)
        if m and (m["name"] == MANIFEST or any(fnmatch.fnmatchcase(m["name"], pat) for pat in listed)):
            return True
        return (folder / rel).is_dir() and any(pat.startswith(rel + "/") for pat in listed)

    return [rel for rel in _entries(folder) if not ours(rel)]


def _named(entries: list[str]) -> str:
    return ", ".join(entries[:4]) + (f", ... ({len(entries)} in all)" if len(entries) > 4 else "")


def refuse_unless_ours(out: Path, kind: str) -> dict[str, Any] | None:
    """Raise :class:`ConfigurationError` unless the existing folder ``out`` is empty or
    blfcontrol's output of ``kind`` holding nothing but the files its manifest lists; return the
    manifest (``None`` for an empty folder)."""
    entries = sorted(p.name for p in out.iterdir())  # the top level: a folder not ours is not walked
    if not entries:
        return None
    manifest = read_manifest(out)
    if manifest is None:
        parent = read_manifest(out.parent)
        if parent is not None and any(f.startswith(out.name + "/") for f in _listed(parent)):
            raise ConfigurationError(f"--out {str(out)!r} is part of {_KIND_NAMES[parent['kind']]} in "
                                     f"{str(out.parent)!r}: give that folder, or another one")
        if "summary.json" in entries or "compare.json" in entries:
            why = ("looks like an output of an earlier blfcontrol version, which did not list its files "
                   f"({MANIFEST}); so that no file of yours is lost it is not replaced")
        else:
            why = "holds files blfcontrol did not write"
        raise ConfigurationError(f"--out {str(out)!r} {why} ({_named(entries)}): give a new or empty folder, "
                                 "or delete that one yourself")
    if manifest["kind"] != kind:
        raise ConfigurationError(
            f"--out {str(out)!r} holds {_KIND_NAMES[manifest['kind']]} ({_named(entries)}); "
            f"{f'a {kind} cannot be resumed in it' if kind in ('sweep', 'tune') else 'writing ' + _KIND_NAMES[kind] + ' there would delete it'}"
            ": give another folder")
    foreign = _foreign(out, manifest)
    if foreign:
        action = (f"a {kind} would write beside them" if kind in ("sweep", "tune")
                  else "a new output replaces the folder whole")
        raise ConfigurationError(
            f"--out {str(out)!r} holds files blfcontrol did not write there ({_named(foreign)}); {action}, "
            "so move them out first, or give another folder")
    return manifest


def _probe_writable(folder: Path, what: str) -> None:
    """Create and remove a temporary entry in ``folder``: a read-only or immutable folder (which
    the permission bits alone do not show to root) is found now, not after the simulation."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".blfcontrol-probe-", dir=folder))
    except OSError as exc:
        raise ConfigurationError(f"--out {what}: cannot write in {str(folder)!r} ({exc.strerror or exc}); "
                                 "give a folder you can write to") from None


def check_output_folder(out: str | os.PathLike[str], kind: str = "run") -> Path:
    """Raise :class:`ConfigurationError` unless ``out`` can receive an output of ``kind``
    (``"run"``, ``"compare"``, ``"sweep"``): a folder that does not exist yet (its parent writable
    or creatable), an existing empty folder, or blfcontrol's earlier output of the same kind that
    holds only the files its manifest (:data:`MANIFEST`) lists; a run's or a compare's is then
    replaced as a whole, a sweep resumed in it. Anything else (a user's file beside an output, a
    sweep's folder for a run, a symbolic link, the working folder) is refused, naming what is in
    the way. Called before any simulation."""
    if kind not in _KIND_NAMES:
        raise ValueError(f"kind must be one of {', '.join(_KIND_NAMES)}, got {kind!r}")
    out = Path(out)
    if out.is_symlink():
        raise ConfigurationError(f"--out {str(out)!r} is a symbolic link (to {os.readlink(out)!r}); give the folder "
                                 "itself, or a new one (a link is not replaced by a folder)")
    if out.exists():
        st = os.stat(out)
        if not stat.S_ISDIR(st.st_mode):
            kind_of = "a file" if stat.S_ISREG(st.st_mode) else "not a folder"
            raise ConfigurationError(f"--out {str(out)!r} is {kind_of}; give a folder (new, empty, or an earlier output)")
        here = Path.cwd().resolve()
        if out.resolve() in (here, *here.parents):
            raise ConfigurationError(f"--out {str(out)!r} is the folder you are working in (or holds it), which an "
                                     "output would replace: give a sub-folder, for example --out out")
        manifest = refuse_unless_ours(out, kind)
        if manifest is not None:
            _probe_writable(out, repr(str(out)))  # its files are removed (a run) or added to (a sweep)
    parent = out.resolve().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigurationError(f"--out {str(out)!r}: cannot write in {str(probe)!r} (permission denied); "
                                 "give a folder you can write to")
    _probe_writable(probe, repr(str(out)))
    return out


def write_manifest(folder: Path, kind: str, files: list[str] | tuple[str, ...]) -> Path:
    """Write ``folder``'s :data:`MANIFEST`: blfcontrol's claim on the ``files`` (relative paths or,
    for a sweep, patterns) as an output of ``kind``."""
    return write_json(folder / MANIFEST, {"kind": kind, "written_by": f"blfcontrol {__version__}",
                                          "files": list(files)})


def _leftovers(parent: Path, name: str) -> list[Path]:
    """What a writer of the output ``name`` killed mid-write left in ``parent``: its staging folders
    (``.NAME.staging-XXXXXXXX.tmp``) and the old set of an exchange (``.NAME.old-PID``), matched
    exactly, so that another output's (``NAME.v2``) is never taken for one."""
    mine = re.compile(re.escape(f".{name}.") + r"(staging-[a-z0-9_]+\.tmp|old-[0-9]+)")
    return [p for p in parent.iterdir() if mine.fullmatch(p.name)]


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))


@contextlib.contextmanager
def held_interrupts() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM off for the block (the last writes of a finished job), then deliver
    them as they came, to the handlers that were in place: an interrupt then never lands inside
    the block (inside an import of a C extension it aborted the process)."""
    from ._interrupts import HeldInterrupts

    held = HeldInterrupts()
    try:
        with held:
            yield
    finally:
        held.deliver()  # each to its handler, even when an earlier one raised


@contextlib.contextmanager
def folder_lock(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Hold the lock of the output folder ``out`` (a ``.NAME.lock`` file beside it, ``flock``ed):
    a second blfcontrol process writing to the same folder is refused with a clear error. The
    lock goes with the process (a killed writer leaves no lock that blocks the next one)."""
    out = Path(out)
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    lock_path = parent / f".{out.name}.lock"
    lock = open(lock_path, "a+")  # noqa: SIM115 -- held for the whole transaction
    locked = False
    try:
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigurationError(
                f"--out {str(out)!r} is being written by another blfcontrol process (lock {str(lock_path)!r}); "
                "wait for it to finish or choose another folder") from None
        locked = True
        yield out
    finally:
        if locked:  # only the holder removes the lock file (a refused writer must not)
            with contextlib.suppress(OSError):
                lock_path.unlink()
        lock.close()


@contextlib.contextmanager
def output_folder(out: str | os.PathLike[str], kind: str = "run") -> Iterator[Path]:
    """Write a folder of outputs as one transaction: ``with output_folder(out) as tmp: ...`` writes
    into ``tmp`` (a hidden sibling of ``out``); on success the manifest listing what was written
    is added last, ``tmp`` takes ``out``'s place in one atomic exchange and the old contents (all
    of them blfcontrol's, checked: :func:`check_output_folder`) are removed; on any error or
    interrupt ``tmp`` is removed and ``out`` is as it was. A second writer to the same ``out`` is
    refused while one is at work. The files get the user's normal permissions (the umask's)."""
    out = check_output_folder(out, kind)
    parent = out.resolve().parent
    with folder_lock(out):
        check_output_folder(out, kind)  # again, now that it is ours
        # what a writer killed mid-write (SIGKILL, power loss) left beside the folder: with the lock
        # held, no live writer owns it
        for stale in _leftovers(parent, out.name):
            shutil.rmtree(stale, ignore_errors=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", suffix=".tmp", dir=parent))
        try:
            os.chmod(staging, 0o777 & ~umask())
            yield staging
            write_manifest(staging, kind, [p for p in _entries(staging) if (staging / p).is_file()])
            for f in staging.rglob("*"):  # mkstemp makes 0600 files: give them the umask's permissions
                os.chmod(f, (0o777 if f.is_dir() else 0o666) & ~umask())
            if out.exists():
                refuse_unless_ours(out, kind)  # a file the user put there while this one was written
                if _exchange(staging, out):
                    shutil.rmtree(staging)  # the old contents, now at the staging name
                else:  # no atomic exchange here: the old set steps aside, then the new one arrives
                    old = parent / f".{out.name}.old-{os.getpid()}"
                    os.rename(out, old)
                    os.rename(staging, out)
                    shutil.rmtree(old)
            else:
                os.rename(staging, out)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN and inf replaced by ``None`` and NumPy scalars by Python ones."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically (NaN/inf become null)."""
    text = json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(text.encode()))


def write_report(
    result: SimResult,
    out_dir: str | os.PathLike[str],
    *,
    scenario: Any = None,
    late_after: float = 30.0,
    late_band_deg: float | None = None,
    claims: bool = False,
    exports: tuple[str, ...] = (),
    figure: bool = True,
    figure_formats: tuple[str, ...] = ("png",),
    figure_process: FigureProcess | None = None,
) -> dict[str, Any]:
    """Write ``figure.png``, ``summary.json``, ``result.npz`` and ``crossings.json`` into ``out_dir``.

    With ``scenario`` (a :class:`~blfcontrol.scenario.Scenario`) the resolved scenario is written
    as ``scenario.toml`` too, so the run can be repeated exactly with ``blfcontrol run``. With
    ``claims`` the summary also holds ``paper_claims``: the paper's claims checked one by one (see
    :func:`blfcontrol.analysis.check_claims`). ``exports`` (``"csv"``, ``"parquet"``) adds the
    time series as ``result.csv`` / ``result.parquet`` (:meth:`SimResult.columns`). With
    ``figure=False`` no ``figure.png`` is written and matplotlib is not imported (the figure is
    most of the time a report takes); ``figure_formats`` (of :data:`FIGURE_FORMATS`) are the
    figure's files: ``figure.png``, and a vector ``figure.pdf`` / ``figure.svg`` for a paper.
    ``figure_process`` (a :class:`FigureProcess` started before the run) draws the figure while
    the other files are written. Returns the summary.
    """
    check_exports(exports)
    check_figure_formats(figure_formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, late_after=late_after)
    if claims:
        summary["paper_claims"] = check_claims(summary, late_after=late_after)
    figure_job = (result, out / "figure", tuple(figure_formats), late_after, late_band_deg)
    drawing = figure and figure_process is not None and figure_process.draw(*figure_job)
    try:
        result.save(out / "result.npz")
        for fmt in dict.fromkeys(exports):
            (result.to_csv if fmt == "csv" else result.to_parquet)(out / f"result.{fmt}")
        write_json(out / "crossings.json", summary["crossings"])
        if scenario is not None:
            from .scenario_file import dump_scenario_as_given

            try:
                text = dump_scenario_as_given(scenario, out)  # the user's keys and units, where it came from a file
            except ConfigurationError as exc:
                summary["scenario_file"] = f"not written: {exc}"
            else:
                atomic_write(out / "scenario.toml", lambda fh: fh.write(text.encode()))
                summary["scenario_file"] = "scenario.toml"
        summary["package_version"] = __version__
        if figure and not (drawing and figure_process.finished()):  # (drawn here if the process could not)
            if figure_process is not None:  # a child killed inside atomic_write leaves its temporary file
                for stale in out.glob("figure.*.*.tmp"):
                    stale.unlink(missing_ok=True)
            draw_run_figure(*figure_job)
    except BaseException:
        if drawing:  # no file of the child's may land after the caller has rolled the folder back
            figure_process.stop()
        raise
    write_json(out / "summary.json", summary)
    return summary


def draw_run_figure(result: SimResult, stem: Path, formats: tuple[str, ...], late_after: float | None,
                    late_band_deg: float | None) -> list[Path]:
    """A run's figure (:func:`~blfcontrol.plotting.plot_run`) written as ``stem.png`` and the other
    ``formats``; the title from the run itself (scenario, controller, bound, crossings)."""
    from .plotting import offscreen_figure, plot_run, run_figsize  # matplotlib: only here

    # fixed margins, not constrained layout: the same panels in half the time (see offscreen_figure)
    fig = plot_run(result, offscreen_figure(run_figsize(result), layout=None), late_after=late_after,
                   late_band_deg=late_band_deg)
    return write_figure(fig, stem, formats)


class FigureProcess:
    """Draws a run's figure in a process of its own, forked when the command starts so that
    importing matplotlib (0.3-0.6 s) and warming it up overlap reading the scenario and the
    simulation, and drawing overlaps writing the other files:
    the command then waits for the figure about the time of drawing it less the rest of the
    report, not of importing and drawing it after everything else (see ``docs/performance.md``).

    Used as ``with FigureProcess.start() as fp: ...; write_report(..., figure_process=fp)``.
    :meth:`start` forks only where that is safe and pays: on Linux (``fork``), in a process with no
    other thread (a fork copies only the calling thread, and a lock another thread held would stay
    held in the child), with a second core to draw on; elsewhere it gives ``None`` and the figure is
    drawn in the process as before. The child ignores Ctrl-C (the command decides what an interrupt
    means and still writes the figure of an interrupted run), ends when its parent does (the pipe
    closes), and writes its files with :func:`atomic_write` into the folder it is given, the
    output transaction's staging folder; :meth:`finished` says whether it wrote them. Whatever fails
    there (the child dead, an exception, a result that does not pickle), the figure is drawn in the
    process, where an error is raised as it would have been without the child.
    """

    def __init__(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self._conn, child_end = ctx.Pipe()
        self._proc = ctx.Process(target=_figure_child, args=(child_end, self._conn, os.getpid()), daemon=True,
                                 name="blfcontrol-figure")
        self._proc.start()
        child_end.close()
        self._sent = self._replied = False

    @classmethod
    @contextlib.contextmanager
    def start(cls, enabled: bool = True) -> Iterator[FigureProcess | None]:
        """A figure process where one is safe and useful (see the class), else ``None``; stopped on exit."""
        import sys
        import threading

        useful = (enabled and sys.platform.startswith("linux") and threading.active_count() == 1
                  and len(os.sched_getaffinity(0)) >= 2)
        fp = cls() if useful else None
        try:
            yield fp
        finally:
            if fp is not None:
                fp.close()

    def draw(self, result: SimResult, stem: Path, formats: tuple[str, ...], late_after: float | None,
             late_band_deg: float | None) -> bool:
        """Send the figure's job to the child; ``False`` if it could not take it (then draw it here)."""
        if self._sent or not self._proc.is_alive():
            return False
        try:
            self._conn.send((result, str(stem), formats, late_after, late_band_deg))
        except (OSError, ValueError, TypeError, AttributeError, pickle.PicklingError):
            return False  # a broken pipe, or a result that does not pickle
        self._sent = True
        return True

    def finished(self) -> bool:
        """Wait for the child's figure; ``True`` if it wrote every file of it."""
        if not self._sent:
            return False
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            return False  # the child died (killed, out of memory): drawn here instead
        self._replied = True
        return reply == "ok"

    def stop(self) -> None:
        """End the child now, whatever it is doing (SIGTERM: it writes nothing more), and reap it."""
        self._proc.terminate()
        self._proc.join()
        with contextlib.suppress(OSError):
            self._conn.close()

    def close(self) -> None:
        """End the child: at once if it was sent no figure (it may still be importing matplotlib;
        a command that fails before its run must not wait for that) or one it has not finished
        (see :meth:`stop`), else by closing the pipe it waits on; and reap it."""
        if not self._replied:
            self.stop()
            return
        with contextlib.suppress(OSError):
            self._conn.close()  # the child's recv() ends: it exits
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self.stop()


def _figure_child(conn: Any, parent_end: Any, parent: int) -> None:  # noqa: ANN401
    """The figure process: import matplotlib at once (and warm it up, :func:`~blfcontrol.plotting.warm_up`,
    if the job has not come yet), then draw the one job it is sent."""
    import signal

    # killed with its parent (Linux's PR_SET_PDEATHSIG): a parent killed while this draws must not
    # leave it writing into a staging folder a later run has cleared (atomic_write would re-create it)
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent had already gone
        return
    parent_end.close()  # only the parent holds its end: the pipe closes when the parent ends
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the command decides what a Ctrl-C means
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # close() may terminate it
    with contextlib.suppress(Exception):  # an import that fails here fails again in the parent, with its error
        from . import plotting

        if not conn.poll():  # the job not there yet: the first figure's one-time costs now
            plotting.warm_up()
    try:
        job = conn.recv()
    except (EOFError, OSError):
        return  # the parent ended, or closed the pipe without a job
    result, stem, formats, late_after, band = job
    try:
        draw_run_figure(result, Path(stem), formats, late_after, band)
    except BaseException:  # drawn again in the parent, which raises the error as its own
        reply = "failed"
    else:
        reply = "ok"
    with contextlib.suppress(OSError):
        conn.send(reply)


#: Files a figure can be written as: PNG (150 dpi) and the vector formats for papers.
FIGURE_FORMATS = ("png", "pdf", "svg")


def check_figure_formats(formats: tuple[str, ...] | list[str]) -> None:
    """Refuse a figure format that is not one of :data:`FIGURE_FORMATS`, naming them."""
    for fmt in formats:
        if fmt not in FIGURE_FORMATS:
            raise ConfigurationError(f"figure format {fmt!r} is not one of {', '.join(FIGURE_FORMATS)}")


def write_figure(fig: Any, stem: Path, formats: tuple[str, ...] = ("png",)) -> list[Path]:  # noqa: ANN401
    """Write ``fig`` as ``stem.png`` (drawn once on its canvas: :func:`~blfcontrol.plotting.write_png`)
    and/or ``stem.pdf`` / ``stem.svg`` (matplotlib's vector backends), each file atomically."""
    from .plotting import write_png

    written = []
    for fmt in dict.fromkeys(formats):
        path = stem.with_suffix(f".{fmt}")
        if fmt == "png":
            atomic_write(path, lambda fh: write_png(fig, fh))
        else:
            atomic_write(path, lambda fh, fmt=fmt: fig.savefig(fh, format=fmt))
        written.append(path)
    return written


#: Table formats a run's time series (and a sweep's rows) can be written in, besides result.npz.
EXPORT_FORMATS = ("csv", "parquet")


def check_exports(exports: tuple[str, ...] | list[str]) -> None:
    """Raise :class:`ConfigurationError` for an unknown format, or Parquet without pyarrow (before
    any work, so nothing is written)."""
    from .results import require_pyarrow

    for fmt in exports:
        if fmt not in EXPORT_FORMATS:
            raise ConfigurationError(f"export format {fmt!r} is not one of {', '.join(EXPORT_FORMATS)}")
    if "parquet" in exports:
        require_pyarrow()


def format_summary(summary: dict[str, Any], *, late_after: float = 30.0) -> str:
    """A short plain-text table of a summary, one column per joint."""
    n = len(summary["constraint_deg"])
    late = summary.get("late_max_abs_error_deg")
    late_after = summary.get("late_after_s", late_after)

    def share(v: float) -> str:  # 3 decimals near the bound; a diverged run's 1e48 in exponent form
        return f"{v:.3f}" if abs(v) < 1e3 else f"{v:.3g}"

    def same_decimals(values: list[float], digits: int = 4) -> list[str]:
        """A row's values with one number of decimals: ``digits`` significant ones of its largest
        (2.936 beside 2.900, not %g's 2.936 beside 2.9); exponent form past 1e6 or below 1e-4."""
        finite = [abs(v) for v in values if math.isfinite(v) and v != 0]
        top = max(finite, default=0.0)
        if top == 0.0 or not 1e-4 <= top < 1e6:
            return [f"{v:.{digits}g}" for v in values]
        places = max(0, digits - 1 - math.floor(math.log10(top)))
        return [f"{v:.{places}f}" for v in values]

    bound_rows = ([("bound Delta [deg]", [f"{v:.4g}" for v in summary["constraint_deg"]])]
                  if "constraint_lower_deg" not in summary else
                  [("bound -Delta_lower [deg]", [f"{-v:.4g}" for v in summary["constraint_lower_deg"]]),
                   ("bound Delta_upper [deg]", [f"{v:.4g}" for v in summary["constraint_upper_deg"]])])
    rows: list[tuple[str, list[str]]] = [
        *bound_rows,
        ("max |e| [deg]", same_decimals(summary["max_abs_error_deg"])),
        (f"max |e|, t >= {late_after:g} s [deg]", same_decimals(late, 3) if late else ["-"] * n),
        ("max |e| / Delta" if "constraint_lower_deg" not in summary else "max share of the bound",
         [share(v) for v in summary["bound_ratio"]]),
        ("max |tau| applied [N*m]", same_decimals(summary["max_abs_torque"])),
        ("max |tau| commanded [N*m]", same_decimals(summary["max_abs_torque_cmd"])),
        ("time saturated [%]", [f"{100 * v:.2g}" for v in summary["saturated_fraction"]]),
    ]
    w0 = max(len(r[0]) for r in rows)
    head = " " * w0 + "".join(f"{'joint ' + str(i + 1):>12}" for i in range(n))
    lines = [head] + [f"{name:<{w0}}" + "".join(f"{c:>12}" for c in cells) for name, cells in rows]
    names = summary["parameter_names"] or [f"theta{j + 1}" for j in range(len(summary["theta_hat_final"]))]
    shown = list(zip(names, summary["theta_hat_final"]))
    more = f", ... ({len(shown) - 8} more in summary.json)" if len(shown) > 10 else ""
    lines.append("theta_hat(T): " + ", ".join(
        f"{nm}={v:.4g}" for nm, v in (shown[:8] if more else shown)) + more)
    if summary.get("n_crossings"):
        first = summary["crossings"][0]
        lines.append(f"crossings of the bound: {summary['n_crossings']} (first: joint {first['joint']} "
                     f"at t = {first['t']:.4g} s)")
    if summary.get("faults"):
        f = summary["faults"]
        lines.append(f"rejected measurements: {len(f)} (first at t = {f[0]['t']:.4g} s, last at t = {f[-1]['t']:.4g} s; "
                     "every one in summary.json)")
    div = summary.get("diverged")
    if div:
        peak = "" if div.get("peak_ratio") is None else f"; the largest |e|/Delta logged is {div['peak_ratio']:.3g}"
        lines.append(f"DIVERGED: the error of joint {div['joint']} passed {div['ratio']:g} Delta at t = {div['t']:.4g} s"
                     f"{peak} (`blfcontrol check` tests the gains and rate; `blfcontrol tune` designs gains)")
    held = "NO"
    if summary["constraint_held"]:  # with its margin: the closest approach to the bound, in the bound's units
        margins = summary["min_margin_deg"]
        j = int(min(range(len(margins)), key=lambda i: margins[i]))
        held = f"yes (margin {margins[j]:.4g}° at joint {j + 1})"
    lines.append(
        f"constraint held: {held}   status: {summary['status']}   "
        f"simulated {summary['duration_s']:g} s in {summary['wall_time_s']:.1f} s"
    )
    if summary.get("note"):
        lines.append(f"note: {summary['note']}")
    if "paper_claims" in summary:
        lines.append("paper's claims: " + ", ".join(
            f"{k}: {'n/a' if v is None else 'ok' if v else 'FAILED'}" for k, v in summary["paper_claims"].items()
        ))
    return "\n".join(lines)


def format_compare(rows: list[dict[str, Any]], labels: list[str] | None = None) -> str:
    """A plain-text comparison table: a block per figure (max |e|/Delta, rms e, peak and rms
    tau), in it a row per controller (run) and a column per joint, then the crossings; as wide as
    the joints need (a 7-joint arm's is ~100 characters, not one line of 28 columns). ``labels``
    name the rows (default: each row's controller label; the CLI gives the figure's distinct
    ones, :func:`~blfcontrol.results.run_labels`, so two scenarios with the same controller are
    told apart)."""
    n = len(rows[0]["max_bound_ratio"])
    labels = [r["label"] for r in rows] if labels is None else labels
    blocks = [("max |e| / Delta", "max_bound_ratio", "{:.3f}"), ("rms e [deg]", "rms_error_deg", "{:.3g}"),
              ("peak |tau| [N*m]", "peak_torque", "{:.3g}"), ("rms tau [N*m]", "rms_torque", "{:.3g}")]
    w0 = 2 + max(16, *(len(lab) for lab in labels))
    lines = [f"(rms over t >= {rows[0]['transient_s']:g} s)",
             f"{'':<{w0}}" + "".join(f"{'joint ' + str(i + 1):>10}" for i in range(n))]
    for title, key, fmt in blocks:
        lines.append(title)
        lines.extend(f"{'  ' + lab:<{w0}}" + "".join(f"{fmt.format(v):>10}" for v in r[key])
                     for r, lab in zip(rows, labels))
    lines.append("crossings of the bound")
    lines.extend(f"{'  ' + lab:<{w0}}{r['n_crossings']:>10}" for r, lab in zip(rows, labels))
    if any(r.get("own_bound") not in (None, "Delta") for r in rows):  # a controller with a funnel of its own
        lines.append("crossings of its own bound (the bound it promises)")
        lines.extend(f"{'  ' + lab:<{w0}}{'-' if r['own_bound_crossings'] is None else r['own_bound_crossings']:>10}"
                     f"   {r['own_bound']}" for r, lab in zip(rows, labels))
    return "\n".join(lines)
