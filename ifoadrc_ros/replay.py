"""``replay`` node: play a bag back (``ros2 run ifoadrc_ros replay --ros-args -p bag:=DIR``).

``mode:=publish`` (default) publishes the recorded CDR bytes of every selected topic (raw, no
re-encoding) with the recorded spacing of their log (receive) times divided by ``rate``, from
``start_offset_s`` into the bag, optionally looping, or as fast as possible (``fast``). ``/clock``
is the recorded ``/clock`` topic when the bag has one (the plant's simulation time), otherwise it
is generated at ``clock_rate_hz`` from the bag time (``clock``: auto | recorded | generated |
none). Publishers use the QoS the recorded publishers offered.

``mode:=observer`` feeds the recorded measurement y[k] and applied command u[k] (default: the
speed ``measurement`` ``speed_rpm`` times K1, and the speed loop's applied ``u`` from
``estimates``, paired by stamp) into the core ESO (``ifoadrc_core.observers``) the recorded
controller ran (built from its parameter snapshot in the bag with the controller's own
``servo_config``; or from ``observer.*`` with ``observer.config:=parameters``), logs how far the
replayed z_i are from the controller's recorded z_i, writes the estimates to ``observer.output``
(CSV) and publishes them on ``~/estimates`` (JointState: ``name`` = z1..z{n+1}, q_hat,
``position`` = values, ``header.stamp`` = the sample's stamp) with the recorded timing.
"""
from __future__ import annotations

import sys
import threading
import time
from array import array
from typing import Callable, Iterator

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ifoadrc_core.bags import BagError, SignalRef, observer_replay, open_bag

from ._bag_node import run_bag_node
from .recorder import message_class
from .topics import raw_publisher

CLOCK_MODES = ("auto", "recorded", "generated", "none")


