"""Writing a run to disk: ``figure.png``, ``summary.json``, ``result.npz``, and a printed table.

Every file is written atomically (to a temporary file in the same folder, then renamed), so an
interrupted write leaves the previous file or none, never a truncated one.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from .analysis import check_claims, summarize
from .results import SimResult

__all__ = ["atomic_write", "format_summary", "write_report"]


def atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(fh)`` on a temporary file next to ``path``, fsync it, then rename it over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_report(
    result: SimResult,
    out_dir: str | os.PathLike[str],
    *,
    late_after: float = 30.0,
    late_band_deg: float | None = None,
    claims: bool = False,
) -> dict[str, Any]:
    """Write ``figure.png``, ``summary.json`` and ``result.npz`` into ``out_dir``; return the summary.

    With ``claims`` the summary also holds ``paper_claims``: the paper's claims checked one by one
    (see :func:`blfcontrol.analysis.check_claims`).
    """
    from .plotting import plot_run  # matplotlib is imported only when a figure is written

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, late_after=late_after)
    if claims:
        summary["paper_claims"] = check_claims(summary, late_after=late_after)
    result.save(out / "result.npz")
    fig = plot_run(
        result,
        late_after=late_after,
        late_band_deg=late_band_deg,
        title=f"{result.meta.get('scenario', '')}: BLF adaptive output feedback, {_bound_text(result)}",
    )
    import matplotlib.pyplot as plt

    try:
        atomic_write(out / "figure.png", lambda fh: fig.savefig(fh, format="png", dpi=150))
    finally:
        plt.close(fig)
    text = json.dumps(summary, indent=2, allow_nan=False, default=_json_default) + "\n"
    atomic_write(out / "summary.json", lambda fh: fh.write(text.encode()))
    return summary


def _bound_text(result: SimResult) -> str:
    d = np.rad2deg(result.Delta)
    if np.allclose(d, d[0]):
        return f"bound Δ = {d[0]:g}° on every joint"
    return "bounds Δ = " + ", ".join(f"{v:g}°" for v in d)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot serialise {type(obj).__name__}")


def format_summary(summary: dict[str, Any], *, late_after: float = 30.0) -> str:
    """A short plain-text table of a summary, one column per joint."""
    n = len(summary["constraint_deg"])
    late = summary.get(f"max_abs_error_after_{late_after:g}s_deg")
    rows: list[tuple[str, list[str]]] = [
        ("bound Delta [deg]", [f"{v:.4g}" for v in summary["constraint_deg"]]),
        ("max |e| [deg]", [f"{v:.4g}" for v in summary["max_abs_error_deg"]]),
        (f"max |e|, t >= {late_after:g} s [deg]", [f"{v:.3g}" for v in late] if late else ["-"] * n),
        ("max |e| / Delta", [f"{v:.3f}" for v in summary["bound_ratio"]]),
        ("max |tau| applied [N*m]", [f"{v:.4g}" for v in summary["max_abs_torque"]]),
        ("max |tau| commanded [N*m]", [f"{v:.4g}" for v in summary["max_abs_torque_cmd"]]),
        ("time saturated [%]", [f"{100 * v:.2g}" for v in summary["saturated_fraction"]]),
    ]
    w0 = max(len(r[0]) for r in rows)
    head = " " * w0 + "".join(f"{'joint ' + str(i + 1):>12}" for i in range(n))
    lines = [head] + [f"{name:<{w0}}" + "".join(f"{c:>12}" for c in cells) for name, cells in rows]
    names = summary["parameter_names"] or [f"theta{j + 1}" for j in range(len(summary["theta_hat_final"]))]
    lines.append("theta_hat(T): " + ", ".join(
        f"{nm}={v:.4g}" for nm, v in zip(names, summary["theta_hat_final"])
    ))
    lines.append(
        f"constraint held: {'yes' if summary['constraint_held'] else 'NO'}   status: {summary['status']}   "
        f"simulated {summary['duration_s']:g} s in {summary['wall_time_s']:.1f} s"
    )
    if "paper_claims" in summary:
        lines.append("paper's claims: " + ", ".join(
            f"{k}: {'ok' if v else 'FAILED'}" for k, v in summary["paper_claims"].items()
        ))
    return "\n".join(lines)
