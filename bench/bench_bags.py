"""Benchmark of the bag layer: writer cost, recorder sustained rate with zero
drops, and reading throughput on a bag of >= 10^6 messages.

Run: ``.venv/bin/python bench/bench_bags.py`` (about 3 min; ``--quick`` about 30 s). Prints
Markdown tables:

1. writer hot path, microseconds per message (median of ``--repeats``), 10^5 JointState
   messages of 104 bytes: ``BagWriter.write`` (ours, zstd and lz4) against the same-run
   baselines ``mcap.writer.Writer.add_message`` (zstd) and ``rosbags.rosbag2.Writer.write``
   (MCAP storage, zstd), with the ratio and the file size;
2. the recorder node (separate process, KEEP_LAST 1000 instead of KEEP_ALL, so a recorder
   that falls behind drops) against a publisher process sending JointState at fixed rates for
   ``--seconds`` each: achieved publish rate, messages recorded, drops counted by the
   recorder, recorder CPU per message above its idle cost (idle: the 1 ms poll loop); the
   sustained rate is the highest rate with all messages recorded and zero drops (the Python
   publisher itself tops out near 15-20 k msg/s on this host);
3. the real lockstep stack (``ifoadrc stack --duration 1``) without and with ``--record``:
   plant steps/s, messages recorded, drops, and messages the recorder could not receive
   because they were sent before it matched their publisher;
4. reading a bag of ``--messages`` (default 10^6) JointState messages: ``Bag.series`` (typed
   columns), ``Bag.messages`` (raw bytes, log-time order), and the same-run baselines rosbags
   ``AnyReader`` raw iteration and AnyReader + ``deserialize`` (on the first 10^5 messages,
   extrapolated), in messages/s.

Figures are printed, never asserted (tests do not time anything).
"""
from __future__ import annotations

import argparse
import os
import platform
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))
from ifoadrc_core.bags import BagWriter, open_bag  # noqa: E402

JS = "sensor_msgs/msg/JointState"


