"""Parameters of the bag nodes ``recorder`` and ``replay`` (free of rclpy).

Every parameter of both nodes is read-only: set it with ``-p`` or ``--params-file``.
"""
from __future__ import annotations

from .parameters import Spec
from .topics import TOPIC_TYPES

__all__ = ["RECORDER_SPECS", "REPLAY_SPECS", "DEFAULT_TOPICS", "DEFAULT_SNAPSHOT_NODES", "CLOCK_MODES"]

#: recorded by default: the stack's topics with their types (relative names resolve in the
#: recorder's namespace), so they are subscribed before the plant publishes
DEFAULT_TOPICS = tuple(f"{name}:{msgtype}" for name, msgtype in TOPIC_TYPES.items())
DEFAULT_SNAPSHOT_NODES = ("plant", "controller")
#: sources of the replay's ``/clock``
CLOCK_MODES = ("auto", "recorded", "generated", "none")

RECORDER_SPECS: tuple[Spec, ...] = (
    Spec("output", "", "bag directory to create (default bags/ifoadrc_<date-time>)", read_only=True),
    Spec("topics", list(DEFAULT_TOPICS), "topics to record: 'name' (type from the graph) or 'name:pkg/msg/Type' "
         "(subscribed at once); relative names use the node's namespace", read_only=True),
    Spec("all_topics", False, "also record every other topic that appears on the graph", read_only=True),
    Spec("parameter_events", True, "also record /parameter_events (with the start snapshot, the parameter "
         "history of the run)", read_only=True),
    Spec("exclude", ["/rosout"], "topics never recorded", read_only=True),
    Spec("snapshot_nodes", list(DEFAULT_SNAPSHOT_NODES), "nodes whose parameters are snapshotted at start "
         "(relative names use the namespace)", read_only=True),
    Spec("snapshot_timeout_s", 10.0, "give up the snapshot of a node not up after this", "s", 0.0, 3600.0,
         read_only=True),
    Spec("compression", "zstd", "MCAP chunk compression: zstd, lz4 or none", read_only=True),
    Spec("compression_level", 3, "zstd 1..22 / lz4 0..16", "", 0, 22, read_only=True),
    Spec("chunk_size_bytes", 1 << 20, "uncompressed size that closes a chunk", "bytes", 1024, 1 << 30,
         read_only=True),
    Spec("flush_period_s", 1.0, "longest time a message waits in the open chunk: the loss bound after SIGKILL",
         "s", 0.01, 3600.0, read_only=True),
    Spec("queue_depth", 0, "subscription history: 0 = KEEP_ALL (no drop while memory lasts), n = KEEP_LAST n",
         "", 0, 1 << 20, read_only=True),
    Spec("discovery_period_s", 0.2, "graph polling period for topic discovery", "s", 0.01, 60.0, read_only=True),
    Spec("ready_topics", ["measurement", "command", "estimates", "/clock"], "~/ready (latched std_msgs/Bool) "
         "turns true once each of these has a matched publisher: a lockstep plant can wait for it so nothing is "
         "sent before we match", read_only=True),
    Spec("status_period_s", 5.0, "period of the progress log line; 0 = none", "s", 0.0, 3600.0, read_only=True),
    Spec("poll_period_s", 0.001, "sleep of the take loop when no message is queued", "s", 1e-5, 1.0,
         read_only=True),
)

REPLAY_SPECS: tuple[Spec, ...] = (
    Spec("bag", "", "bag directory (or .mcap file) to play", read_only=True),
    Spec("topics", [""], "topics to publish (default: every recorded topic)", read_only=True),
    Spec("rate", 1.0, "playback speed factor (2 = twice as fast)", "", 1e-3, 1e3, read_only=True),
    Spec("fast", False, "publish as fast as possible, ignoring the recorded timing", read_only=True),
    Spec("start_offset_s", 0.0, "start this far into the bag", "s", 0.0, 1e7, read_only=True),
    Spec("loop", False, "start again at the end (until stopped)", read_only=True),
    Spec("clock", "auto", "/clock source: auto (recorded if present, else generated), recorded, generated, none",
         choices=CLOCK_MODES, read_only=True),
    Spec("clock_rate_hz", 100.0, "rate of a generated /clock", "Hz", 0.1, 1e4, read_only=True),
    Spec("start_delay_s", 0.5, "wait after creating publishers, for subscribers to match", "s", 0.0, 60.0,
         read_only=True),
    Spec("wait_for_subscribers", 0, "before starting, also wait (up to 30 s) until every publisher has this many "
         "subscribers", "", 0, 1000, read_only=True),
    Spec("queue_depth", 1000, "publisher history depth", "", 1, 1 << 20, read_only=True),
    Spec("exit_when_done", True, "exit after the last message (else keep the node up)", read_only=True),
)
