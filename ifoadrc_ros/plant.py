"""``plant`` node: the PMSM simulator (``ifoadrc_core.plants.PMSM``; or the Section V LTI plant
``ifoadrc_core.plants.LTIPlant`` with ``plant:=lti``) behind the stack's topics.

Per plant step it publishes one ``measurement`` (JointState, stamp t_k = k·ts) and ``/clock``
(every N-th step also the standard ``joint_states``: ``ifoadrc_ros.joint_states``),
and applies the ``command`` stamped for that measurement: the in-process engine's tick
``m = plant.measure(); c = controller(m, r(t_k)); plant.step(c)`` split over two processes.
When to step, which command to apply and the lockstep / realtime rules are
:class:`ifoadrc_ros.timing.PlantTiming`; this node declares the parameters
(``ifoadrc_ros.plant_params.PLANT_SPECS``), converts messages and owns the transport.

The plant publishes ``/clock``, so its own timers (start/lockstep watchdog, ``/diagnostics``,
the realtime ``timer`` source) run on the steady clock, whatever ``use_sim_time`` says (a shared
``/**`` parameter section may set it true for every node): ``use_sim_time`` then changes only the
stamps of its ``/diagnostics``, which follow the ``/clock`` it publishes.

``duration_s`` > 0 ends the run after round(duration_s/ts) steps (the node exits with 0);
``hold_at_s`` pauses before the measurement at that time (the node sets its own ``paused``
parameter, so a caller sees it through the parameter services), ``paused`` resumes.

Name collisions (``_collision``): the first step waits until discovery has settled; another
publisher on ``measurement`` (or on the clock this plant publishes), or a command received before
the first measurement was sent, refuses a plant that has not stepped yet (exit ``EXIT_REFUSED``) and stops a running one with the safe command (exit
``FAULT_EXIT_CODE``); the cause is one ERROR line and the ERROR status on ``/diagnostics``.
"""
from __future__ import annotations

import struct
import sys
import threading
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import Bool

from . import topics, transport
from ._collision import ADVICE, CHECK_PERIOD_S, EXIT_REFUSED, CollisionCheck, Verdict
from ._node_parameters import declare_checked
from ._runtime import diagnostics_message, node_main, request_stop, set_fifo_priority
from .cdr import JointStateCodec, encode_clock, parse_joint_state
from .input_guard import MAX_MAGNITUDE, InputGuard, bad_values
from .joint_states import JointStatePublisher
from .parameters import candidate
from .plant_params import CORE_NAMES, PLANT_SPECS, joint_states_reason, kind_reason, plant_host
from ._watchdog import FAULT_EXIT_CODE
from .timing import EXIT_TIMEOUT, PlantPort, PlantTiming, run_periodic

__all__ = ["PlantNode", "main", "SUMMARY"]


