"""The controller's divergence and saturation watchdog (``ifoadrc_ros._watchdog``): an
out-of-envelope speed or current, a non-finite command, or i_q* at its limit for longer than
``watchdog.saturation_time_s`` trips a latched fault: zero command, one ERROR line, ERROR on
``/diagnostics``, exit code ``FAULT_EXIT_CODE``; ``fault.clear`` clears it and resets the controller."""
from __future__ import annotations

import math

import pytest

pytest.importorskip("rclpy")

_NS = 1_000_000_000
TS_NS = 62_500  # 16 kHz


def _limits(**kw):
    from ifoadrc_ros._watchdog import WatchdogLimits

    base = dict(speed_factor=2.0, rated_speed_rpm=3000.0, current_limit_A=10.0, current_factor=2.0,
                saturation_time_s=0.01)
    return WatchdogLimits(**(base | kw))


def test_watchdog_rules_and_first_cause_named():
    from ifoadrc_ros._watchdog import Watchdog

    ts = 1e-3
    ok = (0.0, 100.0, 100.0, 1.0, 1.0)
    w = Watchdog(_limits(), ts, pmsm=True)
    assert w.check(ok, 1000.0, 5.0, (1.0, 2.0)) == "" and not w.fault
    assert w.check((0.0, 0.0, 6000.0, 0.0, 0.0), 1000.0, 0.0, (0.0, 0.0)) == ""  # = 2 x rated: inside
    assert "speed 6001 r/min is outside the envelope +-6000" in w.check((0.0, 0.0, 6001.0, 0.0, 0.0), 0.0, 0.0, (0, 0))
    assert w.fault.startswith("speed 6001") and w.trips == 1
    assert w.clear().startswith("speed") and not w.fault
    assert w.check((0.0, 0.0, 9000.0, 0.0, 0.0), 5000.0, 0.0, (0.0, 0.0)) == ""  # envelope follows |reference|
    assert "current |i_dq| = 20.1 A is outside the envelope 20 A" in w.check((0.0, 0.0, 0.0, 0.0, 20.1), 0.0, 0.0, (0, 0))
    w.clear()
    assert "non-finite command" in w.check(ok, 0.0, 0.0, (math.nan, 0.0))
    w.clear()
    for k in range(10):  # 10 ticks of 1 ms at the limit: exactly saturation_time_s, not longer
        assert w.check(ok, 0.0, -10.0, (0.0, 0.0)) == "", k
    assert "i_q* = -10 A at its limit 10 A for 0.011 s" in w.check(ok, 0.0, -10.0, (0.0, 0.0))
    w.clear()
    for _ in range(20):  # a break below the limit restarts the timer
        assert w.check(ok, 0.0, 10.0, (0, 0)) == "" and w.check(ok, 0.0, 9.9, (0, 0)) == ""
    off = Watchdog(_limits(saturation_time_s=0.0), ts, pmsm=True)
    assert all(off.check(ok, 0.0, 10.0, (0, 0)) == "" for _ in range(100))
    lti = Watchdog(_limits(current_limit_A=math.inf), ts, pmsm=False)
    assert lti.check((1e300,), 0.0, 0.0, (1e300,)) == "" and "non-finite" in lti.check((0.0,), 0.0, 0.0, (math.inf,))


