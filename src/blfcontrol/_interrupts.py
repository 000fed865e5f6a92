"""The one place that holds Ctrl-C (SIGINT) and SIGTERM off for a block.

:class:`HeldInterrupts` replaces the handlers of both signals, for the block, by one that records
them (and calls ``on_signal`` if given: a loop's flag, for instance); on exit the handlers that
were in place are back and ``pending`` lists what came, in order. What to do with them is the
caller's: :meth:`deliver` raises each again (as if it had come now, to the handler now in place).
Outside the main thread signals go elsewhere: the block then holds nothing.

Its users: :class:`blfcontrol.records.Assembling` (a run's last moments), the command line's
writes (``cli._finish_writing``), :func:`blfcontrol.report.held_interrupts` (a finished job's last
writes) and the compiled LSODA loop (``fast.continuous``: the right-hand side stops the solver).
"""

from __future__ import annotations

import signal
import threading
from typing import Any, Callable

__all__ = ["HeldInterrupts"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class HeldInterrupts:
    """``with HeldInterrupts() as held: ...``; then ``held.pending`` (see the module text)."""

    def __init__(self, on_signal: Callable[[int], None] | None = None) -> None:
        self.pending: list[int] = []
        self.previous: dict[int, Any] = {}  #: the handlers in place before the block
        self._on_signal = on_signal

    @property
    def active(self) -> bool:
        """Whether the block holds the signals (false outside the main thread)."""
        return bool(self.previous)

    def _record(self, signum: int, frame: Any) -> None:
        self.pending.append(signum)
        if self._on_signal is not None:
            self._on_signal(signum)

    def __enter__(self) -> HeldInterrupts:
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self.previous[sig] = signal.signal(sig, self._record)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def deliver(self) -> None:
        """Raise each signal that came (once each, in order) to the handlers now in place; if
        one raises, the others are still delivered and the first exception goes on."""
        raised: BaseException | None = None
        for sig in dict.fromkeys(self.pending):
            try:
                signal.raise_signal(sig)
            except BaseException as exc:  # noqa: BLE001 - raised again below, the first one
                raised = raised or exc
        if raised is not None:
            raise raised
