"""The nodes as ROS users see them in the graph (issue 13's standard-CLI defects), over DDS in an
isolated domain:

* the plant publishes ``/clock`` and still starts with ``use_sim_time:=true`` (its own timers run
  on the steady clock);
* ``recorder --ros-args -r __node:=rec`` makes exactly one node ``/rec`` (its hidden subscription
  node ignores the process-wide remap);
* a realtime plant stopped by SIGINT logs its final line with the achieved rate and jitter;
* two stacks in two namespaces of one domain each have one ``/NS/clock`` publisher and distinct
  ``/diagnostics`` status names.
"""
from __future__ import annotations

import signal
import subprocess
import time

import pytest

from ros_helpers import node_cmd, stack_cmd

pytest.importorskip("rclpy")


@pytest.fixture
def context(ros_env):
    """A fresh rclpy context of the isolated domain (``rclpy.init`` with given arguments)."""
    import rclpy
    from rclpy.context import Context

    made: list[Context] = []

    def init(*args: str) -> Context:
        ctx = Context()
        rclpy.init(args=["test", *args], context=ctx)
        made.append(ctx)
        return ctx

    try:
        yield init
    finally:
        for ctx in made:
            rclpy.try_shutdown(context=ctx)


def _spin_until(executor, predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def test_plant_with_use_sim_time_starts_on_its_own_timers(context):
    """use_sim_time=true: before the fix the plant's watchdog waited for the /clock it publishes
    itself and no measurement ever came; now the first one (and its /clock) are sent at once."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from ifoadrc_ros.plant import PlantNode

    ctx = context()
    plant = PlantNode(Future(), context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)])
    peer = rclpy.create_node("fake_controller", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    try:
        assert plant.get_parameter("use_sim_time").value is True
        peer.create_publisher(JointState, "command", 10)
        got: dict[str, list] = {"measurement": [], "/clock": []}
        peer.create_subscription(JointState, "measurement", got["measurement"].append, 10)
        peer.create_subscription(Clock, "/clock", got["/clock"].append, 10)
        ex.add_node(plant)
        ex.add_node(peer)
        assert _spin_until(ex, lambda: got["measurement"] and got["/clock"], 10.0), \
            "the plant with use_sim_time=true never started"
        assert plant.timing.started and got["/clock"][0].clock.sec == 0
    finally:
        ex.shutdown(timeout_sec=1.0)
        peer.destroy_node()
        plant.destroy_node()


def test_recorder_node_remap_gives_one_node(context, tmp_path):
    """``-r __node:=rec`` names the recorder ``/rec``; the hidden node is ``/_rec_subscriptions``
    (before the fix both took the remap: two nodes ``/rec``)."""
    import rclpy

    from ifoadrc_ros.recorder import Recorder

    ctx = context("--ros-args", "-r", "__node:=rec", "-r", "__ns:=/ns1", "-p", f"output:={tmp_path / 'bag'}",
                  "-p", "topics:=['measurement:sensor_msgs/msg/JointState']", "-p", "ready_topics:=['measurement']")
    rec = Recorder(context=ctx)
    probe = rclpy.create_node("probe", context=ctx, use_global_arguments=False)
    try:
        names = []
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            names = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in probe.get_node_names_and_namespaces())
            if "/ns1/_rec_subscriptions" in names and "/ns1/rec" in names:
                break
            time.sleep(0.05)
        assert names.count("/ns1/rec") == 1 and "/ns1/_rec_subscriptions" in names, names
        assert rec._topics["/ns1/measurement"].sub.topic_name == "/ns1/measurement"
    finally:
        rec.close()
        rec.destroy_node()
        probe.destroy_node()
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


def test_realtime_plant_stopped_by_sigint_reports_rate_and_jitter(ros_procs, context):
    """SIGINT before ``duration_s``: the plant logs ``stopped: N steps ...; realtime: rate ... Hz,
    period jitter median ... us, p99 ... us`` (before the fix it exited without a word)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    ctx = context()
    peer = rclpy.create_node("fake_controller", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(peer)
    try:
        peer.create_publisher(JointState, "command", 10)
        got: list = []
        peer.create_subscription(JointState, "measurement", got.append, 10)
        plant = ros_procs.start("plant", node_cmd("plant", "-p", "timing:=realtime", "-p", "rate_hz:=1000.0"),
                                stderr=subprocess.PIPE)
        assert _spin_until(ex, lambda: len(got) >= 100, 25.0), "the realtime plant did not run"
        plant.popen.send_signal(signal.SIGINT)
        _, err = plant.popen.communicate(timeout=15)
    finally:
        ex.shutdown(timeout_sec=1.0)
        peer.destroy_node()
    assert plant.popen.returncode == 0, err
    line = next((x for x in err.splitlines() if "stopped:" in x), "")
    assert "steps" in line and "realtime: rate" in line and "period jitter median" in line and " p99 " in line, err


def test_two_namespaced_stacks_keep_their_clocks_and_status_names(ros_procs, context):
    """``ifoadrc stack --namespace a`` and ``--namespace b`` on one domain: ``/a/clock`` and
    ``/b/clock`` have one publisher each, nobody publishes ``/clock``, the ``/diagnostics`` status
    names carry the namespace (``/a/plant: plant`` ...); the controllers (use_sim_time) read their own
stack's clock."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    for ns in ("a", "b"):
        ros_procs.start(f"stack_{ns}", stack_cmd("--composed", "--namespace", ns, "--plant-param", "hold_at_s:=0.0",
                                                 "--controller-param", "use_sim_time:=true"))
    ctx = context()
    probe = rclpy.create_node("probe", context=ctx)
    names: set[str] = set()
    probe.create_subscription(DiagnosticArray, "/diagnostics",
                              lambda m: names.update(s.name for s in m.status), 50)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    want = {"/a/plant: plant", "/b/plant: plant"}
    try:
        done = _spin_until(ex, lambda: want <= names and probe.count_publishers("/a/clock") == 1
                           and probe.count_publishers("/b/clock") == 1, 40.0)
        assert done, (sorted(names), probe.count_publishers("/a/clock"), probe.count_publishers("/b/clock"))
        assert probe.count_publishers("/clock") == 0 and all(n.startswith(("/a/", "/b/")) for n in names), names
        # the controllers run on sim time: their rclpy time sources read the stack's own clock
        assert probe.count_subscribers("/a/clock") >= 1 and probe.count_subscribers("/b/clock") >= 1
    finally:
        ex.shutdown(timeout_sec=1.0)
        probe.destroy_node()


def test_composed_process_refuses_an_unstable_start_set_in_one_line(ros_env, capsys):
    """Both nodes in one process (``ifoadrc stack --composed``) with a γ the FO/IFO-ESO rule
    refuses: one line, exit 1 (before, a traceback)."""
    from ifoadrc_ros import composed

    assert composed.main(["composed", "--ros-args", "-p", "gamma:=0.55"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("controller+plant: gamma=0.55 is out of range"), err
