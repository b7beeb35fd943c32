"""``replay`` node: play a bag back (``ros2 run ifoadrc_ros replay --ros-args -p bag:=DIR``).

It publishes the recorded CDR bytes of every selected topic (raw, no
re-encoding) with the recorded spacing of their log (receive) times divided by ``rate``, from
``start_offset_s`` into the bag, optionally looping, or as fast as possible (``fast``). ``/clock``
is the recorded ``/clock`` topic when the bag has one (the plant's simulation time), otherwise it
is generated at ``clock_rate_hz`` from the bag time (``clock``: auto | recorded | generated |
none). Publishers use the QoS the recorded publishers offered.

The offline observer replay over a bag is the command ``ifoadrc observe BAG``
(``ifoadrc_ros.observe``); this node only republishes.
"""
from __future__ import annotations

import sys
import threading
import time
from array import array
from typing import Callable, Iterator

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ifoadrc_core.bags import BagError, open_bag

from ._bag_node import run_bag_node
from ._node_parameters import declare_checked
from .bag_params import REPLAY_SPECS
from .recorder import message_class
from .transport import raw_publisher

__all__ = ["Replay", "main"]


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
    """Publish a bag with its recorded timing (parameters: ``ifoadrc_ros.bag_params.REPLAY_SPECS``).

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("replay", **kwargs)
        try:
            _, v = declare_checked(self, REPLAY_SPECS, motor_file=False)
        except ValueError as exc:
            raise SystemExit(f"replay: {exc}") from None
        self.rate, self.fast, self.loop = float(v["rate"]), bool(v["fast"]), bool(v["loop"])
        self.offset_ns = int(float(v["start_offset_s"]) * 1e9)
        self.clock_mode, self.clock_period_ns = v["clock"], int(1e9 / float(v["clock_rate_hz"]))
        self.depth = int(v["queue_depth"])
        if not v["bag"]:
            raise SystemExit("replay: parameter 'bag' is required (-p bag:=DIR)")
        try:
            self.bag = open_bag(v["bag"])
        except BagError as exc:
            raise SystemExit(f"replay: {exc}") from None
        self.published = 0
        self.lateness_s = array("d")  # publish time - schedule (s), one per message
        self._clock_pub = None
        self._setup_publish(list(v["topics"]))

    # -- publishing -------------------------------------------------------------------------------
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
        return list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub is not None else [])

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
        loops = 0
        while not self._stop.is_set():
            loops += 1
            if self.loop:
                self.get_logger().info(f"loop {loops}")
            start_wall, start_bag, next_clock = 0.0, None, None
            for t_ns, publish in self._items():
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


SUMMARY = ("Play a bag back: the recorded CDR bytes of every selected topic with the recorded timing (or as fast "
           "as possible), /clock recorded or generated. The offline observer replay is 'ifoadrc observe BAG'.")


def main(argv: list[str] | None = None) -> int:
    """``ros2 run ifoadrc_ros replay --ros-args -p bag:=DIR [-p rate:=2.0 ...]``."""
    return run_bag_node(Replay, _play, argv, usage=("replay", SUMMARY, REPLAY_SPECS))


if __name__ == "__main__":
    sys.exit(main())
