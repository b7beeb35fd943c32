"""``recorder`` node: record topics as received into a rosbag2 MCAP bag (``ros2 run ifoadrc_ros
recorder``).

* Subscriptions are ``raw=True``: the CDR bytes delivered by the middleware are written as they
  are (no decode/re-encode; ``serialize_message``, which can append stray bytes, is never used). Each message's
  log time is the rmw receive time, its publish time the source timestamp, its MCAP sequence the
  publisher's sequence number.
* Drops are counted from gaps in each publisher's sequence numbers. The subscriptions are
  RELIABLE + KEEP_ALL by default (``queue_depth`` 0), so a recorder slower than a burst buffers
  instead of dropping.
* No executor wakes up per message (an executor wake-up costs far more than a message; the
  EventsExecutor is cheaper but cannot pass the message info). The subscriptions
  live on a second, hidden node ``_<name>_subscriptions`` that no executor spins (it ignores the
  process-wide ROS arguments, so ``-r __node:=rec`` names only the recorder itself); the main loop takes every queued
  message from their handles (``take_message``, with info) every ``poll_period_s`` and spins
  the ``recorder`` node (parameter services, snapshot clients) every 20 ms.
* Types are taken from ``topics`` entries ``name:pkg/msg/Type`` (subscribed at once, before any
  publisher exists: nothing is missed at the start of a lockstep run) or discovered from the
  graph (``name`` alone, or ``all_topics``). QoS follows the publishers like rosbag2 (reliable /
  transient-local only if every publisher offers it); the offered profiles go to the bag.
* ``~/ready`` (latched ``std_msgs/Bool``) turns true once every ``ready_topics`` subscription
  has a matched publisher; a lockstep plant that waits for it loses nothing at the start.
* At start it writes a snapshot of every parameter of ``snapshot_nodes`` (ParameterEvent with
  ``new_parameters`` on ``/ifoadrc/parameter_snapshot``, see ``ifoadrc_core.bags._params``).
* The bag is finalized on SIGINT/SIGTERM; chunks reach the OS when full or every
  ``flush_period_s``, so after SIGKILL ``ifoadrc bag repair`` recovers all but the open chunk.
* A write error (a full disk) stops the recording: the file is closed as it is, and one line says
  how many of the received messages the complete chunks on disk keep; exit code 1; ``ifoadrc bag
  repair`` finishes the bag once there is space.
"""
from __future__ import annotations

import importlib
import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime

import rclpy
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from ifoadrc_core.bags import (
    SNAPSHOT_TOPIC, BagError, BagWriter, QosProfile, encode_parameter_event, open_bag)
from ifoadrc_core.validation import cap_message

from ._bag_node import run_bag_node
from ._node_parameters import declare_checked
from .bag_params import RECORDER_SPECS

__all__ = ["Recorder", "main", "message_class"]

PARAMETER_EVENTS = "/parameter_events:rcl_interfaces/msg/ParameterEvent"
ROS_DISTRO = os.environ.get("ROS_DISTRO", "kilted")


def _never_called(_msg) -> None:
    """Callback of the hidden node's subscriptions: no executor spins that node."""


