"""Simulation results: time-major arrays plus metadata, saved as plain ``.npz`` files.

Shapes (``N`` samples, ``n`` joints, ``p`` parameters): ``t: (N,)``; ``q, dq, q_d, dq_d, e, e_f,
tau_cmd, tau, K_e: (N, n)`` (``K_e`` holds the diagonal of the gain matrix); ``theta_hat: (N, p)``;
``lyapunov: (N,)`` (Eq. (Vl), NaN where undefined). Units: s, rad, rad/s, N*m.
Files hold plain float arrays and one JSON string, so they load with ``allow_pickle=False``.
They are written uncompressed (:meth:`SimResult.save` says why); files of earlier versions, which
compressed them, load the same: :func:`load_result` reads either.

For spreadsheets, pandas and polars the time series is also a table (:meth:`SimResult.columns`,
:meth:`SimResult.to_csv`, :meth:`SimResult.to_parquet`, :meth:`SimResult.to_dataframe`): one row
per sample, one column per signal and joint, the unit in the column name (:data:`COLUMN_UNITS`).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from .barriers import excursions
from .errors import ConfigurationError
from .labels import controller_data, degrees_text, describe_controller, run_labels

FloatArray = NDArray[np.float64]

__all__ = ["COLUMN_UNITS", "SimResult", "controller_data", "degrees_text", "describe_controller", "excursions",
           "load_result", "require_pyarrow", "run_labels"]

_ARRAYS = (
    "t", "q", "dq", "q_d", "dq_d", "e", "e_f", "theta_hat", "tau_cmd", "tau", "K_e", "lyapunov",
    "Delta", "theta", "torque_limit",
)


#: The table form's per-joint signals: (array, column stem, unit suffix). Joint ``i`` (1-based) of
#: ``q`` is the column ``q{i}_rad``; ``theta_hat`` has one column per parameter, ``theta_hat{j}``
#: followed by the parameter's name (``theta_hat1_p1``); ``V`` is Eq. (Vl), dimensionless.
COLUMN_UNITS = (
    ("q", "q", "rad"), ("dq", "dq", "rad_s"), ("q_d", "q_d", "rad"), ("dq_d", "dq_d", "rad_s"),
    ("e", "e", "rad"), ("e_f", "e_f", "rad"), ("tau_cmd", "tau_cmd", "Nm"), ("tau", "tau", "Nm"),
    ("K_e", "K_e", ""),
)

PARQUET_EXTRA = "parquet"


def require_pyarrow() -> Any:
    """``pyarrow`` (for Parquet files), or a :class:`ConfigurationError` naming the optional extra."""
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise ConfigurationError(
            f"Parquet output needs pyarrow, which the base install leaves out: pip install 'blfcontrol[{PARQUET_EXTRA}]' "
            "(or pip install pyarrow); CSV needs nothing extra") from None
    return pyarrow


def umask() -> int:
    """The process's umask (read without changing it for good)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(fh)`` on a temporary file next to ``path``, fsync it, then rename it over
    ``path``: a crash leaves the old file or none, never a torn one; the file gets the user's
    normal permissions (the umask's), and an error names the file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fchmod(fh.fileno(), 0o666 & ~umask())  # mkstemp's 0600 -> the user's normal permissions
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:  # say which file could not be written
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    return path


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name).strip("_")


