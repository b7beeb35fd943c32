"""When the plant steps: the lockstep / realtime timing state machine of the ``plant`` node.

Free of rclpy: :class:`PlantTiming` decides when the plant host advances, which command it
applies and what is sent; it talks to the node only through a :class:`PlantPort` (send the
measurement, resend it, send ``/clock``, hold, start the realtime thread, stop, log) and reads
time from injectable clocks, so a test drives it with a fake clock and a fake port.

Timing modes (parameter ``timing``):

* ``lockstep``: the plant advances one period only when the command stamped for its latest
  measurement arrives, so a run equals the in-process engine's tick
  ``m = plant.measure(); c = controller(m, r(t_k)); plant.step(c)``. An unanswered measurement
  is sent again every ``lockstep.retransmit_s``; after ``lockstep.timeout_s`` of wall time the
  plant applies ``lockstep.safe_command`` for one period and continues or stops
  (``lockstep.on_timeout``; exit code :data:`EXIT_TIMEOUT`, also at the end of a run that
  continued after a timeout).
* ``realtime``: :func:`run_periodic` (or an executor timer) calls :meth:`PlantTiming.realtime_tick`
  every period; each period applies the newest command, or the previous one when the answer is
  late (counted in ``late_commands``); achieved rate and period jitter are measured
  (:meth:`PlantTiming.timing_stats`).

Safe commands: ``inverter_off`` (``PMSM.step(None)``: gates off, the free-wheeling diodes drive
the current to zero, the rotor coasts), ``zero_voltage`` (u_dq = 0: the windings are
short-circuited, which brakes a turning motor), ``hold_last`` (repeat the last command).
"""
from __future__ import annotations

import time
from collections import deque
from typing import Any, Callable, Mapping

__all__ = ["PlantTiming", "PlantPort", "run_periodic", "EXIT_TIMEOUT", "COUNTERS"]

#: exit code of the plant node after a lockstep timeout with ``lockstep.on_timeout=stop``
EXIT_TIMEOUT = 3
#: counters of :attr:`PlantTiming.counts` (published on ``/diagnostics``)
COUNTERS = ("steps", "timeouts", "retransmits", "stale_commands", "late_commands")
_NS = 1_000_000_000


class PlantPort:
    """What :class:`PlantTiming` asks of the node (the plant node implements every method)."""

    def send_measurement(self, sec: int, nanosec: int, values: tuple[float, ...]) -> None:
        """Publish the measurement ``values`` stamped ``sec.nanosec`` (and keep it for a resend)."""
        raise NotImplementedError

    def resend_measurement(self) -> None:
        """Publish the last measurement again (lockstep retransmission)."""
        raise NotImplementedError

    def send_clock(self, sec: int, nanosec: int) -> None:
        """Publish ``/clock`` = ``sec.nanosec``."""
        raise NotImplementedError

    def hold(self) -> None:
        """Pause: set the node's own ``paused`` parameter to true (callers see it)."""
        raise NotImplementedError

    def start_realtime(self) -> None:
        """Start the realtime period source (a thread calling ``realtime_tick``)."""
        raise NotImplementedError

    def stop(self, code: int) -> None:
        """Publish the final diagnostics and end the node with exit code ``code``."""
        raise NotImplementedError

    def log(self, level: str, text: str) -> None:
        """Log ``text`` at ``level`` (``info``, ``warning`` or ``error``)."""
        raise NotImplementedError


