"""Rate agreement of plant and controller over DDS: a controller configured for another period
than the plant's (found from the measurement stamps on the first measurements) refuses to run in
lockstep and warns on /diagnostics in realtime."""
from __future__ import annotations

import subprocess
import time

import pytest

from ros_helpers import stack_cmd

pytest.importorskip("rclpy")

# a controller at 1 kHz (speed loop every tick, current-loop PI slow enough for 1 kHz; the paper's
# observer: the accurate IFO loop with omega_o = 700 rad/s is unstable at 1 kHz, see servo_realtime_1khz.yaml)
CONTROLLER_1KHZ = ("--controller-param", "rate_hz:=1000.0", "--controller-param", "speed_loop_divider:=1",
                   "--controller-param", "current_loop.bandwidth_rad_s:=500.0", "--controller-param", "preset:=paper")


def test_lockstep_controller_refuses_a_plant_at_another_rate(ros_procs):
    """Controller at 1 kHz, plant at 16 kHz (lockstep): an ERROR line naming both periods, the
    controller exits 1 and the stack ends with that code instead of running the loop."""
    child = ros_procs.start("stack", stack_cmd("--duration", "0.5", *CONTROLLER_1KHZ), stderr=subprocess.PIPE)
    _, err = child.popen.communicate(timeout=45)
    assert child.popen.returncode == 1, err
    line = next((ln for ln in err.splitlines() if "[ERROR]" in ln and "[controller]" in ln), "")
    assert "every 62.5 us" in line and "1000 us (rate_hz 1000 Hz)" in line, err
    assert "finished: 8000 steps" not in err  # the plant did not run its 0.5 s


def test_realtime_controller_warns_on_diagnostics_at_another_rate(ros_procs):
    """Controller at 1 kHz, realtime plant at 500 Hz: the controller keeps running and its
    /diagnostics status turns to WARN with the period mismatch; the stack ends normally."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    child = ros_procs.start("stack", stack_cmd("--timing", "realtime", "--duration", "4.0", "--plant-param",
                                               "rate_hz:=500.0", *CONTROLLER_1KHZ), stderr=subprocess.PIPE)
    rclpy.init(args=[])
    try:
        node = rclpy.create_node("test_diagnostics")
        warned: list[str] = []

        def on_diag(msg) -> None:
            warned.extend(s.message for s in msg.status if s.name.endswith("controller: servo")
                          and s.level == DiagnosticStatus.WARN)

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        deadline = time.monotonic() + 30.0
        while not warned and time.monotonic() < deadline and child.popen.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    _, err = child.popen.communicate(timeout=30)
    assert warned, err
    assert "period mismatch" in warned[0] and "every 2000 us" in warned[0] and "1000 us" in warned[0], warned[0]
    assert child.popen.returncode == 0, err
    assert "[WARN]" in err and "period mismatch" in err
