"""Bad loop messages at the node boundary (hardening): an unreadable, misnamed, mis-sized or
non-finite measurement or command is dropped and counted, never enters a controller or plant
state, and never ends the loop; consecutive bad measurements lead to the safe output. (Another
publisher on ``measurement`` is refused as a name collision, ``_collision``.)"""
from __future__ import annotations

import math
import subprocess
import threading
import time

import pytest

from ros_helpers import node_cmd

pytest.importorskip("rclpy")

_NS = 1_000_000_000
TS_NS = 62_500  # 16 kHz


def test_guard_counts_rate_limits_and_goes_safe_after_the_limit():
    from ifoadrc_ros.input_guard import InputGuard, bad_values

    assert bad_values(("a", "b"), ("a", "b"), (1.0, 2.0)) == ""
    assert "b=nan is not finite" in bad_values(("a", "b"), ("a", "b"), (1.0, math.nan))
    assert "names ['x'] instead of ['a']" in bad_values(("a",), ("x",), (1.0,))
    assert "1 values for the 2 names" in bad_values(("a", "b"), ("a", "b"), (1.0,))
    now = [0.0]
    g = InputGuard("measurement", 3, clock=lambda: now[0])
    first = g.bad("r1")
    assert first.log.startswith("dropped a bad measurement sample: r1") and not first.safe
    assert g.bad("r2").log == ""  # within the log interval: suppressed
    third = g.bad("r3")
    assert third.safe and "3 consecutive bad measurement samples (last: r3)" in third.log
    now[0] = 5.0
    later = g.bad("r4")
    assert later.safe and "(1 more since the last report); 4 so far" in later.log
    vals, warn = g.status()
    assert vals == {"bad_measurement": 4, "bad_measurement_consecutive": 4} and "safe output commanded" in warn
    assert g.good() == "measurement is good again: control resumes" and not g.safe and g.good() == ""
    assert "last good sample held" in g.status()[1]


def _measurement(k: int, values, names=None, frame="pmsm") -> bytes:
    from ifoadrc_ros._hosts import PMSM_MEASUREMENT
    from ifoadrc_ros.cdr import JointStateCodec

    stamp = k * TS_NS
    return JointStateCodec(names or PMSM_MEASUREMENT, frame).encode(stamp // _NS, stamp % _NS, values)


def _servo_state_finite(node) -> bool:
    names, values = node.host.estimates()
    return all(math.isfinite(v) for v in values)


def test_controller_holds_the_last_good_sample_and_goes_safe(rclpy_ready):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.cdr import parse_joint_state
    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future(), parameter_overrides=[Parameter("measurement.max_bad_samples", value=6)])
    replies: list[bytes] = []
    node._send_cmd = replies.append
    good = (0.0, 100.0, 100.0, 0.0, 0.5)
    try:
        node._on_measurement(_measurement(1, good))
        assert len(replies) == 1
        node._on_measurement(_measurement(2, good[:4] + (math.nan,)))  # NaN current
        node._on_measurement(b"\x00\x01\x00\x00garbage")  # unreadable: no stamp, no answer
        node._on_measurement(_measurement(3, good[:2], names=("angle_rad", "speed_rpm")))  # not this plant's
        assert len(replies) == 2 and not node._stop.done()
        node._on_measurement(_measurement(3, (math.nan,) * 5))
        assert len(replies) == 3 and _servo_state_finite(node)
        node._on_measurement(_measurement(3, (math.nan,) * 5))  # retransmitted: the same answer
        assert len(replies) == 4 and replies[3] == replies[2] and node._guard.total == 5
        replies.pop()
        held = [parse_joint_state(r)[4] for r in replies[1:]]
        assert all(all(math.isfinite(v) for v in cmd) and any(v != 0.0 for v in cmd) for cmd in held)
        assert node._guard.consecutive == 5 and not node._guard.safe
        node._on_measurement(_measurement(4, (math.inf,) * 5))  # the limit is reached: safe output
        assert parse_joint_state(replies[-1])[4] == [0.0, 0.0]
        node._on_measurement(_measurement(5, good))  # good again: control resumes
        assert not node._guard.safe and any(v != 0.0 for v in parse_joint_state(replies[-1])[4])
        assert len(replies) == 5 and _servo_state_finite(node)
        node._on_measurement(_measurement(2, (math.nan,) * 5))  # bad and old: dropped, no reset
        assert len(replies) == 5 and node.host.tick > 0 and not node._stop.done()
        vals, warn = node._guard.status()
        assert vals["bad_measurement"] == 7 and "7 bad measurement samples dropped" in warn
    finally:
        node.destroy_node()