def _qos(topic_info, depth: int) -> QoSProfile:
    """The recorded publishers' QoS (reliability, durability) with our history depth."""
    offered = topic_info.qos
    reliable = all(q.reliability != "best_effort" for q in offered)
    transient = bool(offered) and all(q.durability == "transient_local" for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def _time_msg(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Replay(Node):
    """Publish a bag with its recorded timing, or replay an observer over it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("replay", **kwargs)
        self._declare()
        p = lambda name: self.get_parameter(name).value
        self.rate, self.fast, self.loop = float(p("rate")), bool(p("fast")), bool(p("loop"))
        self.offset_ns = int(float(p("start_offset_s")) * 1e9)
        self.clock_mode, self.clock_period_ns = p("clock"), int(1e9 / float(p("clock_rate_hz")))
        self.mode, self.depth = p("mode"), int(p("queue_depth"))
        if self.clock_mode not in CLOCK_MODES:
            raise SystemExit(f"replay: clock={self.clock_mode!r} is not allowed: choose {CLOCK_MODES}")
        if self.mode not in ("publish", "observer"):
            raise SystemExit(f"replay: mode={self.mode!r} is not allowed: choose publish or observer")
        if not p("bag"):
            raise SystemExit("replay: parameter 'bag' is required (-p bag:=DIR)")
        try:
            self.bag = open_bag(p("bag"))
        except BagError as exc:
            raise SystemExit(f"replay: {exc}") from None
        self.published = 0
        self.lateness_s = array("d")  # publish time - schedule (s), one per message
        self._clock_pub = None
        if self.mode == "publish":
            self._setup_publish(list(p("topics")))
        else:
            self._setup_observer(p)

    def _declare(self) -> None:
        def d(name, default, text, **ranges):
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, read_only=True, **ranges))

        rng = lambda lo, hi: [FloatingPointRange(from_value=lo, to_value=hi)]
        d("bag", "", "bag directory (or .mcap file) to play")
        d("mode", "publish", "publish: the recorded topics; observer: replay an ESO over the bag")
        d("topics", [""], "topics to publish (default: every recorded topic)")
        d("rate", 1.0, "playback speed factor (2 = twice as fast)", floating_point_range=rng(1e-3, 1e3))
        d("fast", False, "publish as fast as possible, ignoring the recorded timing")
        d("start_offset_s", 0.0, "start this far into the bag (s)", floating_point_range=rng(0.0, 1e7))
        d("loop", False, "start again at the end (until stopped)")
        d("clock", "auto", "/clock source: auto (recorded if present, else generated), recorded, "
          "generated, none")
        d("clock_rate_hz", 100.0, "rate of a generated /clock (Hz)", floating_point_range=rng(0.1, 1e4))
        d("start_delay_s", 0.5, "wait after creating publishers, for subscribers to match (s)",
          floating_point_range=rng(0.0, 60.0))
        d("wait_for_subscribers", 0, "before starting, also wait (up to 30 s) until every "
          "publisher has this many subscribers",
          integer_range=[IntegerRange(from_value=0, to_value=1000, step=1)])
        d("queue_depth", 1000, "publisher history depth",
          integer_range=[IntegerRange(from_value=1, to_value=1 << 20, step=1)])
        d("exit_when_done", True, "exit after the last message (else keep the node up)")
        signals = {"y": ("/measurement", "position", "speed_rpm"), "u": ("/estimates", "position", "u")}
        for sig, (topic, fld, name) in signals.items():
            d(f"observer.{sig}_topic", topic, f"topic of the observer's {sig}")
            d(f"observer.{sig}_field", fld, f"field path of {sig} in the message")
            d(f"observer.{sig}_name", name, f"entry of {sig} in the message's name list ('' = none)")
            d(f"observer.{sig}_index", -1, f"array element of {sig} (-1 = scalar field)",
              integer_range=[IntegerRange(from_value=-1, to_value=1 << 16, step=1)])
            d(f"observer.{sig}_scale", 0.0 if sig == "y" else 1.0,
              f"factor applied to {sig}" + (" (0 = the speed loop's K1 r/min -> per unit, from the "
                                            "snapshot; 1 with config=parameters)" if sig == "y" else ""))
        d("observer.stamp", "header.stamp", "stamp field pairing y and u ('' = log time)")
        d("observer.pairing", "stamp", "stamp: u of the same stamp; hold: latest u at or before")
        d("observer.config", "snapshot", "snapshot: the ESO the recorded controller ran (its "
          "parameter snapshot in the bag); parameters: the observer.* values below")
        d("observer.node", "/controller", "node whose parameter snapshot configures the ESO")
        d("observer.kind", "ifo", "ESO kind: io, fo or ifo (config=parameters)")
        d("observer.b0", 1.0, "nominal gain b0 of the ESO (config=parameters)")
        d("observer.ts_s", 1.25e-4, "ESO sampling period (s)", floating_point_range=rng(1e-7, 10.0))
        d("observer.omega_o_rad_s", 300.0, "observer bandwidth (rad/s)",
          floating_point_range=rng(1e-6, 1e7))
        d("observer.gamma", 0.9, "fractional order gamma (fo/ifo)", floating_point_range=rng(0.0, 1.0))
        d("observer.plant_order", 2, "plant order m",
          integer_range=[IntegerRange(from_value=1, to_value=8, step=1)])
        d("observer.method", "irid", "s^r discretization method")
        d("observer.order", 7, "s^r approximation order",
          integer_range=[IntegerRange(from_value=1, to_value=30, step=1)])
        d("observer.output", "", "CSV file for the estimates ('' = none)")

    # -- publish mode ----------------------------------------------------------------------------
    def _setup_publish(self, topics: list[str]) -> None:
        topics = [t for t in topics if t] or list(self.bag.topics)
        try:
            self.bag.require(topics)
        except BagError as exc:
            raise SystemExit(f"replay: {exc}") from None
        has_clock = "/clock" in topics
        if self.clock_mode == "recorded" and not has_clock:
            raise SystemExit(f"replay: {self.bag.path}: clock=recorded but the bag has no /clock")
        generate = self.clock_mode == "generated" or (self.clock_mode == "auto" and not has_clock)
        if generate and has_clock:
            topics.remove("/clock")  # one /clock source only
        if self.clock_mode == "none" and has_clock:
            topics.remove("/clock")
        self.topics = topics
        self._pubs = {t: self.create_publisher(message_class(self.bag.topics[t].msgtype), t,
                                               _qos(self.bag.topics[t], self.depth))
                      for t in topics}
        self._sends = {t: raw_publisher(pub) for t, pub in self._pubs.items()}  # recorded CDR bytes as they are
        if generate:
            self._clock_pub = self.create_publisher(Clock, "/clock", 10)

    def _items(self) -> Iterator[tuple[int, Callable[[], None]]]:
        first = self.bag.time_range_ns[0] + self.offset_ns
        for msg in self.bag.messages(self.topics):
            if msg.log_time_ns >= first:
                yield msg.log_time_ns, (lambda send=self._sends[msg.topic], d=msg.data: send(d))

    # -- observer mode -----------------------------------------------------------------------------
    def _eso_config(self, p) -> tuple[object, float]:
        """(ESOConfig, K1) from the controller's parameter snapshot or from observer.*."""
        from ifoadrc_core.observers import ESOConfig

        if p("observer.config") == "snapshot":
            from ifoadrc_core.bags import read_parameter_log

            from .controller_params import servo_config

            node = p("observer.node")
            snapshot = read_parameter_log(self.bag).snapshot.get(node)
            if snapshot is None:
                raise BagError(f"{self.bag.path}: no parameter snapshot of {node} (use "
                               "observer.config:=parameters)")
            cfg = servo_config(snapshot)
            return cfg.speed_loop.eso, cfg.scaling.k1
        if p("observer.config") != "parameters":
            raise ValueError(f"observer.config={p('observer.config')!r} is not allowed: choose "
                             "snapshot or parameters")
        kind = p("observer.kind")
        return ESOConfig(kind=kind, b0=float(p("observer.b0")), ts_s=float(p("observer.ts_s")),
                         omega_o_rad_s=float(p("observer.omega_o_rad_s")),
                         gamma=None if kind == "io" else float(p("observer.gamma")),
                         plant_order=int(p("observer.plant_order")), method=p("observer.method"),
                         order=int(p("observer.order"))), 1.0

    def _setup_observer(self, p) -> None:
        def ref(sig: str, auto_scale: float) -> SignalRef:
            index, scale = int(p(f"observer.{sig}_index")), float(p(f"observer.{sig}_scale"))
            return SignalRef(p(f"observer.{sig}_topic"), p(f"observer.{sig}_field"),
                             p(f"observer.{sig}_name") or None, None if index < 0 else index,
                             scale or auto_scale, p("observer.stamp"))

        try:
            cfg, k1 = self._eso_config(p)
            y, u = ref("y", k1), ref("u", 1.0)
            self.trace = observer_replay(self.bag, cfg, y, u, pairing=p("observer.pairing"))
        except (ValueError, BagError) as exc:
            raise SystemExit(f"replay: {exc}") from None
        self.get_logger().info(f"{cfg.kind}-ESO over {len(self.trace.t_ns)} samples of {y.topic} "
                               f"and {u.topic}")
        self._compare_with_recorded(u.topic)
        if p("observer.output"):
            self.trace.to_csv(p("observer.output"))
            self.get_logger().info(f"wrote {len(self.trace.t_ns)} estimates to "
                                   f"{p('observer.output')}")
        self._est_pub = self.create_publisher(JointState, "~/estimates", self.depth)

    def _compare_with_recorded(self, topic: str) -> None:
        """Log how far the replayed z_i are from the z_i the controller published, if any."""
        series = self.bag.series(topic)
        names = [f"z_{i + 1}" for i in range(self.trace.estimates.shape[1] - 1)]
        try:
            recorded = np.column_stack([series.named("position", n) for n in names])
        except KeyError:
            return
        t = series.stamp_ns()
        both, ia, ib = np.intersect1d(self.trace.t_ns, t, return_indices=True)
        if both.size:
            diff = np.abs(self.trace.estimates[ia, :-1] - recorded[ib]).max(axis=0)
            scale = np.maximum(np.abs(recorded[ib]).max(axis=0), 1e-300)
            self.get_logger().info("replayed vs recorded estimates over %d samples: max |dz_i| = %s "
                                   "(relative %s)" % (both.size, np.array2string(diff, precision=3),
                                                      np.array2string(diff / scale, precision=3)))

    def _observer_items(self) -> Iterator[tuple[int, Callable[[], None]]]:
        names = self.trace.names()
        first = int(self.trace.t_ns[0]) + self.offset_ns if len(self.trace.t_ns) else 0
        for t, row in zip(self.trace.t_ns, self.trace.estimates):
            if t >= first:
                msg = JointState(name=names, position=[float(v) for v in row])
                msg.header.stamp = _time_msg(int(t))
                yield int(t), (lambda m=msg: self._est_pub.publish(m))

    # -- playing ---------------------------------------------------------------------------------
    def _wait_until(self, executor, deadline: float, stop=None) -> None:
        """Serve the node until ``deadline`` (monotonic s): spin while far, sleep, then spin-wait
        the last 0.2 ms (sleep alone overshoots by up to a scheduler tick on a loaded host)."""
        stop = stop or self._stop
        while not stop.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            if remaining > 0.003:
                executor.spin_once(timeout_sec=min(remaining - 0.002, 0.2))
            elif remaining > 0.0002:
                time.sleep(remaining - 0.0002)

    def close(self) -> str:
        """Close the bag file (called on every exit path by ``run_bag_node``)."""
        if getattr(self, "bag", None) is not None:
            self.bag.close()
        return ""

    def _replay_publishers(self) -> list:
        pubs = list(self._pubs.values()) if self.mode == "publish" else [self._est_pub]
        return pubs + ([self._clock_pub] if self._clock_pub is not None else [])

    def play(self, executor, stop=None) -> None:
        """Publish everything once (or forever with ``loop``, until ``stop`` is set) with the
        recorded timing."""
        self._stop = stop or threading.Event()
        wanted = int(self.get_parameter("wait_for_subscribers").value)
        deadline = time.monotonic() + 30.0
        while wanted and time.monotonic() < deadline and not self._stop.is_set() and any(
                p.get_subscription_count() < wanted for p in self._replay_publishers()):
            executor.spin_once(timeout_sec=0.02)
        self._wait_until(executor, time.monotonic() + float(self.get_parameter("start_delay_s").value))
        items = self._items if self.mode == "publish" else self._observer_items
        loops = 0
        while not self._stop.is_set():
            loops += 1
            if self.loop:
                self.get_logger().info(f"loop {loops}")
            start_wall, start_bag, next_clock = 0.0, None, None
            for t_ns, publish in items():
                if start_bag is None:  # the schedule starts when the first message is at hand
                    start_wall, start_bag, next_clock = time.monotonic(), t_ns, t_ns
                wall = lambda t: start_wall + (t - start_bag) / self.rate * 1e-9
                while self._clock_pub is not None and next_clock <= t_ns:  # clock ticks first
                    if not self.fast:
                        self._wait_until(executor, wall(next_clock))
                    self._clock_pub.publish(Clock(clock=_time_msg(next_clock)))
                    next_clock += self.clock_period_ns
                if not self.fast:
                    self._wait_until(executor, wall(t_ns))
                    self.lateness_s.append(time.monotonic() - wall(t_ns))
                publish()
                self.published += 1
                if self._stop.is_set():
                    return
            if not self.loop or start_bag is None:
                break
        for pub in self._replay_publishers():  # reliable delivery needs the writer alive
            pub.wait_for_all_acked(Duration(seconds=5.0))
        if self.lateness_s:
            late = np.abs(np.frombuffer(self.lateness_s, dtype=np.float64)) * 1e3
            self.get_logger().info(
                f"timing vs schedule over {late.size} messages: median {np.median(late):.3f} ms, "
                f"p95 {np.percentile(late, 95):.3f} ms, max {late.max():.3f} ms")


def _play(node: Replay, executor, stop) -> None:
    node.play(executor, stop)
    print(f"replay: published {node.published} messages from {node.bag.path}", flush=True)
    if not node.get_parameter("exit_when_done").value:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.2)


def main(argv: list[str] | None = None) -> int:
    """``ros2 run ifoadrc_ros replay --ros-args -p bag:=DIR [-p rate:=2.0 ...]``."""
    return run_bag_node(Replay, _play, argv)


if __name__ == "__main__":
    sys.exit(main())
