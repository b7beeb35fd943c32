"""No message lost at the start of a recorded run (issue 14 item 5).

``ifoadrc stack --record`` starts the plant only when every recorded loop topic is matched on both
sides: the recorder's readers matched every publisher (its latched ``recorder/ready``), the plant's
writers their subscribers (``min_subscribers``, ``min_clock_subscribers``) and the controller's
writers theirs before it subscribes to the measurement (``min_command_subscribers``,
``min_estimates_subscribers``). Thirty short recorded runs (0.05 s, 800 lockstep steps) with the
stack's own parameters (``stack._stack_values``): the plant and the controller in a host process
with a fresh context (DDS participant) each per run (``test/loop_host.py``), a fresh recorder in
the test process, created before, with or after the loop nodes. Each bag holds every measurement,
command, estimate and /clock the nodes sent, from the first (sequence 1), as many as the plant's
and the controller's step counts, and reports no drop and nothing missed at the start.
"""
from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ros_helpers import PY, ROOT  # noqa: E402

DURATION_S = 0.05
STEPS = round(DURATION_S * 16000)
CLOCK_EVERY = 16  # 16 kHz plant, /clock at 1 kHz (clock_rate_hz)
SPEED_LOOP_DIVIDER = 2  # one estimate per speed-loop sample (estimates_every 1)
RUNS_PER_TEST = 5
TESTS = 6
#: wall time between asking the host for a run and creating the recorder: before, with, after the loop nodes
RECORDER_DELAYS_S = (0.0, 0.15, 0.4)
#: longest wait for the recorder to have every message after the plant finished. The tail of a burst
#: lost under load is repaired at the writer's next periodic heartbeat (Fast DDS: every 3 s; seen:
#: 2.6-2.9 s after the run in about half of the runs under pytest): three periods. A message sent
#: before the writer matched the recorder is never repaired (volatile): it stays missing.
DELIVERY_TIMEOUT_S = 10.0
TOPICS = ("/measurement", "/command", "/estimates", "/clock")


def _values(bag_dir: Path) -> dict:
    from ifoadrc_ros import stack

    plant, ctrl = stack._stack_values(stack.build_parser().parse_args(
        ["--record", str(bag_dir), "--duration", str(DURATION_S)]))
    return {"plant": plant, "controller": ctrl}