def _measurement(k: int, values) -> bytes:
    from ifoadrc_ros._hosts import PMSM_MEASUREMENT
    from ifoadrc_ros.cdr import JointStateCodec

    stamp = k * TS_NS
    return JointStateCodec(PMSM_MEASUREMENT, "pmsm").encode(stamp // _NS, stamp % _NS, values)


def _node(**params):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future(), parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    replies: list[bytes] = []
    node._send_cmd = replies.append
    errors: list[str] = []
    log = node.get_logger()
    real_error = log.error
    node.get_logger = lambda: type("L", (), {"error": lambda s, m: (errors.append(m), real_error(m)),
                                             "info": lambda s, m: log.info(m),
                                             "warning": lambda s, m: log.warning(m)})()
    return node, replies, errors


def _command(reply: bytes) -> tuple[float, ...]:
    from ifoadrc_ros.cdr import parse_joint_state

    return tuple(parse_joint_state(reply)[4])


def test_divergent_speed_trips_the_fault_and_clear_resumes(rclpy_ready):
    """The issue's load of 10,000 N m: the speed runs away (1e122, then NaN); here the runaway
    measurement itself (1e6 r/min: beyond the envelope, below input_guard.MAX_MAGNITUDE, above
    which a sample is a bad message held by the guard): the first sample beyond the envelope trips, the command is zero from then
    on, the status is ERROR, the exit code 4; fault.clear resets the controller and control resumes."""
    from rclpy.parameter import Parameter

    from ifoadrc_ros._watchdog import FAULT_EXIT_CODE

    node, replies, errors = _node(**{"reference.values_rpm": [1000.0]})
    try:
        node._on_measurement(_measurement(1, (0.0, 100.0, 100.0, 0.0, 0.5)))
        assert _command(replies[-1]) != (0.0, 0.0) and node.exit_code == 0
        node._on_measurement(_measurement(2, (0.0, 1e6, 1e6, 0.0, 0.5)))
        assert _command(replies[-1]) == (0.0, 0.0)
        assert len(errors) == 1 and errors[0].startswith("watchdog fault: speed 1e+06 r/min is outside the envelope")
        assert "fault.clear true" in errors[0]
        tick = node.host.tick
        for k in range(3, 8):  # latched, state frozen, one line only
            node._on_measurement(_measurement(k, (0.0, 100.0, 100.0, 0.0, 0.5)))
            assert _command(replies[-1]) == (0.0, 0.0)
        assert node.host.tick == tick and len(errors) == 1 and node.exit_code == FAULT_EXIT_CODE
        captured = []
        node._diag_pub.publish = captured.append
        node._publish_diagnostics()
        servo = next(s for s in captured[-1].status if s.name.endswith("controller: servo"))
        assert servo.level == servo.ERROR and servo.message.startswith("watchdog fault: speed 1e+06")
        assert node.set_parameters([Parameter("fault.clear", value=True)])[0].successful
        assert node._watchdog.fault == "" and node.host.tick == 0  # reset
        node._on_measurement(_measurement(8, (0.0, 100.0, 100.0, 0.0, 0.5)))
        assert _command(replies[-1]) != (0.0, 0.0)
        assert node.exit_code == FAULT_EXIT_CODE  # the run had a fault: the exit code keeps saying so
    finally:
        node.destroy_node()


def test_current_at_its_limit_too_long_trips(rclpy_ready):
    """The issue's J = 1e6: the motor does not move, i_q* sits at its limit; with
    saturation_time_s 0.05 the fault trips after 0.05 s (800 ticks at 16 kHz), not before."""
    node, replies, errors = _node(**{"reference.values_rpm": [3000.0], "watchdog.saturation_time_s": 0.05})
    try:
        lim = node._config.current_loop.current_limit_A
        k = 0
        while not errors and k < 2000:
            k += 1
            node._on_measurement(_measurement(k, (0.0, 0.0, 0.0, 0.0, 0.0)))
        assert errors and "at its limit" in errors[0] and f"{lim:g} A" in errors[0]
        assert 0.05 <= k * 62.5e-6 <= 0.06, k
        assert _command(replies[-1]) == (0.0, 0.0)
    finally:
        node.destroy_node()


def test_stack_exit_code_reflects_a_fault(ros_procs):
    """The issue's case on the lockstep stack: a plant load of 10,000 N m (inside the plant's
    declared range) runs the motor away; the controller's watchdog trips (speed envelope), the
    stack ends with the controller's FAULT_EXIT_CODE and one log line naming the cause."""
    import subprocess

    from ros_helpers import stack_cmd

    from ifoadrc_ros._watchdog import FAULT_EXIT_CODE

    child = ros_procs.start("stack", stack_cmd("--duration", "0.3", "--no-record",
                                               "--plant-param", "load_torque_N_m:=10000"), stderr=subprocess.PIPE)
    _, err = child.popen.communicate(timeout=60)
    assert child.popen.returncode == FAULT_EXIT_CODE, err
    assert err.count("watchdog fault: speed") == 1 and "outside the envelope" in err, err
    assert "Traceback" not in err
