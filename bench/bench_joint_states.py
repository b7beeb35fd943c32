"""Cost of the plant's ``joint_states`` on the hot path.

1. In one process (a ``PlantNode``, no peer): wall time per plant step of the node's
   ``send_measurement`` (encode + publish the measurement, then the joint_states decimation) with
   joint_states off, at 100 Hz and at 1 kHz (every 160th / 16th step), against main's
   ``send_measurement`` without the joint_states call; and the cost of one joint_states message.
2. ``--stack``: lockstep steps/s of plant and controller in two processes with
   ``joint_states.rate_hz`` 0, 100 and 1000, alternated (the same-run comparison).

    .venv/bin/python bench/bench_joint_states.py            # part 1 (about 10 s)
    .venv/bin/python bench/bench_joint_states.py --stack    # and part 2 (about 1 minute)

Figures are printed, never asserted (compare within one run: the box is shared).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from ifoadrc_ros.processes import ros_test_env  # noqa: E402

STEPS = 64_000


def per_step_ns(node, send, every: int | None) -> float:
    """ns per step of ``send(sec, nanosec, values)`` with the stamps of STEPS successive plant steps."""
    if every is not None:
        node.joints.configure({"rate_hz": 16000.0, "joint_states.rate_hz": 16000.0 / every if every else 0.0})
    values = node.host.measure()
    ts_ns = node.timing.ts_ns
    t0 = time.perf_counter()
    for k in range(STEPS):  # the stamps of steps k (no integration: only the transport is timed)
        send(*divmod(k * ts_ns, 1_000_000_000), values)
    return (time.perf_counter() - t0) / STEPS * 1e9


def in_process(reps: int = 11) -> None:
    import rclpy
    from rclpy.task import Future

    from ifoadrc_ros.plant import PlantNode

    rclpy.init(args=[])
    node = PlantNode(Future())
    try:
        def without(sec: int, nanosec: int, values) -> None:  # send_measurement before joint_states
            node._data = node._codec.encode(sec, nanosec, values)
            node._send_meas(node._data)

        cases = {"without joint_states (main)": (without, None),
                 "joint_states off (rate 0)": (node.send_measurement, 0),
                 "joint_states 100 Hz (every 160th)": (node.send_measurement, 160),
                 "joint_states 1 kHz (every 16th)": (node.send_measurement, 16)}
        res: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(reps):  # alternated, so that the load of the box hits every case alike
            for label, (send, every) in cases.items():
                res[label].append(per_step_ns(node, send, every))
        base = min(res["without joint_states (main)"])
        print(f"# per plant step, send_measurement in one process, fastest of {reps} alternated runs of {STEPS} "
              f"steps (the least disturbed), load {os.getloadavg()[0]:.2f}")
        for label, v in res.items():
            print(f"{label:<36} {min(v):7.0f} ns  ({min(v) - base:+6.0f} ns vs main; "
                  f"median {statistics.median(v):.0f})")
        node.joints.configure({"rate_hz": 16000.0, "joint_states.rate_hz": 100.0})
        calls = [timeit.timeit(lambda: node.joints.step(0, 62500), number=100_000) * 1e4 for _ in range(reps)]
        print(f"joint_states call on a step between two messages (step(0, 62500) alone): {min(calls):.0f} ns "
              f"(median {statistics.median(calls):.0f}; includes the timeit lambda call)")
        n, best = 5000, []
        for _ in range(reps):
            t0 = time.perf_counter()
            for k in range(n):
                node.joints.publish(0, k)
            best.append((time.perf_counter() - t0) / n * 1e6)
        print(f"one joint_states message (build + publish): {min(best):.1f} us (median {statistics.median(best):.1f})")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def stack(reps: int = 2, sim_s: float = 0.5) -> None:
    from bench_ros import node, run_nodes

    env = ros_test_env(90 + os.getpid() % 10)
    ref = "reference.values_rpm:=[1000.0]"
    res: dict[float, list[int]] = {0.0: [], 100.0: [], 1000.0: []}
    for _ in range(reps):
        for rate in res:
            fig, _ = run_nodes({"controller": node("controller", ref),
                                "plant": node("plant", f"duration_s:={sim_s}", f"joint_states.rate_hz:={rate}")},
                               env, timeout_s=120)
            res[rate].append(fig["steps_per_s"])
    print(f"# lockstep, 2 processes, EventsExecutor, {sim_s:g} s simulated, {reps} runs each, alternated")
    for rate, v in res.items():
        print(f"joint_states.rate_hz {rate:6g}: {statistics.median(v):6.0f} steps/s (runs {v})")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stack", action="store_true", help="also the cross-process lockstep comparison")
    args = ap.parse_args()
    os.environ.update({k: v for k, v in ros_test_env(90 + os.getpid() % 10).items() if k.startswith("ROS_")})
    in_process()
    if args.stack:
        stack()
    return 0


if __name__ == "__main__":
    sys.exit(main())
