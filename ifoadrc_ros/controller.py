"""``controller`` node: the speed servo (IO/FO/IFO-ADRC speed loop + dq PI current loop).

Hosts ``ifoadrc_core.simulation.SpeedServo`` (with ``plant:=lti``: ``ADRCController`` of the
Section V loop, ``u = ctrl.step(r, y)`` every tick); per measurement it does exactly what one tick of
the in-process engine does, ``command = servo.step(measurement, reference(t_k))``, and answers
with the command stamped like the measurement (t_k = k·ts recovered from the stamp, so the
reference is evaluated at the engine's instants). A repeated measurement (the plant
retransmits when an answer is late) is answered again from a cache without stepping.

Topics (see ``ifoadrc_ros.topics``): subscribes ``measurement`` (JointState, raw) and
``speed_ref`` (Float64, r/min: from its arrival on it replaces the reference profile);
publishes ``command``, ``estimates`` (every speed-loop sample) and ``/diagnostics`` (1 Hz: status
``servo`` and ``operator accuracy``).

On the first measurements the stamp differences are compared with ``1/rate_hz``: a plant
running at another rate stops a lockstep controller (ERROR naming both periods, exit 1) and
turns a realtime controller's ``/diagnostics`` status to WARN (``timing`` parameter).

Parameters: ``ifoadrc_ros.controller_params.CONTROLLER_SPECS``. One set-parameters callback
validates the whole set (ranges, choices, the core configuration's own rules and the exact
discrete-time stability check); an accepted set is handed to ``SpeedServo.schedule`` and takes
effect at the start of the next step (the log line names that tick). On start and after every
accepted set that changes the controller, the fractional operators of the ESO are checked at the
nominal loop's crossover (``_operator_check``): an error above 1 dB / 5 deg is accepted but logged
as one WARN and shown on ``/diagnostics``. Both checks are bounded by construction (the stability
check's realization has at most ``controller_params.CHECK_STATES_MAX`` states).

Every answered measurement passes the watchdog (``_watchdog``): a non-finite command, a speed or
current outside its envelope, or i_q* at its limit for longer than ``watchdog.saturation_time_s``
latches a fault: zero command, one ERROR line naming the cause, ``servo`` status ERROR, exit code
``FAULT_EXIT_CODE`` at the end of the run; ``fault.clear true`` clears it and resets the controller.

Name collisions (``_collision``): another publisher on ``command`` or ``estimates`` refuses a
controller that has not stepped yet (exit ``EXIT_REFUSED``) or, after ``YIELD_S``, latches the fault
of a running one; so does the measurement time going back twice within ``REWIND_MIN_STEPS`` steps
(two plants' samples). A first measurement after t = 0 (a running plant's) is answered only once
discovery has settled (``SETTLE_S`` after the first other process was seen).
"""
from __future__ import annotations

import math
import struct
import sys
import time
from collections import deque
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from . import topics, transport
from ._collision import (ADVICE, CHECK_PERIOD_S, EXIT_REFUSED, REWIND_MIN_STEPS, SETTLE_S, CollisionCheck,
                         RewindCheck)
from .cdr import JointStateCodec, parse_joint_state
from .input_guard import MAX_MAGNITUDE, InputGuard, bad_values
from ._node_parameters import declare_checked
from .parameters import candidate
from ._runtime import diagnostics_message, node_main, request_stop, set_fifo_priority
from ._hosts import PMSM_MEASUREMENT, ADRCHost, ServoHost
from ._operator_check import operator_check
from ._watchdog import FAULT_EXIT_CODE, Watchdog
from .controller_params import (CONTROLLER_SPECS, check_speed, controller_config, reference_profile, servo_changes,
                                speed_loop, stability_reason, watchdog_limits)

__all__ = ["ControllerNode", "main", "MEASUREMENT_NAMES"]

MEASUREMENT_NAMES = PMSM_MEASUREMENT
_NS = 1_000_000_000
#: realtime: measurement stamp differences taken before the period check decides (one may be lost)
PERIOD_SAMPLES = 8
#: lockstep: the same, two (every measurement arrives; one stray stamp, e.g. a damaged or foreign
#: message of the plant's layout, must not stop the node)
LOCKSTEP_PERIOD_SAMPLES = 2
#: relative difference of the measured and the configured period above which they mismatch
PERIOD_TOLERANCE = 1e-3


