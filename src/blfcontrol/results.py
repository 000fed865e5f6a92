"""Simulation results: time-major arrays plus metadata, saved as plain ``.npz`` files.

Shapes (``N`` samples, ``n`` joints, ``p`` parameters): ``t: (N,)``; ``q, dq, q_d, dq_d, e, e_f,
tau_cmd, tau, K_e: (N, n)`` (``K_e`` holds the diagonal of the gain matrix); ``theta_hat: (N, p)``;
``lyapunov: (N,)`` (Eq. (Vl), NaN where undefined). Units: s, rad, rad/s, N*m.
Files hold plain float arrays and one JSON string, so they load with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .barriers import bound_excess
from .errors import ConfigurationError

FloatArray = NDArray[np.float64]

__all__ = ["SimResult", "excursions", "load_result"]

_ARRAYS = (
    "t", "q", "dq", "q_d", "dq_d", "e", "e_f", "theta_hat", "tau_cmd", "tau", "K_e", "lyapunov",
    "Delta", "theta", "torque_limit",
)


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

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def p(self) -> int:
        """Number of adapted parameters."""
        return int(self.theta_hat.shape[1])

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
        return np.where(self.e >= 0.0, self.e / self.Delta_upper, -self.e / self.Delta_lower)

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

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` (``.npz``) atomically: a crash leaves the old file or none."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = self.arrays()
        extra = {"parameter_names": list(self.parameter_names), "meta": self.meta}
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez_compressed(fh, **payload, info=np.array(json.dumps(extra)))
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def load_result(path: str | os.PathLike[str]) -> SimResult:
    """Load a result written by :meth:`SimResult.save` (no pickle: plain arrays and JSON only)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"result file {str(path)!r} does not exist")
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


def excursions(t: FloatArray, e: FloatArray, Delta: FloatArray, upper: FloatArray | None = None
               ) -> list[dict[str, float]]:
    """Every interval where some ``e_i`` is on or outside its bound on the samples ``t``, as records.

    The bound is ``|e_i| < Delta_i``, or ``-Delta_i < e_i < upper_i`` when ``upper`` is given.
    Each record: ``joint`` (1-based), ``t`` (first sample outside), ``t_end`` (first sample back
    inside, or the last sample), ``peak_rad`` (largest excess over the bound), ``peak_deg``.
    """
    out: list[dict[str, float]] = []
    over = bound_excess(e, Delta, Delta if upper is None else upper)
    for i in range(e.shape[1]):
        outside = over[:, i] >= 0
        if not outside.any():
            continue
        edges = np.diff(np.concatenate([[False], outside, [False]]).astype(np.int8))
        starts = np.flatnonzero(edges == 1)
        ends = np.flatnonzero(edges == -1)
        for s, f in zip(starts, ends):
            peak = float(over[s:f, i].max())
            out.append({
                "joint": i + 1,
                "t": float(t[s]),
                "t_end": float(t[min(f, t.size - 1)]),
                "peak_rad": peak,
                "peak_deg": float(np.rad2deg(peak)),
            })
    out.sort(key=lambda r: (r["t"], r["joint"]))
    return out
