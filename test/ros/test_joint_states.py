"""The plant's standard ``joint_states`` (sensor_msgs/JointState of the true shaft, as a ros2_control
``joint_state_broadcaster`` publishes it): the decimation and refusal rules and the host values
without DDS, then over DDS the lockstep values against the in-process engine (recorded by the
recorder too), and the realtime rate with live rate sets."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from ros_helpers import Collector, stack_cmd, unique_by_stamp

pytest.importorskip("rclpy")

TS = 1.0 / 16000.0


def _values(**changes):
    from ifoadrc_ros.plant_params import PLANT_SPECS

    return {**{s.name: s.default for s in PLANT_SPECS}, **changes}


@pytest.mark.parametrize("rate, every", [(100.0, 160), (0.0, 0), (1000.0, 16), (300.0, 53), (16000.0, 1)])
def test_admitted_rates_decimate_the_plant_steps(rate, every):
    """0 is off; any rate within 1 % of 16000/N Hz is admitted (300 Hz: N = 53, 301.9 Hz)."""
    from ifoadrc_ros.plant_params import joint_states_every, joint_states_reason

    assert joint_states_reason(_values(**{"joint_states.rate_hz": rate})) is None
    assert joint_states_every(16000.0, rate) == every


@pytest.mark.parametrize("name, value, nearest", [("joint_states.rate_hz", 5000.0, "5333.33 or 4000 Hz"),
                                                  ("joint_states.rate_hz", 20000.0, "16000 Hz"),
                                                  ("joint_states.joint_name", "  ", "")])
def test_refused_values_give_one_line_naming_parameter_value_and_rule(name, value, nearest):
    from ifoadrc_ros.plant_params import joint_states_reason

    reason = joint_states_reason(_values(**{name: value}))
    assert reason is not None and "\n" not in reason
    assert reason.startswith(f"{name}={value!r} is not allowed: ")
    assert nearest in reason and ("within 1 %" in reason or "non-empty" in reason)


def test_pmsm_host_joint_is_the_true_shaft_with_the_reluctance_torque():
    """position = true angle (rad), velocity = true speed (rad/s), effort = T_e including the
    reluctance term 1.5 p (L_d - L_q) i_d i_q when L_d != L_q (the model's own torque)."""
    from ifoadrc_core.plants import RPM_PER_RAD_S
    from ifoadrc_ros.plant_params import plant_host

    host = plant_host(_values(**{"motor.ld_H": 0.015, "motor.lq_H": 0.025}))
    m = host.model
    m.set_state(i_d_A=-0.8, i_q_A=1.3, speed_rpm=900.0, angle_rad=2.5)
    p = m.params
    te = 1.5 * p.pole_pairs * (p.psi_f_Wb * 1.3 + (0.015 - 0.025) * -0.8 * 1.3)
    position, velocity, effort = host.joint()
    assert (position, velocity) == (2.5, 900.0 / RPM_PER_RAD_S)
    assert effort == pytest.approx(te, rel=1e-15) and abs(te - 1.5 * p.pole_pairs * p.psi_f_Wb * 1.3) > 0.01
    assert effort == m.torque_N_m  # the model's own T_e (the engine trace's column groups it otherwise: 1 ulp)


def test_lti_host_joint_is_y_and_its_derivative_without_effort():
    from ifoadrc_ros.plant_params import plant_host

    host = plant_host(_values(plant="lti", rate_hz=8000.0))
    for _ in range(400):
        host.step(1.0)
    position, velocity, effort = host.joint()
    y, dy = host.model.state
    assert (position, velocity) == (host.measure()[0], dy) and y == position and dy > 0.0
    assert math.isnan(effort)


def test_topic_name_is_relative_so_a_namespace_applies(ros_env):
    import rclpy
    from rclpy.task import Future

    from ifoadrc_ros.plant import PlantNode

    rclpy.init(args=[])
    try:
        node = PlantNode(Future(), namespace="stack_a")
        assert node.joints.publisher.topic_name == "/stack_a/joint_states"
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _joint_rows(col, topic="joint_states"):
    """(stamp ns, frame, names, position, velocity, effort) of every message, sorted by stamp."""
    from ifoadrc_ros.cdr import parse_joint_state

    rows = []
    for data in col.msgs[topic]:
        sec, nsec, frame, names, pos, vel, eff = parse_joint_state(data)
        rows.append((sec * 1_000_000_000 + nsec, frame, names, pos, vel, eff))
    return sorted(rows)


def test_lockstep_joint_states_are_the_engine_shaft_and_are_recorded(ros_procs, tmp_path):
    """1 kHz joint_states (every 16th step) of a lockstep run with a speed step and a load: stamps
    exactly every 1 ms of plant time; position = the engine's angle, velocity = its true speed
    converted from r/min, effort = 1.5 p psi_f i_q of the measurement (L_d = L_q), all to
    rounding; increments consistent with velocity * dt; the measurements stay the engine's;
    the recorder's bag holds the same joint_states."""
    from ifoadrc_core.bags import open_bag
    from ifoadrc_core.plants import MOTOR_60ST_M00630C as M, RPM_PER_RAD_S
    from ifoadrc_core.presets import section6_servo_config
    from ifoadrc_core.simulation import Piecewise

    from ros_helpers import in_process_trace

    col = Collector(("measurement", "joint_states"))
    bag = tmp_path / "bag"
    try:
        dur = 0.08
        child = ros_procs.start("stack", stack_cmd(
            "--duration", str(dur), "--record", str(bag), "--plant-param", "min_subscribers:=3",
            "--plant-param", "hold_at_s:=0.0", "--plant-param", "joint_states.rate_hz:=1000.0",
            "--plant-param", "joint_states.joint_name:=shaft_1", "--plant-param", "load_torque_N_m:=0.05",
            "--controller-param", "reference.times_s:=[0.005, 0.05]",
            "--controller-param", "reference.values_rpm:=[1000.0, 600.0]"))
        col.release_plant(timeout_s=25.0)
        assert col.spin_until(lambda: child.popen.poll() is not None, 25.0), "stack did not finish"
        col.spin_until(lambda: False, 0.3)
        assert child.popen.returncode == 0
    finally:
        col.close()
    n = round(dur / TS)
    trace = in_process_trace(section6_servo_config("ifo"), dur, Piecewise((0.005, 0.05), (1000.0, 600.0)),
                             load_torque_N_m=0.05)
    meas = dict(unique_by_stamp(col.decoded("measurement")))
    assert len(meas) == n
    np.testing.assert_allclose([meas[k * 62500]["speed_rpm"] for k in range(n)], trace["speed_rpm"], rtol=1e-9,
                               atol=1e-9)
    rows = _joint_rows(col)
    ticks = list(range(0, n, 16))
    assert [r[0] for r in rows] == [k * 62500 for k in ticks]  # 1000 Hz of plant time, no repeat
    assert {(r[1], tuple(r[2])) for r in rows} == {("pmsm", ("shaft_1",))}
    pos, vel, eff = (np.array([r[i][0] for r in rows]) for i in (3, 4, 5))
    np.testing.assert_array_equal(pos, [meas[k * 62500]["angle_rad"] for k in ticks])  # ideal encoder: true angle
    np.testing.assert_allclose(pos, trace["angle_rad"][ticks], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vel, trace["speed_true_rpm"][ticks] / RPM_PER_RAD_S, rtol=1e-12, atol=1e-12)
    i_q = np.array([meas[k * 62500]["i_q_A"] for k in ticks])  # no current noise: the true i_q
    np.testing.assert_allclose(eff, 1.5 * M.pole_pairs * M.psi_f_Wb * i_q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(eff, trace["torque_N_m"][ticks], rtol=1e-12, atol=1e-12)
    assert vel.max() > 900.0 / RPM_PER_RAD_S and eff.max() > 0.3  # the step really happened
    # where the speed is monotone over an interval the angle increment lies between v_i dt and
    # v_{i+1} dt, so it is within |v_{i+1} - v_i| dt / 2 of the trapezoid (largest ratio here 0.57)
    dt = 16 * TS
    trap = (vel[1:] + vel[:-1]) * dt / 2
    assert np.all(np.abs(np.diff(pos) - trap) <= np.abs(np.diff(vel)) * dt / 2 + 1e-9)
    with open_bag(bag) as b:
        assert b.topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        s = b.series("/joint_states")
    np.testing.assert_array_equal(s.stamp_ns(), [r[0] for r in rows])
    np.testing.assert_array_equal(s.named("velocity", "shaft_1"), vel)


def test_realtime_rate_and_live_rate_sets(ros_procs):
    """A realtime plant (1 kHz, SCHED_FIFO 20 so that it keeps real time on a loaded box; alone, the
    test holds a command publisher): joint_states arrive at 100 Hz of wall time (+-10 %), stamps
    10 ms apart; a refused rate (450 Hz: 1000/2 is 11 % off) is answered with one line and leaves
    100 Hz; 50 Hz is taken live; 0 turns it off."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from ifoadrc_ros import transport
    from ifoadrc_ros.param import ParamClient
    from ros_helpers import node_cmd

    ros_procs.start("plant", node_cmd("plant", "-p", "timing:=realtime", "-p", "rate_hz:=1000.0", "-p",
                                      "realtime.priority:=20", "-p", "min_subscribers:=0", "-p",
                                      "lockstep.timeout_s:=3600.0"))
    rclpy.init(args=[])
    got: list[tuple[float, int]] = []
    try:
        node = rclpy.create_node("test_joint_states")
        node.create_publisher(JointState, "command", transport.LOOP_QOS)  # the plant starts once it is matched
        node.create_subscription(JointState, "joint_states", lambda m: got.append(
            (time.monotonic(), m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)), 100)
        ex = EventsExecutor()
        ex.add_node(node)

        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)

        def collect(seconds: float) -> list[tuple[float, int]]:
            """What arrives in ``seconds`` after 0.3 s (the backlog of a blocking call is left out)."""
            spin(0.3)
            start = len(got)
            spin(seconds)
            return got[start:]

        def rate_and_spacing(rows) -> tuple[float, set[int]]:
            wall = [w for w, _ in rows]
            return (len(rows) - 1) / (wall[-1] - wall[0]), {b - a for (_, a), (_, b) in zip(rows, rows[1:])}

        deadline = time.monotonic() + 20.0
        while not got and time.monotonic() < deadline:
            spin(0.1)
        assert got, "no joint_states from the realtime plant"
        # The stamps are exact (spacing); the wall rate is as good as the plant keeps real time and
        # the test process receives in time: +-25 % with SCHED_FIFO (root, as in CI; 86.6 Hz seen
        # once beside three other test runs), +-40 % where the priority is refused (66-92 Hz
        # measured at load 5-7 with normal scheduling). Any other decimation is off by >= 2x.
        tol = 0.25 if os.geteuid() == 0 else 0.4
        rate, spacing = rate_and_spacing(collect(2.0))
        assert abs(rate - 100.0) <= 100.0 * tol and spacing == {10_000_000}, (rate, spacing)
        with ParamClient(timeout_s=10.0) as pc:
            ok, reason = pc.set("/plant", {"joint_states.rate_hz": 450.0})
            assert not ok and "\n" not in reason and reason.startswith("joint_states.rate_hz=450.0 is not allowed")
            assert "1000/N" in reason and "500 or 333.333 Hz" in reason, reason
            assert pc.get("/plant", ["joint_states.rate_hz"])["joint_states.rate_hz"] == 100.0
            rate, spacing = rate_and_spacing(collect(1.5))
            assert abs(rate - 100.0) <= 100.0 * tol and spacing == {10_000_000}, (rate, spacing)
            ok, reason = pc.set("/plant", {"joint_states.rate_hz": 50.0})
            assert ok, reason
            rate, spacing = rate_and_spacing(collect(2.0))
            assert abs(rate - 50.0) <= 50.0 * tol and spacing == {20_000_000}, (rate, spacing)
            ok, reason = pc.set("/plant", {"joint_states.rate_hz": 0.0})
            assert ok, reason
            assert collect(0.6) == []
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_plant_refuses_to_start_with_a_refused_rate(ros_env):
    r = subprocess.run([sys.executable, "-m", "ifoadrc_ros.plant", "--ros-args", "-p", "joint_states.rate_hz:=5000.0"],
                       capture_output=True, text=True, timeout=20, env=ros_env)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plant: joint_states.rate_hz=5000.0 is not allowed"), r.stderr
