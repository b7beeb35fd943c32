"""Stop requests from SIGINT/SIGTERM, async-signal-safe (no rclpy here).

A Python signal handler runs in the main thread between two bytecodes, wherever that thread is:
inside ``threading.Event.set`` (holding its condition's lock), inside an rclpy future's lock,
inside a write. A handler that takes a lock, completes a future or sets an Event can therefore
deadlock on a lock its own thread holds (a recorder once hung for a minute after SIGINT, nested
handlers blocked in ``Event.set``). The handler here stores the signal number in a plain
attribute and returns; the node loops poll :meth:`StopFlag.is_set` (every spin slice) and do
the work of stopping outside the handler.

``STOP`` is the process's flag. The package installs it while it is imported for a node program
(``python -m ifoadrc_ros.controller``: ``ifoadrc_ros/__init__.py``, before the module is compiled
and rclpy imported), so a signal at any moment of start-up, run or shutdown only sets the flag;
the main functions use the same flag.
"""
from __future__ import annotations

import signal

__all__ = ["StopFlag", "STOP", "SIGNALS"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """A stop request: set by a signal (:meth:`install`) or by code (:meth:`set`, any thread)."""

    def __init__(self) -> None:
        self.signum = 0
        self.requested = False
        self._previous: dict[int, object] = {}

    def _handler(self, signum: int, _frame) -> None:
        self.signum = signum  # the only thing a handler does: no lock, no future, no I/O

    def set(self) -> None:
        """Request the stop from code."""
        self.requested = True

    def is_set(self) -> bool:
        """True once a signal arrived or :meth:`set` was called."""
        return self.requested or self.signum != 0

    def install(self) -> "StopFlag":
        """Route SIGINT/SIGTERM to this flag (idempotent; main thread only); returns self."""
        for sig in SIGNALS:
            if signal.getsignal(sig) != self._handler:
                self._previous.setdefault(sig, signal.getsignal(sig))
                signal.signal(sig, self._handler)
        return self

    def restore(self) -> None:
        """Put back the handlers that :meth:`install` replaced and clear the request (the flag's
        life is one run)."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        self.signum, self.requested = 0, False


#: The process's stop flag (see the module docstring).
STOP = StopFlag()
