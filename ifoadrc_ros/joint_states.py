"""``joint_states`` of the plant node: the motor shaft as a ros2_control ``joint_state_broadcaster``
publishes a joint, so any ROS tool (rqt_plot, PlotJuggler, robot_state_publisher) reads the motor.

One ``sensor_msgs/msg/JointState`` per N plant steps (``joint_states.rate_hz``, rules in
``ifoadrc_ros.plant_params``), on the relative topic ``joint_states`` (namespaces apply),
stamped with the plant time t_k of the step (the stamp of the ``measurement`` of that step),
``frame_id`` = plant kind, one joint named ``joint_states.joint_name``:

* PMSM: ``position`` true cumulative mechanical angle (rad), ``velocity`` true mechanical speed
  (rad/s; the r/min of the paper divided by 30/pi), ``effort`` electromagnetic torque T_e (N·m).
* LTI plant: ``position`` y, ``velocity`` dy/dt (the plant's own units), ``effort`` NaN (no torque
  in the model; NaN is what the broadcaster sends for a missing interface).

The message is built only on the decimated steps; the others cost one integer modulo of the
stamp (a step is due when its stamp k·ts is a multiple of N·ts, i.e. when k is a multiple of N).
"""
from __future__ import annotations

from typing import Any, Mapping

from sensor_msgs.msg import JointState

from . import topics
from .plant_params import joint_states_every, joint_states_reason

__all__ = ["JointStatePublisher", "QOS_DEPTH"]

#: history depth of the publisher (reliable, volatile: rclcpp's SystemDefaultsQoS, as the broadcaster)
QOS_DEPTH = 10


class JointStatePublisher:
    """Publishes the plant host's ``joint()`` on ``joint_states`` every N-th plant step.

    Parameters
    ----------
    node : rclpy.node.Node
        Creates the publisher.
    host : PMSMPlantHost or LTIPlantHost
        ``frame`` and ``joint() -> (position, velocity, effort)``.
    values : mapping of str to Any
        The plant node's parameter values (``rate_hz``, ``joint_states.*``): ``ValueError`` with
        the reason of ``plant_params.joint_states_reason`` when they are refused.
    ts_ns : int
        The plant period in ns (``PlantTiming.ts_ns``: the stamps are k·ts_ns).
    """

    def __init__(self, node, host, values: Mapping[str, Any], ts_ns: int) -> None:
        reason = joint_states_reason(values)
        if reason:
            raise ValueError(reason)
        self.host = host
        self.ts_ns = int(ts_ns)
        self.publisher = node.create_publisher(JointState, topics.JOINT_STATES, QOS_DEPTH)
        self._msg = JointState(name=[values["joint_states.joint_name"]])
        self._msg.header.frame_id = host.frame
        self.every = self._period_ns = 0
        self.configure(values)

    def configure(self, values: Mapping[str, Any]) -> None:
        """Take the (accepted) rate: from the next plant step on, every N-th step (0: off)."""
        self.every = joint_states_every(float(values["rate_hz"]), float(values["joint_states.rate_hz"]))
        self._period_ns = self.every * self.ts_ns

    def step(self, sec: int, nanosec: int) -> None:
        """Called with the stamp of every measurement: publish when the step k is a multiple of N."""
        period = self._period_ns
        if period and (sec * 1_000_000_000 + nanosec) % period == 0:
            self.publish(sec, nanosec)

    def publish(self, sec: int, nanosec: int) -> None:
        """Publish the present joint state stamped ``sec.nanosec``."""
        msg = self._msg
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = nanosec
        position, velocity, effort = self.host.joint()
        msg.position = [position]
        msg.velocity = [velocity]
        msg.effort = [effort]
        self.publisher.publish(msg)
