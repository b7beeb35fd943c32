"""Name collisions (``ifoadrc_ros._collision``): a second plant or controller on a stack's topics.

Unit tests drive :class:`CollisionCheck` with a fake graph and clock; the others run real nodes
over DDS in an isolated domain: a second plant / controller is refused at start in one line, a
second stack started into a running one's namespace is refused while the first runs on, an
intruder that stays (publishing plant-like measurements) ends the running stack with the fault
(exit 4) instead of thousands of silent resets, and two stacks in two namespaces run clean.
"""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest

from ros_helpers import node_cmd, stack_cmd

pytest.importorskip("rclpy")

from ifoadrc_ros._collision import (ADVICE, DISCOVERY_MARGIN_S, NAME_WAIT_S, NEWCOMER_S, PARTICIPANTS_TOPIC,
                                    REWIND_MIN_STEPS, SETTLE_S, YIELD_S, CollisionCheck, RewindCheck)


class FakeGraph:
    """The graph queries of a node ``/ns/plant`` whose one publisher is on ``/ns/measurement``."""

    def __init__(self) -> None:
        self.others: list[tuple[str, str]] = []  # (name, namespace) of other publishers
        self.nodes: list[tuple[str, str]] = [("plant", "/ns")]
        self.participants = 1  # processes discovered, this one included

    def get_fully_qualified_name(self) -> str:
        return "/ns/plant"

    def count_publishers(self, topic: str) -> int:
        return 1 + len(self.others)

    def get_publishers_info_by_topic(self, topic: str, no_mangle: bool = False):
        if topic == PARTICIPANTS_TOPIC:
            assert no_mangle  # a DDS topic, not a ROS one
            return [SimpleNamespace(node_name="_NODE_NAME_UNKNOWN_", node_namespace="/")] * self.participants
        return [SimpleNamespace(node_name=n, node_namespace=ns) for n, ns in [("plant", "/ns"), *self.others]]

    def get_node_names_and_namespaces(self):
        return list(self.nodes)


PUB = [SimpleNamespace(topic_name="/ns/measurement")]


def _check():
    now = [100.0]
    graph = FakeGraph()
    return CollisionCheck(graph, "plant", clock=lambda: now[0]), graph, now


