"""Helpers of the bag/recorder/replay tests: isolated ROS processes and a test publisher.

Every ROS process a test starts runs in the isolated graph of conftest's ``ros_env`` fixture
(a ROS_DOMAIN_ID no other test process holds, discovery on localhost only), in its own process
group, and is killed (by its process group id) when the test ends; the fixture then checks that
no process is left. ``python test/bags_helpers.py publish ...`` is the test publisher:
a node called ``plant`` with a few parameters, publishing standard messages (JointState,
Float64, Clock) whose content encodes the message index, so a test can tell exactly which
messages a bag holds.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
STATE, CMD = "/bagtest/state", "/bagtest/cmd"
JOINTS = ["rotor", "i_d", "i_q"]
HELPER = str(Path(__file__).resolve())


def node_env(ros_env: dict[str, str], tmp_path: Path) -> dict[str, str]:
    """The isolated graph of conftest's ``ros_env`` plus what our child processes need."""
    env = dict(ros_env)
    env.update(PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1", ROS_LOG_DIR=str(tmp_path / "roslog"),
               AMENT_PREFIX_PATH=sys.prefix)
    return env


class Processes:
    """Start processes in their own groups; ``kill_all`` kills every group started."""

    def __init__(self, env: dict[str, str], cwd: Path) -> None:
        self.env, self.cwd, self.procs = env, cwd, []

    def start(self, *args: str, name: str) -> subprocess.Popen:
        log = open(self.cwd / f"{name}.log", "w")
        proc = subprocess.Popen([PYTHON, *args], env=self.env, cwd=self.cwd, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        proc.log_path = self.cwd / f"{name}.log"
        self.procs.append(proc)
        return proc

    def signal(self, proc: subprocess.Popen, sig: int) -> None:
        if proc.poll() is None:
            os.killpg(proc.pid, sig)

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            proc.wait(timeout=10)
        left = [p.args for p in self.procs if p.poll() is None]
        assert not left, f"processes left behind: {left}"

    @staticmethod
    def output(proc: subprocess.Popen) -> str:
        return proc.log_path.read_text()


@pytest.fixture
def procs(ros_env, tmp_path):
    """Processes of one test, in conftest's isolated graph; all killed when the test ends."""
    p = Processes(node_env(ros_env, tmp_path), tmp_path)
    yield p
    p.kill_all()


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def recorder_args(out: Path, *params: str) -> list[str]:
    return ["-m", "ifoadrc_ros.recorder", "--ros-args", "-p", f"output:={out}", *[
        x for p in params for x in ("-p", p)]]


def publish_main(argv: list[str]) -> int:
    """``publish N RATE_HZ [WAIT_SUBS] [LINGER_S] [WAIT_READY]``: N messages per topic, RATE_HZ 0 =
    flat out; first wait until the state topic has WAIT_SUBS subscribers and, if WAIT_READY is
    1, until the recorder's latched ``/recorder/ready`` is true (its subscriptions matched us)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    n, rate = int(argv[0]), float(argv[1])
    wait_subs = int(argv[2]) if len(argv) > 2 else 1
    linger = float(argv[3]) if len(argv) > 3 else 1.0
    wait_ready = len(argv) > 4 and argv[4] == "1"
    rclpy.init()
    node = Node("plant")
    node.declare_parameter("gain_scale", 1.0)
    node.declare_parameter("algorithm", "ifo")
    node.declare_parameter("fo_order", 7)
    node.declare_parameter("flags", [True, False])
    # the stack's LOOP_QOS depth: a reliable writer keeps 5000 samples for a lagging reader
    qos = QoSProfile(depth=int(os.environ.get("BAGTEST_DEPTH", "5000")),
                     reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, STATE, qos), node.create_publisher(Float64, CMD, qos),
            node.create_publisher(Clock, "/clock", qos)]
    deadline = time.monotonic() + 20.0
    while pubs[0].get_subscription_count() < wait_subs and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if wait_ready:
        from rclpy.qos import DurabilityPolicy
        from std_msgs.msg import Bool

        ready = []
        node.create_subscription(Bool, "/recorder/ready", lambda m: ready.append(m.data), QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        while not any(ready) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert any(ready), "the recorder never reported ready"
    for _ in range(10):  # let the recorder's parameter snapshot find the services
        rclpy.spin_once(node, timeout_sec=0.05)
    state, cmd, clock = JointState(name=list(JOINTS)), Float64(), Clock()
    state.position, state.velocity, state.effort = [0.0] * 3, [0.0] * 3, [0.0] * 3
    t0 = time.perf_counter()
    for i in range(n):
        stamp_ns = i * 62_500
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        state.position[0], state.velocity[0], state.effort[2] = float(i), 0.5 * i, -float(i)
        cmd.data = 0.25 * i
        clock.clock = state.header.stamp
        pubs[0].publish(state), pubs[1].publish(cmd), pubs[2].publish(clock)
        if i == n // 2:
            node.set_parameters([Parameter("gain_scale", value=1.4)])
        if rate > 0:
            while time.perf_counter() < t0 + (i + 1) / rate:
                rclpy.spin_once(node, timeout_sec=0.0005)
        elif i % 200 == 0:
            rclpy.spin_once(node, timeout_sec=0.0)
    print(f"published {n}", flush=True)
    end = time.monotonic() + linger
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    if sys.argv[1] == "publish":
        sys.exit(publish_main(sys.argv[2:]))
    raise SystemExit(f"unknown helper command {sys.argv[1]!r}")
