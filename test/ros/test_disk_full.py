"""A full disk under the recorder and under ``ifoadrc bag repair``: one line that says what was kept,
no traceback, no leftovers, and the bag repaired once there is space.

The disk is a 192 KiB tmpfs when the test may mount one (root, as on CI); elsewhere the MCAP
writer's low-level write raises ENOSPC past the same size (the same ``OSError`` a full disk gives).
"""
from __future__ import annotations

import errno
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

from ifoadrc_core.bags import open_bag

pytest.importorskip("rclpy")

DISK_BYTES = 192 * 1024


@pytest.fixture
def small_disk(tmp_path, monkeypatch):
    """A directory on a file system that holds about :data:`DISK_BYTES`."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    try:
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs", str(mnt)],
                                 capture_output=True).returncode == 0
    except OSError:  # no mount(8)
        mounted = False
    if not mounted:
        from ifoadrc_core.bags import _mcap_writer

        real = _mcap_writer.McapFileWriter._write

        def write(self, data):
            if str(self.path).startswith(str(mnt)) and self._offset + len(data) > DISK_BYTES:
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(self, data)

        monkeypatch.setattr(_mcap_writer.McapFileWriter, "_write", write)
    try:
        yield mnt
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_recorder_and_repair_on_a_full_disk(small_disk, ros_env, tmp_path, capsys):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from ifoadrc_ros._signals import StopFlag
    from ifoadrc_ros.cli import main as cli
    from ifoadrc_ros.recorder import Recorder

    bag_dir = small_disk / "bag"
    rclpy.init(args=["test", "--ros-args", "-p", f"output:={bag_dir}", "-p", "compression:=none",
                     "-p", "chunk_size_bytes:=16384", "-p", "topics:=['/big:sensor_msgs/msg/JointState']",
                     "-p", "ready_topics:=['/big']", "-p", "parameter_events:=false"])
    stop = StopFlag()
    sent = []
    try:
        rec = Recorder()
        peer = rclpy.create_node("big_publisher")
        pub = peer.create_publisher(JointState, "/big", 1000)

        def publish() -> None:  # 4 KB per message: the disk is full after about 45
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                time.sleep(0.02)
            while not stop.is_set() and time.monotonic() < deadline and len(sent) < 400:
                pub.publish(JointState(name=["q"], position=[float(len(sent))] * 500))
                sent.append(1)
                time.sleep(0.002)
            stop.set()  # the recorder must have stopped by itself long before

        th = threading.Thread(target=publish, daemon=True)
        th.start()
        ex = SingleThreadedExecutor()
        ex.add_node(rec)
        code = rec.run(ex, stop)
        summary = rec.close()
        stop.set()
        th.join(timeout=5)
        ex.shutdown(timeout_sec=1.0)
        rec.destroy_node()
        peer.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert code == 1 and len(sent) < 400, (code, len(sent))
    assert "No space left on device" in summary and "in " in summary and "complete chunks" in summary, summary
    kept = int(summary.split("kept ")[1].split(" ")[0])
    assert kept > 0 and "\n" not in summary and len(summary) <= 300
    assert not (bag_dir / "metadata.yaml").exists()

    # repair on the full disk fails in one line and leaves nothing behind
    before = sorted(p.name for p in bag_dir.iterdir())
    assert cli(["bag", "repair", str(bag_dir)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "the bag is unchanged" in err, err
    assert "None" not in err and "Traceback" not in err
    assert sorted(p.name for p in bag_dir.iterdir()) == before

    # with space, the repair keeps exactly what the recorder said
    roomy = tmp_path / "roomy"
    shutil.copytree(bag_dir, roomy)
    assert cli(["bag", "repair", str(roomy)]) == 0
    with open_bag(roomy) as bag:
        assert bag.complete and bag.message_count == kept


def test_metadata_write_failure_removes_its_temporary_file(tmp_path, monkeypatch):
    from ifoadrc_core.bags import _metadata

    (tmp_path / "metadata.yaml").write_text("old\n")

    def full(self, *args, **kwargs):
        Path.write_bytes(self, b"partial")  # what a full disk leaves before the error
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(OSError):
        _metadata.write_metadata(tmp_path, {"x": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metadata.yaml"]
    assert (tmp_path / "metadata.yaml").read_text() == "old\n"