def test_collision_module_is_free_of_rclpy():
    out = subprocess.run([sys.executable, "-c", "import sys, ifoadrc_ros._collision; "
                          "print(any(m.startswith('rclpy') for m in sys.modules))"], capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


def test_alone_on_its_domain_it_is_settled_only_after_the_discovery_time():
    check, _, now = _check()
    assert not check.settled() and check.poll(PUB).action == ""
    now[0] += SETTLE_S - 0.01
    assert not check.settled()
    now[0] += 0.02
    assert check.settled() and check.poll(PUB).action == ""


def test_settled_a_margin_after_the_first_other_participant_is_discovered():
    check, graph, now = _check()
    check.poll(PUB)
    now[0] += 0.3
    graph.participants = 2  # e.g. the controller's process
    assert check.poll(PUB).action == "" and not check.settled()
    now[0] += DISCOVERY_MARGIN_S - 0.01
    assert not check.settled()
    now[0] += 0.02
    assert check.settled() and DISCOVERY_MARGIN_S < SETTLE_S / 2
    assert not check.settled(SETTLE_S)  # the controller's wait before answering a running plant
    now[0] += SETTLE_S
    assert check.settled(SETTLE_S)
    assert not CollisionCheck(graph, "plant", clock=lambda: now[0]).settled()  # not before a first look


def test_the_newcomer_is_refused_naming_the_topic_the_other_node_and_what_to_do():
    check, graph, now = _check()
    graph.others = [("plant", "/ns")]  # there before this node looked
    v = check.poll(PUB)
    assert v.action == "refuse"
    assert v.cause == (f"another plant publishes /ns/measurement: node /ns/plant (a node with this node's name: "
                       f"started twice?); {ADVICE}")
    assert "\n" not in v.cause and "ROS_DOMAIN_ID" in v.cause and "--namespace" in v.cause


def test_the_incumbent_waits_for_a_newcomer_to_leave_and_faults_when_it_stays():
    check, graph, now = _check()
    check.poll(PUB)
    now[0] += NEWCOMER_S + 1.0
    graph.others = [("plant2", "/ns")]
    v = check.poll(PUB)
    assert v.action == "wait" and "node /ns/plant2;" in v.cause
    graph.others = []  # it refused and left within YIELD_S
    now[0] += YIELD_S - 0.1
    assert check.poll(PUB).action == ""
    graph.others = [("plant2", "/ns")]  # a newcomer that stays
    assert check.poll(PUB).action == "wait"
    now[0] += YIELD_S - 0.01
    assert check.poll(PUB).action == "wait"
    now[0] += 0.02
    v = check.poll(PUB)
    assert v.action == "fault" and v.cause.startswith("another plant publishes /ns/measurement: node /ns/plant2;")


def test_a_publisher_not_yet_named_waits_for_its_name_then_is_reported_anyway():
    check, graph, now = _check()
    graph.others = [("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")]
    assert check.poll(PUB).action == "wait"
    now[0] += NAME_WAIT_S
    v = check.poll(PUB)
    assert v.action == "refuse" and "node (its name is not discovered)" in v.cause


def test_a_newcomer_refuses_on_a_duplicate_node_name_an_incumbent_ignores_it():
    check, graph, now = _check()
    graph.nodes = [("plant", "/ns"), ("plant", "/other")]  # another namespace: no collision
    assert check.poll(PUB).action == ""
    graph.nodes = [("plant", "/ns"), ("plant", "/ns"), ("controller", "/ns")]
    v = check.poll(PUB)
    assert v.action == "refuse" and v.cause.startswith("another node is named /ns/plant (a plant started twice?)")
    incumbent, graph, now = _check()
    incumbent.poll(PUB)
    now[0] += NEWCOMER_S + 0.1
    graph.nodes = [("plant", "/ns"), ("plant", "/ns")]  # a newcomer still being built: no publisher yet
    now[0] += YIELD_S + 1.0
    assert incumbent.poll(PUB).action == ""


def test_rewinds_of_two_plants_are_told_from_a_restart():
    r = RewindCheck()
    assert not r.rewound(5000)  # a restarted plant
    assert not r.rewound(5000 + REWIND_MIN_STEPS)  # and again, much later
    assert r.rewound(5000 + REWIND_MIN_STEPS + 3)  # two plants: the time goes back every few steps
    r.reset()
    assert not r.rewound(6000)


# ---------------------------------------------------------------------------------------- over DDS


def _wait_for(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


#: after a refused newcomer exited: its nodes are gone from the graph (a clean exit), so had the
#: first one seen it for YIELD_S it would have faulted by then
_GONE_S = 1.5


def _one_refusal(err: str, prefix: str) -> None:
    lines = [x for x in err.splitlines() if "refused:" in x]
    assert len(lines) == 1 and prefix in lines[0] and ADVICE in lines[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("node, topic", [("plant", "/measurement"), ("controller", "/command")])
def test_a_second_node_on_the_same_topics_is_refused_at_start_in_one_line(ros_procs, tmp_path, node, topic):
    """A plant (controller) waits for its peer; a second one started on the same topics is refused
    at once (one ERROR line naming the topic, the first node and what to do; exit 2); the first
    runs on."""
    from ifoadrc_ros._collision import EXIT_REFUSED

    log = tmp_path / "first.log"
    with open(log, "w") as out:
        first = ros_procs.start("first", node_cmd(node), stderr=out)
    word = "lockstep at" if node == "plant" else "waiting for measurements"
    assert _wait_for(lambda: word in log.read_text(), 25), log.read_text()
    time.sleep(NEWCOMER_S)  # past the first one's own newcomer window
    second = ros_procs.start("second", node_cmd(node), stderr=subprocess.PIPE)
    try:
        _, err = second.popen.communicate(timeout=25)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"not refused; first: {log.read_text()}") from None
    assert second.popen.returncode == EXIT_REFUSED, err
    _one_refusal(err, f"refused: another {node} publishes {topic}: node /{node} (a node with this node's name")
    time.sleep(_GONE_S)
    assert first.popen.poll() is None and "refused" not in log.read_text(), log.read_text()


def test_a_second_stack_in_a_running_stacks_namespace_is_refused_and_the_first_runs_on(ros_procs, tmp_path):
    """``ifoadrc stack --namespace a --composed`` twice: the second stack is refused (exit 2, one line per
    refused node, nothing published: its plant never steps), the first (started, then holding at
    0.2 s so that the second starts in seconds on a loaded box) runs on and ends cleanly on SIGINT
    (exit 0) without a reset or a collision fault."""
    import signal

    from ifoadrc_ros._collision import EXIT_REFUSED

    log = tmp_path / "first.log"
    with open(log, "w") as out:  # it runs, then holds (idle: the second one starts in a few seconds)
        first = ros_procs.start("first", stack_cmd("--namespace", "a", "--composed", "--plant-param", "hold_at_s:=0.2"),
                                stderr=out)
    assert _wait_for(lambda: "holding at tick 3200" in log.read_text(), 30), log.read_text()
    second = ros_procs.start("second", stack_cmd("--namespace", "a", "--composed", "--duration", "0.1"),
                             stderr=subprocess.PIPE)
    try:
        _, err = second.popen.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        ros_procs.stop(only=["second"])
        raise AssertionError(f"second stack not refused: {second.popen.communicate()[1]}; first: {log.read_text()}")
    assert second.popen.returncode == EXIT_REFUSED, err
    refusals = [x for x in err.splitlines() if "refused: another" in x]
    assert 1 <= len(refusals) <= 2 and all(ADVICE in x for x in refusals), err
    assert "Traceback" not in err
    time.sleep(_GONE_S)
    assert first.popen.poll() is None, log.read_text()
    first.popen.send_signal(signal.SIGINT)
    first.popen.wait(timeout=20)
    text = log.read_text()
    assert first.popen.returncode == 0, text
    assert "resetting the servo" not in text and "collision" not in text and "refused" not in text, text


def test_an_intruder_that_stays_ends_the_run_with_the_fault_not_silent_resets(ros_procs):
    """A node publishing plant-like measurements (its own clock from t = 0) into a running lockstep
    stack: the controller sees the measurement time go back and forth and trips its fault at once
    (one line, zero command, no reset storm); the plant sees the second publisher on
    ``measurement``, waits YIELD_S for it to leave, then applies its safe command and stops: the
    stack ends with FAULT_EXIT_CODE (before: ~10,000 resets, exit 0), and both nodes' statuses on
    ``/diagnostics`` turn ERROR naming the collision."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    from ifoadrc_ros import topics, transport
    from ifoadrc_ros._watchdog import FAULT_EXIT_CODE
    from ifoadrc_ros.cdr import JointStateCodec

    child = ros_procs.start("stack", stack_cmd(), stderr=subprocess.PIPE)
    rclpy.init(args=[])
    done = threading.Event()
    th = None
    try:
        node = rclpy.create_node("intruder")
        got: list[bytes] = []
        node.create_subscription(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT, got.append,
                                 transport.LOOP_QOS, raw=True)
        errors: dict[str, str] = {}  # status name -> message of an ERROR status

        def on_diag(msg) -> None:
            for st in msg.status:
                if st.level == DiagnosticStatus.ERROR:
                    errors[st.name] = st.message

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        deadline = time.monotonic() + 30
        while len(got) < 200 and time.monotonic() < deadline:  # the stack runs
            ex.spin_once(timeout_sec=0.05)
        assert len(got) >= 200, "the stack did not run"
        until = time.monotonic() + NEWCOMER_S  # past the plant's newcomer window: it is the incumbent
        while time.monotonic() < until:
            ex.spin_once(timeout_sec=0.05)
        pub = node.create_publisher(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT, transport.LOOP_QOS)
        send = transport.raw_publisher(pub)
        codec = JointStateCodec(("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A"), "pmsm")

        def plant_like() -> None:
            k = 0
            while not done.is_set():
                k += 1
                send(codec.encode(0, k * 62_500, (0.0, 0.0, 0.0, 0.0, 0.0)))
                time.sleep(0.002)

        th = threading.Thread(target=plant_like, daemon=True)
        th.start()
        while child.popen.poll() is None and time.monotonic() < deadline + 20:
            ex.spin_once(timeout_sec=0.05)  # the statuses while the stack ends
        _, err = child.popen.communicate(timeout=10)
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
    finally:
        done.set()
        if th is not None:
            th.join(timeout=2)
        rclpy.try_shutdown()
    assert child.popen.returncode == FAULT_EXIT_CODE, err
    assert err.count("resetting the servo") <= 1, err
    ctrl = [x for x in err.splitlines() if "[controller]: name collision" in x]
    plant = [x for x in err.splitlines() if "[plant]: name collision" in x]
    assert len(ctrl) == 1 and "went back twice" in ctrl[0], err
    assert len(plant) == 1 and "another plant publishes /measurement: node /intruder;" in plant[0], err
    assert "Traceback" not in err and "refused" not in err
    assert "name collision: another plant publishes /measurement" in errors.get("/plant: plant", ""), errors
    assert "name collision: the measurement time went back twice" in errors.get("/controller: servo", ""), errors


def test_two_stacks_in_two_namespaces_run_clean_side_by_side(ros_procs):
    """``--namespace a`` and ``--namespace b`` (one composed, one two-process) run their whole
    lockstep run at the same time: both end with exit 0 and no collision is reported."""
    a = ros_procs.start("a", stack_cmd("--namespace", "a", "--duration", "0.2", "--composed"), stderr=subprocess.PIPE)
    b = ros_procs.start("b", stack_cmd("--namespace", "b", "--duration", "0.2"), stderr=subprocess.PIPE)
    _, err_a = a.popen.communicate(timeout=40)
    _, err_b = b.popen.communicate(timeout=40)
    for rc, err in ((a.popen.returncode, err_a), (b.popen.returncode, err_b)):
        assert rc == 0, err
        assert "finished: 3200 steps" in err and "collision" not in err and "refused" not in err, err


def test_a_plant_that_receives_commands_before_it_measured_is_refused(ros_procs):
    """Commands for another plant's stamps reach a plant that has not sent a measurement (a second
    stack whose plant found the running controller before the running plant): refused in one
    line naming the command topic, exit 2, nothing stepped."""
    import rclpy

    from ifoadrc_ros import topics, transport
    from ifoadrc_ros._collision import EXIT_REFUSED
    from ifoadrc_ros.cdr import JointStateCodec

    rclpy.init(args=[])
    done = threading.Event()
    th = None
    try:
        node = rclpy.create_node("running_controller")
        pub = node.create_publisher(transport.TOPIC_CLASS[topics.COMMAND], topics.COMMAND, transport.LOOP_QOS)
        node.create_subscription(transport.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT, lambda _: None,
                                 transport.LOOP_QOS, raw=True)  # the plant's peer, as far as the graph goes
        send = transport.raw_publisher(pub)
        codec = JointStateCodec(("u_d_V", "u_q_V"))

        def answers() -> None:  # a running loop's commands, stamped with its plant's time
            k = 10_000
            while not done.is_set():
                k += 1
                send(codec.encode(0, k * 62_500, (0.0, 1.0)))
                time.sleep(0.002)

        th = threading.Thread(target=answers, daemon=True)
        th.start()
        plant = ros_procs.start("plant", node_cmd("plant"), stderr=subprocess.PIPE)
        _, err = plant.popen.communicate(timeout=25)
    finally:
        done.set()
        if th is not None:
            th.join(timeout=2)
        rclpy.try_shutdown()
    assert plant.popen.returncode == EXIT_REFUSED, err
    _one_refusal(err, "refused: commands arrive on /command before this plant sent a measurement (stamped t = 0.")
    assert "finished" not in err and all("stopped: 0 steps" in x for x in err.splitlines() if "stopped:" in x), err