class PlantNode(Node, PlantPort):
    """The plant node (see the module docstring).

    Parameters
    ----------
    stop : rclpy.task.Future
        Completed with the exit code when the node is done (``_runtime.request_stop``).
    name : str, optional
        Node name.
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, stop: Future, name: str = "plant", **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._stop = stop
        self._specs, v = declare_checked(self, PLANT_SPECS)
        self._values = v
        self.host = plant_host(v)
        plant_host(v).step(None)  # load the step's kernels now (scratch copy), not at the first tick
        self.timing = PlantTiming(self.host, v, self)
        self.joints = JointStatePublisher(self, self.host, v, self.timing.ts_ns)  # every N-th step
        self._codec = JointStateCodec(self.host.out_names, self.host.frame)
        self._cmd_codecs: dict[tuple[str, ...], JointStateCodec] = {}
        self._guard = InputGuard("command")  # counts and log rate; a bad command is never applied
        self._data = b""
        self._meas_pub = self.create_publisher(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT,
                                               transport.LOOP_QOS)
        self._send_meas = transport.raw_publisher(self._meas_pub)
        self._clock_pub = self.create_publisher(transport.TOPIC_CLASS[topics.CLOCK], topics.CLOCK, transport.LOOP_QOS)
        self._send_clock = transport.raw_publisher(self._clock_pub)
        self._diag_pub = self.create_publisher(transport.TOPIC_CLASS[topics.DIAGNOSTICS], topics.DIAGNOSTICS, 10)
        self._cmd_sub = self.create_subscription(transport.TOPIC_CLASS[topics.COMMAND], topics.COMMAND,
                                                 self._on_command, transport.LOOP_QOS, raw=True)
        self._ready = not v["start_on"]
        if v["start_on"]:
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.create_subscription(Bool, v["start_on"], self._on_ready, latched)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._accept)
        # the plant is the source of /clock: its timers never run on the ROS clock (with use_sim_time
        # true they would wait for the /clock the plant publishes only once they have fired)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.02, self._watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self._collision = CollisionCheck(self, "plant")
        self._fault = ""  # a name collision (ERROR on /diagnostics)
        self._fault_code = 0
        self._early_command = ""  # stamp of a command that came before this plant's first measurement
        self.create_timer(CHECK_PERIOD_S, self._check_collision, clock=steady)
        self._lock = threading.RLock()  # hold() sets a parameter from inside a locked tick
        self._rt_thread: threading.Thread | None = None
        if self.timing.realtime and v["realtime.clock"] == "timer":
            self.create_timer(self.timing.ts_s, self._locked_tick, clock=steady)
        self.get_logger().info(f"{self.host.label}, {v['timing']} at {1.0 / self.timing.ts_s:g} Hz")

    @property
    def exit_code(self) -> int:
        """Exit code at a stop by signal (``_runtime.run_nodes``): FAULT_EXIT_CODE after a name
        collision, EXIT_TIMEOUT after a lockstep timeout."""
        if self._fault_code:
            return self._fault_code
        return EXIT_TIMEOUT if self.counts["timeouts"] and not self.timing.realtime else 0

    @property
    def counts(self) -> dict[str, int]:
        """Step, timeout, retransmission and stale / late command counters (``PlantTiming.counts``)."""
        return self.timing.counts

    # ------------------------------------------------------------------ parameters
    def _validate(self, params) -> SetParametersResult:
        cand, reason = candidate(self._specs, self._values, params)
        reason = reason or kind_reason(self._values["plant"], [p.name for p in params]) or joint_states_reason(cand)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        try:
            plant_host(cand)  # the models and the integrator tables, as the accepted set would build them
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except ArithmeticError as exc:  # admissible values whose model overflows (e.g. L = 1e-308 H)
            names = ", ".join(f"{p.name}={p.value!r}" for p in params)
            return SetParametersResult(successful=False, reason=f"{names} is not allowed: the plant model cannot "
                                                                f"be built with it ({exc})")
        return SetParametersResult(successful=True)

    def _accept(self, params) -> None:
        with self._lock:
            core = {}
            for p in params:
                spec = self._specs.get(p.name)
                if spec is None:  # rclpy's own parameter (use_sim_time, ...): rclpy applies it
                    continue
                self._values[p.name] = float(p.value) if spec.kind == "float" else p.value
                if p.name in CORE_NAMES:
                    core[CORE_NAMES[p.name]] = self._values[p.name]
            self.timing.parameters_changed(core, paused_set=any(p.name == "paused" for p in params))
            self.joints.configure(self._values)

    # ------------------------------------------------------------------ messages
    def _decode_command(self, data: bytes):
        for names, codec in self._cmd_codecs.items():
            dec = codec.decode(data)
            if dec is not None:
                total = sum(dec[2])
                if total - total != 0.0 or max(map(abs, dec[2])) > MAX_MAGNITUDE:  # never into the plant state
                    raise ValueError(bad_values(names, names, dec[2]) or "a command value is not finite")
                return dec[0], dec[1], self.host.command(names, dec[2])
        sec, nsec, _, names, position, _, _ = parse_joint_state(data)
        reason = bad_values(names, names, position)
        if reason:
            raise ValueError(reason)
        cmd = self.host.command(tuple(names), position)
        self._cmd_codecs[tuple(names)] = JointStateCodec(names)
        return sec, nsec, cmd

    def _on_command(self, data: bytes) -> None:
        try:
            sec, nsec, cmd = self._decode_command(data)
        except (ValueError, struct.error) as exc:
            line = self._guard.bad(str(exc)).log
            if line:
                self.get_logger().error(line)
            self.timing.bad_command()
            return
        if not self.timing.started and not self._early_command:
            self._early_command = f"{sec + nsec * 1e-9:g} s"  # answers to another plant (_check_collision)
        self.timing.on_command((sec, nsec), cmd)

    def _on_ready(self, msg) -> None:
        if msg.data and not self._ready:
            self._ready = True
            self.get_logger().info(f"{self._values['start_on']} is true: starting")

    def _matched(self) -> bool:
        return (self._ready and self._meas_pub.get_subscription_count() >= self._values["min_subscribers"]
                and self._clock_pub.get_subscription_count() >= self._values["min_clock_subscribers"]
                and self._cmd_sub.get_publisher_count() >= 1 and not self._check_collision()
                and self._collision.settled())

    def _check_collision(self) -> bool:
        """The graph check (``_collision``); True while the plant must not start: another publisher
        is on ``measurement`` (or the clock this plant publishes), or the node is stopping. Before
        its first step a newcomer, or an incumbent whose intruder stays ``YIELD_S``, is refused (one
        ERROR line, exit EXIT_REFUSED); afterwards either is a fault: the safe command, then the end
        with FAULT_EXIT_CODE."""
        if self._stop.done() or self.timing.finished:
            return True
        pubs = [self._meas_pub] + ([self._clock_pub] if self._values["clock_rate_hz"] > 0 else [])
        verdict = self._collision.poll(pubs)
        if self._early_command and not self.timing.started:
            verdict = Verdict("refuse", f"commands arrive on {self._cmd_sub.topic_name} before this plant sent a "
                                        f"measurement (stamped t = {self._early_command}): a controller answers "
                                        f"another plant on these topics; {ADVICE}")
        if verdict.action in ("", "wait"):
            return verdict.action == "wait"
        with self._lock:
            if not self.timing.started:
                self._fault, code = f"refused: {verdict.cause}", EXIT_REFUSED
                self.get_logger().error(self._fault)
            else:
                self._fault, code = f"name collision: {verdict.cause}", FAULT_EXIT_CODE
                kind = self._values["lockstep.safe_command"]
                self.get_logger().error(f"{self._fault}; applying the safe command {kind!r} and stopping "
                                        f"(exit code {code})")
            self._fault_code = code
            self.timing.abort(code)
        return True

    def _watchdog(self) -> None:
        with self._lock:
            self.timing.watchdog(self._matched)

    # ------------------------------------------------------------------ PlantPort
    def send_measurement(self, sec: int, nanosec: int, values: tuple[float, ...]) -> None:
        self._data = self._codec.encode(sec, nanosec, values)
        self._send_meas(self._data)
        self.joints.step(sec, nanosec)

    def resend_measurement(self) -> None:
        self._send_meas(self._data)

    def send_clock(self, sec: int, nanosec: int) -> None:
        self._send_clock(encode_clock(sec, nanosec))

    def hold(self) -> None:
        self.set_parameters([Parameter("paused", value=True)])

    def start_realtime(self) -> None:
        self._rt_thread = threading.Thread(target=self._realtime_loop, name="realtime", daemon=True)
        self._rt_thread.start()

    def stop(self, code: int) -> None:
        self._publish_diagnostics()
        request_stop(self._stop, code)

    def log(self, level: str, text: str) -> None:
        logger = self.get_logger()  # one call site per severity (rclpy refuses a change between calls)
        if level == "info":
            logger.info(text)
        elif level == "warning":
            logger.warning(text)
        else:
            logger.error(text)

    # ------------------------------------------------------------------ realtime
    def _realtime_loop(self) -> None:
        set_fifo_priority(self, self._values["realtime.priority"])
        run_periodic(self._guarded_tick, self.timing.ts_s,
                     lambda: not self.timing.finished and not self._stop.done())

    def _guarded_tick(self) -> None:
        try:
            self._locked_tick()
        except Exception as exc:  # the loop must not die silently (the watchdog would spin forever)
            self.get_logger().error(f"realtime step failed at t = {self.host.t_s:.6f} s: {exc!r}")
            self.timing.finished = True
            request_stop(self._stop, 1)

    def _locked_tick(self) -> None:
        with self._lock:
            self.timing.realtime_tick()

    def timing_stats(self) -> dict[str, float]:
        """Realtime: achieved rate (Hz) and period jitter median / p99 (µs), see ``PlantTiming``."""
        return self.timing.timing_stats()

    def _publish_diagnostics(self) -> None:
        vals, warn = self.timing.diagnostics()
        bad, bad_warn = self._guard.status()
        self._diag_pub.publish(diagnostics_message(self, "plant", {**vals, **bad, "fault": self._fault or "none"},
                                                   warn="; ".join(w for w in (warn, bad_warn) if w), error=self._fault))

    def close(self) -> None:
        """Before the node goes: stop the realtime thread, log the final line (rate and jitter in
        realtime) if the run was stopped before ``duration_s``, let every subscriber acknowledge the
        last messages."""
        self.timing.finished = True
        if self._rt_thread is not None:
            self._rt_thread.join(timeout=2.0)
        if self.timing.started and not self.timing.reported:
            self.get_logger().info(self.timing.report("stopped"))
        transport.flush([self._meas_pub, self._clock_pub, self.joints.publisher, self._diag_pub],
                        timeout_s=5.0)  # the final status too


SUMMARY = ("Plant simulator (PMSM, or the Section V LTI plant with plant:=lti): publishes 'measurement', "
           "'joint_states' and /clock, applies the 'command' stamped for each measurement (lockstep) or the newest "
           "one (realtime).")


def main(argv: list[str] | None = None) -> int:
    """``ros2 run ifoadrc_ros plant [--ros-args -p NAME:=VALUE ...]``; ``--help`` lists the parameters."""
    return node_main("plant", SUMMARY, PLANT_SPECS, PlantNode, argv)


if __name__ == "__main__":
    sys.exit(main())
