"""Bags without ROS: writer format, both independent readers agree, metadata.yaml v9, columns."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from bag_messages import TS, T, float64, stamp, write_bag
from ifoadrc_core.bags import (
    ROOT_KEY, BagWriter, encode_parameter_event, message_definition, open_bag, read_parameter_log,
    validate_metadata)


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("bags") / "run")


def test_both_independent_readers_agree_with_ours(bag_dir):
    ours = {}
    with open_bag(bag_dir) as bag:
        for raw, msg in bag.decoded():
            ours.setdefault(raw.topic, []).append((raw.log_time_ns, raw.data))
    with AnyReader([bag_dir]) as reader:
        rosbags = {}
        for conn, t, data in reader.messages():
            rosbags.setdefault(conn.topic, []).append((t, bytes(data)))
            reader.deserialize(data, conn.msgtype)
    mcap = {}  # the mcap library with mcap-ros2-support's decoder
    with open(bag_dir / "run_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            mcap.setdefault(channel.topic, []).append((message.log_time, message.data, decoded))
    assert {k: len(v) for k, v in ours.items()} == {k: len(v) for k, v in rosbags.items()} == \
        {k: len(v) for k, v in mcap.items()} == {"/plant/state": 3000, "/controller/cmd": 1500,
                                                 "/diagnostics": 30,
                                                 "/ifoadrc/parameter_snapshot": 1}
    for topic in ours:
        assert ours[topic] == rosbags[topic] == [(t, d) for t, d, _ in mcap[topic]]
    # decoded values agree field by field
    with AnyReader([bag_dir]) as reader:
        conns = [c for c in reader.connections if c.topic == "/plant/state"]
        decoded = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages(conns)]
    for a, (_, _, b) in zip(decoded, mcap["/plant/state"]):
        assert list(a.name) == list(b.name) and list(a.position) == list(b.position)
        assert a.header.frame_id == b.header.frame_id and a.header.stamp.nanosec == \
            b.header.stamp.nanosec


def test_columns_equal_rosbags_decoding_for_every_field(bag_dir):
    with open_bag(bag_dir) as bag:
        series = bag.read_series(["/plant/state", "/controller/cmd", "/diagnostics"])
    with AnyReader([bag_dir]) as reader:
        by_topic = {}
        for c, t, d in reader.messages():
            by_topic.setdefault(c.topic, []).append((t, reader.deserialize(d, c.msgtype)))
    js, cmd, diag = series["/plant/state"], series["/controller/cmd"], series["/diagnostics"]
    ref = by_topic["/plant/state"]
    np.testing.assert_array_equal(js.log_time_ns, [t for t, _ in ref])
    np.testing.assert_array_equal(js["position"], [m.position for _, m in ref])
    np.testing.assert_array_equal(js["velocity"], [m.velocity for _, m in ref])
    assert js["effort"].shape == (3000, 0)
    assert list(js["header.frame_id"]) == [m.header.frame_id for _, m in ref]
    np.testing.assert_array_equal(js.stamp_ns(), np.arange(3000) * 62_500)
    np.testing.assert_array_equal(js.named("velocity", "i_q"), 0.5 * np.arange(3000))
    np.testing.assert_array_equal(js.sequence, np.arange(1, 3001))
    np.testing.assert_array_equal(js.publish_time_ns, js.log_time_ns - 7)
    np.testing.assert_array_equal(cmd["data"], [m.data for _, m in by_topic["/controller/cmd"]])
    # variable layout (1 or 2 statuses, strings of varying length): missing entries are None
    ref = by_topic["/diagnostics"]
    assert list(diag["status[0].values[0].value"]) == [m.status[0].values[0].value for _, m in ref]
    assert list(diag["status[0].message"]) == [m.status[0].message for _, m in ref]
    second = [m.status[1].name if len(m.status) > 1 else None for _, m in ref]
    assert list(diag["status[1].name"]) == second


def test_metadata_yaml_is_rosbag2_version_9_field_by_field(bag_dir):
    import yaml

    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())
    assert list(meta) == [ROOT_KEY]
    info = meta[ROOT_KEY]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["duration"] == {"nanoseconds": 10_000 + 2999 * 62_500 - 1_000}  # last - first
    assert info["starting_time"] == {"nanoseconds_since_epoch": 1_000}
    assert info["message_count"] == 4531
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["files"] == [{"path": "run_0.mcap", "starting_time": info["starting_time"],
                              "duration": info["duration"], "message_count": 4531}]
    assert info["custom_data"] == {"note": "test"} and info["ros_distro"] == "kilted"
    topics = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    js = topics["/plant/state"]
    assert list(js) == ["topic_metadata", "message_count"] and js["message_count"] == 3000
    tm = js["topic_metadata"]
    assert list(tm) == ["name", "type", "serialization_format", "offered_qos_profiles",
                        "type_description_hash"]
    assert tm["type"] == "sensor_msgs/msg/JointState" and tm["serialization_format"] == "cdr"
    infinite = {"sec": 9223372036, "nsec": 854775807}
    assert tm["offered_qos_profiles"] == [{
        "history": "keep_last", "depth": 100, "reliability": "reliable", "durability": "volatile",
        "deadline": infinite, "lifespan": infinite, "liveliness": "automatic",
        "liveliness_lease_duration": infinite, "avoid_ros_namespace_conventions": False}]
    share = Path(sys.prefix) / "share/sensor_msgs/msg/JointState.json"
    if share.exists():  # the hash rosidl generated for the installed package
        hashes = json.loads(share.read_text())["type_hashes"]
        assert tm["type_description_hash"] == hashes[0]["hash_string"]
    assert tm["type_description_hash"] == TS.hash_rihs01("sensor_msgs/msg/JointState")
    assert validate_metadata(meta) == []
    broken = json.loads(json.dumps(meta))
    del broken[ROOT_KEY]["files"][0]["path"]
    broken[ROOT_KEY]["message_count"] = "many"
    assert validate_metadata(broken) == [
        f"{ROOT_KEY}.message_count='many' has the wrong type"]


def test_mcap_file_is_chunked_compressed_indexed_with_ros2msg_schemas(bag_dir, tmp_path):
    with open(bag_dir / "run_0.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2"
        assert sum(1 for _ in reader.iter_messages()) == 4531  # every chunk CRC checked
    assert len(summary.chunk_indexes) > 10
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert all(c.message_index_offsets and c.compressed_size < c.uncompressed_size
               for c in summary.chunk_indexes)
    assert summary.statistics.message_count == 4531
    assert len(summary.metadata_indexes) == 2  # ifoadrc.recording + rosbag2
    schemas = {s.name: s for s in summary.schemas.values()}
    js = schemas["sensor_msgs/msg/JointState"]
    assert js.encoding == "ros2msg"
    assert js.data.decode() == message_definition("sensor_msgs/msg/JointState").text
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
    lz4 = write_bag(tmp_path / "lz4", n=500, compression="lz4")
    with open(lz4 / "lz4_0.mcap", "rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {"lz4"}
    with AnyReader([lz4]) as reader:
        assert reader.message_count == 500 + 250 + 5 + 1


def test_message_definition_is_rosbag2s_concatenation():
    text = message_definition("sensor_msgs/msg/JointState").text
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header",
                                                      "MSG: builtin_interfaces/Time"]
    own = Path(sys.prefix) / "share/sensor_msgs/msg/JointState.msg"
    if own.exists():
        assert parts[0] == own.read_text()
    from rosbags.typesys import get_types_from_msg

    types = get_types_from_msg(text, "sensor_msgs/msg/JointState")
    assert types["sensor_msgs/msg/JointState"] == TS.fielddefs["sensor_msgs/msg/JointState"]
    assert set(types) == {"sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                          "builtin_interfaces/msg/Time"}


def test_parameter_snapshot_and_changes(tmp_path):
    values = {"k": 1.5, "algo": "ifo", "n": 3, "on": True, "v": [1.0, 2.5], "ids": [1, 2],
              "names": ["a", "b"], "raw": b"\x01\x02", "unset": None}
    events = T["rcl_interfaces/msg/ParameterEvent"]
    param = T["rcl_interfaces/msg/Parameter"]
    pv = T["rcl_interfaces/msg/ParameterValue"]
    change = events(stamp=stamp(5), node="/plant", new_parameters=[], deleted_parameters=[],
                    changed_parameters=[param(name="k", value=pv(
                        type=3, bool_value=False, integer_value=0, double_value=2.0,
                        string_value="", byte_array_value=np.zeros(0, np.uint8),
                        bool_array_value=np.zeros(0, bool), integer_array_value=np.zeros(0, np.int64),
                        double_array_value=np.zeros(0), string_array_value=[]))])
    with BagWriter(tmp_path / "p") as bag:
        snap = bag.add_topic("/ifoadrc/parameter_snapshot", "rcl_interfaces/msg/ParameterEvent")
        ev = bag.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
        bag.write(ev, 50, bytes(TS.serialize_cdr(change, "rcl_interfaces/msg/ParameterEvent")))
        bag.write(snap, 100, encode_parameter_event("/plant", values, 100))
        bag.write(ev, 200, bytes(TS.serialize_cdr(change, "rcl_interfaces/msg/ParameterEvent")))
    with open_bag(tmp_path / "p") as bag:
        log = read_parameter_log(bag)
    assert log.snapshot == {"/plant": values} and log.snapshot_time_ns == {"/plant": 100}
    assert [(c.log_time_ns, c.name, c.value, c.kind) for c in log.changes] == \
        [(200, "k", 2.0, "changed")]  # the change before the snapshot is already in it
    assert log.at("/plant", 150)["k"] == 1.5 and log.at("/plant", 200)["k"] == 2.0
    with AnyReader([tmp_path / "p"]) as reader:
        msgs = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages()]
    assert msgs[1].node == "/plant" and len(msgs[1].new_parameters) == len(values)


def test_a_change_racing_with_the_snapshot_request_is_not_lost(tmp_path):
    """The recorder logs a snapshot at the time it requested the parameters and writes it when
    the answer comes; a set logged in between (written to the file before the snapshot) must be
    applied on top of the snapshot, whether or not the answer already held it."""
    with BagWriter(tmp_path / "r") as bag:
        snap = bag.add_topic("/ifoadrc/parameter_snapshot", "rcl_interfaces/msg/ParameterEvent")
        ev = bag.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
        bag.write(ev, 100, encode_parameter_event("/controller", {}, 100, changed={"gain_scale": 1.4}))
        bag.write(ev, 120, encode_parameter_event("/controller", {}, 120, changed={"ifo.kp": 1050.0}))
        bag.write(snap, 100, encode_parameter_event("/controller", {"ifo.kp": 750.0, "algorithm": "ifo"}, 100))
    with open_bag(tmp_path / "r") as bag:
        log = read_parameter_log(bag)
    assert log.snapshot_time_ns == {"/controller": 100}
    assert log.at("/controller", 110)["ifo.kp"] == 750.0 and log.at("/controller", 110)["gain_scale"] == 1.4
    assert log.at("/controller", 120)["ifo.kp"] == 1050.0 and log.at("/controller", 130)["algorithm"] == "ifo"


def test_writer_rejects_bad_configuration(tmp_path):
    with pytest.raises(ValueError, match="compression='gzip' is not supported"):
        BagWriter(tmp_path / "a", compression="gzip")
    write_bag(tmp_path / "b", n=10)
    from ifoadrc_core.bags import BagError

    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "b")
    with pytest.raises(ValueError, match="chunk_size_bytes=10 is out of range"):
        BagWriter(tmp_path / "c", chunk_size_bytes=10)


def test_messages_out_of_order_across_chunks_come_back_in_log_time_order(tmp_path):
    rng = np.random.default_rng(1)
    times = 1_000 + rng.permutation(4000) * 1000  # unique, shuffled: chunks overlap in time
    with BagWriter(tmp_path / "shuffled", chunk_size_bytes=2048) as bag:
        cid = bag.add_topic("/x", "std_msgs/msg/Float64")
        for t in times:
            bag.write(cid, int(t), float64(float(t)))
    with open_bag(tmp_path / "shuffled") as bag:
        assert len(bag.contents.chunks) > 20
        got = [m.log_time_ns for m in bag.messages()]
        series = bag.series("/x")
    assert got == sorted(times.tolist())
    np.testing.assert_array_equal(series["data"], np.sort(times).astype(float))
    with AnyReader([tmp_path / "shuffled"]) as reader:
        assert [t for _, t, _ in reader.messages()] == got


def test_the_bag_layer_and_its_command_do_not_import_ros():
    import subprocess

    code = ("import sys, ifoadrc_core.bags, ifoadrc_core.studies.bag; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'ifoadrc_ros', 'rosidl_runtime_py', 'sensor_msgs')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
