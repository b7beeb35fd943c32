"""Messages and bags for the bag tests, built with rosbags' typestore (no rclpy)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from ifoadrc_core.bags import BagWriter, QosProfile, encode_parameter_event

TS = get_typestore(Stores.ROS2_KILTED)
T = TS.types


def stamp(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def joint_state(i: int, names=("rotor", "i_d", "i_q"), frame="") -> bytes:
    k = len(names)
    msg = T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=stamp(i * 62_500), frame_id=frame),
        name=list(names), position=np.arange(k) + float(i), velocity=np.full(k, 0.5 * i),
        effort=np.zeros(0))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def float64(x: float) -> bytes:
    return bytes(TS.serialize_cdr(T["std_msgs/msg/Float64"](data=x), "std_msgs/msg/Float64"))


def diagnostics(i: int) -> bytes:
    kv = T["diagnostic_msgs/msg/KeyValue"]
    status = [T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=b"\x00"[0], name=f"eso{j}", message="ok" * (i // 100 % 3), hardware_id="",
        values=[kv(key="z1", value=repr(0.1 * i)), kv(key="u", value=str(i))])
        for j in range(1 + i // 100 % 2)]
    msg = T["diagnostic_msgs/msg/DiagnosticArray"](
        header=T["std_msgs/msg/Header"](stamp=stamp(i), frame_id=""), status=status)
    return bytes(TS.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))


def write_bag(path: Path, n: int = 3000, **kw) -> Path:
    with BagWriter(path, chunk_size_bytes=16384, ros_distro="kilted", **kw) as bag:
        js = bag.add_topic("/plant/state", "sensor_msgs/msg/JointState",
                           qos=(QosProfile(depth=100),))
        cmd = bag.add_topic("/controller/cmd", "std_msgs/msg/Float64")
        diag = bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        snap = bag.add_topic("/ifoadrc/parameter_snapshot", "rcl_interfaces/msg/ParameterEvent")
        bag.write(snap, 1_000, encode_parameter_event("/controller", {"gain_scale": 1.0}, 1_000))
        for i in range(n):
            t = 10_000 + i * 62_500
            bag.write(js, t, joint_state(i, frame="f" * (i % 3)), t - 7, i + 1)
            if i % 2 == 0:
                bag.write(cmd, t + 1, float64(0.25 * i), t, i // 2 + 1)
            if i % 100 == 0:
                bag.write(diag, t + 2, diagnostics(i))
        bag.custom_data["note"] = "test"
    return path
