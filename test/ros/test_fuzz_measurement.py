"""Fuzzing the controller's measurement input (hypothesis; settings in fuzz_helpers): in-process
``ControllerNode`` (plant=pmsm and plant=lti), messages given straight to ``_on_measurement``.

A run is a sequence of messages: good samples at the next tick, the plant's layout with any
values (NaN, inf, huge, negative zero), other names or lengths, other frames, stamps repeated or
going back, random bytes and damaged good bytes. The plant's own messages move on by one tick
(a skipped tick at start-up is the documented lockstep period-mismatch stop, not fuzzed here). After every message: the node is not stopping,
every state and estimate of the controller is finite, every answer is a well-formed command with
finite values, and a good sample after any sequence is answered with a finite command.
"""
from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from fuzz_helpers import fuzz

pytest.importorskip("rclpy")

_NS = 1_000_000_000
VALUES = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: a good PMSM measurement (angle, speed, raw speed, i_d, i_q) and LTI output
GOOD = {"pmsm": (0.0, 100.0, 100.0, 0.0, 0.5), "lti": (0.2,)}


@st.composite
def message(draw, n: int):
    """(kind, tick step, payload) of one message for a plant with ``n`` measured values."""
    kind = draw(st.sampled_from(["good", "good", "values", "names", "frame", "bytes", "damaged", "stamp"]))
    # ticks from the previous message: the plant's own messages (good, values, frame) move on by one or
    # repeat (a retransmission); a "stamp" message repeats or goes back (a restarted plant); foreign and
    # unreadable messages carry the current tick and do not move the plant's clock
    step = draw({"good": st.just(1), "frame": st.just(1), "values": st.sampled_from([1, 1, 0]),
                 "stamp": st.sampled_from([0, -1, -5])}.get(kind, st.just(0)))
    if kind == "values":
        return kind, step, tuple(draw(st.lists(VALUES | st.sampled_from([1e300, -1e300, 1e30, -0.0]),
                                               min_size=n, max_size=n)))
    if kind == "names":
        names = draw(st.lists(st.text(max_size=6), max_size=6))
        return kind, step, (tuple(names), tuple(draw(st.lists(VALUES, min_size=len(names), max_size=len(names)))))
    if kind == "frame":
        return kind, step, draw(st.text(max_size=8))
    if kind in ("bytes", "damaged"):
        return kind, step, (draw(st.binary(max_size=120)), draw(st.integers(0, 10**6)))
    return kind, step, None


def _bytes(node, kind: str, k: int, payload, good) -> bytes:
    from ifoadrc_ros.cdr import ENCAPSULATION, JointStateCodec

    names, frame = node.host.in_names, node.host.frame
    stamp = max(k, 0) * round(_NS / 16000.0 if node._values["plant"] == "pmsm" else _NS / 8000.0)
    sec, nsec = stamp // _NS, stamp % _NS
    if kind == "values":
        return JointStateCodec(names, frame).encode(sec, nsec, payload)
    if kind == "names":
        return JointStateCodec(payload[0], frame).encode(sec, nsec, payload[1])
    if kind == "frame":
        return JointStateCodec(names, payload).encode(sec, nsec, good)
    if kind == "bytes":
        return ENCAPSULATION + payload[0]
    if kind == "damaged":
        raw = bytearray(JointStateCodec(names, frame).encode(sec, nsec, good))
        at = payload[1] % len(raw)
        raw[at:at + len(payload[0]) % 9] = payload[0][:8]
        return bytes(raw)
    return JointStateCodec(names, frame).encode(sec, nsec, good)


def _finite_state(node) -> bool:
    _, values = node.host.estimates()
    return all(math.isfinite(v) for v in values)


def _run(plant: str, msgs) -> None:
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.cdr import parse_joint_state
    from ifoadrc_ros.controller import ControllerNode

    over = [Parameter("plant", value=plant)] + ([Parameter("rate_hz", value=8000.0)] if plant == "lti" else [])
    node = ControllerNode(Future(), parameter_overrides=over + [Parameter("measurement.max_bad_samples", value=4)])
    replies: list[bytes] = []
    node._send_cmd = replies.append
    good = GOOD[plant]
    try:
        k = 10
        for kind, step, payload in list(msgs) + [("good", 1, None)]:
            k = max(1, k + step)
            node._on_measurement(_bytes(node, kind, k, payload, good))
            assert not node._stop.done(), (kind, step, payload)
            assert _finite_state(node), (kind, step, payload, node.host.estimates())
            for r in replies:
                cmd = parse_joint_state(r)[4]
                assert len(cmd) == len(node.host.out_names) and all(map(math.isfinite, cmd)), (kind, payload, cmd)
            replies.clear()
        assert node._last_good is None or all(map(math.isfinite, node._last_good))
    finally:
        node.destroy_node()


@fuzz(25)
@given(st.lists(message(5), min_size=1, max_size=25))
def test_no_measurement_sequence_stops_the_pmsm_controller_or_makes_it_nan(rclpy_ready, msgs):
    _run("pmsm", msgs)


@fuzz(20)
@given(st.lists(message(1), min_size=1, max_size=25))
def test_no_measurement_sequence_stops_the_lti_controller_or_makes_it_nan(rclpy_ready, msgs):
    _run("lti", msgs)


def test_found_by_fuzzing_a_huge_finite_value_is_dropped_and_a_stray_stamp_does_not_stop(rclpy_ready):
    """Two inputs the fuzzing found: y = 1.5e299 (finite) overflowed the LTI observer to inf/NaN; a
    message of the plant's layout with a damaged stamp (1 s ahead) among the first measurements
    stopped a lockstep controller as a period mismatch."""
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.cdr import JointStateCodec, parse_joint_state
    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future(), parameter_overrides=[Parameter("plant", value="lti"),
                                                        Parameter("rate_hz", value=8000.0)])
    replies: list[bytes] = []
    node._send_cmd = replies.append
    codec, ts_ns = JointStateCodec(("y",), "lti"), 125_000
    try:
        node._on_measurement(codec.encode(0, 10 * ts_ns, (0.2,)))
        node._on_measurement(codec.encode(1, 11 * ts_ns, (0.2,)))  # stray: 1 s ahead
        node._on_measurement(codec.encode(0, 11 * ts_ns, (0.2,)))  # the plant again (time went back)
        node._on_measurement(codec.encode(0, 12 * ts_ns, (1.5e299,)))
        node._on_measurement(codec.encode(0, 13 * ts_ns, (0.2,)))
        assert not node._stop.done() and _finite_state(node)
        assert node._guard.total == 1 and "out of range" in node._guard.last_reason
        assert all(math.isfinite(parse_joint_state(r)[4][0]) for r in replies) and len(replies) == 5
    finally:
        node.destroy_node()
