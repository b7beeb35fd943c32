"""The controller node's divergence and saturation watchdog (rclpy-free).

Every answered measurement is checked, in this order, against:

* a non-finite command (the controller's state overflowed);
* the speed envelope: |speed_raw_rpm| > ``speed_factor`` x max(rated speed, |reference|);
* the current envelope: |i_dq| > ``current_factor`` x the current limit;
* saturation: |i_q*| at the current limit (within :data:`AT_LIMIT_RTOL`) without a break for
  longer than ``saturation_time_s``.

The first violation (or a cause found elsewhere and handed to :meth:`Watchdog.trip`, e.g. a
name collision, ``_collision``) trips a latched fault: the node commands the safe output (zero), logs one
ERROR line naming the cause, its ``/diagnostics`` status ``servo`` turns to ERROR, and the process
exits with :data:`FAULT_EXIT_CODE` at the end of the run (so ``ifoadrc stack`` does too). The fault
stays until it is cleared (``ros2 param set /controller fault.clear true``), which resets the
controller's state. Per tick this costs a few comparisons; nothing here allocates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AT_LIMIT_RTOL", "FAULT_EXIT_CODE", "WatchdogLimits", "Watchdog"]

#: Exit code of a controller (and of ``ifoadrc stack``) whose watchdog tripped during the run.
FAULT_EXIT_CODE = 4
#: |i_q*| >= (1 - AT_LIMIT_RTOL) x limit counts as "at the limit".
AT_LIMIT_RTOL = 1e-9


@dataclass(frozen=True)
class WatchdogLimits:
    """What trips the watchdog.

    Parameters
    ----------
    speed_factor : float
        Envelope of |speed| as a multiple of max(rated speed, |reference|) (inf: no envelope).
    rated_speed_rpm : float
        Rated speed of the nominal motor (r/min).
    current_limit_A : float
        Limit of |i_dq*| (A); inf: no limit (LTI plant).
    current_factor : float
        Envelope of the measured |i_dq| as a multiple of ``current_limit_A``.
    saturation_time_s : float
        Longest time |i_q*| may stay at the limit (s); 0: not checked.
    """

    speed_factor: float
    rated_speed_rpm: float
    current_limit_A: float
    current_factor: float
    saturation_time_s: float


class Watchdog:
    """Checks one tick at a time (see the module docstring).

    Parameters
    ----------
    limits : WatchdogLimits
    ts_s : float
        Tick period (s).
    pmsm : bool
        True for the PMSM measurement ``(angle, speed, speed_raw, i_d, i_q)``; False (LTI plant):
        only the command is checked.
    """

    def __init__(self, limits: WatchdogLimits, ts_s: float, pmsm: bool) -> None:
        self.fault = ""
        self.trips = 0
        self._ts = ts_s
        self._pmsm = pmsm
        self._at_limit_ticks = 0
        self.configure(limits)

    def configure(self, limits: WatchdogLimits) -> None:
        """Take new limits (the saturation timer keeps running)."""
        self.limits = limits
        self._i_sq = (limits.current_factor * limits.current_limit_A) ** 2
        self._sat_A = (1.0 - AT_LIMIT_RTOL) * limits.current_limit_A
        t = limits.saturation_time_s
        self._sat_ticks = math.inf if t <= 0 or math.isinf(limits.current_limit_A) else t / self._ts

    def check(self, values: tuple[float, ...], reference_rpm: float, i_q_ref_A: float,
              command: tuple[float, ...]) -> str:
        """Check one tick; returns the cause when this tick trips the fault, else ``""``.

        Parameters
        ----------
        values : tuple of float
            The (finite) measurement of the tick.
        reference_rpm : float
            Speed reference of the tick.
        i_q_ref_A : float
            The speed loop's current reference i_q* (A).
        command : tuple of float
            The controller's command for the tick.
        """
        total = sum(command)
        if total - total != 0.0:
            return self.trip(f"non-finite command {list(command)}: the controller's state diverged")
        if not self._pmsm:
            return ""
        lim = self.limits
        speed = values[2]
        env = lim.speed_factor * max(lim.rated_speed_rpm, abs(reference_rpm))
        if abs(speed) > env:
            return self.trip(f"speed {speed:.6g} r/min is outside the envelope +-{env:.6g} r/min "
                              f"(watchdog.speed_factor {lim.speed_factor:g} x max(rated speed, |reference|))")
        i_sq = values[3] * values[3] + values[4] * values[4]
        if i_sq > self._i_sq:
            return self.trip(f"current |i_dq| = {math.sqrt(i_sq):.6g} A is outside the envelope "
                              f"{math.sqrt(self._i_sq):.6g} A (watchdog.current_factor {lim.current_factor:g} x "
                              f"the current limit {lim.current_limit_A:g} A)")
        if abs(i_q_ref_A) >= self._sat_A:
            self._at_limit_ticks += 1
            if self._at_limit_ticks > self._sat_ticks:
                return self.trip(f"current reference i_q* = {i_q_ref_A:.6g} A at its limit "
                                  f"{lim.current_limit_A:g} A for {self._at_limit_ticks * self._ts:.3f} s "
                                  f"(watchdog.saturation_time_s {lim.saturation_time_s:g} s)")
        else:
            self._at_limit_ticks = 0
        return ""

    def trip(self, cause: str) -> str:
        """Latch the fault with ``cause`` (also a cause found outside :meth:`check`, e.g. a name
        collision, ``_collision``); returns ``cause``."""
        self.fault = cause
        self.trips += 1
        return cause

    def clear(self) -> str:
        """Clear the fault; returns the cause that was active (``""``: none)."""
        cause, self.fault, self._at_limit_ticks = self.fault, "", 0
        return cause
