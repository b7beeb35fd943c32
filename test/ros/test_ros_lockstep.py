"""Lockstep stack over DDS (plant and controller in separate processes) against the in-process
engine: equality, live parameter changes at a known tick, algorithm switch, rejected sets."""
from __future__ import annotations

import numpy as np
import pytest

from ros_helpers import Collector, in_process_trace, stack_cmd, unique_by_stamp, wait_for_node

pytest.importorskip("rclpy")

TS = 1.0 / 16000.0
FIELDS = ("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A")


def _run_stack(ros_procs, collector, duration_s, *extra):
    """Start the stack; the collector is the second subscriber the plant waits for."""
    child = ros_procs.start("stack", stack_cmd("--duration", str(duration_s), "--plant-param", "min_subscribers:=2",
                                               "--plant-param", "hold_at_s:=0.0", *extra))
    return child


def _assert_equal_to_engine(rows, trace, n):
    assert len(rows) == n, f"expected {n} measurements, got {len(rows)}"
    stamps = [s for s, _ in rows]
    assert stamps == [k * 62500 for k in range(n)]
    for name in FIELDS:
        ros = np.array([v[name] for _, v in rows])
        ref = trace[name][:n]
        scale = max(1.0, float(np.max(np.abs(ref))))
        # the nodes run the engine's Python objects (float64 on the wire, exact): a same-path check,
        # the tolerance is no rounding argument; a lost, doubled or late tick is an O(1e-3) change
        np.testing.assert_allclose(ros, ref, rtol=1e-9, atol=1e-9 * scale, err_msg=name)


def test_lockstep_equals_in_process_engine(ros_procs):
    from ifoadrc_core.presets import section6_servo_config
    from ifoadrc_core.simulation import Piecewise

    col = Collector()
    try:
        dur = 0.08
        child = _run_stack(ros_procs, col, dur, "--controller-param", "reference.times_s:=[0.005, 0.05]",
                           "--controller-param", "reference.values_rpm:=[1000.0, 600.0]",
                           "--plant-param", "load_torque_N_m:=0.05")
        col.release_plant()
        n = round(dur / TS)
        assert col.spin_until(lambda: child.popen.poll() is not None, 25.0), "stack did not finish"
        col.spin_until(lambda: False, 0.3)
        assert child.popen.returncode == 0
        rows = unique_by_stamp(col.decoded("measurement"))
        trace = in_process_trace(section6_servo_config("ifo"), dur, Piecewise((0.005, 0.05), (1000.0, 600.0)),
                                 load_torque_N_m=0.05)
        _assert_equal_to_engine(rows, trace, n)
        assert max(v["speed_rpm"] for _, v in rows) > 500.0  # the step really happened
        cmds = unique_by_stamp(col.decoded("command"))
        assert len(cmds) == n
        np.testing.assert_allclose([v["u_q_V"] for _, v in cmds], trace["cmd_u_q_V"][:n], rtol=1e-9, atol=1e-9)
    finally:
        col.close()


def _hold_change_resume(col, child, hold_s, changes, resume_extra=None):
    """Wait until the plant holds at hold_s, set the controller parameters, resume."""
    from ifoadrc_ros.param import ParamClient

    with ParamClient(timeout_s=20.0) as pc:
        deadline_ok = col.spin_until(lambda: pc.get("/plant", ["paused"])["paused"], 20.0)
        assert deadline_ok, "plant did not hold"
        ok, reason = pc.set("/controller", changes)
        assert ok, reason
        ok, reason = pc.set("/plant", {"paused": False, **(resume_extra or {})})
        assert ok, reason