def test_plant_never_applies_a_non_finite_command(rclpy_ready):
    from rclpy.task import Future

    from ifoadrc_ros.cdr import JointStateCodec
    from ifoadrc_ros.plant import PlantNode

    node = PlantNode(Future())
    try:
        before = node.counts["stale_commands"]
        codec = JointStateCodec(("u_d_V", "u_q_V"))
        node._on_command(codec.encode(0, 0, (0.0, math.nan)))
        node._on_command(codec.encode(0, 0, (math.inf, 1.0)))
        node._on_command(b"\x00\x01\x00\x00xx")
        assert node.counts["stale_commands"] == before + 3 and node._guard.total == 3
        node.timing.apply_pending()
        assert node.timing.last_command is None  # nothing applied
        node._on_command(codec.encode(0, 0, (0.0, 1.0)))  # a good one is taken
        assert node._guard.total == 3 and all(math.isfinite(x) for x in node.host.measure())
        assert "3 bad command samples dropped" in node._guard.status()[1]
    finally:
        node.destroy_node()


def test_a_foreign_publisher_on_measurement_is_dropped_and_refuses_the_plant(ros_procs, tmp_path):
    """A second node floods ``measurement`` with misnamed and NaN messages: the controller drops
    every one (no step fails, no traceback, it keeps running) and, since another publisher on
    ``measurement`` is another plant on these topics (``_collision``), a plant started next, the
    newcomer, is refused in one line naming the intruder."""
    import rclpy
    from sensor_msgs.msg import JointState

    from ifoadrc_ros._collision import EXIT_REFUSED
    from ifoadrc_ros._watchdog import FAULT_EXIT_CODE

    rclpy.init(args=[])
    done = threading.Event()
    log = tmp_path / "controller.log"
    th = None
    try:
        node = rclpy.create_node("intruder")
        pub = node.create_publisher(JointState, "measurement", 10)

        def flood() -> None:
            k = 0
            while not done.is_set():
                k += 1
                bad = JointState(name=["speed"], position=[math.nan])
                bad.header.stamp.sec = 10_000 + k  # far ahead: a bad sample with a new stamp
                pub.publish(bad)
                time.sleep(0.01)

        th = threading.Thread(target=flood, daemon=True)
        th.start()
        with open(log, "w") as out:
            ctrl = ros_procs.start("controller", node_cmd("controller"), stderr=out)
        deadline = time.monotonic() + 25
        while "dropped a bad measurement sample" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        plant = ros_procs.start("plant", node_cmd("plant"), stderr=subprocess.PIPE)
        _, err = plant.popen.communicate(timeout=30)
        assert ctrl.popen.poll() is None, log.read_text()  # the controller runs on
        ros_procs.stop(only=["controller"])
    finally:
        done.set()
        if th is not None:
            th.join(timeout=2)
        rclpy.try_shutdown()
    # Refused before its first step (exit 2); on a loaded box DDS may show the intruder only after
    # the plant's bounded discovery wait, and the plant, then stepping, stops with the collision
    # fault instead (exit 4). Either way it is one line naming the intruder.
    if plant.popen.returncode == EXIT_REFUSED:
        assert err.count("refused: another plant publishes /measurement: node /intruder;") == 1, err
    else:
        assert plant.popen.returncode == FAULT_EXIT_CODE, err
        assert err.count("name collision: another plant publishes /measurement: node /intruder;") == 1, err
    text = log.read_text()
    assert "dropped a bad measurement sample: names ['speed']" in text, text
    assert "controller step failed" not in text and "Traceback" not in text + err
