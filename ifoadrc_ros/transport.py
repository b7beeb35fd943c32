"""Transport of the loop topics: message classes, QoS, raw publishing, delivery flush (rclpy).

The topic names and types are in ``ifoadrc_ros.topics``.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from .topics import CLOCK, COMMAND, DIAGNOSTICS, ESTIMATES, JOINT_STATES, MEASUREMENT, SPEED_REF

__all__ = ["TOPIC_CLASS", "LOOP_QOS", "raw_publisher", "flush"]

#: topic -> rclpy message class.
TOPIC_CLASS = {MEASUREMENT: JointState, COMMAND: JointState, SPEED_REF: Float64, ESTIMATES: JointState,
               JOINT_STATES: JointState, CLOCK: Clock, DIAGNOSTICS: DiagnosticArray}

#: QoS of the loop topics: reliable, volatile, keep last 5000. Lockstep has one message in flight
#: between plant and controller; the depth is the backlog a slower extra subscriber (recorder,
#: test collector) may fall behind before a reliable writer overwrites what it has not acknowledged.
LOOP_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def raw_publisher(publisher):
    """The fastest ``send(data: bytes)`` of a publisher.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher

    Returns
    -------
    callable
        The rmw call itself (``publish_raw`` of the handle, without ``Publisher.publish``'s type
        dispatch and handle guard), else ``publisher.publish``. Only for nodes whose publishers
        outlive their executor's spin (all nodes of this package).
    """
    handle = getattr(publisher, "handle", None)
    send = getattr(handle, "publish_raw", None)
    return send if callable(send) else publisher.publish


def flush(publishers, timeout_s: float = 2.0) -> bool:
    """Wait until every subscriber acknowledged what ``publishers`` sent (reliable QoS).

    A node that exits right after its last message would otherwise take the unacknowledged tail
    with it (a recorder or a slow subscriber would miss it).

    Parameters
    ----------
    publishers : iterable of rclpy.publisher.Publisher
    timeout_s : float, optional
        Longest total wait in s.

    Returns
    -------
    bool
        True when every publisher was acknowledged in time.
    """
    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
    return ok