@pytest.mark.parametrize("case", ["gain", "switch"])
def test_live_change_mid_run_matches_engine(ros_procs, case):
    """A parameter set while the plant holds takes effect at the next tick; the in-process engine
    with the same change at that tick gives the same trace (to 1e-9), so the next step response
    is the predicted one."""
    from ifoadrc_core.controllers import pd_gains
    from ifoadrc_core.presets import SECTION6, section6_servo_config
    from ifoadrc_core.simulation import Piecewise, ScheduledChange

    col = Collector()
    try:
        dur, hold = 0.1, 0.04
        child = _run_stack(ros_procs, col, dur, "--controller-param", "reference.times_s:=[0.0, 0.05]",
                           "--controller-param", "reference.values_rpm:=[500.0, 1000.0]",
                           )
        col.release_plant(hold_at_s=hold)
        if case == "gain":
            ros_change = {"gain_scale": 1.4}
            core_change = {"kp": 1.4 * SECTION6["kfp"]}
        else:
            ros_change = {"algorithm": "io"}
            kp, kd = pd_gains(SECTION6["kip"], SECTION6["kid_s"])
            core_change = {"kind": "io", "kp": kp, "kd": kd}
        _hold_change_resume(col, child, hold, ros_change)
        assert col.spin_until(lambda: child.popen.poll() is not None, 25.0), "stack did not finish"
        col.spin_until(lambda: False, 0.3)
        assert child.popen.returncode == 0
        rows = unique_by_stamp(col.decoded("measurement"))
        trace = in_process_trace(section6_servo_config("ifo"), dur, Piecewise((0.0, 0.05), (500.0, 1000.0)),
                                 changes=[ScheduledChange(hold, "controller", core_change)])
        _assert_equal_to_engine(rows, trace, round(dur / TS))
        est = unique_by_stamp(col.decoded("estimates"))
        k_hold = round(hold / TS)
        seq = {s // 62500: v["param_seq"] for s, v in est}
        assert seq[k_hold - 2] == 0 and seq[k_hold] == 1  # applied exactly at the held tick
        if case == "switch":
            # stated bound (bumpless switch): at the switch the speed-loop output u = i_q* (A)
            # changes no more than the largest sample-to-sample change in the 10 ms before it,
            # and the speed stays within 1.5 % of the 500 r/min step of the run without the
            # switch during the 10 ms after it (in-process: 4.998 r/min for IFO -> IO here)
            u = np.array([v["u"] for _, v in est])
            ks = np.array([s // 62500 for s, _ in est])
            i = int(np.searchsorted(ks, k_hold))
            assert ks[i] == k_hold
            before = np.max(np.abs(np.diff(u[i - 80:i])))
            assert abs(u[i] - u[i - 1]) <= before, (u[i] - u[i - 1], before)
            base = in_process_trace(section6_servo_config("ifo"), dur, Piecewise((0.0, 0.05), (500.0, 1000.0)))
            sp = np.array([v["speed_rpm"] for _, v in rows])
            k1 = round(0.05 / TS)
            assert np.max(np.abs(sp[k_hold:k1] - base.speed_rpm[k_hold:k1])) < 0.015 * 500.0
    finally:
        col.close()


def test_rejected_set_keeps_old_value(ros_procs):
    import subprocess
    import sys

    from ifoadrc_ros.param import ParamClient

    ros_procs.start("controller", [sys.executable, "-m", "ifoadrc_ros.controller", "--ros-args", "-p",
                                   "algorithm:=fo"])
    wait_for_node("/controller")
    with ParamClient(timeout_s=10.0) as pc:
        ok, reason = pc.set("/controller", {"gain_scale": 50.0})
        assert not ok and "stability" in reason and "spectral radius" in reason, reason
        assert pc.get("/controller", ["gain_scale"])["gain_scale"] == 1.0
        ok, reason = pc.set("/controller", {"gain_scale": 1.2, "algorithm": "nope"})  # atomic: nothing applied
        assert not ok and "algorithm" in reason
        assert pc.get("/controller", ["gain_scale"])["gain_scale"] == 1.0
        ok, reason = pc.set("/controller", {"gain_scale": 1.2})
        assert ok, reason
    cli = [sys.executable, "-m", "ifoadrc_ros.cli", "param"]
    r = subprocess.run(cli + ["set", "/controller", "fo_order", "99"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 1 and "fo_order" in r.stderr and r.stdout == ""
    r = subprocess.run(cli + ["set", "/controller", "io.kp", "2000"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 0, r.stderr  # an integer for a double parameter is sent as a double
    r = subprocess.run(cli + ["get", "/controller", "io.kp"], capture_output=True, text=True, timeout=20)
    assert r.stdout.strip() == "Double value is: 2000.0"  # as `ros2 param get` prints it
    r = subprocess.run(cli + ["--timeout", "1", "get", "/nobody", "x"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "not available" in r.stderr


def test_speed_ref_topic_replaces_the_profile(ros_procs):
    """A speed_ref message (r/min) replaces the reference profile from its arrival on; one above
    the rated speed is ignored with a warning (the servo would refuse it)."""
    from std_msgs.msg import Float64

    col = Collector(("measurement", "estimates"))
    try:
        pub = col.node.create_publisher(Float64, "speed_ref", 10)
        child = _run_stack(ros_procs, col, 0.15)
        assert col.spin_until(lambda: pub.get_subscription_count() >= 1, 20.0)
        pub.publish(Float64(data=5000.0))  # over the rated 3000 r/min: ignored
        pub.publish(Float64(data=800.0))
        col.spin_until(lambda: False, 0.5)
        col.release_plant()
        assert col.spin_until(lambda: child.popen.poll() is not None, 25.0)
        col.spin_until(lambda: False, 0.3)
        assert child.popen.returncode == 0
        refs = {v["speed_ref_rpm"] for _, v in col.decoded("estimates")}
        assert refs == {800.0}
        assert unique_by_stamp(col.decoded("measurement"))[-1][1]["speed_rpm"] > 400.0
    finally:
        col.close()
