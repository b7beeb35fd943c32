"""Recorder node across processes: exact content, parameter snapshot, drops, SIGINT/SIGTERM/SIGKILL.

Each test runs its own ROS graph (bags_helpers.ros_env) and kills every process it starts.
"""
from __future__ import annotations

import signal
import struct
from pathlib import Path

import numpy as np
import pytest

from bags_helpers import CMD, HELPER, JOINTS, STATE, procs, recorder_args, wait_for  # noqa: F401
from ifoadrc_core.bags import (
    ROOT_KEY, SNAPSHOT_TOPIC, SignalRef, observer_replay, open_bag, read_parameter_log, repair_bag)

pytest.importorskip("rclpy")
TOPICS = (f"topics:=['{STATE}:sensor_msgs/msg/JointState','{CMD}:std_msgs/msg/Float64',"
          "'/clock:rosgraph_msgs/msg/Clock','/parameter_events:rcl_interfaces/msg/ParameterEvent']")


def _custom(bag) -> dict:
    return bag.metadata[ROOT_KEY]["custom_data"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_records_every_message_exactly_and_the_parameter_snapshot(procs, tmp_path, sig):
    n = 2000
    out = tmp_path / "bag"
    rec = procs.start(*recorder_args(out, TOPICS, "snapshot_nodes:=['plant','ghost']",
                                     "snapshot_timeout_s:=4.0", "chunk_size_bytes:=32768",
                                     f"ready_topics:=['{STATE}','{CMD}','/clock']"),
                      name="recorder")
    pub = procs.start(HELPER, "publish", str(n), "4000", "1", "2.5", "1", name="pub")
    pub.wait(timeout=40)
    assert pub.returncode == 0, procs.output(pub)
    wait_for(lambda: "ghost" in procs.output(rec), 10, "the snapshot timeout")
    assert f"ready: matched the publishers of {STATE}, {CMD}, /clock" in procs.output(rec)
    procs.signal(rec, sig)
    rec.wait(timeout=20)
    assert rec.returncode == 0, procs.output(rec)
    assert "recorder: wrote" in procs.output(rec) and "0 dropped" in procs.output(rec)

    with open_bag(out) as bag:
        assert bag.complete and bag.problems == []
        assert not [k for k in _custom(bag) if k.startswith("ifoadrc.missed_at_start./bagtest")], \
            sorted(_custom(bag).items())
        assert {t: bag.topics[t].message_count for t in (STATE, CMD, "/clock")} == \
            {STATE: n, CMD: n, "/clock": n}, procs.output(rec) + procs.output(pub)
        custom = _custom(bag)
        assert custom["ifoadrc.dropped"] == "0"
        assert custom["ifoadrc.snapshot_missing"] == "/ghost"
        series = bag.read_series([STATE, CMD, "/clock"])
        state = series[STATE]
        i = np.arange(n)
        np.testing.assert_array_equal(state.named("position", "rotor"), i)
        np.testing.assert_array_equal(state["velocity"][:, 0], 0.5 * i)
        np.testing.assert_array_equal(state["effort"][:, 2], -i)
        assert (state["name"] == JOINTS).all()
        np.testing.assert_array_equal(state.stamp_ns(), i * 62_500)
        np.testing.assert_array_equal(series[CMD]["data"], 0.25 * i)
        np.testing.assert_array_equal(series["/clock"].stamp_ns("clock"), i * 62_500)
        # publish sequence numbers 1..n, receive times ordered and after publish times
        np.testing.assert_array_equal(state.sequence, i + 1)
        assert np.all(state.log_time_ns >= state.publish_time_ns)
        params = read_parameter_log(bag)
        assert params.snapshot["/plant"] == {"gain_scale": 1.0, "algorithm": "ifo",
                                             "fo_order": 7, "flags": [True, False],
                                             "use_sim_time": False,
                                             "start_type_description_service": True}
        changes = [c for c in params.changes if c.node == "/plant" and c.name == "gain_scale"]
        # the publisher declares gain_scale = 1.0 at start-up: whether that "new" event reaches the
        # recorder depends on when discovery matched /parameter_events (both are correct records);
        # the change to 1.4 during the run must be there exactly once
        assert [(c.kind, c.value) for c in changes if c.kind != "new"] == [("changed", 1.4)]
        assert all(c.value == 1.0 for c in changes if c.kind == "new")
        assert params.at("/plant", bag.time_range_ns[1])["gain_scale"] == 1.4
        assert bag.topics[SNAPSHOT_TOPIC].message_count == 1


def _complete_chunks(mcap: Path) -> int:
    """Independent count: chunk records wholly inside the (truncated) file."""
    data, pos, count = mcap.read_bytes(), 8, 0
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            break
        count += opcode == 0x06
        pos += 9 + length
    return count


def test_sigkill_mid_run_every_complete_chunk_is_recovered(procs, tmp_path):
    out = tmp_path / "killed"
    rec = procs.start(*recorder_args(out, TOPICS, "snapshot_nodes:=['plant']",
                                     "chunk_size_bytes:=16384", "flush_period_s:=0.2",
                                     f"ready_topics:=['{STATE}','{CMD}','/clock']"),
                      name="recorder")
    pub = procs.start(HELPER, "publish", "200000", "3000", "1", "0", "1", name="pub")
    mcap = out / "killed_0.mcap"
    wait_for(lambda: mcap.exists() and mcap.stat().st_size > 300_000, 30, "recorded data")
    procs.signal(rec, signal.SIGKILL)
    rec.wait(timeout=10)
    procs.signal(pub, signal.SIGKILL)
    assert not (out / "metadata.yaml").exists()
    with pytest.raises(Exception, match="truncated"):
        open_bag(out)
    chunks = _complete_chunks(mcap)
    with open_bag(out, tolerant=True) as bag:
        assert len(bag.contents.chunks) == chunks > 5
        state = bag.series(STATE)
        k = len(state)
    # the recovered messages are a gap-free prefix of what was published
    np.testing.assert_array_equal(state.named("position", "rotor"), np.arange(k))
    report = repair_bag(out)
    assert report.action == "rewritten" and report.topics[STATE] == k
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts[STATE] == k
        assert sum(1 for _ in reader.messages()) == reader.message_count
    with open_bag(out) as bag:
        assert bag.complete and bag.metadata is not None
        assert _custom(bag)["repaired"].startswith(f"recovered {chunks} complete chunks")
    assert repair_bag(out).action == "none"


def test_drops_are_counted_from_sequence_gaps(procs, tmp_path):
    n = 30000
    out = tmp_path / "lossy"
    rec = procs.start(*recorder_args(out, f"topics:=['{STATE}:sensor_msgs/msg/JointState']",
                                     "queue_depth:=1", "snapshot_nodes:=['']",
                                     "snapshot_timeout_s:=0.0"), name="recorder")
    pub = procs.start(HELPER, "publish", str(n), "0", "1", "1.0", name="pub")
    pub.wait(timeout=60)
    procs.signal(rec, signal.SIGINT)
    rec.wait(timeout=20)
    with open_bag(out) as bag:
        seq = bag.series(STATE).sequence
        dropped = int(_custom(bag)["ifoadrc.dropped"])
    # every missing publisher sequence number between the first and last recorded is counted
    assert dropped == int(seq[-1] - seq[0] + 1) - len(seq)
    print(f"recorded {len(seq)} of {n}, {dropped} dropped (KEEP_LAST 1)")
    assert np.all(np.diff(seq) >= 1)


def test_stack_record_writes_a_self_describing_bag_of_the_real_nodes(procs, tmp_path):
    """``ifoadrc stack --record`` with a speed step: every plant step recorded, both parameter
    snapshots, exact accounting of what was sent before the recorder matched; and the observer
    replayed offline over the recorded y and u (``ifoadrc observe``, ESO built from the
    controller's snapshot) reproduces the controller's recorded estimates."""
    from ifoadrc_ros.controller_params import servo_config
    from ifoadrc_ros.topics import TOPIC_TYPES

    out = tmp_path / "stackbag"
    stack = procs.start("-m", "ifoadrc_ros.cli", "stack", "--record", str(out), "--duration",
                        "0.05", "--plant-param", "start_delay_s:=2.5", "--controller-param",
                        "reference.values_rpm:=[1000.0]", "--log-dir", str(tmp_path / "logs"),
                        name="stack")
    stack.wait(timeout=90)
    assert stack.returncode == 0, procs.output(stack)
    steps = int(0.05 * 16000)
    with open_bag(out) as bag:
        assert bag.complete
        for name, msgtype in TOPIC_TYPES.items():
            full = name if name.startswith("/") else f"/{name}"
            if full in bag.topics:
                assert bag.topics[full].msgtype == msgtype
        custom = _custom(bag)
        assert custom["ifoadrc.dropped"] == "0"
        series = bag.read_series(["/measurement", "/command", "/estimates"])
        assert len(series["/measurement"]) == steps  # the plant waits for the recorder
        np.testing.assert_array_equal(series["/measurement"].sequence, np.arange(1, steps + 1))
        missed = {t: int(custom.get(f"ifoadrc.missed_at_start./{t}", 0))
                  for t in ("command", "estimates")}
        assert len(series["/command"]) + missed["command"] == steps
        np.testing.assert_array_equal(series["/command"].stamp_ns(),
                                      series["/measurement"].stamp_ns()[missed["command"]:])
        params = read_parameter_log(bag)
        assert {"/plant", "/controller"} <= set(params.snapshot)
        assert params.snapshot["/controller"]["reference.values_rpm"] == [1000.0]
        assert missed["estimates"] == 0, "estimates sent before the recorder matched"
        cfg = servo_config(params.snapshot["/controller"])
        trace = observer_replay(bag, cfg.speed_loop.eso,
                                SignalRef("/measurement", "position", "speed_rpm",
                                          scale=cfg.scaling.k1),
                                SignalRef("/estimates", "position", "u"))
    est = series["/estimates"]
    recorded = np.column_stack([est.named("position", f"z_{i}") for i in (1, 2, 3)])
    assert trace.estimates.shape == (steps // 2, 4) and recorded.shape == (steps // 2, 3)
    assert np.abs(recorded).max() > 1.0  # the speed step excited the observer
    relative = np.abs(trace.estimates[:, :3] - recorded).max(axis=0) / np.abs(recorded).max(axis=0)
    # offline standalone ESO vs the controller's fused observer update: another grouping of the same
    # sums (IFO gains up to w_o^3 cancel), relative to the largest estimate; measured ~1e-12
    assert np.all(relative < 1e-9), relative
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        assert reader.message_count == bag.message_count
        for conn, _, data in reader.messages():
            reader.deserialize(data, conn.msgtype)
    from ifoadrc_ros.observe import main as observe

    assert observe([str(out), "--out", str(tmp_path / "z.csv")]) == 0  # the same replay as a command
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "z.csv", delimiter=",", skiprows=1)[:, 3:], trace.estimates)
