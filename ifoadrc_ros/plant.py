"""``plant`` node: the PMSM simulator (``ifoadrc_core.plants.PMSM``; or the Section V LTI plant
``ifoadrc_core.plants.LTIPlant`` with ``plant:=lti``) behind the stack's topics.

Per plant step it publishes one ``measurement`` (JointState, stamp t_k = k·ts) and ``/clock``,
and applies the ``command`` stamped for that measurement: the in-process engine's tick
``m = plant.measure(); c = controller(m, r(t_k)); plant.step(c)`` split over two processes.

Timing (parameter ``timing``, read-only):

* ``lockstep``: the plant advances one period only when the command for its latest measurement
  has arrived (deterministic; equals ``ifoadrc_core.simulation.simulate``). A measurement
  without an answer is sent again every ``lockstep.retransmit_s`` (the controller answers a
  repeat from its cache, never stepping twice); after ``lockstep.timeout_s`` of wall time the
  plant applies ``lockstep.safe_command`` for one period, logs a warning, counts it on
  ``/diagnostics`` and continues or stops (``lockstep.on_timeout``; exit code 3).
* ``realtime``: a wall-clock timer at ``rate_hz``; each period applies the newest command (the
  previous one when the answer is late: counted as a miss) and reports the achieved rate and
  period jitter on ``/diagnostics``.

Safe commands: ``inverter_off`` (default; ``PMSM.step(None)``: gates off, the free-wheeling
diodes drive the current to zero, no torque below the speed where the back-EMF exceeds
U_dc/√3, the rotor coasts), ``zero_voltage`` (u_dq = 0: the windings are short-circuited, which
brakes a turning motor), ``hold_last`` (repeat the last command).

``duration_s`` > 0 ends the run after round(duration_s/ts) steps (the node exits with 0);
``hold_at_s`` pauses before the measurement at that time (the node sets its own ``paused``
parameter, so a caller sees it through the parameter services), ``paused`` resumes.
"""
from __future__ import annotations

import sys
import threading
import time
from collections import deque
from dataclasses import fields, replace
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from ifoadrc_core.plants import MOTOR_60ST_M00630C
from ifoadrc_core.plants import PMSMParams, SensorParams

from . import topics
from ._cdr import JointStateCodec, encode_clock, parse_joint_state
from ._parameters import Spec, candidate, declare_checked
from ._runtime import diagnostics_message, node_main, request_stop, set_fifo_priority
from ._hosts import LTIPlantHost, PMSMPlantHost

__all__ = ["PlantNode", "PLANT_SPECS", "main", "EXIT_TIMEOUT"]

EXIT_TIMEOUT = 3
_NS = 1_000_000_000
_M = MOTOR_60ST_M00630C
_MOTOR = (("rs_ohm", "ohm"), ("ld_H", "H"), ("lq_H", "H"), ("psi_f_Wb", "Wb"), ("j_kg_m2", "kg*m^2"),
          ("b_N_m_s", "N*m*s/rad"), ("coulomb_N_m", "N*m"), ("u_dc_V", "V"))

