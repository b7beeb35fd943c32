#!/usr/bin/env python3
"""Start-up latency of a lockstep stack: how long after its nodes are ready the loop takes its first step.

Runs ``ifoadrc stack --duration 0.05`` (two processes, or ``--composed``) ``--runs`` times in an
isolated graph (``--domain``, localhost discovery) and reads three moments from the nodes' log lines:
the plant made (``lockstep at``), the controller ready (``waiting for measurements``) and the
first answered step (the ``finished`` line's time minus its wall time). Prints one line per run
and the median and maximum of "ready -> first step" (the part the name-collision discovery wait,
``ifoadrc_ros._collision``, can add to) and of "plant made -> first step".

``--discovery`` measures what the wait rests on: fresh processes polling for the publishers of two
running ones (how long discovery takes, and how far apart the two are found).

Example, and the baseline without the discovery wait (a copy with its waits set to zero, run from
outside the checkout: ``python -m`` puts the working directory first on ``sys.path``)::

    .venv/bin/python tools/start_latency.py --runs 6
    mkdir -p /tmp/nowait && cp -r ifoadrc_ros /tmp/nowait/ && \\
        sed -i -E 's/^(SETTLE_S|DISCOVERY_MARGIN_S) = .*/\\1 = 0.0/' /tmp/nowait/ifoadrc_ros/_collision.py && \\
        (cd /tmp && PYTHONPATH=/tmp/nowait $OLDPWD/.venv/bin/python $OLDPWD/tools/start_latency.py --runs 6)
    .venv/bin/python tools/start_latency.py --discovery --runs 20
"""
from __future__ import annotations

import argparse
import re
import signal
import statistics
import subprocess
import sys
import time

from ifoadrc_ros.processes import ros_test_env

_STAMP = re.compile(r"\[(\d+\.\d+)\] \[(\w+)\]: (.*)")
_WALL = re.compile(r"finished: .* in ([0-9.]+) s wall")


def one_run(env: dict[str, str], composed: bool) -> tuple[float, float]:
    """One stack run: (controller ready -> first step, plant made -> first step) in s."""
    cmd = [sys.executable, "-m", "ifoadrc_ros.cli", "stack", "--duration", "0.05"] + (["--composed"] if composed else [])
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    made = ready = first = None
    for line in out.stderr.splitlines():
        m = _STAMP.search(line)
        if not m:
            continue
        t, text = float(m.group(1)), m.group(3)
        if "lockstep at" in text:
            made = t
        elif "waiting for measurements" in text:
            ready = t
        elif (w := _WALL.search(text)) is not None:
            first = t - float(w.group(1))
    if out.returncode != 0 or None in (made, ready, first):
        raise SystemExit(f"start_latency: the stack run failed (exit {out.returncode}): {out.stderr[-2000:]}")
    return first - ready, first - made


_HOLDER = """
import sys, rclpy
from std_msgs.msg import Empty
rclpy.init(args=[])
node = rclpy.create_node(sys.argv[1])
node.create_publisher(Empty, "/" + sys.argv[1], 10)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""
_PROBE = """
import time, rclpy
rclpy.init(args=[])
node = rclpy.create_node("probe")
t0, seen = time.monotonic(), {}
while time.monotonic() - t0 < 6.0 and len(seen) < 2:
    for topic in ("/holder_a", "/holder_b"):
        if topic not in seen and node.count_publishers(topic) >= 1:
            seen[topic] = time.monotonic() - t0
    time.sleep(0.002)
print(seen.get("/holder_a", -1.0), seen.get("/holder_b", -1.0))
"""


def discovery(env: dict[str, str], runs: int) -> None:
    """Two processes hold a publisher each; ``runs`` fresh processes report when they see them
    (s after their node was made): the discovery latency and how far apart the two are found."""
    holders = [subprocess.Popen([sys.executable, "-c", _HOLDER, name], env=env) for name in ("holder_a", "holder_b")]
    try:
        time.sleep(3.0)
        rows = []
        for i in range(runs):
            out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=60)
            a, b = (float(x) for x in out.stdout.split())
            rows.append((a, b))
            print(f"probe {i + 1}: holder_a after {a:.3f} s, holder_b after {b:.3f} s")
    finally:
        for h in holders:
            h.send_signal(signal.SIGINT)
        for h in holders:
            h.wait(timeout=10)
    firsts = [min(r) for r in rows]
    fast = sum(1 for t in firsts if t <= 0.16)
    print(f"discovery: within 0.16 s in {fast} of {runs} probes, the others after {min([t for t in firsts if t > 0.16], default=0):.3f}"
          f"-{max(firsts):.3f} s; the two holders found at most {max(abs(a - b) for a, b in rows):.3f} s apart")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=6, help="stack runs (default 6)")
    ap.add_argument("--domain", type=int, default=95, help="ROS_DOMAIN_ID of the isolated graph (default 95)")
    ap.add_argument("--composed", action="store_true", help="plant and controller in one process")
    ap.add_argument("--discovery", action="store_true",
                    help="measure DDS discovery instead: --runs fresh processes finding two running ones")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs {args.runs} must be >= 1")
    env = ros_test_env(args.domain)
    if args.discovery:
        discovery(env, args.runs)
        return 0
    rows = [one_run(env, args.composed) for _ in range(args.runs)]
    for i, (ready, made) in enumerate(rows, 1):
        print(f"run {i}: ready -> first step {ready:.3f} s, plant made -> first step {made:.3f} s")
    for k, name in enumerate(("ready -> first step", "plant made -> first step")):
        vals = [r[k] for r in rows]
        print(f"{name}: median {statistics.median(vals):.3f} s, max {max(vals):.3f} s ({args.runs} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