class ControllerNode(Node):
    """The controller node (see the module docstring).

    Parameters
    ----------
    stop : rclpy.task.Future
        Completed with the exit code when the node is done.
    name : str, optional
        Node name.
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, stop: Future, name: str = "controller", **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._stop = stop
        self._specs, self._values = declare_checked(self, CONTROLLER_SPECS)
        self._config = controller_config(self._values)
        if self._values["stability_check"]:
            reason = stability_reason(self._values, self._config)
            if reason:
                raise ValueError(reason)
        self._ref = reference_profile(self._values)
        host_class = ADRCHost if self._values["plant"] == "lti" else ServoHost
        self.host = host_class(self._config)
        # Load (or compile) the step's numba kernels now, on a scratch copy: not on the first
        # measurement, where a lockstep plant would wait (and retransmit) and a realtime loop miss.
        host_class(self._config).step(0.0, (0.0,) * len(self.host.in_names), 0.0)
        self._ts = 1.0 / float(self._values["rate_hz"])
        self._ts_ns = round(self._ts * _NS)
        self._div = self.host.divider
        self._est_every = int(self._values["estimates_every"])
        self._topic_ref: float | None = None
        self._candidate: tuple[dict, Any, dict] | None = None
        self._applied: list[str] = []  # accepted sets waiting for their first step (for the log)
        self._param_seq = 0
        self._last_stamp = -1
        self._period_diffs: list[int] | None = []  # stamp differences of the first measurements; None: checked
        self._period_warn = ""
        self._last_reply = b""
        self._last_wall = 0.0
        self._steps = 0
        self._compute_us: deque[float] = deque(maxlen=4096)
        self._period_us: deque[float] = deque(maxlen=4096)
        self._mcodec = JointStateCodec(self.host.in_names, self.host.frame)
        self._ccodec = JointStateCodec(self.host.out_names)
        self._ecodec: JointStateCodec | None = None
        self._guard = InputGuard("measurement", int(self._values["measurement.max_bad_samples"]))
        self._last_good: tuple[float, ...] | None = None
        self._held: tuple[int, bytes] = (-1, b"")  # stamp and answer of the last held (bad) sample
        self._watchdog = Watchdog(watchdog_limits(self._values, self._config), self._ts, self._values["plant"] == "pmsm")
        self._safe_cmd = (0.0,) * len(self.host.out_names)
        self._clear_timer = None
        #: exit code at a clean stop (``_runtime.run_nodes``): FAULT_EXIT_CODE once the watchdog tripped
        self.exit_code = 0
        self._refused = ""  # another controller publishes this one's topics (ERROR on /diagnostics)
        self._diag_pub = self.create_publisher(transport.TOPIC_CLASS[topics.DIAGNOSTICS], topics.DIAGNOSTICS, 10)
        self.create_subscription(transport.TOPIC_CLASS[topics.SPEED_REF], topics.SPEED_REF, self._on_speed_ref, 10)
        set_fifo_priority(self, self._values["realtime.priority"])  # the executor runs in this thread
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._accept)
        self.create_timer(1.0, self._publish_diagnostics)
        self._report_accuracy()
        # the loop topics last, the graph checked at once: a newcomer (another controller publishes
        # them) shows its publishers to the incumbent only for the moment it takes to refuse
        self._cmd_pub = self.create_publisher(transport.TOPIC_CLASS[topics.COMMAND], topics.COMMAND, transport.LOOP_QOS)
        self._est_pub = self.create_publisher(transport.TOPIC_CLASS[topics.ESTIMATES], topics.ESTIMATES, transport.LOOP_QOS)
        self._send_cmd = transport.raw_publisher(self._cmd_pub)
        self._send_est = transport.raw_publisher(self._est_pub)
        self._collision = CollisionCheck(self, "controller")
        self._rewinds = RewindCheck()
        self._first_data = b""  # a measurement that came before discovery settled: answered once it has
        self._meas_sub = None
        self._wait_timer = None
        self.create_timer(CHECK_PERIOD_S, self._on_check_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if self._check_collision() and self._stop.done():
            return  # refused: no subscription, the node ends
        # last: the plant sees the controller (and sends its first measurement) only once it is ready and
        # its publishers have matched their subscribers (min_command_subscribers, min_estimates_subscribers)
        if not self._subscribe_measurement():
            self._wait_timer = self.create_timer(0.02, self._subscribe_measurement,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"{self.host.label}: speed loop {1.0 / (self._ts * self._div):g} Hz, current loop "
                               f"{1.0 / self._ts:g} Hz; waiting for "
                               + ("measurements" if self._meas_sub else
                                  f"{self._values['min_command_subscribers']} command and "
                                  f"{self._values['min_estimates_subscribers']} estimates subscribers"))

    def _subscribe_measurement(self) -> bool:
        """Subscribe to ``measurement`` once ``command`` and ``estimates`` have their minimum numbers of
        matched subscribers (the writers' side of the match: what they send from then on reaches them).

        Returns
        -------
        bool
            True when subscribed (now or before).
        """
        if self._meas_sub is None:
            if (self._cmd_pub.get_subscription_count() < self._values["min_command_subscribers"]
                    or self._est_pub.get_subscription_count() < self._values["min_estimates_subscribers"]):
                return False
            self._meas_sub = self.create_subscription(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT,
                                                      self._on_measurement, transport.LOOP_QOS, raw=True)
        if self._wait_timer is not None:
            self.destroy_timer(self._wait_timer)
            self._wait_timer = None
            self.get_logger().info("command and estimates subscribers matched: waiting for measurements")
        return True

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        own = [p for p in params if p.name in self._specs]
        if not own:  # only rclpy's own parameters (use_sim_time, ...): rclpy handles them
            self._candidate = None
            return SetParametersResult(successful=True)
        cand, reason = candidate(self._specs, self._values, own)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        try:
            cfg = controller_config(cand)
            ref = reference_profile(cand)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if cand["stability_check"] and speed_loop(cfg) != speed_loop(self._config):
            try:
                reason = stability_reason(cand, cfg)
            except (ValueError, np.linalg.LinAlgError) as exc:
                reason = f"the stability check could not be evaluated: {exc}"
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        self._candidate = (cand, cfg, {"ref": ref, "names": [p.name for p in own]})
        return SetParametersResult(successful=True)

    def _accept(self, params) -> None:
        if self._candidate is None:
            return
        cand, cfg, extra = self._candidate
        self._candidate = None
        changes = servo_changes(self._config, cfg)
        if changes:
            self.host.schedule(changes)
        controller_changed = speed_loop(cfg) != speed_loop(self._config)
        clear = bool(cand["fault.clear"])
        cand = dict(cand, **{"fault.clear": False})
        self._config, self._values, self._ref = cfg, cand, extra["ref"]
        self._watchdog.configure(watchdog_limits(cand, cfg))
        if clear:
            self._clear_fault()
        if controller_changed:
            self._report_accuracy()
        self.host.label = getattr(cfg, "label", self.host.label)
        self._est_every = int(cand["estimates_every"])
        self._param_seq += 1
        self._applied.append(", ".join(f"{n}={cand[n]!r}" for n in extra["names"]))

    def _clear_fault(self) -> None:
        """``fault.clear`` was set true: clear the watchdog's fault, reset the controller, and set
        the parameter back to false (from a timer: not inside the set-parameters callback)."""
        cause = self._watchdog.clear()
        if cause:
            self.host.reset()
            self._rewinds.reset()
            self.get_logger().info(f"watchdog fault cleared ({cause}): controller state reset, control resumes")
        else:
            self.get_logger().info("fault.clear: no watchdog fault is active")
        if self._clear_timer is None:
            self._clear_timer = self.create_timer(0.0, self._reset_clear_flag)

    def _reset_clear_flag(self) -> None:
        self.destroy_timer(self._clear_timer)
        self._clear_timer = None
        self.set_parameters([Parameter("fault.clear", value=False)])

    def _on_fault(self, cause: str) -> None:
        """The watchdog tripped: one ERROR line, the ERROR status now, the exit code for later."""
        self.exit_code = FAULT_EXIT_CODE
        self.get_logger().error(f"watchdog fault: {cause}; commanding the safe output (zero) until cleared with "
                                f"'ros2 param set {self.get_fully_qualified_name()} fault.clear true'")
        self._publish_diagnostics()

    def _check_collision(self) -> bool:
        """The graph check (``_collision``) of ``command`` and ``estimates``; True when the node must
        answer nothing: it is stopping, or it has not stepped yet and another publisher is there. Before its first step a newcomer, or an incumbent whose intruder
        stayed ``YIELD_S``, is refused (one ERROR line, exit EXIT_REFUSED); afterwards either is a
        latched fault (:meth:`_collision_fault`). Not checked while a fault is latched."""
        if self._stop.done():
            return True
        if self._watchdog.fault:
            return False
        verdict = self._collision.poll((self._cmd_pub, self._est_pub))
        if verdict.action in ("refuse", "fault") and not self._steps:
            self._refused = f"refused: {verdict.cause}"
            self.get_logger().error(self._refused)
            self._publish_diagnostics()
            request_stop(self._stop, EXIT_REFUSED)
            return True
        if verdict.action in ("refuse", "fault"):
            self._collision_fault(verdict.cause)
        return not self._steps and verdict.action == "wait"

    def _on_check_timer(self) -> None:
        """The periodic graph check; answers a measurement kept while discovery was settling."""
        if (not self._check_collision() and self._first_data and not self._steps
                and self._collision.settled(SETTLE_S)):
            data, self._first_data = self._first_data, b""
            self._on_measurement(data)

    def _collision_fault(self, cause: str) -> None:
        """A name collision during the run: the watchdog's latched fault (safe output, ERROR status,
        exit code FAULT_EXIT_CODE), one ERROR line."""
        self._watchdog.trip(f"name collision: {cause}")
        self.exit_code = FAULT_EXIT_CODE
        self.get_logger().error(f"name collision: {cause}; commanding the safe output (zero) until cleared with "
                                f"'ros2 param set {self.get_fully_qualified_name()} fault.clear true'")
        self._publish_diagnostics()

    def _report_accuracy(self) -> None:
        """The operator-accuracy check of the configuration (``_operator_check``): one WARN when an
        operator's error at the loop's crossover exceeds the tolerance, and the diagnostic status."""
        self._accuracy = operator_check(self._values, self._config)
        if self._accuracy.warning:
            self.get_logger().warning(self._accuracy.warning)
        self._diag_pub.publish(self._accuracy_diagnostics())

    def _accuracy_diagnostics(self):
        """The ``operator accuracy`` status (a DiagnosticArray with it alone)."""
        a = self._accuracy
        return diagnostics_message(self, "operator accuracy", a.values(), warn=a.warning,
                                   message="every fractional operator within the tolerance at the loop's crossover")

    # ------------------------------------------------------------------ loop
    def _on_speed_ref(self, msg) -> None:
        try:
            if not math.isfinite(msg.data):
                raise ValueError(f"speed_ref={msg.data!r} is not allowed: it must be finite")
            check_speed(self._values, msg.data, "speed_ref")
        except ValueError as exc:
            self.get_logger().warning(f"ignored: {exc}")
            return
        self._topic_ref = float(msg.data)

    def _decode(self, data: bytes) -> tuple[int | None, int, tuple[float, ...], str]:
        """``(sec, nanosec, values, reason)`` of a measurement; ``reason`` is ``""`` for a good one
        (``input_guard.bad_values``), ``sec`` None when the message cannot be parsed at all."""
        dec = self._mcodec.decode(data)
        if dec is not None:
            vals = dec[2]
            total = sum(vals)  # finite exactly when every value is (the hot path's check), then the range
            if total - total == 0.0 and max(map(abs, vals)) <= MAX_MAGNITUDE:
                return dec[0], dec[1], vals, ""
            return dec[0], dec[1], vals, bad_values(self.host.in_names, self.host.in_names, vals)
        try:
            sec, nsec, frame, names, position, _, _ = parse_joint_state(data)
        except (ValueError, struct.error) as exc:
            return None, 0, (), f"unreadable message ({exc})"
        reason = bad_values(self.host.in_names, names, position)
        if not reason:  # another frame_id: the layout of the plant in use
            self._mcodec = JointStateCodec(self.host.in_names, frame)
        elif tuple(names) != self.host.in_names:
            reason += f" (frame {frame!r}; plant={self._values['plant']!r})"
        return sec, nsec, tuple(position), reason

    def _on_bad(self, sec: int | None, nsec: int, vals: tuple[float, ...], reason: str) -> None:
        """A bad measurement: dropped and counted. One of the plant's layout with a value that is
        not finite (or above ``input_guard.MAX_MAGNITUDE``) and a new stamp is answered with the last
        good sample (the safe output once ``measurement.max_bad_samples`` follow each other), so a
        lockstep plant goes on; any
        other (unreadable, other names or lengths: not this plant's) gets no answer."""
        verdict = self._guard.bad(reason)
        if verdict.log and verdict.safe:  # rclpy: one severity per call site
            self.get_logger().error(verdict.log)
        elif verdict.log:
            self.get_logger().warning(verdict.log)
        if (sec is None or self._last_good is None or len(vals) != len(self._last_good)
                or not any(m in reason for m in ("not finite", "out of range"))):  # bad_values' value reasons
            return
        stamp = sec * _NS + nsec
        if stamp == self._held[0]:  # retransmitted: same answer
            self._send_cmd(self._held[1])
            return
        if stamp <= self._last_stamp:
            return
        if verdict.safe or self._watchdog.fault:
            reply = self._ccodec.encode(sec, nsec, self._safe_cmd)
        else:
            t = round(stamp / self._ts_ns) * self._ts
            ref = self._topic_ref if self._topic_ref is not None else self._ref(t)
            reply = self._ccodec.encode(sec, nsec, self.host.step(t, self._last_good, ref))
        self._send_cmd(reply)
        self._held = (stamp, reply)  # not the last good stamp: a foreign stamp cannot move the loop's time

    def _on_measurement(self, data: bytes) -> None:
        t0 = time.perf_counter()
        try:
            sec, nsec, vals, reason = self._decode(data)
            if reason:
                self._on_bad(sec, nsec, vals, reason)
                return
            if self._guard.consecutive:
                line = self._guard.good()
                if line:
                    self.get_logger().info(line)
            self._last_good = vals
            stamp = sec * _NS + nsec
            if stamp == self._last_stamp:
                self._send_cmd(self._last_reply)  # retransmitted measurement: same answer
                return
            # before the first step: the graph; and a running plant's sample (t > 0: not one starting with
            # this controller, another controller may be answering it) only once discovery has settled
            if not self._steps and (self._check_collision()
                                    or (stamp > 0 and not self._collision.settled(SETTLE_S))):
                self._first_data = data
                return
            k = round(stamp / self._ts_ns)
            t = k * self._ts
            if stamp < self._last_stamp and not self._watchdog.fault:
                if self._rewinds.rewound(self._steps):
                    self._collision_fault(f"the measurement time went back twice within {REWIND_MIN_STEPS} "
                                          f"steps (now to t={t:g} s from {self._last_stamp / _NS:g} s): the "
                                          f"samples of two plants interleave on {self._meas_sub.topic_name}; {ADVICE}")
                else:
                    self.get_logger().warning(f"measurement time went back to t={t:g} s: resetting the servo")
                    self.host.reset()
            elif self._period_diffs is not None and self._last_stamp >= 0 and self._period_mismatch(stamp):
                return
            ref = self._topic_ref if self._topic_ref is not None else self._ref(t)
            watchdog = self._watchdog
            if watchdog.fault:  # latched: the safe output, the controller state frozen
                speed_sample, cmd = False, self._safe_cmd
            else:
                speed_sample = self.host.tick % self._div == 0
                cmd = self.host.step(t, vals, ref)
                cause = watchdog.check(vals, ref, self.host.i_q_ref_A, cmd)
                if cause:
                    self._on_fault(cause)
                    speed_sample, cmd = False, self._safe_cmd
            reply = self._ccodec.encode(sec, nsec, cmd)
            self._send_cmd(reply)
        except Exception as exc:  # a failing step stops the node (the plant times out safely)
            self.get_logger().error(f"controller step failed: {exc}")
            request_stop(self._stop, 1)
            return
        self._last_stamp, self._last_reply = stamp, reply
        self._steps += 1
        if self._applied:
            self.get_logger().info(f"parameters applied at tick {k} (t = {t:.6f} s): {'; '.join(self._applied)}")
            self._applied.clear()
        period = (t0 - self._last_wall) * 1e6 if self._last_wall else 0.0
        self._last_wall = t0
        if speed_sample and self._est_every and ((self.host.tick - 1) // self._div) % self._est_every == 0:
            self._publish_estimates(sec, nsec, ref, t0, period)
        self._compute_us.append((time.perf_counter() - t0) * 1e6)
        self._period_us.append(period)

    def _period_mismatch(self, stamp: int) -> bool:
        """Compare the measurement period with ``1/rate_hz`` on the first measurements.

        The period is the smallest stamp difference of consecutive measurements: the least of the
        first :data:`LOCKSTEP_PERIOD_SAMPLES` in lockstep (every measurement arrives; a single stray
        stamp does not decide), of the first :data:`PERIOD_SAMPLES` in realtime (where one may be lost). A period off by more than :data:`PERIOD_TOLERANCE`
        (relative) is logged as an ERROR that stops the node with exit code 1 (lockstep; True is
        returned for this and every later measurement, which stay unanswered) or as a warning that
        the ``/diagnostics`` status carries from then on (realtime). Otherwise the check is off
        after its decision.

        Parameters
        ----------
        stamp : int
            Stamp of the new measurement (ns), later than the previous one.

        Returns
        -------
        bool
            True when the node is stopping: do not step.
        """
        if self._stop.done():  # refused already: answer nothing until the node is gone
            return True
        diffs = self._period_diffs
        diff = stamp - max(self._last_stamp, self._held[0])  # a held bad sample was a period too
        if diff > 0:  # 0: the stamp of a held bad sample again, no period
            diffs.append(diff)
        lockstep = self._values["timing"] == "lockstep"
        if len(diffs) < (LOCKSTEP_PERIOD_SAMPLES if lockstep else PERIOD_SAMPLES):
            return False
        measured = min(diffs)
        if abs(measured - self._ts_ns) <= PERIOD_TOLERANCE * self._ts_ns:
            self._period_diffs = None
            return False
        text = (f"the measurements come every {measured / 1e3:g} us (plant period from their stamps), the "
                f"controller is configured for {self._ts_ns / 1e3:g} us (rate_hz {1.0 / self._ts:g} Hz): "
                f"its gains and stability check assume its own period; give plant and controller the same rate_hz")
        if lockstep:
            self.get_logger().error(f"{text}; stopping")
            request_stop(self._stop, 1)
            return True
        self._period_diffs = None
        self._period_warn = f"period mismatch: {text}"
        self.get_logger().warning(self._period_warn)
        return False

    def _publish_estimates(self, sec: int, nsec: int, ref: float, t0: float, period_us: float) -> None:
        names, values = self.host.estimates()
        names = tuple(names) + ("speed_ref_rpm", "param_seq", "compute_us", "period_us")
        if self._ecodec is None or self._ecodec.names != names:
            self._ecodec = JointStateCodec(names)
        values += [ref, float(self._param_seq), (time.perf_counter() - t0) * 1e6, period_us]
        self._send_est(self._ecodec.encode(sec, nsec, values))

    @property
    def steps(self) -> int:
        """Measurements answered with a controller step (the ``steps`` of ``/diagnostics``)."""
        return self._steps

    def close(self) -> None:
        """Before the node goes: let every subscriber acknowledge the last messages."""
        transport.flush([self._cmd_pub, self._est_pub, self._diag_pub], timeout_s=5.0)  # the final status too

    def _publish_diagnostics(self) -> None:
        comp = sorted(self._compute_us)
        per = sorted(p for p in self._period_us if p > 0)

        def pct(xs, q):
            return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else 0.0

        bad, bad_warn = self._guard.status()
        fault = self._watchdog.fault
        msg = diagnostics_message(self, "servo", {
            "steps": self._steps, "tick": self.host.tick, "param_seq": self._param_seq,
            "compute_us_median": f"{pct(comp, 0.5):.1f}", "compute_us_p99": f"{pct(comp, 0.99):.1f}",
            "period_us_median": f"{pct(per, 0.5):.1f}", "period_us_p99": f"{pct(per, 0.99):.1f}", **bad,
            "fault": fault or "none", "faults": self._watchdog.trips},
            warn="; ".join(w for w in (self._period_warn, bad_warn) if w), message=self.host.label,
            error="; ".join(e for e in (self._refused, f"watchdog fault: {fault}" if fault else "",
                                        bad_warn if self._guard.safe else "") if e))
        msg.status.extend(self._accuracy_diagnostics().status)
        self._diag_pub.publish(msg)


SUMMARY = ("Speed servo of the PMSM: IO/FO/IFO-ADRC speed loop and dq PI current loop (or, with plant:=lti, the "
           "ADRC of Section V alone); answers every 'measurement' with a 'command' stamped like it.")


def main(argv: list[str] | None = None) -> int:
    """``ros2 run ifoadrc_ros controller [--ros-args -p NAME:=VALUE ...]``; ``--help`` lists the parameters."""
    return node_main("controller", SUMMARY, CONTROLLER_SPECS, ControllerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
