"""The plant's lockstep / realtime state machine (``ifoadrc_ros.timing``) without DDS or rclpy:
a fake port records what the node would send, fake clocks give the wall time."""
from __future__ import annotations

import sys

import pytest

from ifoadrc_core.presets import section5_plant
from ifoadrc_ros.plant_params import PLANT_SPECS, plant_host
from ifoadrc_ros.timing import EXIT_TIMEOUT, PlantPort, PlantTiming, run_periodic

TS = 1.0 / 16000.0
TS_NS = 62500


class Clock:
    """Settable fake time source (s)."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class Port(PlantPort):
    """Records every request of the state machine."""

    def __init__(self) -> None:
        self.sent: list[tuple[int, int, tuple]] = []
        self.resent = self.holds = self.realtime_starts = 0
        self.clocks: list[tuple[int, int]] = []
        self.stops: list[int] = []
        self.logs: list[tuple[str, str]] = []

    def send_measurement(self, sec, nanosec, values):
        self.sent.append((sec, nanosec, tuple(values)))

    def resend_measurement(self):
        self.resent += 1

    def send_clock(self, sec, nanosec):
        self.clocks.append((sec, nanosec))

    def hold(self):
        self.holds += 1

    def start_realtime(self):
        self.realtime_starts += 1

    def stop(self, code):
        self.stops.append(code)

    def log(self, level, text):
        self.logs.append((level, text))


class Host:
    """A plant that counts: measurement = tick, records commands and reconfigurations."""

    out_names = ("y",)

    def __init__(self) -> None:
        self.tick = 0
        self.commands: list = []
        self.changes: list[tuple[int, dict]] = []

    @property
    def t_s(self) -> float:
        return self.tick * TS

    def measure(self):
        return (float(self.tick),)

    def step(self, command) -> None:
        self.commands.append(command)
        self.tick += 1

    def safe(self, kind, last):
        return {"inverter_off": None, "zero_voltage": (0.0, 0.0), "hold_last": last}[kind]

    def reconfigure(self, changes) -> None:
        self.changes.append((self.tick, dict(changes)))


def values(**changes) -> dict:
    v = {s.name: s.default for s in PLANT_SPECS}
    v.update({k.replace("__", "."): x for k, x in changes.items()})
    return v


def machine(host=None, **changes):
    clock, perf, port = Clock(), Clock(0.0), Port()
    t = PlantTiming(host or Host(), values(**changes), port, clock=clock, perf_counter=perf)
    return t, port, clock, perf


def stamp(k: int) -> tuple[int, int]:
    return divmod(k * TS_NS, 1_000_000_000)


def test_timing_module_is_free_of_rclpy():
    import subprocess

    code = ("import sys, ifoadrc_ros.timing, ifoadrc_ros.plant_params, ifoadrc_ros.controller_params, "
            "ifoadrc_ros.parameters, ifoadrc_ros.tables, ifoadrc_ros.observe, ifoadrc_ros.experiment; "
            "sys.exit(any(m.split('.')[0] in ('rclpy', 'rcl_interfaces') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0


def test_lockstep_handshake_steps_only_on_the_matching_command():
    t, port, clock, _ = machine(clock_rate_hz=4000.0)
    t.watchdog(lambda: False)
    assert not t.started and port.sent == []
    t.watchdog(lambda: True)
    assert t.started and t.waiting and port.sent == [(0, 0, (0.0,))]
    t.on_command(stamp(1), "early")  # not the stamp of the latest measurement
    assert t.counts["stale_commands"] == 1 and t.host.commands == []
    for k in range(8):
        t.on_command(stamp(k), ("u", k))
    assert t.host.commands == [("u", k) for k in range(8)]
    assert port.sent == [(*stamp(k), (float(k),)) for k in range(9)]
    assert port.clocks == [stamp(k) for k in range(0, 9, 4)]  # every round(16000/4000) = 4th step
    t.on_command(stamp(7), "repeat")  # a late duplicate of an answered stamp
    assert t.counts == {"steps": 8, "timeouts": 0, "retransmits": 0, "stale_commands": 2, "late_commands": 0}


def test_lockstep_equals_the_in_process_tick():
    """With the real LTI host the handshake reproduces ``y = plant.output; plant.step(u)`` exactly."""
    host = plant_host(values(plant="lti"))
    t, port, _, _ = machine(host, plant="lti")
    t.watchdog(lambda: True)
    ref = section5_plant(ts_s=TS)
    for k in range(50):
        sec, nsec, (y,) = port.sent[-1]
        assert (sec, nsec) == stamp(k) and y == ref.output
        u = 0.5 - 0.01 * k
        t.on_command((sec, nsec), u)
        ref.step(u, 0.0)


def test_start_waits_for_the_start_delay():
    t, port, clock, _ = machine(start_delay_s=1.0)
    t.watchdog(lambda: True)
    clock.t += 0.5
    t.watchdog(lambda: True)
    assert not t.started
    clock.t += 0.6
    t.watchdog(lambda: True)
    assert t.started and len(port.sent) == 1


def test_retransmit_then_timeout_applies_the_safe_command_and_continues():
    t, port, clock, _ = machine(lockstep__retransmit_s=0.25, lockstep__timeout_s=2.0,
                                lockstep__safe_command="zero_voltage")
    t.watchdog(lambda: True)
    assert port.logs == [("info", "started at tick 0 (t = 0.000000 s): subscribers matched, lockstep")]
    t.on_command(stamp(0), "c0")
    for dt in (0.2, 0.1, 0.3):  # 0.2: nothing; 0.3: first resend; 0.6: second
        clock.t += dt
        t.watchdog(lambda: True)
    assert port.resent == 2 and t.counts["retransmits"] == 2
    clock.t += 1.5  # 2.1 s since the measurement of tick 1
    t.watchdog(lambda: True)
    assert t.counts["timeouts"] == 1 and t.host.commands == ["c0", (0.0, 0.0)]
    assert any(level == "warning" and "'zero_voltage'" in text and "then continue" in text
               for level, text in port.logs)
    assert port.sent[-1][:2] == stamp(2) and t.waiting and not port.stops  # continues
    t.on_command(stamp(1), "late c1")  # the answer to the timed-out measurement: stale, not a resumption
    assert not [text for _, text in port.logs if "the loop resumed" in text]
    t.on_command(stamp(2), "c2")
    t.on_command(stamp(3), "c3")
    assert t.host.commands[-2:] == ["c2", "c3"] and t.counts["stale_commands"] == 1
    resumed = [(level, text) for level, text in port.logs if "the loop resumed" in text]
    assert resumed == [("info", f"command for t = {2 * TS:.6f} s received: the loop resumed (timeouts so far 1)")]


@pytest.mark.parametrize("kind, expected", [("inverter_off", None), ("hold_last", "c0")])
def test_timeout_can_stop_with_the_safe_command(kind, expected):
    t, port, clock, _ = machine(lockstep__on_timeout="stop", lockstep__safe_command=kind)
    t.watchdog(lambda: True)
    t.on_command(stamp(0), "c0")
    clock.t += 2.5
    t.watchdog(lambda: True)
    assert port.stops == [EXIT_TIMEOUT] and t.finished
    assert t.host.commands == ["c0", expected] and t.counts["steps"] == 2
    n = len(port.sent)
    clock.t += 5.0
    t.watchdog(lambda: True)  # finished: nothing more
    assert len(port.sent) == n and t.counts["timeouts"] == 1


def test_hold_pause_resume_and_duration():
    t, port, _, _ = machine(hold_at_s=3 * TS, duration_s=5 * TS)
    t.watchdog(lambda: True)
    for k in range(3):
        t.on_command(stamp(k), k)
    assert port.holds == 1 and len(port.sent) == 3  # no measurement of tick 3 yet
    t.values["paused"] = True  # the node's own parameter, as PlantNode.hold sets it
    t.parameters_changed({}, paused_set=True)
    assert len(port.sent) == 3
    t.values["paused"] = False
    t.parameters_changed({}, paused_set=True)
    assert port.sent[-1][:2] == stamp(3)
    t.on_command(stamp(3), 3)
    t.on_command(stamp(4), 4)
    assert port.stops == [0] and t.finished and t.host.tick == 5
    assert any(text.startswith("finished: 5 steps") for _, text in port.logs)


def test_hold_at_zero_holds_before_the_first_measurement():
    t, port, _, _ = machine(hold_at_s=0.0)
    t.watchdog(lambda: True)
    assert port.holds == 1 and port.sent == []


def test_plant_changes_wait_for_the_step_boundary():
    t, port, _, _ = machine()
    t.parameters_changed({"load_torque": 0.1})  # not started, not waiting: at once
    assert t.host.changes == [(0, {"load_torque": 0.1})]
    t.watchdog(lambda: True)
    t.parameters_changed({"load_torque": 0.2})  # waiting for the command of tick 0
    assert len(t.host.changes) == 1
    t.on_command(stamp(0), "c0")
    assert t.host.changes[-1] == (1, {"load_torque": 0.2})  # after step 0, before measurement 1


def test_realtime_applies_the_newest_command_and_counts_late_ones():
    t, port, clock, perf = machine(timing="realtime")
    t.watchdog(lambda: True)
    assert port.realtime_starts == 1 and port.sent == []  # the period source sends
    t.realtime_tick()
    assert port.sent == [(0, 0, (0.0,))]
    t.on_command(stamp(0), "c0")
    perf.t += TS
    t.realtime_tick()  # answered in time
    perf.t += TS
    t.realtime_tick()  # no answer for tick 1: the previous command again, counted late
    assert t.host.commands == ["c0", "c0"] and t.counts["late_commands"] == 1
    t.on_command(stamp(1), "c1")  # late answer: still the newest command
    perf.t += TS
    t.realtime_tick()
    assert t.host.commands[-1] == "c1" and t.counts["late_commands"] == 2
    clock.t += 3.0  # no command at all within lockstep.timeout_s: the safe command next period
    t.watchdog(lambda: True)
    perf.t += TS
    t.realtime_tick()
    assert t.counts["timeouts"] == 1 and t.host.commands[-1] is None


def test_realtime_rate_and_jitter_accounting():
    t, _, _, perf = machine(timing="realtime", rate_hz=1000.0)
    t.watchdog(lambda: True)
    assert t.timing_stats() == {}
    offsets_us = [0, 10, -10, 30, 0, 0, 200, 0, 0, 0, 0]  # deviation of each fire from k·1 ms
    for k, off in enumerate(offsets_us):
        perf.t = k * 1e-3 + off * 1e-6
        t.realtime_tick()
        t.on_command(t.stamp, "c")
    stats = t.timing_stats()
    periods = [(b - a) for a, b in zip(offsets_us, offsets_us[1:])]
    jitter = sorted(abs(p) for p in periods)
    assert stats["rate_hz"] == pytest.approx(10 / 10e-3)
    assert stats["jitter_us_median"] == pytest.approx(jitter[len(jitter) // 2], abs=1e-6)
    assert stats["jitter_us_p99"] == pytest.approx(max(jitter), abs=1e-6)
    vals, warn = t.diagnostics()
    assert vals["timing"] == "realtime" and vals["steps"] == 10 and warn == ""


class SleepClock:
    """Fake perf_counter advanced by the fake sleep (and a little by each poll)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt if dt > 0 else 1e-6


def test_run_periodic_keeps_absolute_deadlines_and_restarts_after_an_overrun():
    c = SleepClock()
    fired: list[float] = []

    def tick():
        fired.append(c.t)
        if len(fired) == 3:
            c.t += 0.0035  # an overrun of 3.5 periods

    run_periodic(tick, 1e-3, lambda: len(fired) < 6, clock=c, sleep=c.sleep)
    assert [round(f, 5) for f in fired[:3]] == [0.001, 0.002, 0.003]
    # overrun: the next deadline is 'now' (no burst of catch-up ticks), then every 1 ms again
    assert fired[3] == pytest.approx(0.0065, abs=1e-5)
    assert fired[4] - fired[3] == pytest.approx(1e-3, abs=2e-6)
    assert fired[5] - fired[4] == pytest.approx(1e-3, abs=2e-6)