PLANT_SPECS: tuple[Spec, ...] = (
    Spec("plant", "pmsm", "plant model: the PMSM, or the LTI plant b/(s^2 + a_1 s + a_0) of Section V",
         choices=("pmsm", "lti"), read_only=True),
    Spec("lti.a", [0.0, 26.08], "LTI plant (a_0, a_1) (plant=lti)", read_only=True),
    Spec("lti.b", 383.635, "LTI plant gain b (plant=lti)", "", -1e12, 1e12, read_only=True),
    Spec("lti.disturbance", 0.0, "input-side disturbance d added to y'' (plant=lti; live)", "", -1e12, 1e12),
    Spec("timing", "lockstep", "lockstep (deterministic) or realtime (wall-clock timer)",
         choices=("lockstep", "realtime"), read_only=True),
    Spec("rate_hz", 16000.0, "plant step rate (the period ts is the simulation step)", "Hz", 100.0, 100000.0,
         read_only=True),
    *(Spec(f"motor.{n}", float(getattr(_M, n)), f"true motor {n} (live)", u, 0.0, 1e6) for n, u in _MOTOR),
    Spec("motor.pole_pairs", _M.pole_pairs, "true motor pole pairs", "", 1, 100),
    Spec("load_torque_N_m", 0.0, "load torque T_L (live)", "N*m", -1e4, 1e4),
    Spec("sensors.encoder_counts_per_rev", 0, "encoder counts per revolution (0 = ideal angle)", "", 0, 10**9),
    Spec("sensors.current_noise_std_A", 0.0, "std of the Gaussian noise on each measured dq current", "A", 0.0, 1e3),
    Spec("sensors.speed_filter_tc_s", 0.01, "T_i of the speed feedback filter 1/(T_i s + 1)", "s", 0.0, 10.0),
    Spec("sensors.seed", 0, "seed of the current noise (a change reseeds)", "", 0, 2**31 - 1),
    Spec("computation_delay", False, "apply each command one period late", read_only=True),
    Spec("initial_speed_rpm", 0.0, "speed at start", "r/min", -1e6, 1e6, read_only=True),
    Spec("integrator", "etd2", "integration scheme of the PMSM", choices=("etd2", "rk4"), read_only=True),
    Spec("duration_s", 0.0, "simulated time after which the node exits (0 = run until stopped)", "s", 0.0, 1e9),
    Spec("hold_at_s", -1.0, "pause before the measurement at this simulation time (< 0: never)", "s", -1.0, 1e9),
    Spec("paused", False, "hold the plant (set by hold_at_s; set false to resume)"),
    Spec("min_subscribers", 1, "start when 'measurement' has this many subscribers (recorder: 2)", "", 0, 100),
    Spec("start_on", "", "start only after a latched std_msgs/Bool true on this topic (e.g. recorder/ready; "
         "empty: do not wait)", read_only=True),
    Spec("start_delay_s", 0.0, "wall time between the subscribers matching and the first step", "s", 0.0, 3600.0),
    Spec("clock_rate_hz", 1000.0, "rate of /clock in simulation time (every round(rate_hz/clock_rate_hz)-th "
         "step; >= rate_hz: every step; 0: never)", "Hz", 0.0, 1e6),
    Spec("realtime.clock", "thread", "realtime period source: a thread sleeping to absolute deadlines (the last "
         "0.2 ms polled) or an executor wall timer", choices=("thread", "timer"), read_only=True),
    Spec("realtime.priority", 0, "SCHED_FIFO priority of the realtime thread (0: normal scheduling; needs "
         "CAP_SYS_NICE)", "", 0, 99, read_only=True),
    Spec("lockstep.timeout_s", 2.0, "wall time without a command before the safe command", "s", 0.001, 3600.0),
    Spec("lockstep.retransmit_s", 0.25, "wall time after which an unanswered measurement is sent again",
         "s", 0.001, 3600.0),
    Spec("lockstep.safe_command", "inverter_off", "command applied after a timeout",
         choices=("inverter_off", "zero_voltage", "hold_last")),
    Spec("lockstep.on_timeout", "continue", "after a timeout: continue, or stop the node (exit code 3)",
         choices=("continue", "stop")),
)

_CORE = {f"motor.{n}": n for n, _ in _MOTOR} | {"motor.pole_pairs": "pole_pairs",
                                               "load_torque_N_m": "load_torque", "lti.disturbance": "disturbance",
                                               **{f"sensors.{f.name}": f.name for f in fields(SensorParams)}}