def message_class(msgtype: str):
    """The rclpy message class of a type name.

    Parameters
    ----------
    msgtype : str
        ``pkg/msg/Name``.

    Returns
    -------
    type
        The class (``ImportError`` / ``AttributeError`` when not installed).
    """
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _qos_from_rclpy(profile) -> QosProfile:
    names = lambda policy: policy.name.lower()
    return QosProfile(
        history=names(profile.history), depth=int(profile.depth),
        reliability=names(profile.reliability), durability=names(profile.durability),
        deadline_ns=int(profile.deadline.nanoseconds), lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=names(profile.liveliness),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


@dataclass
class _Topic:
    name: str
    msgtype: str
    msg_class: type
    reliable: bool
    sub: object = None
    channel: int | None = None
    received: int = 0
    dropped: int = 0
    missed_at_start: int = 0
    last_seq: dict = field(default_factory=dict)


class Recorder(Node):
    """Record topics into a bag directory (parameters: ``ifoadrc_ros.bag_params.RECORDER_SPECS``).

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        self._declare()
        p = lambda name: self.get_parameter(name).value
        out = p("output") or f"bags/ifoadrc_{datetime.now():%Y_%m_%d-%H_%M_%S}"
        self._wanted = self._parse_topics(list(p("topics")) + (
            [PARAMETER_EVENTS] if p("parameter_events") else []))
        self._all, self._exclude = bool(p("all_topics")), set(p("exclude"))
        self._depth = int(p("queue_depth"))
        try:
            self.bag = BagWriter(out, compression=p("compression"),
                                 chunk_size_bytes=int(p("chunk_size_bytes")),
                                 compression_level=int(p("compression_level")),
                                 ros_distro=ROS_DISTRO,
                                 recording_info={"recorder": self.get_fully_qualified_name(),
                                                 "started": datetime.now().isoformat(),
                                                 "topics": " ".join(p("topics"))})
        except (BagError, ValueError) as exc:
            raise SystemExit(f"recorder: {exc}") from None
        self._topics: dict[str, _Topic] = {}
        # the process-wide arguments (``-r __node:=rec``, launch's ``name=``) are the recorder's: the
        # hidden node ignores them, else it would take the same name; its topics come resolved
        self._io = rclpy.create_node(f"_{self.get_name()}_subscriptions",
                                     namespace=self.get_namespace(), context=self.context,
                                     use_global_arguments=False,
                                     start_parameter_services=False, enable_rosout=False)
        self._closed = False
        self._write_error: OSError | None = None
        self._snapshot_pending = {self.resolve_topic_name(n) if not n.startswith("/") else n:
                                  None for n in p("snapshot_nodes") if n}
        self._snapshot_deadline = time.monotonic() + float(p("snapshot_timeout_s"))
        self._snapshot_topic_id = None
        self._last_status = (time.monotonic(), 0)
        self._ready_topics = [self.resolve_topic_name(n) for n in p("ready_topics") if n]
        self._ready_pub = self.create_publisher(Bool, "~/ready", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._ready = False
        self._discover()
        self.get_logger().info(f"recording to {self.bag.path}")

    # -- configuration -----------------------------------------------------------------------------
    def _declare(self) -> None:
        """Declare :data:`~ifoadrc_ros.bag_params.RECORDER_SPECS` (a refused value ends the node)."""
        try:
            declare_checked(self, RECORDER_SPECS, motor_file=False)
        except ValueError as exc:
            raise SystemExit(f"recorder: {exc}") from None

    def _parse_topics(self, entries: list[str]) -> dict[str, str | None]:
        wanted: dict[str, str | None] = {}
        for entry in entries:
            name, _, msgtype = entry.partition(":")
            if not name:
                raise SystemExit(f"recorder: topics entry {entry!r} has no topic name")
            wanted[self.resolve_topic_name(name)] = msgtype or None
        return wanted

    # -- subscriptions -----------------------------------------------------------------------------
    def _publishers_reliable(self, topic: str) -> tuple[bool, bool, list]:
        infos = self.get_publishers_info_by_topic(topic)
        rel = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        tl = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                 for i in infos)
        return rel, tl, infos

    def _subscribe(self, topic: str, msgtype: str) -> None:
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f"not recording {topic}: type {msgtype} is not installed")
            self._exclude.add(topic)
            return
        reliable, transient, _ = self._publishers_reliable(topic)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL if self._depth == 0 else HistoryPolicy.KEEP_LAST,
            depth=max(self._depth, 1),
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)
        old = self._topics.get(topic)
        t = old or _Topic(topic, msgtype, cls, reliable)
        t.reliable = reliable
        if old is not None and old.sub is not None:
            self._drain(old)
            self._io.destroy_subscription(old.sub)

        t.sub = self._io.create_subscription(cls, topic, _never_called, qos, raw=True)
        self._topics[topic] = t

    def _check_ready(self) -> None:
        """Latch ~/ready once every ready topic's subscription has a matched publisher."""
        subs = [self._topics.get(name) for name in self._ready_topics]
        if all(t is not None and t.sub.get_publisher_count() > 0 for t in subs):
            self._ready = True
            self._ready_pub.publish(Bool(data=True))
            self.get_logger().info(f"ready: matched the publishers of {', '.join(self._ready_topics)}")

    def _discover(self) -> None:
        """Subscribe to wanted topics as their types become known; adapt QoS to publishers."""
        if not self._ready:
            self._check_ready()
        graph = dict(self.get_topic_names_and_types())
        candidates = dict(self._wanted)
        if self._all:
            for name in graph:
                candidates.setdefault(name, None)
        for name, msgtype in candidates.items():
            if name in self._exclude:
                continue
            t = self._topics.get(name)
            if t is None:
                msgtype = msgtype or (graph.get(name) or [None])[0]
                if msgtype is not None:
                    self._subscribe(name, msgtype)
            elif t.reliable and not self._publishers_reliable(name)[0]:
                self.get_logger().info(f"{name}: a best-effort publisher appeared; "
                                       "re-subscribing best effort")
                self._subscribe(name, t.msgtype)

    def _drain(self, t: _Topic) -> int:
        """Write every message queued on ``t``'s subscription; returns how many."""
        count, handle, cls = 0, t.sub.handle, t.msg_class
        with handle:
            while (taken := handle.take_message(cls, True)) is not None:
                self._write(t, *taken)
                count += 1
        return count

    def run(self, executor, stop, poll_period_s: float | None = None) -> int:
        """Record until ``stop`` is set (SIGINT/SIGTERM) or the context shuts down; the exit code
        (1 after a write error such as a full disk, 0 otherwise)."""
        p = lambda name: float(self.get_parameter(name).value)
        poll = p("poll_period_s") if poll_period_s is None else poll_period_s
        periods = {"spin": 0.02, "discover": p("discovery_period_s"), "flush": p("flush_period_s"),
                   "status": p("status_period_s"), "snapshot": 0.05}
        due = dict.fromkeys(periods, 0.0)
        actions = {"spin": lambda: executor.spin_once(timeout_sec=0.0), "discover": self._discover,
                   "flush": self.bag.flush, "status": self._status, "snapshot": self._snapshot_step}
        try:
            while not stop.is_set() and rclpy.ok(context=self.context):
                taken = sum(self._drain(t) for t in list(self._topics.values()))
                now = time.monotonic()
                for name, period in periods.items():
                    if period > 0 and now >= due[name]:
                        if name != "snapshot" or self._snapshot_pending:
                            actions[name]()
                        due[name] = now + period
                if not taken:
                    time.sleep(poll)
        except OSError as exc:  # disk full, I/O error: stop writing, keep what is on disk (close())
            self._write_error = exc
            self.get_logger().error(cap_message(
                f"writing {self.bag.path} failed ({exc.strerror or exc}) after {self.bag.message_count} messages: "
                "recording stopped"))
            return 1
        return 0

    def _write(self, t: _Topic, data: bytes, info: dict) -> None:
        if t.channel is None:
            _, _, infos = self._publishers_reliable(t.name)
            t.channel = self.bag.add_topic(t.name, t.msgtype,
                                           qos=tuple(_qos_from_rclpy(i.qos_profile) for i in infos))
        seq = info["publication_sequence_number"]
        gid = info["publisher_gid"]["data"] if info.get("publisher_gid") else b""
        last = t.last_seq.get(gid)
        if last is None:  # first message of this publisher: 1..seq-1 went out before we matched
            if seq > 1:
                t.missed_at_start += seq - 1
                self.get_logger().warning(f"{t.name}: {seq - 1} messages of a publisher were sent "
                                          "before the recorder matched it")
        elif seq > last + 1:
            t.dropped += seq - last - 1
        t.last_seq[gid] = seq
        t.received += 1
        self.bag.write(t.channel, info["received_timestamp"], data, info["source_timestamp"], seq)

    # -- parameter snapshot ------------------------------------------------------------------------
    def _snapshot_step(self) -> None:
        """Advance every pending snapshot: wait for the services, list, get, write."""
        for node, state in list(self._snapshot_pending.items()):
            if state is None:
                client = AsyncParameterClient(self, node)
                self._snapshot_pending[node] = state = {"client": client, "future": None}
            if state["future"] is None:
                if state["client"].services_are_ready():
                    # the snapshot is logged at the time of this request, so every change
                    # logged after it (also one racing with the get) is applied on top of it
                    state["request_ns"] = time.time_ns()
                    state["future"] = state["client"].list_parameters([], 0)
                    state["stage"] = "list"
            elif state["future"].done():
                result = state["future"].result()
                if state["stage"] == "list":
                    state["names"] = list(result.result.names)
                    state["future"] = state["client"].get_parameters(state["names"])
                    state["stage"] = "get"
                else:
                    values = {n: parameter_value_to_python(v)
                              for n, v in zip(state["names"], result.values)}
                    self._write_snapshot(node, values, state["request_ns"])
                    del self._snapshot_pending[node]
        if self._snapshot_pending and time.monotonic() > self._snapshot_deadline:
            missing = ", ".join(self._snapshot_pending)
            self.get_logger().warning(f"no parameter snapshot of {missing}: node(s) not reachable")
            self.bag.custom_data["ifoadrc.snapshot_missing"] = missing
            self._snapshot_pending.clear()

    def _write_snapshot(self, node: str, values: dict, request_ns: int) -> None:
        if self._snapshot_topic_id is None:
            self._snapshot_topic_id = self.bag.add_topic(
                SNAPSHOT_TOPIC, "rcl_interfaces/msg/ParameterEvent",
                qos=(QosProfile(depth=len(values) or 1, durability="transient_local"),))
        self.bag.write(self._snapshot_topic_id, request_ns, encode_parameter_event(node, values, request_ns))
        self.get_logger().info(f"parameter snapshot of {node}: {len(values)} parameters")

    # -- reporting and closing ---------------------------------------------------------------------
    @property
    def dropped(self) -> int:
        return sum(t.dropped for t in self._topics.values())

    @property
    def received(self) -> dict[str, int]:
        """Messages written so far, per topic (resolved name)."""
        return {name: t.received for name, t in self._topics.items()}

    def _status(self) -> None:
        now, count = time.monotonic(), self.bag.message_count
        rate = (count - self._last_status[1]) / max(now - self._last_status[0], 1e-9)
        self._last_status = (now, count)
        self.get_logger().info(f"{count} messages ({rate:.0f}/s), {self.dropped} dropped, "
                               f"{self.bag.bytes_written / 1e6:.1f} MB")

    def _close_failed(self) -> str:
        """After a write error: close the file as it is and say what the disk kept (complete chunks,
        read back as ``ifoadrc bag repair`` would)."""
        try:
            self.bag.abort()
        except OSError:
            pass
        self._io.destroy_node()
        received = sum(t.received for t in self._topics.values())
        try:
            with open_bag(self.bag.path, tolerant=True) as bag:
                kept, chunks = bag.message_count, len(bag.contents.chunks)
        except BagError:
            kept, chunks = 0, 0
        exc = self._write_error
        return cap_message(f"recorder: writing {self.bag.path} failed ({exc.strerror or exc}): kept {kept} of "
                           f"{received} messages received, in {chunks} complete chunks; the bag is unfinished: "
                           f"free space, then 'ifoadrc bag repair {self.bag.path}' finishes it")

    def close(self) -> str:
        """Finalize the bag (idempotent) and destroy the hidden node; returns the summary."""
        if self._closed:
            return ""
        self._closed = True
        if self._write_error is not None:
            return self._close_failed()
        for t in self._topics.values():
            try:
                self._drain(t)  # whatever arrived before the shutdown
            except Exception:  # noqa: BLE001 - the context may already be shut down
                break
        if self._snapshot_pending:
            self.bag.custom_data["ifoadrc.snapshot_missing"] = ", ".join(self._snapshot_pending)
        missed = sum(t.missed_at_start for t in self._topics.values())
        for t in self._topics.values():
            self.bag.custom_data[f"ifoadrc.dropped.{t.name}"] = str(t.dropped)
            if t.missed_at_start:
                self.bag.custom_data[f"ifoadrc.missed_at_start.{t.name}"] = str(t.missed_at_start)
        self.bag.custom_data["ifoadrc.dropped"] = str(self.dropped)
        self.bag.custom_data["ifoadrc.missed_at_start"] = str(missed)
        try:
            self.bag.close()
        except OSError as exc:  # the disk filled while finishing
            self._write_error = exc
            return self._close_failed()
        self._io.destroy_node()
        counts = self.bag.topic_counts()
        return (f"recorder: wrote {self.bag.path}: {sum(counts.values())} messages on "
                f"{len(counts)} topics, {self.dropped} dropped, {missed} sent before the "
                "recorder matched their publisher")


SUMMARY = ("Record topics as received (raw CDR bytes, no re-encoding) into a rosbag2 MCAP bag, with a parameter "
           "snapshot of the stack's nodes; finalized on SIGINT/SIGTERM.")


def main(argv: list[str] | None = None) -> int:
    """``ros2 run ifoadrc_ros recorder [--ros-args -p output:=DIR ...]``; returns the exit code."""
    return run_bag_node(Recorder, lambda node, executor, stop: node.run(executor, stop), argv,
                        usage=("recorder", SUMMARY, RECORDER_SPECS))


if __name__ == "__main__":
    sys.exit(main())