@dataclass(frozen=True, eq=False)
class SimResult:
    """One closed-loop run (see the module text for shapes and units)."""

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    q_d: FloatArray
    dq_d: FloatArray
    e: FloatArray
    e_f: FloatArray
    theta_hat: FloatArray
    tau_cmd: FloatArray
    tau: FloatArray
    K_e: FloatArray
    lyapunov: FloatArray
    Delta: FloatArray  #: (n,) bound of Eq. (obj), rad
    theta: FloatArray  #: (p,) true parameters of the plant
    torque_limit: FloatArray  #: (n,) N*m, inf without saturation
    parameter_names: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        """One line: what ran, how it ended, its size; not the arrays (``result.e`` etc. hold them)."""
        m = self.meta
        rows = self.t.size
        span = f"t = {self.t[0]:g}..{self.t[-1]:g} s, {rows} rows" if rows else "no rows"
        peak = np.abs(self.e) / self.Delta if rows and self.Delta.size == self.e.shape[1] else None
        worst = "" if peak is None or not np.isfinite(peak).any() else f", max |e|/Delta = {np.nanmax(peak):.3g}"
        return (f"SimResult(scenario={m.get('scenario')!r}, controller={m.get('controller')!r}, "
                f"mode={m.get('mode')!r}, status={m.get('status')!r}, n={self.n}, p={self.p}, {span}{worst}, "
                f"path={m.get('path')!r})")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def p(self) -> int:
        """Number of adapted parameters."""
        return int(self.theta_hat.shape[1])

    @property
    def guarantee(self) -> Any:
        """What the run's controller promised about ``e`` (``meta["guarantee"]``, see
        :mod:`blfcontrol.controllers.guarantees`): a constant bound, a funnel ``rho(t)``, or ``None``."""
        from .controllers.guarantees import guarantee_from_meta

        return guarantee_from_meta(self.meta.get("guarantee"))

    def funnel(self) -> FloatArray | None:
        """The controller's own time-varying bound ``rho_i(t)`` at the rows ``(N, n)`` [rad], or
        ``None`` when it promises a constant bound (the scenario's) or none."""
        g = self.guarantee
        return None if g is None or g.constant else g.rho(self.t)

    @property
    def Delta_lower(self) -> FloatArray:
        """``Delta_lower`` of the bound ``-Delta_lower < e < Delta_upper`` (``Delta`` unless asymmetric)."""
        b = self.meta.get("bound")
        return np.asarray(b["lower_rad"], dtype=float) if b else self.Delta

    @property
    def Delta_upper(self) -> FloatArray:
        """``Delta_upper`` of the bound (``Delta`` unless asymmetric)."""
        b = self.meta.get("bound")
        return np.asarray(b["upper_rad"], dtype=float) if b else self.Delta

    @property
    def bound_ratio(self) -> FloatArray:
        """``e_i / Delta_upper,i`` where ``e_i >= 0``, ``-e_i / Delta_lower,i`` below, ``(N, n)``:
        the fraction of the bound in use (``|e_i| / Delta_i`` for a symmetric bound)."""
        e, upper, lower = self.e, self.Delta_upper, self.Delta_lower
        out = np.empty(e.shape)
        for i in range(e.shape[1]):  # a column at a time: NumPy broadcasts an (n,) row over (N, n) slowly
            out[:, i] = np.where(e[:, i] >= 0.0, e[:, i] / upper[i], -e[:, i] / lower[i])
        return out

    @property
    def status(self) -> str:
        """``"completed"``, or ``"stopped at t = ... s: <reason>"`` for a run that ended early
        (bound reached, rejected measurement, solver failure or stall); the arrays then hold
        the part that was simulated."""
        return str(self.meta.get("status", "completed"))

    @property
    def completed(self) -> bool:
        """Whether the run reached its full duration."""
        return self.status == "completed"

    def arrays(self) -> dict[str, FloatArray]:
        """The result's arrays by name."""
        return {name: getattr(self, name) for name in _ARRAYS}

    def plot(self, fig: Any = None, **kw: Any) -> Any:  # noqa: ANN401
        """The run's figure (:func:`blfcontrol.plotting.plot_run`; ``kw`` are its options, e.g.
        ``late_after=None``): a matplotlib ``Figure``, to show or to ``savefig`` as PDF.
        Imports matplotlib only when called (plotting imports nothing of this module at run time:
        the layering test holds that)."""
        from .plotting import plot_run

        return plot_run(self, fig, **kw)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` (``.npz``) atomically: a crash leaves the old file or none.

        The archive is stored, not compressed: the samples are full-precision floats, which
        deflate shrinks by only 16 % (the paper's run: 12.0 MB to 10.1 MB) at 14 times the cost
        (0.57 s against 0.04 s, written and synced). The arrays and the JSON record are the same
        either way, and :func:`load_result` (``numpy.load``) reads both, so the compressed files
        of earlier versions still load.
        """
        payload = self.arrays()
        extra = {"parameter_names": list(self.parameter_names), "meta": self.meta}
        return atomic_write(Path(path), lambda fh: np.savez(fh, **payload, info=np.array(json.dumps(extra))))

    def columns(self) -> dict[str, FloatArray]:
        """The time series as named columns of length ``N``, units in the names (no dependency).

        ``t_s``; per joint ``i`` = 1..n: ``q{i}_rad``, ``dq{i}_rad_s`` (the plant's velocity, for
        analysis: the controller never sees it), ``q_d{i}_rad``, ``dq_d{i}_rad_s``, ``e{i}_rad``
        (``e = q_d - q``), ``e_f{i}_rad``, ``tau_cmd{i}_Nm`` (commanded), ``tau{i}_Nm`` (applied,
        after the actuator), ``K_e{i}`` (the barrier gain's diagonal); per parameter ``j``:
        ``theta_hat{j}_{name}`` (``theta_hat{j}`` without names; the parameter's own unit);
        ``V`` (Eq. (Vl), NaN where undefined). ``polars.DataFrame(result.columns())`` and
        ``pandas.DataFrame(result.columns())`` take it as it is.
        """
        cols: dict[str, FloatArray] = {"t_s": self.t}
        for attr, stem, unit in COLUMN_UNITS:
            a = getattr(self, attr)
            for i in range(self.n):
                cols[f"{stem}{i + 1}" + (f"_{unit}" if unit else "")] = a[:, i]
        names = self.parameter_names if len(self.parameter_names) == self.p else ()
        for j in range(self.p):
            tail = _safe(names[j]) if names else ""
            cols[f"theta_hat{j + 1}" + (f"_{tail}" if tail else "")] = self.theta_hat[:, j]
        cols["V"] = self.lyapunov
        return cols

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`columns` as CSV (header row, comma-separated, ``%.17g``: the floats read back
        exactly; NaN as ``nan``), atomically. ``pandas.read_csv(path)`` and ``polars.read_csv(path)``
        read it as it is."""
        cols = self.columns()
        table = np.column_stack(list(cols.values()))

        def write(fh: Any) -> None:
            fh.write((",".join(cols) + "\n").encode())
            np.savetxt(fh, table, delimiter=",", fmt="%.17g")

        return atomic_write(Path(path), write)

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`columns` as a Parquet file (needs the optional extra ``parquet``: pyarrow),
        atomically. The file's metadata key ``blfcontrol`` holds a JSON record of the rest:
        ``parameter_names``, ``Delta_rad``, ``theta``, ``torque_limit_Nm`` and ``meta``."""
        pa = require_pyarrow()
        import pyarrow.parquet as pq

        info = {"parameter_names": list(self.parameter_names), "Delta_rad": self.Delta.tolist(),
                "theta": self.theta.tolist(), "torque_limit_Nm": self.torque_limit.tolist(), "meta": self.meta}
        table = pa.table(self.columns())
        table = table.replace_schema_metadata({"blfcontrol": json.dumps(info, default=str)})
        return atomic_write(Path(path), lambda fh: pq.write_table(table, fh))

    def to_dataframe(self) -> Any:
        """:meth:`columns` as a ``pandas.DataFrame`` (pandas is not a dependency: an
        ``ImportError`` says so; ``columns()`` needs nothing)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimResult.to_dataframe needs pandas (pip install pandas); without it, "
                              "result.columns() gives the same columns as a dict of arrays "
                              "(e.g. polars.DataFrame(result.columns()))") from None
        return pd.DataFrame(self.columns())


def load_result(path: str | os.PathLike[str]) -> SimResult:
    """Load a result written by :meth:`SimResult.save` (no pickle: plain arrays and JSON only)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"result file {str(path)!r} does not exist")
    _check_declared_sizes(path)
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a plain .npy array, not an archive of named arrays
            raise ConfigurationError(f"{str(path)!r} is not a blfcontrol result: one bare array, not an .npz")
        with loaded as data:
            missing = [name for name in (*_ARRAYS, "info") if name not in data.files]
            if missing:
                raise ConfigurationError(
                    f"{str(path)!r} is not a blfcontrol result: missing arrays {', '.join(missing)}"
                )
            arrays = {name: np.array(data[name]) for name in _ARRAYS}
            info = json.loads(str(data["info"]))
    except ConfigurationError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:  # torn, truncated, foreign
        raise ConfigurationError(f"cannot read result file {str(path)!r} ({type(exc).__name__}: {exc}); "
                                 "it is damaged or not a blfcontrol result") from None
    _check_loaded(path, arrays, info)
    names = {f.name for f in fields(SimResult)}
    assert set(_ARRAYS) <= names
    return SimResult(
        **arrays, parameter_names=tuple(info.get("parameter_names", ())), meta=info.get("meta", {})
    )


def _check_declared_sizes(path: Path) -> None:
    """Refuse an archive whose arrays declare more data than they hold (a crafted header asking
    for 10^11 rows made NumPy allocate before it read): each member's header is read, and its
    shape's bytes compared with the member's size, before any array is loaded."""
    try:
        with zipfile.ZipFile(path) as zf:
            for member in zf.infolist():
                if not member.filename.endswith(".npy"):
                    continue
                with zf.open(member) as fh:
                    version = np.lib.format.read_magic(fh)
                    shape, _, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                                       else np.lib.format.read_array_header_2_0(fh))
                    header = fh.tell()
                declared = math.prod(shape) * dtype.itemsize
                if dtype.hasobject or declared > member.file_size - header:
                    raise ConfigurationError(
                        f"cannot read result file {str(path)!r}: its array {member.filename[:-4]!r} declares shape "
                        f"{shape} ({declared:.3g} bytes) but holds {member.file_size - header} bytes; it is damaged "
                        "or not a blfcontrol result")
    except ConfigurationError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError):
        return  # np.load's own error follows, in load_result's words


def _check_loaded(path: Path, arrays: dict[str, np.ndarray], info: Any) -> None:
    """Shapes consistent with ``t`` (the module text), float arrays, and the JSON part a mapping."""
    def bad(why: str) -> ConfigurationError:
        return ConfigurationError(f"{str(path)!r} is not a consistent blfcontrol result: {why}")

    for name, a in arrays.items():
        if a.dtype.kind not in "fi":
            raise bad(f"array {name!r} holds {a.dtype} values, not numbers")
    t = arrays["t"]
    if t.ndim != 1 or t.size == 0:
        raise bad(f"t has shape {t.shape}, not (N,) with N >= 1")
    N = t.size
    q = arrays["q"]
    if q.ndim != 2 or q.shape[0] != N:
        raise bad(f"q has shape {q.shape}, not (N, n) with N = {N} rows of t")
    n = q.shape[1]
    for name in ("dq", "q_d", "dq_d", "e", "e_f", "tau_cmd", "tau", "K_e"):
        if arrays[name].shape != (N, n):
            raise bad(f"{name} has shape {arrays[name].shape}, not ({N}, {n}) like q")
    th = arrays["theta_hat"]
    if th.ndim != 2 or th.shape[0] != N:
        raise bad(f"theta_hat has shape {th.shape}, not ({N}, p)")
    if arrays["lyapunov"].shape != (N,):
        raise bad(f"lyapunov has shape {arrays['lyapunov'].shape}, not ({N},)")
    for name in ("Delta", "torque_limit"):
        if arrays[name].shape != (n,):
            raise bad(f"{name} has shape {arrays[name].shape}, not ({n},)")
    if np.any(np.diff(t) < 0):
        raise bad("t decreases")
    if not isinstance(info, dict) or not isinstance(info.get("meta", {}), dict) or not isinstance(
            info.get("parameter_names", []), list):
        raise bad("its info record is not the mapping {parameter_names: [...], meta: {...}}")
