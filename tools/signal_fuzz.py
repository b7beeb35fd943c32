"""SIGINT/SIGTERM at random moments of a node's start-up, run and shutdown.

Every run must end within a bound (no hang), print no traceback, and a recorder that opened its
bag must leave it complete: metadata.yaml written, its message count equal to what an
independent MCAP reader (``mcap``) finds and to the recorder's own summary line, nothing dropped.
A publisher in this process feeds the recorder (``measurement`` at ~500 Hz) so the bags hold
messages. Seeded: the same seed gives the same delays and signals.

    .venv/bin/python tools/signal_fuzz.py --runs 50                # plant, controller, recorder
    .venv/bin/python tools/signal_fuzz.py --runs 5 --nodes recorder --seed 7

The suite runs a few of these per node (``test/ros/test_signal_fuzz.py``).
"""
from __future__ import annotations

import argparse
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

NODES = ("plant", "controller", "recorder")
SIGNALS = (signal.SIGINT, signal.SIGTERM)
BOUND_S = 15.0  # a run that has not exited this long after its first signal hangs
_SUMMARY = re.compile(r"recorder: wrote .*?: (\d+) messages on \d+ topics, (\d+) dropped")


def node_command(node: str, bag_dir: Path) -> list[str]:
    """The node's program with parameters that let it run alone for a few seconds."""
    cmd = [sys.executable, "-m", f"ifoadrc_ros.{node}", "--ros-args"]
    if node == "recorder":
        cmd += ["-p", f"output:={bag_dir}", "-p", "topics:=[measurement]", "-p", "snapshot_nodes:=['']",
                "-p", "parameter_events:=false", "-p", "status_period_s:=0.0"]
    return cmd


def _bag_counts(bag_dir: Path) -> tuple[int | None, int | None]:
    """(metadata.yaml message_count, messages read from the .mcap files by ``mcap``)."""
    import yaml
    from mcap.reader import make_reader

    meta = bag_dir / "metadata.yaml"
    declared = None
    if meta.exists():
        declared = int(yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]["message_count"])
    found = 0
    for f in sorted(bag_dir.glob("*.mcap")):
        with open(f, "rb") as fh:
            found += sum(1 for _ in make_reader(fh).iter_messages())
    return declared, found


_FRAME = re.compile(r'^  File "([^"]+)"', re.M)
_FLAG_INSTALLERS = ("ifoadrc_ros/__init__.py", "ifoadrc_ros/_signals.py")


def before_flag(err: str) -> bool:
    """Whether ``err`` is a KeyboardInterrupt raised before the stop flag was installed: in the
    interpreter's start-up (site, runpy, imports) or while ``ifoadrc_ros/__init__`` installs it,
    i.e. with no frame of the node's own code. Python's default SIGINT handler is in force until
    then; nothing of the node has run (no bag is open), so such a run is counted apart, not failed."""
    if not err.rstrip().endswith("KeyboardInterrupt"):
        return False
    own = [f for f in _FRAME.findall(err) if "/ifoadrc_ros/" in f.replace("\\", "/")]
    return all(f.replace("\\", "/").endswith(_FLAG_INSTALLERS) for f in own)


def _stacks(err: str, frames: int = 6) -> str:
    """The innermost ``frames`` lines of each thread in a faulthandler dump (``err``)."""
    out, block = [], []
    for line in err.splitlines() + [""]:
        if line.startswith(("Thread 0x", "Current thread 0x")) or not line.strip():
            if block:
                out += [block[0]] + block[1:frames + 1]
            block = [line] if line.strip() else []
        elif block:
            block.append(line)
    return "\n".join(out) or err[-2000:]