def template() -> tuple[bytes, int, int]:
    """A serialized JointState (3 joints) and the offsets of header.stamp.sec and position[0]."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    t = ts.types
    msg = t[JS](header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
        sec=0x11111111, nanosec=0), frame_id=""), name=["rotor", "i_d", "i_q"],
        position=np.array([1234.5, 0.0, 0.0]), velocity=np.zeros(3), effort=np.zeros(3))
    data = bytes(ts.serialize_cdr(msg, JS))
    return data, data.index(struct.pack("<i", 0x11111111)), data.index(struct.pack("<d", 1234.5))


def payloads(n: int) -> list[bytes]:
    data, stamp_at, pos_at = template()
    out = []
    buf = bytearray(data)
    for i in range(n):
        struct.pack_into("<iI", buf, stamp_at, i // 16000, (i % 16000) * 62_500)
        struct.pack_into("<d", buf, pos_at, float(i))
        out.append(bytes(buf))
    return out


def bench_writers(tmp: Path, n: int, repeats: int) -> None:
    msgs = payloads(n)
    results: dict[str, list[float]] = {}
    sizes: dict[str, int] = {}

    def run(label, make, write, close, size):
        for r in range(repeats):
            target = tmp / f"w_{label.replace(' ', '_')}_{r}"
            ctx = make(target)
            t0 = time.perf_counter()
            for i, m in enumerate(msgs):
                write(ctx, i, m)
            close(ctx)
            results.setdefault(label, []).append((time.perf_counter() - t0) / n * 1e6)
            sizes[label] = size(target)
            shutil.rmtree(target, ignore_errors=True) if target.is_dir() else target.unlink()

    for comp in ("zstd", "lz4"):
        def make(p, comp=comp):
            w = BagWriter(p, compression=comp)
            return w, w.add_topic("/s", JS)
        run(f"ours {comp}", make, lambda c, i, m: c[0].write(c[1], 1000 + i * 62_500, m),
            lambda c: c[0].close(), lambda p: sum(f.stat().st_size for f in p.iterdir()))

    from mcap.writer import CompressionType, Writer

    def make_mcap(p):
        f = open(p, "wb")
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        sid = w.register_schema(JS, "ros2msg", b"")
        return f, w, w.register_channel("/s", "cdr", sid, {})

    def close_mcap(c):
        c[1].finish()
        c[0].close()
    run("mcap.Writer zstd", make_mcap,
        lambda c, i, m: c[1].add_message(c[2], 1000 + i * 62_500, m, 1000 + i * 62_500),
        close_mcap, lambda p: p.stat().st_size)

    from rosbags.rosbag2 import StoragePlugin, Writer as RosbagsWriter
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)

    def make_rosbags(p):
        w = RosbagsWriter(p, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        w.open()
        return w, w.add_connection("/s", JS, typestore=store)
    run("rosbags Writer zstd", make_rosbags, lambda c, i, m: c[0].write(c[1], 1000 + i * 62_500, m),
        lambda c: c[0].close(), lambda p: sum(f.stat().st_size for f in p.iterdir()))

    base = statistics.median(results["ours zstd"])
    print(f"\n### Writer hot path ({n} JointState messages of {len(msgs[0])} B, median of "
          f"{repeats})\n")
    print("| writer | us/message | ratio to ours zstd | file MB |")
    print("|---|---:|---:|---:|")
    for label, times in results.items():
        med = statistics.median(times)
        print(f"| {label} | {med:.2f} | {med / base:.2f} | {sizes[label] / 1e6:.2f} |")


def bench_recorder(tmp: Path, rates: list[int], seconds: float) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(90 + os.getpid() % 10),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(ROOT),
               ROS_LOG_DIR=str(tmp / "roslog"))
    helper = str(ROOT / "test" / "bags_helpers.py")
    print(f"\n### Recorder node, sustained rate ({seconds:.0f} s per rate, JointState, "
          "KEEP_LAST 1000)\n")
    print("| target msg/s | published msg/s | recorded | dropped | recorder CPU us/msg (above idle) |")
    print("|---:|---:|---:|---:|---:|")
    sustained = 0
    for rate in rates:
        out = tmp / f"rec_{rate}"
        n = int(rate * seconds)
        log = open(tmp / f"rec_{rate}.log", "w+")
        rec = subprocess.Popen(
            [sys.executable, "-m", "ifoadrc_ros.recorder", "--ros-args", "-p", f"output:={out}",
             "-p", "topics:=['/bagtest/state:sensor_msgs/msg/JointState']", "-p",
             "queue_depth:=1000", "-p", "snapshot_nodes:=['']", "-p", "status_period_s:=0.0"],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            deadline = time.monotonic() + 30
            while "recording to" not in (tmp / f"rec_{rate}.log").read_text():
                if time.monotonic() > deadline or rec.poll() is not None:
                    raise RuntimeError("recorder did not start")
                time.sleep(0.05)
            idle0 = _cpu_s(rec.pid)
            time.sleep(1.0)
            cpu0, t0 = _cpu_s(rec.pid), time.monotonic()
            idle_per_s = cpu0 - idle0
            pub = subprocess.run([sys.executable, helper, "publish", str(n), str(rate), "1", "1.0"],
                                 env=env, capture_output=True, text=True, timeout=seconds * 4 + 60,
                                 start_new_session=True)
            cpu = _cpu_s(rec.pid) - cpu0 - idle_per_s * (time.monotonic() - t0)
            os.killpg(rec.pid, signal.SIGINT)
            rec.wait(timeout=30)
        finally:
            if rec.poll() is None:
                os.killpg(rec.pid, signal.SIGKILL)
        with open_bag(out) as bag:
            series = bag.series("/bagtest/state")
            dropped = int(bag.metadata["rosbag2_bagfile_information"]["custom_data"]
                          ["ifoadrc.dropped"])
            span = (series.publish_time_ns[-1] - series.publish_time_ns[0]) * 1e-9 \
                if len(series) > 1 else seconds
        achieved = (len(series) + dropped) / span if span > 0 else 0.0
        cpu_per_msg = cpu / max(len(series), 1) * 1e6
        ok = len(series) == n and dropped == 0
        sustained = max(sustained, int(achieved)) if ok else sustained
        print(f"| {rate} | {achieved:.0f} | {len(series)} of {n} | {dropped} | {cpu_per_msg:.1f} |"
              + ("" if pub.returncode == 0 else " (publisher failed)"))
        shutil.rmtree(out, ignore_errors=True)
    print(f"\nsustained with zero drops: {sustained} messages/s (highest rate above with every "
          "message recorded)")


def bench_lockstep(tmp: Path, duration_s: float) -> None:
    """The real stack in lockstep with and without the recorder: steps/s and drops."""
    import re

    env = dict(os.environ, ROS_DOMAIN_ID=str(90 + (os.getpid() + 1) % 10),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(ROOT),
               ROS_LOG_DIR=str(tmp / "roslog"))
    print(f"\n### Lockstep stack ({duration_s:g} s simulated = {int(duration_s * 16000)} plant "
          "steps), with and without the recorder\n")
    print("| run | steps/s | messages recorded | dropped | sent before the recorder matched |")
    print("|---|---:|---:|---:|---:|")
    for record in (False, True):
        logs = tmp / f"stack_logs_{record}"
        cmd = [sys.executable, "-m", "ifoadrc_ros.cli", "stack", "--duration", str(duration_s),
               "--log-dir", str(logs)] + (["--record", str(tmp / "stackbag")] if record else [])
        subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600,
                       start_new_session=True)
        plant = (logs / "plant.log").read_text()
        rate = re.search(r"\((\d+) steps/s\)", plant)
        row = f"| {'with recorder' if record else 'without recorder'} | " \
              f"{rate[1] if rate else '?'} |"
        if record:
            summary = re.search(r"(\d+) messages on \d+ topics, (\d+) dropped, (\d+) sent",
                                (logs / "recorder.log").read_text())
            row += f" {summary[1]} | {summary[2]} | {summary[3]} |" if summary else " ? | ? | ? |"
        else:
            row += " - | - | - |"
        print(row)
        shutil.rmtree(logs, ignore_errors=True)


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process and its children (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(x) for x in fields[11:15]) / os.sysconf("SC_CLK_TCK")


def bench_reading(tmp: Path, n: int) -> None:
    path = tmp / "big"
    msgs = payloads(min(n, 100_000))
    t0 = time.perf_counter()
    with BagWriter(path) as bag:
        cid = bag.add_topic("/plant/state", JS)
        for i in range(n):
            bag.write(cid, 1000 + i * 62_500, msgs[i % len(msgs)])
    t_write = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in path.iterdir())
    rows = []

    def timed(label, fn, count):
        t = time.perf_counter()
        got = fn()
        dt = time.perf_counter() - t
        rows.append((label, count / dt, dt, got))

    def series():
        with open_bag(path) as b:
            s = b.series("/plant/state")
            return float(s["position"][:, 0].sum()) + float(s.stamp_ns()[-1])
    timed("ifoadrc Bag.series (typed columns)", series, n)

    def raw():
        with open_bag(path) as b:
            return sum(1 for _ in b.messages())
    timed("ifoadrc Bag.messages (raw bytes)", raw, n)

    from rosbags.highlevel import AnyReader

    def anyreader_raw():
        with AnyReader([path]) as r:
            return sum(1 for _ in r.messages())
    timed("rosbags AnyReader.messages (raw bytes)", anyreader_raw, n)
    sub = min(n, 100_000)

    def anyreader_decode():
        with AnyReader([path]) as r:
            k = 0
            for c, _, d in r.messages():
                r.deserialize(d, c.msgtype)
                k += 1
                if k == sub:
                    return k
    timed(f"rosbags AnyReader + deserialize (first {sub})", anyreader_decode, sub)
    print(f"\n### Reading a bag of {n} JointState messages ({size / 1e6:.1f} MB zstd, written in "
          f"{t_write:.1f} s = {n / t_write / 1e3:.0f} k msg/s)\n")
    print("| reader | messages/s | seconds | ratio to Bag.series |")
    print("|---|---:|---:|---:|")
    base = rows[0][1]
    for label, rate, dt, _ in rows:
        print(f"| {label} | {rate:,.0f} | {dt:.2f} | {rate / base:.3f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--messages", type=int, default=1_000_000)
    parser.add_argument("--writer-messages", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rates", type=str, default="1000,2500,5000,10000,15000")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    parser.add_argument("--skip-recorder", action="store_true")
    args = parser.parse_args()
    if args.quick:
        args.messages, args.writer_messages, args.repeats = 100_000, 20_000, 1
        args.rates, args.seconds = "1000,5000", 2.0
    print(f"bench_bags on {platform.node()} ({os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}, load {os.getloadavg()[0]:.2f})")
    with tempfile.TemporaryDirectory(prefix="bench_bags_") as d:
        tmp = Path(d)
        bench_writers(tmp, args.writer_messages, args.repeats)
        if not args.skip_recorder:
            bench_recorder(tmp, [int(r) for r in args.rates.split(",")], args.seconds)
            bench_lockstep(tmp, 0.25 if args.quick else 1.0)
        bench_reading(tmp, args.messages)
    return 0


if __name__ == "__main__":
    sys.exit(main())
