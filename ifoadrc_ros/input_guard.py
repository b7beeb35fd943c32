"""Validation of a node's loop input at the boundary: a bad message never reaches a controller or
plant state (no rclpy here).

A sample is bad when its message cannot be parsed, carries other names (or another number of
values) than the node expects, or holds a value that is not finite or larger in magnitude than
:data:`MAX_MAGNITUDE` (finite, but it would overflow a controller or plant state to inf/NaN). The node drops it, counts it
and logs at most one line per :data:`LOG_INTERVAL_S` (with the number suppressed since); the
controller answers a bad sample that has a new stamp with the last good sample, so a lockstep
plant never waits for it. After ``max_bad`` consecutive bad samples the node commands its safe
output until a good sample arrives, and says so once (ERROR) and on ``/diagnostics``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

__all__ = ["LOG_INTERVAL_S", "MAX_MAGNITUDE", "InputGuard", "Verdict", "bad_values"]

#: Shortest interval between two log lines about bad samples (s).
LOG_INTERVAL_S = 1.0
#: Largest magnitude of a loop value (measurement or command): no quantity of the loop (rad, r/min,
#: A, V, the LTI output) comes near it, and a finite 1e299 would overflow the observer's state (the
#: fuzz suite found it: test/ros/test_fuzz_measurement.py).
MAX_MAGNITUDE = 1e12


def bad_values(expected: Sequence[str], names: Sequence[str], values: Sequence[float]) -> str:
    """Why a sample ``names -> values`` is unusable, or ``""`` when it is good.

    Parameters
    ----------
    expected : sequence of str
        The names the node takes, in order.
    names, values : sequence
        The names and values of the sample.

    Returns
    -------
    str
        ``""`` or one short reason naming the offending field.
    """
    if tuple(names) != tuple(expected):
        return f"names {list(names)} instead of {list(expected)}"
    if len(values) != len(expected):
        return f"{len(values)} values for the {len(expected)} names {list(expected)}"
    for n, v in zip(expected, values):
        if not math.isfinite(v):
            return f"{n}={v!r} is not finite"
        if abs(v) > MAX_MAGNITUDE:
            return f"{n}={v!r} is out of range: |{n}| > {MAX_MAGNITUDE:g}"
    return ""


@dataclass
class Verdict:
    """What the node does with one bad sample: ``log`` (a line to log now, or ``""``) and
    ``safe`` (True: command the safe output; the consecutive limit is reached)."""

    log: str
    safe: bool


@dataclass
class InputGuard:
    """Counts bad samples of one input and decides when to log and when to go safe.

    Parameters
    ----------
    what : str
        The input, as the log lines name it (``"measurement"``).
    max_bad : int, optional
        Consecutive bad samples after which the safe output is commanded (>= 1); None: never
        (the plant, which applies its own safe command when no good command comes).
    clock : callable
        Monotonic time (s) for the log rate limit.
    """

    what: str
    max_bad: int | None = None
    clock: Callable[[], float] = time.monotonic
    total: int = 0
    consecutive: int = 0
    last_reason: str = ""
    _suppressed: int = 0
    _last_log: float = field(default=-math.inf)
    _safe_said: bool = False

    def good(self) -> str:
        """A good sample arrived; returns a line to log when it ends a safe-output episode."""
        said, self._safe_said, self.consecutive = self._safe_said, False, 0
        return f"{self.what} is good again: control resumes" if said else ""

    def bad(self, reason: str) -> Verdict:
        """Count a bad sample.

        Parameters
        ----------
        reason : str
            Why it is bad (:func:`bad_values` or a parse error).

        Returns
        -------
        Verdict
        """
        self.total += 1
        self.consecutive += 1
        self.last_reason = reason
        safe = self.safe
        if safe and not self._safe_said:
            self._safe_said = True
            return Verdict(f"{self.consecutive} consecutive bad {self.what} samples (last: {reason}): "
                           f"commanding the safe output until a good one arrives", True)
        now = self.clock()
        if now - self._last_log < LOG_INTERVAL_S:
            self._suppressed += 1
            return Verdict("", safe)
        more = f" ({self._suppressed} more since the last report)" if self._suppressed else ""
        self._last_log, self._suppressed = now, 0
        return Verdict(f"dropped a bad {self.what} sample: {reason}{more}; {self.total} so far", safe)

    @property
    def safe(self) -> bool:
        """True while the safe output is commanded."""
        return self.max_bad is not None and self.consecutive >= self.max_bad

    def status(self) -> tuple[dict[str, int | str], str]:
        """``/diagnostics`` values and a warning text (``""`` when no bad sample was seen)."""
        vals = {f"bad_{self.what}": self.total, f"bad_{self.what}_consecutive": self.consecutive}
        if not self.total:
            return vals, ""
        state = "safe output commanded" if self.safe else "last good sample held"
        return vals, f"{self.total} bad {self.what} samples dropped ({state}; last: {self.last_reason})"
