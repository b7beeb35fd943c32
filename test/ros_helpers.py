"""Helpers of the ROS tests (test_ros_*.py): start nodes/stacks in a ProcessGroup, collect the
loop topics in the test process, run the in-process engine for the same configuration."""
from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def stack_cmd(*args: str) -> list[str]:
    return [PY, "-m", "ifoadrc_ros.cli", "stack", *args]


def node_cmd(node: str, *ros_args: str) -> list[str]:
    return [PY, "-m", f"ifoadrc_ros.{node}", "--ros-args", *ros_args]


class Collector:
    """A node in the test process that records raw messages of the loop topics."""

    def __init__(self, topics_: tuple[str, ...] = ("measurement", "command", "estimates")) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor

        from ifoadrc_ros import transport

        if not rclpy.ok():
            rclpy.init(args=[])
        self.node = rclpy.create_node("test_collector")
        self.msgs: dict[str, list[bytes]] = {t: [] for t in topics_}
        self.subs = [self.node.create_subscription(transport.TOPIC_CLASS[t], t, self.msgs[t].append,
                                                   transport.LOOP_QOS, raw=True) for t in topics_]
        self.executor = EventsExecutor()  # keeps up with three 2-3 kHz topics on a loaded box
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def matched(self) -> bool:
        return all(s.get_publisher_count() >= 1 for s in self.subs)

    def release_plant(self, timeout_s: float = 20.0, **plant_params) -> None:
        """The plant starts held (hold_at_s:=0): wait until it holds and every collector
        subscription is matched, then resume it (with ``plant_params`` set in the same call)."""
        from ifoadrc_ros.param import ParamClient

        with ParamClient(timeout_s=timeout_s) as pc:
            assert self.spin_until(lambda: self.matched() and pc.get("/plant", ["paused"])["paused"], timeout_s), \
                "plant did not hold / topics not matched"
            self.spin_until(lambda: False, 0.2)
            ok, reason = pc.set("/plant", {"paused": False, **plant_params})
            assert ok, reason

    def decoded(self, topic: str) -> list[tuple[int, dict[str, float]]]:
        """(stamp in ns, {name: value}) of every message, in arrival order."""
        from ifoadrc_ros.cdr import parse_joint_state

        out = []
        for data in self.msgs[topic]:
            sec, nsec, _, names, position, _, _ = parse_joint_state(data)
            out.append((sec * 1_000_000_000 + nsec, dict(zip(names, position))))
        return out

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def unique_by_stamp(rows):
    """Drop repeats (retransmissions) keeping the first message of each stamp, sorted by stamp."""
    seen = {}
    for stamp, vals in rows:
        seen.setdefault(stamp, vals)
    return [(s, seen[s]) for s in sorted(seen)]


def wait_for_node(node_name: str, timeout_s: float = 20.0) -> None:
    from ifoadrc_ros.param import ParamClient

    with ParamClient(timeout_s=timeout_s) as pc:
        pc.list(node_name)


def in_process_trace(servo_cfg, duration_s: float, reference, changes=(), load_torque_N_m: float = 0.0):
    """The engine run the lockstep stack must reproduce (plant built like the plant node)."""
    from ifoadrc_core.plants import PMSM, SensorParams
    from ifoadrc_core.controllers import SpeedServo
    from ifoadrc_core.simulation import simulate

    plant = PMSM(None, SensorParams(speed_filter_tc_s=0.01), servo_cfg.ts_s, load_torque=load_torque_N_m)
    servo = SpeedServo(servo_cfg)
    return simulate(plant, servo, reference, duration_s, changes=changes)
