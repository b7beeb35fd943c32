"""Synthetic bags in the stack's wire format (for test_scoring, test_score_cli, bench_scoring).

:func:`write_stack_bag` writes what ``ifoadrc stack --record`` records: ``/measurement`` (one
JointState per plant tick, stamp k·ts, the plant node's entry names), ``/estimates`` (every
speed-loop sample, with ``speed_ref_rpm`` and ``param_seq``), the recorder's parameter snapshot
of ``/plant`` and ``/controller`` and ``/parameter_events``; receive (log) times advance by
``wall_per_tick_ns`` per tick, a parameter change is received just before the first
measurement of the tick it applies to, as in a lockstep run that holds for the change.
No ROS is needed (the CDR comes from ``ifoadrc_ros.cdr`` and ``ifoadrc_core.bags``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ifoadrc_core.bags import EVENTS_TOPIC, SNAPSHOT_TOPIC, BagWriter, encode_parameter_event
from ifoadrc_ros.cdr import JointStateCodec

MEASUREMENT_NAMES = ("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A")
ESTIMATE_NAMES = ("z_1", "z_2", "z_3", "f_hat", "q_hat", "u0", "u", "speed_ref_rpm", "i_q_ref_A", "param_seq",
                  "compute_us", "period_us")
JS = "sensor_msgs/msg/JointState"
EV = "rcl_interfaces/msg/ParameterEvent"

#: The controller parameters of a default node (the ones the scorer reads; the rest is ignored).
CONTROLLER = {"plant": "pmsm", "rate_hz": 16000.0, "speed_loop_divider": 2, "algorithm": "ifo", "gain_scale": 1.0,
              "io.kp": 2314.69, "io.kd": 0.0185, "fo.kp": 750.0, "ifo.kp": 750.0, "omega_o": 700.0, "gamma": 0.75,
              "b0": 0.0, "fo_method": "irid", "fo_order": 5, "reference.initial_rpm": 0.0,
              "reference.times_s": [0.0], "reference.values_rpm": [1000.0], "stability_check": True,
              "estimates_every": 1}
PLANT = {"plant": "pmsm", "timing": "lockstep", "rate_hz": 16000.0, "load_torque_N_m": 0.0, "paused": False,
         "hold_at_s": 0.0, "duration_s": 0.0}


def write_stack_bag(path: Path, speed_rpm: np.ndarray, *, rate_hz: float = 16000.0,
                    controller: Mapping[str, Any] | None = None, plant: Mapping[str, Any] | None = None,
                    changes: Sequence[tuple[int, str, Mapping[str, Any]]] = (),
                    reference_rpm: np.ndarray | None = None, estimates: bool = True,
                    snapshot: bool = True, repeat_ticks: Iterable[int] = (), drop_ticks: Iterable[int] = (),
                    start_tick: int = 0, wall_per_tick_ns: int = 400_000, chunk_size_bytes: int = 1 << 20,
                    namespace: str = "", event_delay_ticks: int = 0, measurement_names: Sequence[str] = MEASUREMENT_NAMES,
                    output_entry: str = "speed_rpm", compression: str = "zstd") -> Path:
    """Write a stack bag of the speed samples ``speed_rpm[i]`` at ticks ``start_tick + i``.

    changes : ``(tick, node, {name: value})`` with node "controller" or "plant": a parameter
        set applied at that tick (controller sets also step ``param_seq``).
    reference_rpm : ``speed_ref_rpm`` of the estimates (default: the controller's profile).
    repeat_ticks : measurements sent twice (retransmissions); drop_ticks : never recorded.
    event_delay_ticks : parameter events received this many ticks after the controller applied
        them (a live set while the loop runs), instead of just before the tick.
    """
    ctrl = {**CONTROLLER, **(controller or {})}
    pl = {**PLANT, **(plant or {}), "rate_hz": rate_hz}
    ctrl["rate_hz"] = rate_hz
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    ts_ns = round(1e9 / rate_hz)
    n = len(speed_rpm)
    ticks = start_tick + np.arange(n)
    wall0 = 1_800_000_000_000_000_000
    log = lambda k: wall0 + int(k - start_tick + 10) * wall_per_tick_ns
    if reference_rpm is None:
        init, times, values = ctrl["reference.initial_rpm"], ctrl["reference.times_s"], ctrl["reference.values_rpm"]
        t = ticks / rate_hz
        i = np.searchsorted(np.asarray(times, float), t, side="right")
        reference_rpm = np.where(i > 0, np.asarray(values, float)[np.maximum(i - 1, 0)], init)
    mcodec = JointStateCodec(tuple(measurement_names), "pmsm")
    ecodec = JointStateCodec(ESTIMATE_NAMES)
    repeats, drops = set(repeat_ticks), set(drop_ticks)
    by_tick: dict[int, list[tuple[str, Mapping[str, Any]]]] = {}
    for k, node, ch in changes:
        by_tick.setdefault(int(k), []).append((node, ch))
    late: list[tuple[int, int, bytes]] = []
    with BagWriter(path, chunk_size_bytes=chunk_size_bytes, compression=compression) as bag:
        m_id = bag.add_topic(f"{ns}/measurement", JS)
        e_id = bag.add_topic(f"{ns}/estimates", JS) if estimates else None
        ev_id = bag.add_topic(EVENTS_TOPIC, EV)
        if snapshot:
            s_id = bag.add_topic(SNAPSHOT_TOPIC, EV)
            for j, (node, values) in enumerate(((f"{ns}/plant", pl), (f"{ns}/controller", ctrl))):
                stamp = wall0 + j
                bag.write(s_id, stamp, encode_parameter_event(node, dict(values), stamp))
        seq = 0
        pos = list(measurement_names).index(output_entry)
        for i, k in enumerate(ticks.tolist()):
            for node, ch in by_tick.get(k, ()):
                when = log(k + event_delay_ticks) - 1000
                late.append((when, ev_id, encode_parameter_event(f"{ns}/{node}", {}, when, changed=dict(ch))))
                if node == "controller":
                    seq += 1
            while late and late[0][0] <= log(k):
                bag.write(late[0][1], late[0][0], late[0][2])
                late.pop(0)
            if k in drops:
                continue
            sec, nsec = divmod(k * ts_ns, 1_000_000_000)
            vals = [0.0] * len(measurement_names)
            vals[pos] = float(speed_rpm[i])
            data = mcodec.encode(sec, nsec, vals)
            bag.write(m_id, log(k), data)
            if k in repeats:
                bag.write(m_id, log(k) + 500, data)
            if e_id is not None and k % 2 == 0:
                est = [0.0] * len(ESTIMATE_NAMES)
                est[7], est[9] = float(reference_rpm[i]), float(seq)
                bag.write(e_id, log(k) + 200, ecodec.encode(sec, nsec, est))
        for when, cid, data in late:
            bag.write(cid, when, data)
    return path


def second_order_step(t_s: np.ndarray, zeta: float, omega_n: float) -> np.ndarray:
    """Unit-step response of omega_n^2/(s^2 + 2 zeta omega_n s + omega_n^2), 0 < zeta < 1, t >= 0."""
    wd = omega_n * np.sqrt(1.0 - zeta ** 2)
    phi = np.arccos(zeta)
    t = np.maximum(t_s, 0.0)
    return 1.0 - np.exp(-zeta * omega_n * t) / np.sqrt(1.0 - zeta ** 2) * np.sin(wd * t + phi)
