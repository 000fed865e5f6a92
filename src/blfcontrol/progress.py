"""Progress as plain lines on stderr, for a log file, a pipe or a Python session (a bar needs a
terminal): the command line's runs and sweeps off a terminal, and :func:`blfcontrol.sweep` called
from Python. A leaf module: it imports nothing of the package."""

from __future__ import annotations

import sys
import time

__all__ = ["PROGRESS_EVERY_S", "ProgressLines"]

#: Seconds between two plain progress lines.
PROGRESS_EVERY_S = 5.0


class ProgressLines:
    """One plain line on stderr every :data:`PROGRESS_EVERY_S` seconds and one at the end, e.g.
    ``sweep paper_montecarlo: 120/1000 runs, 37 s`` (``unit`` None: a percentage)."""

    def __init__(self, label: str, total: int, unit: str | None) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.t0 = self.last = time.monotonic()
        self.ended = False

    def __call__(self, done: int, *, first: bool = False) -> None:
        now = time.monotonic()
        end = done >= self.total
        if self.ended or not (end or now - self.last >= PROGRESS_EVERY_S or (first and done)):
            return
        self.last, self.ended = now, end
        what = f"{done}/{self.total} {self.unit}" if self.unit else f"{100 * done / self.total:.0f} %"
        if first and done:
            what += " finished before (resumed)"
        print(f"{self.label}: {what}, {now - self.t0:.0f} s", file=sys.stderr, flush=True)

    def for_sweep(self):  # noqa: ANN201
        """A ``progress(done, total)`` callback of :func:`blfcontrol.sweeping.run_sweep` that writes
        these lines (the first call says how many runs a resumed sweep found finished)."""
        calls = [0]

        def progress(done: int, total: int) -> None:  # noqa: ARG001
            calls[0] += 1
            self(done, first=calls[0] == 1)

        return progress