def one_run(node: str, rng: random.Random, env: dict[str, str], workdir: Path, index: int) -> dict:
    """Start ``node``, signal it at a random moment (sometimes twice), check how it ended.

    Returns
    -------
    dict
        ``node, delay_s, signals, exit_s`` (from the first signal to the exit), ``rc``, ``ok`` and
        ``problem`` (why not ok).
    """
    delay = rng.uniform(0.0, 3.0)  # start-up takes ~1 s: the signal lands in start-up or run
    sigs = [rng.choice(SIGNALS)]
    second = rng.uniform(0.0, 0.5) if rng.random() < 0.3 else None  # a second one during shutdown
    if second is not None:
        sigs.append(rng.choice(SIGNALS))
    bag_dir = workdir / f"{node}_{index}"
    p = subprocess.Popen(node_command(node, bag_dir), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    time.sleep(delay)
    t_sig = time.monotonic()
    p.send_signal(sigs[0])
    if second is not None:
        time.sleep(second)
        if p.poll() is None:
            p.send_signal(sigs[1])
    problem, messages = "", None
    try:
        out, err = p.communicate(timeout=BOUND_S)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGABRT)  # PYTHONFAULTHANDLER: every thread's stack goes to stderr
        try:
            out, err = p.communicate(timeout=5.0)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, err = p.communicate()
        os.killpg(p.pid, signal.SIGKILL) if p.poll() is None else None
        problem = f"hung: not exited {BOUND_S:g} s after the signal; stacks:\n" + _stacks(err)
    exit_s = time.monotonic() - t_sig
    early = False
    if not problem and "Traceback" in err:
        early = before_flag(err)
        if not early:
            problem = "traceback: " + err.strip().splitlines()[-1][:200]
    if not problem and not early and p.returncode not in (0, -signal.SIGINT, -signal.SIGTERM):
        problem = f"exit code {p.returncode}: {err.strip()[-200:]}"
    if not problem and node == "recorder" and bag_dir.exists() and any(bag_dir.glob("*.mcap")):
        declared, found = _bag_counts(bag_dir)
        messages = found
        m = _SUMMARY.search(out + err)
        if declared is None:
            problem = "bag opened but no metadata.yaml"
        elif declared != found:
            problem = f"metadata.yaml says {declared} messages, the mcap reader finds {found}"
        elif m is None:
            problem = "no summary line"
        elif int(m.group(1)) != found or int(m.group(2)) != 0:
            problem = f"summary {m.group(0)!r} but {found} messages in the bag"
    return {"node": node, "delay_s": round(delay, 3), "signals": [signal.Signals(s).name for s in sigs],
            "exit_s": round(exit_s, 3), "rc": p.returncode, "messages": messages, "ok": not problem, "problem": problem,
            "before_flag": early}


class _Feeder:
    """Publishes JointState on ``measurement`` at ~500 Hz from this process (for the recorder)."""

    def __init__(self) -> None:
        import rclpy
        from sensor_msgs.msg import JointState

        rclpy.init(args=[])
        self._node = rclpy.create_node("signal_fuzz_feeder")
        self._pub = self._node.create_publisher(JointState, "measurement", 10)
        self._msg = JointState(name=["y"], position=[0.0])
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k = 0
        while not self._done.is_set():
            k += 1
            self._msg.header.stamp.sec = k
            self._pub.publish(self._msg)
            time.sleep(0.002)

    def close(self) -> None:
        import rclpy

        self._done.set()
        self._thread.join(timeout=2)
        self._node.destroy_node()
        rclpy.try_shutdown()


def fuzz(nodes: tuple[str, ...], runs: int, seed: int, env: dict[str, str] | None = None,
         progress=None) -> list[dict]:
    """``runs`` signalled runs of each node (see :func:`one_run`); the environment ``env``
    (default ``os.environ``) should isolate the ROS domain."""
    env = dict(os.environ if env is None else env)
    env.setdefault("PYTHONFAULTHANDLER", "1")  # a hung run's stacks (see one_run)
    results = []
    feeder = _Feeder() if "recorder" in nodes else None
    try:
        with tempfile.TemporaryDirectory(prefix="ifoadrc_signal_fuzz_") as tmp:
            for node in nodes:
                rng = random.Random(f"{seed}-{node}")
                for i in range(runs):
                    r = one_run(node, rng, env, Path(tmp), i)
                    results.append(r)
                    if progress:
                        progress(r)
    finally:
        if feeder is not None:
            feeder.close()
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=50, help="signalled runs per node (default 50)")
    ap.add_argument("--nodes", nargs="+", choices=NODES, default=list(NODES))
    ap.add_argument("--seed", type=int, default=20261220)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")),
                    help="ROS_DOMAIN_ID of the runs (default $ROS_DOMAIN_ID or 77)")
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error(f"--runs={a.runs} is out of range: give an integer >= 1")
    env = dict(os.environ, ROS_DOMAIN_ID=str(a.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_DOMAIN_ID=str(a.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    done = [0]

    def progress(r: dict) -> None:
        done[0] += 1
        mark = ("ok (before the stop flag)" if r["before_flag"] else "ok") if r["ok"] else f"FAIL {r['problem']}"
        if r["messages"] is not None:
            mark += f" (bag complete: {r['messages']} messages)"
        print(f"[{done[0]}/{a.runs * len(a.nodes)}] {r['node']:10s} signal at {r['delay_s']:.2f} s "
              f"{'+'.join(r['signals']):13s} exit after {r['exit_s']:.2f} s rc {r['rc']}: {mark}", flush=True)

    results = fuzz(tuple(a.nodes), a.runs, a.seed, env, progress)
    print("\nnode        runs  failed  before flag  exit after signal: median / max (s)")
    for node in a.nodes:
        rs = [r for r in results if r["node"] == node]
        ex = sorted(r["exit_s"] for r in rs)
        print(f"{node:10s}  {len(rs):4d}  {sum(not r['ok'] for r in rs):6d}  {sum(r['before_flag'] for r in rs):11d}  "
              f"{ex[len(ex) // 2]:.2f} / {ex[-1]:.2f}")
    print("before flag: SIGINT landed in the interpreter's start-up, before ifoadrc_ros installed its stop flag "
          "(Python's KeyboardInterrupt; nothing of the node had run)")
    return 0 if all(r["ok"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
