"""Topics of the ROS stack: names, types and QoS (the contract between the nodes, the recorder,
the replay node and the README).

Relative names resolve in the stack's namespace (``ifoadrc stack --namespace NS``); ``/clock``
and ``/diagnostics`` are global as in every ROS system. Only standard message packages are used.

========================  ===========================  =========================================
topic                     type                         publisher -> subscribers
========================  ===========================  =========================================
``measurement``           sensor_msgs/msg/JointState   plant -> controller (every plant step)
``command``               sensor_msgs/msg/JointState   controller -> plant (one per measurement)
``speed_ref``             std_msgs/msg/Float64         user/experiment -> controller (r/min)
``estimates``             sensor_msgs/msg/JointState   controller (every speed-loop sample)
``/clock``                rosgraph_msgs/msg/Clock      plant (simulation time, 1 kHz)
``/diagnostics``          diagnostic_msgs/msg/         plant, controller (1 Hz summaries)
                          DiagnosticArray
========================  ===========================  =========================================

Field mappings (every JointState: ``name[i]`` names the quantity, ``position[i]`` holds its value
in the unit its name ends with; ``velocity`` and ``effort`` are empty):

* ``measurement``: ``header.stamp`` = sample time t_k = k·ts (simulation time), ``frame_id`` =
  plant kind (``pmsm`` / ``lti``); PMSM names ``angle_rad`` (encoder, cumulative mechanical
  angle), ``speed_rpm`` (speed feedback after the 1/(T_i s + 1) filter), ``speed_raw_rpm``
  (unfiltered), ``i_d_A``, ``i_q_A`` (measured dq currents); LTI name ``y``.
* ``command``: ``header.stamp`` = the stamp of the measurement it answers; names ``u_d_V``,
  ``u_q_V`` (dq voltage reference), or ``i_d_A``, ``i_q_A`` (ideal current loop), or ``u``
  (LTI actuator command).
* ``estimates``: stamp of the measurement; names ``z_1`` .. ``z_{n+1}``, ``f_hat``, ``q_hat``,
  ``u0``, ``u`` (speed-loop signals in the loop's per-unit speed scale; u = i_q* in A),
  ``i_q_ref_A`` (PMSM), ``speed_ref_rpm`` (reference used), ``param_seq`` (count of parameter
  sets applied so far), ``compute_us`` (wall time of the controller callback), ``period_us``
  (wall time since the previous measurement).
* ``/clock``: the simulated time of the latest measurement, at ``clock_rate_hz`` (plant).
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

__all__ = [
    "MEASUREMENT", "COMMAND", "SPEED_REF", "ESTIMATES", "CLOCK", "DIAGNOSTICS",
    "TOPIC_TYPES", "TOPIC_CLASS", "LOOP_QOS", "recorder_topics", "raw_publisher", "flush",
]

MEASUREMENT = "measurement"
COMMAND = "command"
SPEED_REF = "speed_ref"
ESTIMATES = "estimates"
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"

#: topic -> ``pkg/msg/Type`` (the form the recorder's ``topics`` parameter takes).
TOPIC_TYPES: dict[str, str] = {
    MEASUREMENT: "sensor_msgs/msg/JointState",
    COMMAND: "sensor_msgs/msg/JointState",
    SPEED_REF: "std_msgs/msg/Float64",
    ESTIMATES: "sensor_msgs/msg/JointState",
    CLOCK: "rosgraph_msgs/msg/Clock",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

#: topic -> rclpy message class.
TOPIC_CLASS = {MEASUREMENT: JointState, COMMAND: JointState, SPEED_REF: Float64, ESTIMATES: JointState,
               CLOCK: Clock, DIAGNOSTICS: DiagnosticArray}

#: QoS of the loop topics: reliable, volatile, keep last 5000. Lockstep has one message in flight
#: between plant and controller; the depth is the backlog a slower extra subscriber (recorder,
#: test collector) may fall behind before a reliable writer overwrites what it has not acknowledged.
LOOP_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def recorder_topics(namespace: str = "") -> list[str]:
    """``name:pkg/msg/Type`` entries of every stack topic, resolved in ``namespace``."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    out = []
    for name, msgtype in TOPIC_TYPES.items():
        full = name if name.startswith("/") else f"{ns}/{name}"
        out.append(f"{full}:{msgtype}")
    return out


def raw_publisher(publisher):
    """``send(data: bytes)`` for a publisher: the rmw call itself, without ``Publisher.publish``'s
    type dispatch and handle guard (about 10 µs per message here, 3.5 messages per lockstep tick).
    Only for nodes whose publishers outlive their executor's spin (all nodes of this package)."""
    handle = getattr(publisher, "handle", None)
    send = getattr(handle, "publish_raw", None)
    return send if callable(send) else publisher.publish


def flush(publishers, timeout_s: float = 2.0) -> bool:
    """Wait until every subscriber acknowledged what ``publishers`` sent (reliable QoS), at most
    ``timeout_s`` in total: a node that exits right after its last message would otherwise take
    the unacknowledged tail with it (a recorder or a slow subscriber would miss it)."""
    import time

    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
    return ok