class PlantTiming:
    """Lockstep / realtime stepping of a plant host.

    Parameters
    ----------
    host : PMSMPlantHost or LTIPlantHost
        The plant (``measure``, ``step``, ``safe``, ``reconfigure``, ``tick``, ``t_s``).
    values : mapping of str to Any
        The plant node's parameter values (``ifoadrc_ros.plant_params.PLANT_SPECS``), read live:
        after the node changed them it calls :meth:`parameters_changed`.
    port : PlantPort
        The node's side: transport, parameters, logging, exit.
    clock : callable, optional
        Monotonic wall time in s for the lockstep watchdog (default ``time.monotonic``).
    perf_counter : callable, optional
        High-resolution wall time in s for the realtime period statistics (default
        ``time.perf_counter``).

    Attributes
    ----------
    counts : dict of str to int
        :data:`COUNTERS`: plant steps, timeouts, retransmissions, stale (unexpected stamp or
        undecodable) commands, late realtime commands.
    """

    def __init__(self, host, values: Mapping[str, Any], port: PlantPort,
                 clock: Callable[[], float] = time.monotonic,
                 perf_counter: Callable[[], float] = time.perf_counter) -> None:
        self.host, self.values, self.port = host, values, port
        self._clock, self._perf = clock, perf_counter
        self.ts_s = 1.0 / float(values["rate_hz"])
        self.ts_ns = round(self.ts_s * _NS)
        self.realtime = values["timing"] == "realtime"
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.started = self.waiting = self.finished = False
        self.reported = False  # the final line (:meth:`report`) was made
        self.stamp = (0, 0)  # of the latest measurement
        self.last_command = None
        self._measured = False
        self._sent_at = self._last_answer = clock()
        self._retries = 0
        self._timed_out = False  # lockstep: the last step applied the safe command
        self._matched_at: float | None = None
        self._latest = None  # realtime: (stamp or None after a timeout, command)
        self._fires: deque[float] = deque(maxlen=100000)
        self._wall0: float | None = None
        self._pending: dict[str, Any] = {}
        self._refresh()

    # ------------------------------------------------------------------ parameters
    def _refresh(self) -> None:
        """Ticks of /clock, ``duration_s`` and ``hold_at_s`` (None: off), once per change, not per step."""
        rate = self.values["clock_rate_hz"]
        self._clock_every = 0 if rate <= 0 else max(1, round(1.0 / (self.ts_s * rate)))
        dur, hold = self.values["duration_s"], self.values["hold_at_s"]
        self._end_tick = round(dur / self.ts_s) if dur > 0 else None
        self._hold_tick = round(hold / self.ts_s) if hold >= 0 else None

    def parameters_changed(self, core_changes: Mapping[str, Any], paused_set: bool = False) -> None:
        """Take an accepted parameter set (the node has updated ``values`` already).

        Parameters
        ----------
        core_changes : mapping of str to Any
            Keywords of the host's ``reconfigure`` (``plant_params.CORE_NAMES``): applied now when
            the plant is not waiting for a command, else right after the next step.
        paused_set : bool, optional
            The set contained ``paused``; when it is now false the plant resumes.
        """
        self._pending.update(core_changes)
        self._refresh()
        if not self.waiting:
            self.apply_pending()
        if paused_set and not self.values["paused"]:
            self._resume()

    def apply_pending(self) -> None:
        """Hand the waiting plant changes to the host (between two steps)."""
        if self._pending:
            changes, self._pending = self._pending, {}
            self.host.reconfigure(changes)
            self.port.log("info", f"plant parameters applied at tick {self.host.tick}: {changes}")

    # ------------------------------------------------------------------ lockstep
    def publish_measurement(self) -> None:
        """Measure, stamp t_k = k·ts, send; ``/clock`` every ``clock_rate_hz``."""
        k = self.host.tick
        sec, nsec = divmod(k * self.ts_ns, _NS)
        self.stamp = (sec, nsec)
        values = self.host.measure()
        self.waiting = True
        self._measured = True
        self._retries = 0
        self._sent_at = self._clock()
        self.port.send_measurement(sec, nsec, values)
        every = self._clock_every
        if every and k % every == 0:
            self.port.send_clock(sec, nsec)

    def on_command(self, stamp: tuple[int, int], command) -> None:
        """A decoded command stamped ``(sec, nanosec)``.

        Lockstep: the command for the latest measurement advances the plant; any other stamp is
        counted stale and dropped. Realtime: kept as the newest command.
        """
        self._last_answer = self._clock()
        if self.realtime:
            self._latest = (stamp, command)
            return
        if not self.waiting or stamp != self.stamp:
            self.counts["stale_commands"] += 1
            return
        if self._timed_out:
            self._timed_out = False
            self.port.log("info", f"command for t = {self.host.t_s:.6f} s received: the loop resumed "
                                  f"(timeouts so far {self.counts['timeouts']})")
        self._advance(command)

    def bad_command(self) -> None:
        """A command that could not be decoded (counted stale)."""
        self.counts["stale_commands"] += 1

    def _advance(self, command) -> None:
        self.waiting = False
        self.host.step(command)
        if command is not None:
            self.last_command = command
        self.counts["steps"] += 1
        if self._wall0 is None:
            self._wall0 = self._perf()
        self.apply_pending()
        k = self.host.tick
        if self._end_tick is not None and k >= self._end_tick:
            self._finish()
            return
        if k == self._hold_tick:
            self._hold()
            return
        if not self.values["paused"] and not self.realtime:
            self.publish_measurement()

    def _hold(self) -> None:
        self.port.log("info", f"holding at tick {self.host.tick} (t = {self.host.t_s:.6f} s)")
        self.port.hold()

    def _resume(self) -> None:
        if self.started and not self.waiting and not self.finished and not self.realtime:
            self.publish_measurement()

    def _finish(self) -> None:
        """``duration_s`` reached: exit 0, or :data:`EXIT_TIMEOUT` when a lockstep run timed out
        at least once (``on_timeout=continue``), so that ``ifoadrc stack`` reports it."""
        self.finished = True
        self.port.log("info", self.report("finished"))
        self.port.stop(EXIT_TIMEOUT if self.counts["timeouts"] and not self.realtime else 0)

    def report(self, how: str) -> str:
        """The run's final line: steps, simulated and wall time, timeouts, retransmissions and, in
        realtime, the achieved rate, period jitter and late commands (:meth:`timing_stats`).

        Parameters
        ----------
        how : str
            First word: ``finished`` (``duration_s`` reached) or ``stopped`` (SIGINT/SIGTERM).

        Returns
        -------
        str
        """
        self.reported = True
        wall = self._perf() - (self._wall0 or self._perf())
        rt = self.timing_stats()
        extra = (f"; realtime: rate {rt['rate_hz']:.1f} Hz, period jitter median {rt['jitter_us_median']:.1f} us, "
                 f"p99 {rt['jitter_us_p99']:.1f} us, late commands {self.counts['late_commands']}") if rt else ""
        return (f"{how}: {self.counts['steps']} steps, t = {self.host.t_s:.6f} s in {wall:.2f} s "
                f"wall ({self.counts['steps'] / wall if wall > 0 else 0:.0f} steps/s), timeouts "
                f"{self.counts['timeouts']}, retransmits {self.counts['retransmits']}{extra}")

    def safe_command(self):
        """The command ``lockstep.safe_command`` stands for (host-specific; None: no actuation)."""
        return self.host.safe(self.values["lockstep.safe_command"], self.last_command)

    def watchdog(self, matched: Callable[[], bool]) -> None:
        """Call periodically (every 20 ms): start, retransmit, time out.

        Parameters
        ----------
        matched : callable
            True when the node may start (subscribers matched, start topic true); evaluated only
            before the start. The first step follows ``start_delay_s`` after the first True.
        """
        now = self._clock()
        if not self.started:
            if matched():
                if self._matched_at is None:
                    self._matched_at = now
                if now - self._matched_at < self.values["start_delay_s"]:
                    return
                self.started = True
                self._last_answer = now
                self.port.log("info", f"started at tick {self.host.tick} (t = {self.host.t_s:.6f} s): "
                                      f"subscribers matched, {self.values['timing']}")
                if self.realtime and self.values["realtime.clock"] == "thread":
                    self.port.start_realtime()
                if self._hold_tick == 0:
                    self._hold()
                elif not self.values["paused"] and not self.realtime:
                    self.publish_measurement()
            return
        if self.finished or self.values["paused"]:
            return
        if self.realtime:
            if now - self._last_answer > self.values["lockstep.timeout_s"]:
                self._timeout(now)
            return
        if not self.waiting:
            return
        waited = now - self._sent_at
        if waited > self.values["lockstep.timeout_s"]:
            self._timeout(now)
        elif waited > self.values["lockstep.retransmit_s"] * (self._retries + 1):
            self._retries += 1
            self.counts["retransmits"] += 1
            self.port.resend_measurement()

    def _timeout(self, now: float) -> None:
        self.counts["timeouts"] += 1
        kind, then = self.values["lockstep.safe_command"], self.values["lockstep.on_timeout"]
        self.port.log("warning", f"no command for t = {self.host.t_s:.6f} s within "
                                 f"{self.values['lockstep.timeout_s']:g} s: applying the safe command {kind!r} "
                                 f"for one period, then {then}")
        self._last_answer = now
        if self.realtime:
            self._latest = (None, self.safe_command())
            return
        self._timed_out = True
        if then == "stop":
            self.abort(EXIT_TIMEOUT)
            return
        self._advance(self.safe_command())

    def abort(self, code: int) -> None:
        """End the run now with exit code ``code`` (a lockstep timeout with ``on_timeout=stop``, or a
        fault the node found, e.g. a name collision): a plant waiting for a command applies
        ``lockstep.safe_command`` for one period first; nothing is sent after it."""
        if self.finished:
            return
        if self.started and self.waiting:
            self.waiting = False
            self.host.step(self.safe_command())
            self.counts["steps"] += 1
        self.finished = True
        self.port.stop(code)

    # ------------------------------------------------------------------ realtime
    def realtime_tick(self) -> None:
        """One realtime period: apply the command for the last measurement (or the newest one,
        counted late), step, and send the next measurement."""
        if not self.started or self.finished or self.values["paused"]:
            return
        self._fires.append(self._perf())
        if self._measured:
            latest = self._latest
            if latest is not None and (latest[0] == self.stamp or latest[0] is None):
                cmd = latest[1]
            else:
                self.counts["late_commands"] += 1
                cmd = latest[1] if latest is not None else self.last_command
            self._advance(cmd)
            if self.finished or self.values["paused"]:
                return
        self.publish_measurement()

    def timing_stats(self) -> dict[str, float]:
        """Realtime period statistics (empty before three periods).

        Returns
        -------
        dict
            ``rate_hz`` (achieved periods per second), ``jitter_us_median`` and ``jitter_us_p99``
            (|period - ts| in µs) over the last 100000 periods.
        """
        f = list(self._fires)
        if len(f) < 3:
            return {}
        per = sorted(abs((b - a) - self.ts_s) * 1e6 for a, b in zip(f, f[1:]))
        return {"rate_hz": (len(f) - 1) / (f[-1] - f[0]), "jitter_us_median": per[len(per) // 2],
                "jitter_us_p99": per[min(len(per) - 1, int(0.99 * len(per)))]}

    def diagnostics(self) -> tuple[dict[str, Any], str]:
        """``(values, warning)`` of the ``/diagnostics`` status (warning empty when all is well)."""
        wall = self._perf() - self._wall0 if self._wall0 else 0.0
        vals = dict(self.counts, tick=self.host.tick, t_s=f"{self.host.t_s:.6f}", timing=self.values["timing"],
                    steps_per_s=f"{self.counts['steps'] / wall:.1f}" if wall > 0 else "0")
        vals.update({k: f"{x:.2f}" for k, x in self.timing_stats().items()})
        return vals, "timeouts: safe command applied" if self.counts["timeouts"] else ""


def run_periodic(tick: Callable[[], None], period_s: float, running: Callable[[], bool],
                 clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep) -> None:
    """Call ``tick`` at absolute deadlines k·period while ``running()``.

    Sleeps until min(0.2 ms, period/4) before each deadline, then polls with ``sleep(0)``
    (yielding the GIL, so another thread can take a message meanwhile). After an overrun of more
    than one period the schedule restarts from now (no catch-up burst).

    Parameters
    ----------
    tick : callable
        One period's work.
    period_s : float
        Period in s.
    running : callable
        Checked before each period.
    clock, sleep : callable, optional
        Time source in s and sleep function (default ``time.perf_counter``, ``time.sleep``).
    """
    poll = min(2e-4, period_s / 4)
    deadline = clock()
    while running():
        deadline += period_s
        now = clock()
        if now > deadline + period_s:
            deadline = now
        elif deadline - now > poll:
            sleep(deadline - now - poll)
        while clock() < deadline:
            sleep(0)
        tick()
        if now > deadline:
            sleep(0)  # behind schedule: still let the other threads take the GIL
