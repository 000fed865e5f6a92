"""Progress as plain lines on stderr, for a log file, a pipe or a Python session (a bar needs a
terminal): the command line's runs and sweeps off a terminal, and :func:`blfcontrol.sweep` called
from Python. A leaf module: it imports nothing of the package."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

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

    def __call__(self, done: int) -> None:
        now = time.monotonic()
        end = done >= self.total
        if self.ended or not (end or now - self.last >= PROGRESS_EVERY_S):
            return
        self.last, self.ended = now, end
        self._say(now, self._count(done))

    def start(self, done: int, where: str | None = None) -> None:
        """The first line, at once: what started (``done`` finished before, when resumed) and
        ``where`` it runs (``2 local worker processes``)."""
        now = time.monotonic()
        what = self._count(done)
        if done:
            what += " finished before (resumed)"
        if done < self.total and where:
            what += f", {self.total - done} to run on {where}" if done else f", started on {where}"
        self.last, self.ended = now, done >= self.total
        self._say(now, what)

    def _count(self, done: int) -> str:
        return f"{done}/{self.total} {self.unit}" if self.unit else f"{100 * done / self.total:.0f} %"

    def _say(self, now: float, what: str) -> None:
        print(f"{self.label}: {what}, {now - self.t0:.0f} s", file=sys.stderr, flush=True)

    def for_sweep(self, where: Callable[[int], str] | None = None):  # noqa: ANN201
        """A ``progress(done, total)`` callback of :func:`blfcontrol.sweeping.run_sweep` that writes
        these lines; its first call writes the :meth:`start` line, with ``where(runs left)``."""
        calls = [0]

        def progress(done: int, total: int) -> None:
            calls[0] += 1
            if calls[0] == 1:
                self.start(done, where(total - done) if where is not None and done < total else None)
            else:
                self(done)

        return progress