class PlantNode(Node):
    def __init__(self, stop: Future, name: str = "plant", **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._stop = stop
        self._specs, v = declare_checked(self, PLANT_SPECS)
        self._values = v
        motor, sensors = self._models(v)
        self._ts = 1.0 / float(v["rate_hz"])
        self._ts_ns = round(self._ts * _NS)
        if v["plant"] == "lti":
            if len(v["lti.a"]) != 2:
                raise ValueError(f"lti.a={v['lti.a']!r} is out of range: give (a_0, a_1) of b/(s^2 + a_1 s + a_0)")
            self.host = LTIPlantHost(v["lti.a"], float(v["lti.b"]), self._ts, float(v["lti.disturbance"]))
        else:
            self.host = PMSMPlantHost(motor, sensors, self._ts, load_torque=float(v["load_torque_N_m"]),
                                      computation_delay=bool(v["computation_delay"]),
                                      initial_speed_rpm=float(v["initial_speed_rpm"]), integrator=v["integrator"])
        self._realtime = v["timing"] == "realtime"
        self._clock_every = self._clock_ticks()
        self._end_tick, self._hold_tick = self._stop_ticks()
        self._codec = JointStateCodec(self.host.out_names, self.host.frame)
        self._cmd_codecs: dict[tuple[str, ...], JointStateCodec] = {}
        self._pending: dict[str, Any] = {}
        self._started = self._waiting = self._finished = False
        self._stamp = (0, 0)
        self._data = b""
        self._sent_at = self._last_answer = time.monotonic()
        self._retries = 0
        self._matched_at: float | None = None
        self._last_cmd = None
        self._latest = None  # realtime: newest command and its stamp
        self.counts = {"steps": 0, "timeouts": 0, "retransmits": 0, "stale_commands": 0, "late_commands": 0}
        self._fires: deque[float] = deque(maxlen=100000)
        self._wall0 = None
        self._meas_pub = self.create_publisher(topics.TOPIC_CLASS[topics.MEASUREMENT], topics.MEASUREMENT,
                                               topics.LOOP_QOS)
        self._send_meas = topics.raw_publisher(self._meas_pub)
        self._clock_pub = self.create_publisher(topics.TOPIC_CLASS[topics.CLOCK], topics.CLOCK, topics.LOOP_QOS)
        self._send_clock = topics.raw_publisher(self._clock_pub)
        self._diag_pub = self.create_publisher(topics.TOPIC_CLASS[topics.DIAGNOSTICS], topics.DIAGNOSTICS, 10)
        self._cmd_sub = self.create_subscription(topics.TOPIC_CLASS[topics.COMMAND], topics.COMMAND,
                                                 self._on_command, topics.LOOP_QOS, raw=True)
        self._ready = not v["start_on"]
        if v["start_on"]:
            from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
            from std_msgs.msg import Bool

            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.create_subscription(Bool, v["start_on"], self._on_ready, latched)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._accept)
        self.create_timer(0.02, self._watchdog)
        self.create_timer(1.0, self._publish_diagnostics)
        self._lock = threading.RLock()  # _hold() sets a parameter from inside a locked tick
        self._rt_thread: threading.Thread | None = None
        if self._realtime and v["realtime.clock"] == "timer":
            self.create_timer(self._ts, self._locked_tick)
        self.get_logger().info(f"{self.host.label}, {v['timing']} at {1.0 / self._ts:g} Hz")

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _models(v: dict[str, Any]) -> tuple[PMSMParams, SensorParams]:
        motor = replace(_M, pole_pairs=int(v["motor.pole_pairs"]), **{n: float(v[f"motor.{n}"]) for n, _ in _MOTOR})
        sensors = SensorParams(**{f.name: v[f"sensors.{f.name}"] for f in fields(SensorParams)})
        return motor, sensors

    def _validate(self, params):
        from rcl_interfaces.msg import SetParametersResult

        cand, reason = candidate(self._specs, self._values, params)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        try:
            self._models(cand)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _accept(self, params) -> None:
        with self._lock:
            self._accept_locked(params)

    def _accept_locked(self, params) -> None:
        for p in params:
            spec = self._specs[p.name]
            self._values[p.name] = float(p.value) if spec.kind == "float" else p.value
            if p.name in _CORE:
                self._pending[_CORE[p.name]] = self._values[p.name]
        self._clock_every = self._clock_ticks()
        self._end_tick, self._hold_tick = self._stop_ticks()
        if not self._waiting:
            self._apply_pending()
        if any(p.name == "paused" for p in params) and not self._values["paused"]:
            self._resume()

    def _clock_ticks(self) -> int:
        rate = self._values["clock_rate_hz"]
        return 0 if rate <= 0 else max(1, round(1.0 / (self._ts * rate)))

    def _stop_ticks(self) -> tuple[int | None, int | None]:
        """Ticks of ``duration_s`` and ``hold_at_s`` (None: off), once per parameter change, not per step."""
        dur, hold = self._values["duration_s"], self._values["hold_at_s"]
        return (round(dur / self._ts) if dur > 0 else None), (round(hold / self._ts) if hold >= 0 else None)

    def _apply_pending(self) -> None:
        if self._pending:
            changes, self._pending = self._pending, {}
            self.host.reconfigure(changes)
            self.get_logger().info(f"plant parameters applied at tick {self.host.tick}: {changes}")

    # ------------------------------------------------------------------ lockstep
    def _publish_measurement(self) -> None:
        k = self.host.tick
        sec, nsec = divmod(k * self._ts_ns, _NS)
        self._stamp = (sec, nsec)
        self._data = self._codec.encode(sec, nsec, self.host.measure())
        self._waiting = True
        self._retries = 0
        self._sent_at = time.monotonic()
        self._send_meas(self._data)
        every = self._clock_every
        if every and k % every == 0:
            self._send_clock(encode_clock(sec, nsec))

    def _decode_command(self, data: bytes):
        for names, codec in self._cmd_codecs.items():
            dec = codec.decode(data)
            if dec is not None:
                return dec[0], dec[1], self.host.command(names, dec[2])
        sec, nsec, _, names, position, _, _ = parse_joint_state(data)
        cmd = self.host.command(tuple(names), position)
        self._cmd_codecs[tuple(names)] = JointStateCodec(names)
        return sec, nsec, cmd

    def _on_command(self, data: bytes) -> None:
        try:
            sec, nsec, cmd = self._decode_command(data)
        except ValueError as exc:
            self.get_logger().error(str(exc))
            self.counts["stale_commands"] += 1
            return
        self._last_answer = time.monotonic()
        if self._realtime:
            self._latest = ((sec, nsec), cmd)
            return
        if not self._waiting or (sec, nsec) != self._stamp:
            self.counts["stale_commands"] += 1
            return
        self._advance(cmd)

    def _advance(self, cmd) -> None:
        self._waiting = False
        self.host.step(cmd)
        if cmd is not None:
            self._last_cmd = cmd
        self.counts["steps"] += 1
        if self._wall0 is None:
            self._wall0 = time.perf_counter()
        self._apply_pending()
        k = self.host.tick
        if self._end_tick is not None and k >= self._end_tick:
            self._finish()
            return
        if k == self._hold_tick:
            self._hold()
            return
        if not self._values["paused"] and not self._realtime:
            self._publish_measurement()

    def _hold(self) -> None:
        self.get_logger().info(f"holding at tick {self.host.tick} (t = {self.host.t_s:.6f} s)")
        self.set_parameters([Parameter("paused", value=True)])

    def _resume(self) -> None:
        if self._started and not self._waiting and not self._finished and not self._realtime:
            self._publish_measurement()

    def _finish(self) -> None:
        self._finished = True
        wall = time.perf_counter() - (self._wall0 or time.perf_counter())
        rt = self.timing_stats()
        extra = (f"; realtime: rate {rt['rate_hz']:.1f} Hz, period jitter median {rt['jitter_us_median']:.1f} us, "
                 f"p99 {rt['jitter_us_p99']:.1f} us, late commands {self.counts['late_commands']}") if rt else ""
        self.get_logger().info(f"finished: {self.counts['steps']} steps, t = {self.host.t_s:.6f} s in {wall:.2f} s wall "
                               f"({self.counts['steps'] / wall if wall > 0 else 0:.0f} steps/s), timeouts "
                               f"{self.counts['timeouts']}, retransmits {self.counts['retransmits']}{extra}")
        self._publish_diagnostics()
        request_stop(self._stop, 0)

    def _safe_command(self):
        return self.host.safe(self._values["lockstep.safe_command"], self._last_cmd)

    def _on_ready(self, msg) -> None:
        if msg.data and not self._ready:
            self._ready = True
            self.get_logger().info(f"{self._values['start_on']} is true: starting")

    def _watchdog(self) -> None:
        with self._lock:
            self._watchdog_locked()

    def _watchdog_locked(self) -> None:
        now = time.monotonic()
        if not self._started:
            if (self._ready and self._meas_pub.get_subscription_count() >= self._values["min_subscribers"]
                    and self._cmd_sub.get_publisher_count() >= 1):
                if self._matched_at is None:
                    self._matched_at = now
                if now - self._matched_at < self._values["start_delay_s"]:
                    return
                self._started = True
                self._last_answer = now
                if self._realtime and self._values["realtime.clock"] == "thread":
                    self._rt_thread = threading.Thread(target=self._realtime_loop, name="realtime", daemon=True)
                    self._rt_thread.start()
                if self._hold_tick == 0:
                    self._hold()
                elif not self._values["paused"] and not self._realtime:
                    self._publish_measurement()
            return
        if self._finished or self._values["paused"]:
            return
        if self._realtime:
            if now - self._last_answer > self._values["lockstep.timeout_s"]:
                self._timeout(now)
            return
        if not self._waiting:
            return
        waited = now - self._sent_at
        if waited > self._values["lockstep.timeout_s"]:
            self._timeout(now)
        elif waited > self._values["lockstep.retransmit_s"] * (self._retries + 1):
            self._retries += 1
            self.counts["retransmits"] += 1
            self._send_meas(self._data)

    def _timeout(self, now: float) -> None:
        self.counts["timeouts"] += 1
        kind, then = self._values["lockstep.safe_command"], self._values["lockstep.on_timeout"]
        self.get_logger().warning(
            f"no command for t = {self.host.t_s:.6f} s within {self._values['lockstep.timeout_s']:g} s: applying the "
            f"safe command {kind!r} for one period, then {then}")
        self._last_answer = now
        if self._realtime:
            self._latest = (None, self._safe_command())
            return
        if then == "stop":
            self._waiting = False
            self.host.step(self._safe_command())
            self.counts["steps"] += 1
            self._finished = True
            self._publish_diagnostics()
            request_stop(self._stop, EXIT_TIMEOUT)
            return
        self._advance(self._safe_command())

    def close(self) -> None:
        """Before the node goes: stop the realtime thread, let every subscriber acknowledge the last
        messages."""
        self._finished = True
        if self._rt_thread is not None:
            self._rt_thread.join(timeout=2.0)
        topics.flush([self._meas_pub, self._clock_pub], timeout_s=5.0)

    # ------------------------------------------------------------------ realtime
    def _realtime_loop(self) -> None:
        """Absolute deadlines k·ts: sleep until min(0.2 ms, ts/4) before, then poll (yielding the GIL, so the
        executor thread can take the command meanwhile); after an overrun of more than a period the
        schedule restarts from now (no catch-up burst)."""
        set_fifo_priority(self, self._values["realtime.priority"])
        clock, ts, sleep = time.perf_counter, self._ts, time.sleep
        poll = min(2e-4, ts / 4)
        deadline = clock()
        while not self._finished and not self._stop.done():
            deadline += ts
            now = clock()
            if now > deadline + ts:
                deadline = now
            elif deadline - now > poll:
                sleep(deadline - now - poll)
            while clock() < deadline:
                sleep(0)
            try:
                self._locked_tick()
            except Exception as exc:  # the loop must not die silently (the watchdog would spin forever)
                self.get_logger().error(f"realtime step failed at t = {self.host.t_s:.6f} s: {exc!r}")
                self._finished = True
                request_stop(self._stop, 1)
                return
            if now > deadline:
                sleep(0)  # behind schedule: still let the executor thread take the GIL

    def _locked_tick(self) -> None:
        with self._lock:
            self._realtime_tick()

    def _realtime_tick(self) -> None:
        if not self._started or self._finished or self._values["paused"]:
            return
        self._fires.append(time.perf_counter())
        if self._data:
            latest = self._latest
            if latest is not None and (latest[0] == self._stamp or latest[0] is None):
                cmd = latest[1]
            else:
                self.counts["late_commands"] += 1
                cmd = latest[1] if latest is not None else self._last_cmd
            self._advance(cmd)
            if self._finished or self._values["paused"]:
                return
        self._publish_measurement()

    def timing_stats(self) -> dict[str, float]:
        """Realtime: achieved rate (Hz) and period jitter (|period - ts|) median/p99 in µs."""
        f = list(self._fires)
        if len(f) < 3:
            return {}
        per = sorted(abs((b - a) - self._ts) * 1e6 for a, b in zip(f, f[1:]))
        return {"rate_hz": (len(f) - 1) / (f[-1] - f[0]), "jitter_us_median": per[len(per) // 2],
                "jitter_us_p99": per[min(len(per) - 1, int(0.99 * len(per)))]}

    def _publish_diagnostics(self) -> None:
        wall = time.perf_counter() - self._wall0 if self._wall0 else 0.0
        vals = dict(self.counts, tick=self.host.tick, t_s=f"{self.host.t_s:.6f}", timing=self._values["timing"],
                    steps_per_s=f"{self.counts['steps'] / wall:.1f}" if wall > 0 else "0")
        vals.update({k: f"{x:.2f}" for k, x in self.timing_stats().items()})
        warn = "timeouts: safe command applied" if self.counts["timeouts"] else ""
        self._diag_pub.publish(diagnostics_message(self, "plant", vals, warn=warn))


SUMMARY = ("Plant simulator (PMSM, or the Section V LTI plant with plant:=lti): publishes 'measurement' and "
           "/clock, applies the 'command' stamped for each measurement (lockstep) or the newest one (realtime).")


def main(argv: list[str] | None = None) -> int:
    return node_main("plant", SUMMARY, PLANT_SPECS, PlantNode, argv)


if __name__ == "__main__":
    sys.exit(main())
