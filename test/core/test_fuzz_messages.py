"""Fuzzing the measurement-message boundary without rclpy (hypothesis; settings in fuzz_helpers).

* ``parse_joint_state`` on arbitrary bytes and on damaged valid messages: a result or a
  ``ValueError`` (the controller's ``_decode`` turns it into "unreadable message"), nothing else.
* Any JointState serialized by rosbags (an independent CDR implementation) decodes to the same
  fields; ``JointStateCodec`` bytes equal rosbags' bytes and decode back exactly (NaN included).
* ``JointStateCodec.decode`` on damaged bytes: None or a sample of its own length.
* ``input_guard.bad_values`` calls a sample good exactly when names match, lengths match and every
  value is finite and at most ``MAX_MAGNITUDE`` in magnitude.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from bag_messages import TS, T
from fuzz_helpers import fuzz
from ifoadrc_ros._hosts import PMSM_MEASUREMENT
from ifoadrc_ros.cdr import ENCAPSULATION, JointStateCodec, parse_joint_state
from ifoadrc_ros.input_guard import MAX_MAGNITUDE, bad_values

NAMES = st.lists(st.text(max_size=12), max_size=6)
DOUBLES = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _rosbags(sec: int, nsec: int, frame: str, names, position, velocity, effort) -> bytes:
    msg = T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame),
        name=list(names), position=np.array(position, dtype=np.float64), velocity=np.array(velocity, dtype=np.float64),
        effort=np.array(effort, dtype=np.float64))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def _same(a, b) -> bool:
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


@fuzz(400)
@given(st.one_of(st.binary(max_size=300), st.binary(max_size=300).map(lambda b: ENCAPSULATION + b)))
def test_arbitrary_bytes_parse_or_raise_value_error(data):
    try:
        out = parse_joint_state(data)
    except ValueError:
        return
    assert len(out) == 7 and all(isinstance(n, str) for n in out[3])


@st.composite
def messages(draw):
    sec = draw(st.integers(-2**31, 2**31 - 1))
    nsec = draw(st.integers(0, 2**32 - 1))
    frame = draw(st.text(max_size=10))
    names = draw(NAMES)
    pos, vel, eff = (draw(st.lists(DOUBLES, max_size=6)) for _ in range(3))
    return sec, nsec, frame, names, pos, vel, eff


@fuzz(200)
@given(messages())
def test_every_rosbags_joint_state_decodes_to_its_fields(msg):
    sec, nsec, frame, names, pos, vel, eff = parse_joint_state(_rosbags(*msg))
    assert (sec, nsec, frame, names) == msg[:4]
    assert _same(pos, msg[4]) and _same(vel, msg[5]) and _same(eff, msg[6])


@fuzz(300)
@given(messages(), st.data())
def test_damaged_messages_parse_or_raise_value_error(msg, data):
    raw = bytearray(_rosbags(*msg))
    kind = data.draw(st.sampled_from(["cut", "flip", "overwrite", "append"]))
    if kind == "cut":
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    elif kind == "flip":
        for i in data.draw(st.lists(st.integers(0, len(raw) - 1), min_size=1, max_size=4)):
            raw[i] ^= data.draw(st.integers(1, 255))
    elif kind == "overwrite":
        at = data.draw(st.integers(0, len(raw) - 1))
        raw[at:at + 4] = data.draw(st.binary(min_size=4, max_size=4))
    else:
        raw += data.draw(st.binary(min_size=1, max_size=20))
    try:
        parse_joint_state(bytes(raw))
    except ValueError:
        pass


@fuzz(300)
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1), st.text(max_size=8), NAMES, st.data())
def test_codec_bytes_equal_rosbags_and_decode_back(sec, nsec, frame, names, data):
    values = data.draw(st.lists(DOUBLES, min_size=len(names), max_size=len(names)))
    codec = JointStateCodec(names, frame)
    raw = codec.encode(sec, nsec, values)
    assert raw == _rosbags(sec, nsec, frame, names, values, [], [])
    got = codec.decode(raw)
    assert got is not None and got[:2] == (sec, nsec) and _same(got[2], values)
    p = parse_joint_state(raw)
    assert p[2:4] == (frame, list(names)) and _same(p[4], values)


@fuzz(300)
@given(st.lists(DOUBLES, min_size=5, max_size=5), st.data())
def test_codec_decodes_damaged_bytes_to_none_or_its_own_length(values, data):
    codec = JointStateCodec(PMSM_MEASUREMENT, "pmsm")
    raw = bytearray(codec.encode(1, 2, values))
    for i in data.draw(st.lists(st.integers(0, len(raw) - 1), min_size=1, max_size=3)):
        raw[i] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    got = codec.decode(bytes(raw))
    assert got is None or len(got[2]) == len(PMSM_MEASUREMENT)


@fuzz(400)
@given(NAMES, st.lists(DOUBLES | st.sampled_from([1e12, -1e12, 1.0000001e12, 1e300]), max_size=6), st.sampled_from([PMSM_MEASUREMENT, ("y",)]))
def test_bad_values_is_empty_exactly_for_a_usable_sample(names, values, expected):
    reason = bad_values(expected, names, values)
    usable = (tuple(names) == tuple(expected) and len(values) == len(expected)
              and all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in values))
    assert (reason == "") == usable
    assert "\n" not in reason


def test_empty_layout_round_trips():
    """No names: no doubles and no padding after the count (the edge of the layout the strategies hit)."""
    raw = JointStateCodec((), "").encode(0, 0, ())
    assert raw == _rosbags(0, 0, "", [], [], [], []) and parse_joint_state(raw)[3:5] == ([], [])