def _expected(answer: dict) -> dict[str, int]:
    """Messages per topic that the nodes sent in the run (from their step counts)."""
    steps, ctrl = answer["counts"]["steps"], answer["controller_steps"]
    return {"/measurement": steps, "/command": ctrl, "/estimates": ctrl // SPEED_LOOP_DIVIDER,
            "/clock": steps // CLOCK_EVERY}


def _record(out: Path, values: dict, host: subprocess.Popen, delay_s: float) -> dict:
    """One recorded run: ask the host for a run, create a recorder after ``delay_s``, stop it once it
    has every message the nodes sent (or after :data:`DELIVERY_TIMEOUT_S`); the host's answer."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ifoadrc_ros.recorder import Recorder
    from ifoadrc_ros.topics import recorder_topics

    host.stdin.write(json.dumps(values) + "\n")
    host.stdin.flush()
    time.sleep(delay_s)
    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    rec = ex = None
    stop = threading.Event()
    try:
        rec = Recorder(context=ctx, parameter_overrides=[
            Parameter("output", value=str(out)), Parameter("topics", value=recorder_topics("")),
            Parameter("snapshot_nodes", value=[""]), Parameter("status_period_s", value=0.0)])
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(rec)
        loop = threading.Thread(target=rec.run, args=(ex, stop), daemon=True)
        loop.start()
        line = host.stdout.readline()
        answer = json.loads(line) if line else {}
        if answer.get("counts"):
            want = _expected(answer)
            deadline = time.monotonic() + DELIVERY_TIMEOUT_S
            while time.monotonic() < deadline and any(rec.received.get(t, 0) < n for t, n in want.items()):
                time.sleep(0.01)
            answer["recorder_received"] = rec.received
        stop.set()
        loop.join(timeout=10.0)
        return answer
    finally:
        stop.set()
        if rec is not None:
            rec.close()
            ex.shutdown(timeout_sec=1.0)
            rec.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _check_bag(out: Path, answer: dict) -> None:
    from ifoadrc_core.bags import ROOT_KEY, open_bag

    counts = answer["counts"]
    assert answer["code"] == 0 and counts["steps"] == STEPS and counts["timeouts"] == 0, answer
    assert answer["controller_steps"] == STEPS, answer
    with open_bag(out) as bag:
        custom = bag.metadata[ROOT_KEY]["custom_data"]
        assert custom["ifoadrc.dropped"] == "0", custom
        missed = {k: v for k, v in custom.items() if k.startswith("ifoadrc.missed_at_start.")
                  and k.split(".", 2)[2] in TOPICS}
        assert not missed, missed
        s = bag.read_series(list(TOPICS))
    stamps = np.arange(STEPS) * 62_500  # t_k = k ts, ts = 62.5 us
    want = {"/measurement": stamps, "/command": stamps, "/estimates": stamps[::SPEED_LOOP_DIVIDER],
            "/clock": stamps[::CLOCK_EVERY]}
    for topic, n in _expected(answer).items():
        got = s[topic]
        assert len(want[topic]) == n, (topic, n)
        # every message the node sent, from its first (sequence 1), once; in publication order. The bag
        # is in log-time (= receive-time) order, which differs from it where the middleware repaired a
        # lost sample (it arrives after later ones): sorted by sequence here
        order = np.argsort(got.sequence, kind="stable")
        np.testing.assert_array_equal(got.sequence[order], np.arange(1, n + 1), err_msg=f"{topic}: {answer}")
        np.testing.assert_array_equal(got.stamp_ns("clock" if topic == "/clock" else "header.stamp")[order],
                                      want[topic], err_msg=topic)


@pytest.fixture(scope="module")
def loop_host(ros_env_module, tmp_path_factory):
    """The plant-and-controller host process (``test/loop_host.py``) shared by the tests; its
    stderr goes to ``host.log`` (``.log`` attribute); ended (killed if need be) after the module."""
    env = dict(ros_env_module, PYTHONPATH=str(ROOT), AMENT_PREFIX_PATH=str(Path(PY).parents[1]))
    log = tmp_path_factory.mktemp("loop_host") / "host.log"
    with open(log, "w") as err:
        host = subprocess.Popen([PY, str(ROOT / "test" / "loop_host.py")], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=err, text=True, env=env, start_new_session=True)
    host.log = log
    try:
        # a warm-up run without a recorder: the host's imports and the nodes' kernels load here
        host.stdin.write(json.dumps({"plant": {"duration_s": 0.01}, "controller": {}}) + "\n")
        host.stdin.flush()
        line = host.stdout.readline()
        assert line and json.loads(line)["code"] == 0, f"warm-up run failed: {line!r} {log.read_text()[-2000:]}"
        yield host
    finally:
        host.stdin.close()
        try:
            host.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            host.kill()
            host.wait()
        host.stdout.close()


@pytest.mark.parametrize("batch", range(TESTS))
def test_every_message_of_a_recorded_run_is_in_the_bag(loop_host, tmp_path, batch):
    """Five recorded runs per test (thirty in all), the recorder created 0, 0.15 and 0.4 s after
    the host was asked for the run (the host's nodes take about 0.05-0.3 s to come up)."""
    assert loop_host.poll() is None, f"the loop host ended: {loop_host.log.read_text()[-2000:]}"
    for i in range(RUNS_PER_TEST):
        out = tmp_path / f"run{i}"
        answer = _record(out, _values(out), loop_host, RECORDER_DELAYS_S[(i + batch) % len(RECORDER_DELAYS_S)])
        assert answer, f"the loop host ended: {loop_host.log.read_text()[-2000:]}"
        _check_bag(out, answer)


def test_record_sets_every_start_gate():
    """``--record``: the plant waits for the recorder's ``ready`` and for its two measurement and one
    /clock subscribers; the controller for two command and one estimates subscribers."""
    plant, ctrl = _values(Path("bag")).values()
    assert (plant["start_on"], plant["min_subscribers"], plant["min_clock_subscribers"]) == ("recorder/ready", 2, 1)
    assert (ctrl["min_command_subscribers"], ctrl["min_estimates_subscribers"]) == (2, 1)


@pytest.fixture
def graph(ros_env):
    """A fresh context, a probe node in it and an executor: ``(context, probe, executor, spin_until)``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(args=[], context=ctx)
    probe = rclpy.create_node("probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)

    def spin_until(predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not predicate():
            ex.spin_once(timeout_sec=0.02)
        return predicate()

    try:
        yield ctx, probe, ex, spin_until
    finally:
        ex.shutdown(timeout_sec=1.0)
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_controller_subscribes_to_measurement_once_its_writers_matched(graph):
    """The controller (min 2 command, 1 estimates subscribers) shows no measurement subscriber, so a
    waiting plant does not start, until its writers matched that many readers (the missing start of
    commands and estimates of the issue: the recorder matched them, they had not matched it)."""
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros import transport
    from ifoadrc_ros.controller import ControllerNode

    ctx, probe, ex, spin_until = graph
    node = ControllerNode(Future(), context=ctx, parameter_overrides=[
        Parameter("min_command_subscribers", value=2), Parameter("min_estimates_subscribers", value=1)])
    ex.add_node(node)
    try:
        subscribed = lambda: probe.count_subscribers("/measurement") > 0
        sub = lambda topic: probe.create_subscription(transport.TOPIC_CLASS[topic], topic, lambda _m: None,
                                                      transport.LOOP_QOS, raw=True)
        for topic in ("command", "command"):
            sub(topic)
            assert not spin_until(subscribed, 0.5), f"subscribed with too few subscribers (after one on {topic})"
        sub("estimates")
        assert spin_until(subscribed, 10.0), "no measurement subscription after every writer matched"
        assert node._cmd_pub.get_subscription_count() == 2 and node._est_pub.get_subscription_count() == 1
    finally:
        ex.remove_node(node)
        node.destroy_node()


def test_plant_waits_for_its_clock_subscriber(graph):
    """The plant (min 1 /clock subscriber) does not start while only the controller's side is matched."""
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros import transport
    from ifoadrc_ros.plant import PlantNode

    ctx, probe, ex, spin_until = graph
    node = PlantNode(Future(), context=ctx, parameter_overrides=[Parameter("min_clock_subscribers", value=1)])
    ex.add_node(node)
    try:
        probe.create_publisher(transport.TOPIC_CLASS["command"], "command", transport.LOOP_QOS)
        got: list[bytes] = []
        probe.create_subscription(transport.TOPIC_CLASS["measurement"], "measurement", got.append,
                                  transport.LOOP_QOS, raw=True)
        assert not spin_until(lambda: node.timing.started, 1.0) and not got, "started without a /clock subscriber"
        probe.create_subscription(transport.TOPIC_CLASS["/clock"], "/clock", lambda _m: None, transport.LOOP_QOS)
        assert spin_until(lambda: node.timing.started and got, 10.0), "not started with its /clock subscriber"
    finally:
        ex.remove_node(node)
        node.destroy_node()
