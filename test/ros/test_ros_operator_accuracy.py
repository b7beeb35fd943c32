"""The controller node's operator-accuracy check: the paper's IRID-5 (large error at the speed loop's
crossover ~42 rad/s) is accepted with a WARN on /diagnostics; an accurate Oustaloup-7 is not flagged."""
from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")


def _accuracy_status(node, listener, statuses, level, timeout_s=10.0):
    """Spin both nodes until a '... operator accuracy' status of ``level`` arrives."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(listener)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            hit = [s for s in statuses if s.level == level]
            if hit:
                return hit[-1]
    finally:
        ex.remove_node(node)
        ex.remove_node(listener)
    raise AssertionError(f"no operator-accuracy status of level {level!r} in {timeout_s} s: {statuses[-1:]}")


def test_irid5_warns_on_diagnostics_and_oustaloup7_does_not(ros_env):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    rclpy.init(args=[])
    try:
        node = ControllerNode(Future(), parameter_overrides=[Parameter("fo_method", value="irid"),
                                                             Parameter("fo_order", value=5)])
        listener = rclpy.create_node("test_operator_accuracy")
        statuses: list = []
        listener.create_subscription(DiagnosticArray, "/diagnostics", lambda m: statuses.extend(
            s for s in m.status if s.name.endswith("controller: operator accuracy")), 10)
        try:
            warn = _accuracy_status(node, listener, statuses, DiagnosticStatus.WARN)
            kv = {v.key: v.value for v in warn.values}
            assert float(kv["omega_c_rad_s"]) == pytest.approx(41.84, abs=0.01)  # IFO, K = 1
            # IRID-5 at omega_c: +1.33 dB / +2.7 deg (faithful), -0.90 dB / -5.8 deg (integral realization)
            assert abs(float(kv["I_gamma.mag_error_db"])) > 1.0 or abs(float(kv["I_gamma.phase_error_deg"])) > 5.0
            assert "I_gamma = s^-0.75" in warn.message and "omega_c = 41.84 rad/s" in warn.message
            assert "irid N=5" in warn.message and "tolerance 1 dB / 5 deg" in warn.message
            statuses.clear()
            res = node.set_parameters_atomically([Parameter("fo_method", value="oustaloup"),
                                                  Parameter("fo_order", value=7)])
            assert res.successful, res.reason  # the check never rejects; the stability guard decides
            ok = _accuracy_status(node, listener, statuses, DiagnosticStatus.OK)
            kv = {v.key: v.value for v in ok.values}
            assert abs(float(kv["I_gamma.mag_error_db"])) < 0.2 and "oustaloup N=7" in kv["discretization"]
            assert ok.message.startswith("every fractional operator within the tolerance")
        finally:
            listener.destroy_node()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
