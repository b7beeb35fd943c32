"""Topics of the ROS stack: names, types and QoS (the contract between the nodes, the recorder,
the replay node and the documentation).

Free of rclpy (the message classes, QoS and fast publishing are in ``ifoadrc_ros.transport``).
Relative names resolve in the stack's namespace (``ifoadrc stack --namespace NS``); ``/clock``
and ``/diagnostics`` are global as in every ROS system, except that a namespaced stack remaps
``/clock`` to ``/NS/clock`` (:func:`stack_clock`: two stacks on one domain must not share a clock);
the ``/diagnostics`` status names carry each node's fully qualified name (``/NS/plant: plant``).
Only standard message packages are used.

========================  ===========================  =========================================
topic                     type                         publisher -> subscribers
========================  ===========================  =========================================
``measurement``           sensor_msgs/msg/JointState   plant -> controller (every plant step)
``command``               sensor_msgs/msg/JointState   controller -> plant (one per measurement)
``speed_ref``             std_msgs/msg/Float64         user/experiment -> controller (r/min)
``estimates``             sensor_msgs/msg/JointState   controller (every speed-loop sample)
``joint_states``          sensor_msgs/msg/JointState   plant (``joint_states.rate_hz``, 100 Hz)
``/clock``                rosgraph_msgs/msg/Clock      plant (simulation time, 1 kHz)
``/diagnostics``          diagnostic_msgs/msg/         plant, controller (1 Hz summaries)
                          DiagnosticArray
========================  ===========================  =========================================

Field mappings (every loop JointState: ``name[i]`` names the quantity, ``position[i]`` holds its value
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
* ``joint_states``: the standard joint topic (``ifoadrc_ros.joint_states``), the one JointState
  here whose fields mean what the message definition says: stamp t_k of a measurement,
  ``frame_id`` = plant kind, ``name`` = [``joint_states.joint_name``]; PMSM ``position`` true
  cumulative mechanical angle (rad), ``velocity`` true mechanical speed (rad/s), ``effort``
  electromagnetic torque (N·m); LTI ``position`` y, ``velocity`` dy/dt, ``effort`` NaN.
* ``/clock``: the simulated time of the latest measurement, at ``clock_rate_hz`` (plant).
"""
from __future__ import annotations

__all__ = [
    "MEASUREMENT", "COMMAND", "SPEED_REF", "ESTIMATES", "JOINT_STATES", "CLOCK", "DIAGNOSTICS",
    "TOPIC_TYPES", "recorder_topics", "stack_clock",
]

MEASUREMENT = "measurement"
COMMAND = "command"
SPEED_REF = "speed_ref"
ESTIMATES = "estimates"
JOINT_STATES = "joint_states"
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"

#: topic -> ``pkg/msg/Type`` (the form the recorder's ``topics`` parameter takes).
TOPIC_TYPES: dict[str, str] = {
    MEASUREMENT: "sensor_msgs/msg/JointState",
    COMMAND: "sensor_msgs/msg/JointState",
    SPEED_REF: "std_msgs/msg/Float64",
    ESTIMATES: "sensor_msgs/msg/JointState",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    CLOCK: "rosgraph_msgs/msg/Clock",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}


def stack_clock(namespace: str = "") -> str:
    """The clock topic of a stack: ``/clock``, or ``/NS/clock`` in namespace ``NS``.

    Parameters
    ----------
    namespace : str, optional
        Namespace of the stack (leading / trailing ``/`` optional).

    Returns
    -------
    str
    """
    ns = namespace.strip("/")
    return f"/{ns}{CLOCK}" if ns else CLOCK


def recorder_topics(namespace: str = "") -> list[str]:
    """The recorder's ``topics`` entries for a stack.

    Parameters
    ----------
    namespace : str, optional
        Namespace of the stack (relative topic names resolve in it).

    Returns
    -------
    list of str
        ``name:pkg/msg/Type`` of every stack topic (the clock as :func:`stack_clock`).
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    out = []
    for name, msgtype in TOPIC_TYPES.items():
        full = stack_clock(ns) if name == CLOCK else name if name.startswith("/") else f"{ns}/{name}"
        out.append(f"{full}:{msgtype}")
    return out
