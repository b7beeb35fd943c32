"""The hand-rolled CDR of the loop messages against rclpy's and rosbags' (de)serializers."""
from __future__ import annotations

import struct

import pytest

pytest.importorskip("rclpy")

from ifoadrc_ros.cdr import JointStateCodec, decode_clock, encode_clock, parse_joint_state  # noqa: E402

CASES = [
    (("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A"), "pmsm"),
    (("u_d_V", "u_q_V"), ""),
    (("y",), "lti"),
    ((), "x"),
    (("a", "bb", "ccc", "dddd"), "abcdefg"),
]


@pytest.mark.parametrize("names,frame", CASES)
def test_joint_state_bytes_are_what_rclpy_reads(names, frame):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    values = [1.5 * i - 0.25 for i in range(len(names))]
    c = JointStateCodec(names, frame)
    data = c.encode(1234, 62500, values)
    assert len(data) == c.size
    m = deserialize_message(data, JointState)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (1234, 62500, frame)
    assert list(m.name) == list(names) and list(m.position) == values
    assert len(m.velocity) == 0 and len(m.effort) == 0
    assert c.decode(data) == (1234, 62500, tuple(values))
    assert parse_joint_state(data) == (1234, 62500, frame, list(names), values, [], [])
    # same bytes as rclpy's serializer up to its stray trailing bytes and padding garbage
    ref = JointState(name=list(names), position=values)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = 1234, 62500, frame
    assert deserialize_message(serialize_message(ref), JointState) == m


@pytest.mark.parametrize("names,frame", CASES)
def test_joint_state_bytes_are_what_rosbags_reads(names, frame):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.LATEST)
    data = JointStateCodec(names, frame).encode(7, 8, [float(i) for i in range(len(names))])
    msg = store.deserialize_cdr(data, "sensor_msgs/msg/JointState")
    assert list(msg.name) == list(names) and list(msg.position) == [float(i) for i in range(len(names))]
    assert store.serialize_cdr(msg, "sensor_msgs/msg/JointState") == data  # exact, zero padding


def test_decode_rejects_other_layouts():
    a = JointStateCodec(("u_d_V", "u_q_V"))
    b = JointStateCodec(("i_d_A", "i_q_A"))
    assert b.decode(a.encode(0, 0, (1.0, 2.0))) is None
    assert JointStateCodec(("u",)).decode(a.encode(0, 0, (1.0, 2.0))) is None
    with pytest.raises(ValueError):
        parse_joint_state(b"\x00\x01\x00\x00" + struct.pack("<iII", 0, 0, 99))  # truncated frame_id


def test_clock():
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    data = encode_clock(12, 345)
    m = deserialize_message(data, Clock)
    assert (m.clock.sec, m.clock.nanosec) == (12, 345) and decode_clock(data) == (12, 345)
