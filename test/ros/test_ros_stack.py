"""``ifoadrc stack`` process handling and the lockstep timeout path, with real processes."""
from __future__ import annotations

import re
import signal
import subprocess
import time

import pytest

from ros_helpers import Collector, node_cmd, stack_cmd, wait_for_node

pytest.importorskip("rclpy")

from ifoadrc_ros.processes import pid_alive  # noqa: E402


def _started_pids(stream, count: int, timeout_s: float = 20.0) -> dict[str, int]:
    pids: dict[str, int] = {}
    deadline = time.monotonic() + timeout_s
    while len(pids) < count and time.monotonic() < deadline:
        line = stream.readline()
        m = re.match(r"\[stack\] started (\w+) \(pid (\d+)\)", line)
        if m:
            pids[m.group(1)] = int(m.group(2))
    return pids


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_every_process(ros_procs, sig):
    child = ros_procs.start("stack", stack_cmd("--controller-param", "reference.values_rpm:=[300.0]"),
                            stderr=subprocess.PIPE)
    pids = _started_pids(child.popen.stderr, 2)
    assert set(pids) == {"plant", "controller"}
    wait_for_node("/plant")
    wait_for_node("/controller")
    time.sleep(0.5)  # let the loop run
    assert all(pid_alive(p) for p in pids.values())
    child.popen.send_signal(sig)  # to the launcher only: it must forward
    rc = child.popen.wait(timeout=20)
    assert rc == 0
    deadline = time.monotonic() + 5
    while any(pid_alive(p) for p in pids.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [n for n, p in pids.items() if pid_alive(p)], "a node outlived the stack"


def test_stack_reports_failing_node(ros_procs):
    """A node that cannot start (a reference above the rated speed: the node's own check, which the
    stack's start-set check does not repeat) ends the stack with its exit code and one line naming
    the parameter."""
    child = ros_procs.start("stack", stack_cmd("--controller-param", "reference.values_rpm:=[5000.0]"),
                            stderr=subprocess.PIPE)
    rc = child.popen.wait(timeout=25)
    err = child.popen.stderr.read()
    assert rc != 0 and "controller: reference.values_rpm=5000.0 is out of range" in err
    assert "Traceback" not in err
    assert "plant" in err


class FakeController:
    """Answers every measurement with u = (0, 30) V, except those of tick ``skip``."""

    def __init__(self, col: Collector, skip: int) -> None:
        from ifoadrc_ros import topics, transport
        from ifoadrc_ros.cdr import JointStateCodec, parse_joint_state

        self.codec = JointStateCodec(("u_d_V", "u_q_V"))
        self.pub = col.node.create_publisher(transport.TOPIC_CLASS[topics.COMMAND], topics.COMMAND, transport.LOOP_QOS)
        self.arrivals: dict[int, float] = {}

        def on_meas(data: bytes) -> None:
            sec, nsec, *_ = parse_joint_state(data)
            k = (sec * 1_000_000_000 + nsec) // 62500
            self.arrivals.setdefault(k, time.monotonic())
            if k != skip:
                self.pub.publish(self.codec.encode(sec, nsec, (0.0, 30.0)))

        col.node.create_subscription(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT, on_meas,
                                     transport.LOOP_QOS, raw=True)


def test_lockstep_timeout_applies_safe_command_and_continues(ros_procs):
    import numpy as np

    from ifoadrc_core.plants import PMSM, SensorParams, VoltageCommand

    col = Collector(("measurement",))
    try:
        fake = FakeController(col, skip=5)
        plant = ros_procs.start("plant", node_cmd("plant", "-p", "duration_s:=0.002", "-p", "lockstep.timeout_s:=0.4",
                                                  "-p", "lockstep.retransmit_s:=0.1", "-p", "min_subscribers:=2"),
                                stderr=subprocess.PIPE)
        assert col.spin_until(lambda: plant.popen.poll() is not None, 20.0), "plant did not finish"
        err = plant.popen.stderr.read()
        assert plant.popen.returncode == 3  # it ran to the end; the exit code reports the timeout
        assert "safe command 'inverter_off'" in err and "no command for t = 0.00031" in err
        assert fake.arrivals[6] - fake.arrivals[5] >= 0.4  # waited the timeout, then went on
        rows = {}
        for data in col.msgs["measurement"]:
            from ifoadrc_ros.cdr import parse_joint_state

            sec, nsec, _, names, pos, _, _ = parse_joint_state(data)
            rows.setdefault((sec * 10**9 + nsec) // 62500, dict(zip(names, pos)))
        assert sorted(rows) == list(range(32))
        ref = PMSM(None, SensorParams(speed_filter_tc_s=0.01), 62.5e-6)
        for k in range(32):
            m = ref.measure()
            # the plant node runs this same PMSM object; float64 on the wire (exact)
            np.testing.assert_allclose([rows[k][n] for n in ("speed_raw_rpm", "i_d_A", "i_q_A")],
                                       [m.speed_raw_rpm, m.i_d_A, m.i_q_A], rtol=1e-9, atol=1e-12)
            ref.step(None if k == 5 else VoltageCommand(0.0, 30.0))  # inverter off for the missing tick
    finally:
        col.close()


def test_lockstep_timeout_can_stop(ros_procs):
    col = Collector(("measurement",))
    try:
        from ifoadrc_ros import topics, transport

        col.node.create_publisher(transport.TOPIC_CLASS[topics.COMMAND], topics.COMMAND, transport.LOOP_QOS)  # never answers
        t0 = time.monotonic()
        plant = ros_procs.start("plant", node_cmd("plant", "-p", "lockstep.timeout_s:=0.5", "-p",
                                                  "lockstep.retransmit_s:=0.1", "-p", "lockstep.on_timeout:=stop"),
                                stderr=subprocess.PIPE)
        assert col.spin_until(lambda: plant.popen.poll() is not None, 20.0), "plant hung"
        assert plant.popen.returncode == 3
        assert time.monotonic() - t0 < 15
        assert len(col.msgs["measurement"]) >= 2  # the first measurement and its retransmissions
        assert "then stop" in plant.popen.stderr.read()
    finally:
        col.close()


def test_node_executables_start_and_stop_on_sigint(ros_procs):
    """Each node executable runs standalone and exits 0 on SIGINT (the rclpy signal workaround)."""
    for name in ("plant", "controller"):
        ros_procs.start(name, node_cmd(name))
    wait_for_node("/plant")
    wait_for_node("/controller")
    for c in ros_procs.children:
        c.popen.send_signal(signal.SIGINT)
    for c in ros_procs.children:
        assert c.popen.wait(timeout=10) == 0, c.name


def test_namespace_and_params_file(ros_procs, tmp_path):
    """In a namespace the nodes still find each other (a lost command would stop the plant with
    code 3); the shipped parameter file reaches the nodes there (wildcard node keys); the stack's
    clock is /bench1/clock, and the recorder (which waits for it) records it."""
    from ifoadrc_core.bags import open_bag

    child = ros_procs.start("stack", stack_cmd(
        "--namespace", "bench1", "--params-file", "config/servo_section6.yaml", "--duration", "0.02",
        "--plant-param", "lockstep.on_timeout:=stop", "--plant-param", "lockstep.timeout_s:=3.0",
        "--controller-param", "algorithm:=io", "--record", str(tmp_path / "bag")), stderr=subprocess.PIPE)
    rc = child.popen.wait(timeout=28)
    err = child.popen.stderr.read()
    assert rc == 0, err
    assert "[bench1.plant]: finished: 320 steps" in err and "[bench1.controller]: io-adrc K=1" in err
    with open_bag(tmp_path / "bag") as bag:
        assert bag.topics["/bench1/clock"].message_count == 20 and "/clock" not in bag.topics, sorted(bag.topics)
        assert bag.topics["/bench1/measurement"].message_count == 320


def test_realtime_mode_runs_on_the_wall_clock(ros_procs):
    """Realtime at 1 kHz: the run of 0.5 s simulated takes about 0.5 s of wall time and reports
    its achieved rate (figures in bench/bench_ros.py; not asserted beyond plausibility)."""
    child = ros_procs.start("stack", stack_cmd(
        "--timing", "realtime", "--rate-hz", "1000", "--duration", "0.5",
        "--controller-param", "speed_loop_divider:=1", "--controller-param", "current_loop.bandwidth_rad_s:=500.0",
        "--controller-param", "preset:=paper"),  # accurate IFO at 1 kHz is unstable (servo_realtime_1khz.yaml)
        stderr=subprocess.PIPE)
    rc = child.popen.wait(timeout=25)
    err = child.popen.stderr.read()
    assert rc == 0, err
    m = re.search(r"finished: 500 steps, t = 0.500000 s in ([\d.]+) s wall.*realtime: rate ([\d.]+) Hz", err)
    assert m, err
    assert 0.45 < float(m.group(1)) < 2.0 and 250.0 < float(m.group(2)) < 1050.0


def test_killed_launcher_takes_its_nodes_along(ros_procs):
    """SIGKILL of the launcher (no chance to forward anything): the nodes die with it."""
    child = ros_procs.start("stack", stack_cmd(), stderr=subprocess.PIPE)
    pids = _started_pids(child.popen.stderr, 2)
    wait_for_node("/plant")
    child.popen.kill()
    child.popen.wait(timeout=5)
    deadline = time.monotonic() + 5
    while any(pid_alive(p) for p in pids.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [n for n, p in pids.items() if pid_alive(p)], "a node outlived the killed launcher"


def test_record_hook_records_every_loop_message(ros_procs, tmp_path):
    """--record DIR starts the recorder (issue 6) first; the plant waits for it and the loop nodes
    flush before it stops, so the bag has every measurement and command of the run."""
    import sys

    bag = tmp_path / "bag"
    # a measurement unanswered for lockstep.retransmit_s (0.25 s) is sent again, and the bag then
    # rightly holds it twice: on a loaded machine a 0.25 s stall happens, so allow 1.5 s here
    child = ros_procs.start("stack", stack_cmd("--duration", "0.05", "--record", str(bag), "--plant-param",
                                               "lockstep.retransmit_s:=1.5"), stderr=subprocess.PIPE)
    rc = child.popen.wait(timeout=28)
    err = child.popen.stderr.read()
    assert rc == 0, err
    info = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "bag", "info", str(bag)], capture_output=True,
                          text=True, timeout=20).stdout
    counts = dict(re.findall(r"^\s+(/\S+)\s+(\d+)\s", info, re.M))
    assert counts.get("/measurement") == "800" and counts.get("/command") == "800", info
    assert counts.get("/estimates") == "400" and int(counts.get("/clock", 0)) == 50, info
