"""Multi-rate engine (issue 4 items 5, 7, 8): scheduling, scenarios, replay, batch, changes."""
import math

import numpy as np
import pytest

from ifoadrc_core.controllers import CurrentLoopConfig, ServoConfig, SpeedServo, check_rates
from ifoadrc_core.plants import MOTOR_60ST_M00630C, PMSM, CurrentCommand, SensorParams
from ifoadrc_core.presets import PAPER_SECTION5_OBSERVER, PAPER_SPEED_LOOP_PLANT, section5_plant
from ifoadrc_core.simulation import (Piecewise, Ramp, Scenario, ScheduledChange, Step, identify_speed_loop_plant,
                                     run_batch, run_scenario, simulate)

M = MOTOR_60ST_M00630C


class PISpeed:
    """u = kp e + ki/s e with clamping (a plain test controller with the ADRC interface)."""

    def __init__(self, kp=3.0, ki=60.0, ts=1 / 8000, umax=M.current_limit_A):
        self.kp, self.ki, self.ts, self.umax = kp, ki, ts, umax
        self.calls = 0
        self.reset()

    def reset(self):
        self.x = 0.0

    def reconfigure(self, kp=None, ki=None):
        if kp is not None:
            self.kp = kp
        if ki is not None:
            self.ki = ki

    def step(self, r, y):
        self.calls += 1
        e = r - y
        u = self.kp * e + self.x
        ul = max(-self.umax, min(self.umax, u))
        if ul == u or e * (u - ul) < 0:
            self.x += self.ki * self.ts * e
        return ul

    @property
    def estimates(self):
        return {"x": self.x}


def servo_config(**kw):
    return ServoConfig(current_loop=CurrentLoopConfig.from_motor(M), **kw)


def scenario(**kw):
    base = dict(servo=servo_config(), duration_s=0.6, speed_controller_factory=PISpeed)
    base.update(kw)
    return Scenario(**base)


def test_speed_step_tracking_and_trace_columns():
    tr = run_scenario(scenario())
    assert len(tr) == int(round(0.6 / 62.5e-6))
    assert tr.t_s[1] - tr.t_s[0] == pytest.approx(62.5e-6)
    for col in ("speed_rpm", "speed_true_rpm", "i_q_true_A", "u_q_V", "cmd_u_q_V", "i_q_ref_A", "reference"):
        assert col in tr.columns
    assert abs(tr.speed_rpm[-1] - 1000.0) < 2.0
    # steady state: i_q balances the viscous torque of eq_45's bench (1.34 A at 1000 r/min)
    assert tr.i_q_true_A[-1] == pytest.approx(M.b_N_m_s * 1000 * math.pi / 30 / M.torque_constant_N_m_per_A, rel=0.01)


def test_speed_loop_runs_every_second_tick_and_holds_its_output():
    pi = PISpeed()
    servo = SpeedServo(servo_config(), pi)
    plant = PMSM(M)
    tr = simulate(plant, servo, 500.0, 0.01)
    assert pi.calls == len(tr) // 2
    iq = tr.i_q_ref_A
    assert np.all(iq[1::2] == iq[0::2])  # held for two ticks
    assert servo.diagnostics["speed_loop_samples"] == pi.calls


def test_rates_must_be_integer_multiples():
    assert check_rates(16000, 8000) == 2
    assert check_rates(16000, 16000) == 1
    with pytest.raises(ValueError, match=r"current_loop_rate_hz=12000 is not allowed: it must be an integer multiple"):
        check_rates(12000, 8000)
    with pytest.raises(ValueError, match="speed_loop_rate_hz=0"):
        check_rates(16000, 0)
    with pytest.raises(ValueError, match="current_loop.ts_s"):
        ServoConfig(current_loop=CurrentLoopConfig.from_motor(M), current_loop_rate_hz=8000, speed_loop_rate_hz=4000)


def test_reference_beyond_rated_speed_needs_the_allow_flag():
    with pytest.raises(ValueError, match=r"speed_ref_rpm=3500.0 is out of range.*allow_over_rated_speed=True"):
        scenario(speed_ref_rpm=Step(0.0, 0.0, 3500.0))
    servo = SpeedServo(servo_config(), PISpeed())
    with pytest.raises(ValueError, match=r"speed_ref_rpm=-3100.0 is out of range"):
        servo.step(PMSM(M).measure(), -3100.0)
    ok = scenario(speed_ref_rpm=Step(0.0, 0.0, 3500.0), servo=servo_config(allow_over_rated_speed=True),
                  duration_s=0.01)
    run_scenario(ok)


def test_deterministic_replay_with_noise_and_encoder():
    sensors = SensorParams(encoder_counts_per_rev=10000, current_noise_std_A=0.02, seed=3)
    sc = scenario(sensors=sensors, duration_s=0.1, load_torque_N_m=Step(0.05, 0.0, 0.2))
    a, b = run_scenario(sc), run_scenario(sc)
    for col in a.columns:
        assert np.array_equal(a[col], b[col], equal_nan=True), col
    c = run_scenario(sc.with_(sensors=SensorParams(encoder_counts_per_rev=10000, current_noise_std_A=0.02, seed=4)))
    assert not np.array_equal(a.i_q_A, c.i_q_A)


def test_batch_equals_single_runs():
    scs = [scenario(duration_s=0.05, speed_ref_rpm=Step(0.0, 0.0, r), load_torque_N_m=tl)
           for r, tl in ((300.0, 0.0), (800.0, 0.1), (-500.0, Ramp(0.01, 0.04, 0.0, -0.2)))]
    batch = run_batch(scs)
    par = run_batch(scs, processes=2)
    for sc, tb, tp in zip(scs, batch, par):
        single = run_scenario(sc)
        for col in single.columns:  # one code path (in this process or a worker): bit-identical
            assert np.array_equal(single[col], tb[col], equal_nan=True)
            assert np.array_equal(single[col], tp[col], equal_nan=True)


def test_parameter_changes_take_effect_at_the_given_tick():
    ch = (ScheduledChange(0.2, "controller", {"kp": 6.0}),
          ScheduledChange(0.3, "plant", {"load_torque": 0.25}),
          ScheduledChange(0.35, "controller", {"bandwidth_rad_s": 3000.0}))
    sc = scenario(changes=ch)
    tr = run_scenario(sc)
    plain = run_scenario(scenario())
    k = int(round(0.2 / 62.5e-6))
    assert np.array_equal(tr.speed_rpm[: k + 1], plain.speed_rpm[: k + 1])  # identical up to t = 0.2 s
    assert tr.i_q_ref_A[k] != plain.i_q_ref_A[k]                             # new gain at that tick
    k3 = int(round(0.3 / 62.5e-6))
    assert tr.load_N_m[k3 - 1] == 0.0 and tr.load_N_m[k3] == 0.25


def test_schedule_applies_at_the_next_step_boundary():
    pi = PISpeed()
    servo = SpeedServo(servo_config(), pi)
    servo.schedule(kp=10.0, current_limit_A=3.0)
    assert pi.kp == 3.0
    servo.step(PMSM(M).measure(), 100.0)
    assert pi.kp == 10.0 and servo.current_controller.config.current_limit_A == 3.0


def test_load_torque_step_rejection_with_a_pi_speed_loop():
    sc = scenario(duration_s=1.0, load_torque_N_m=Step(0.5, 0.0, 0.3))
    tr = run_scenario(sc)
    k = int(0.5 / 62.5e-6)
    dip = 1000.0 - np.min(tr.speed_rpm[k:])
    assert 5.0 < dip < 300.0
    assert abs(tr.speed_rpm[-1] - 1000.0) < 5.0


def test_ideal_current_loop_mode_and_zero_torque_command():
    servo = SpeedServo(servo_config(ideal_current_loop=True), PISpeed())
    c = servo.step(PMSM(M).measure(), 1000.0)
    assert isinstance(c, CurrentCommand) and c.i_d_A == 0.0 and c.i_q_A > 0
    tr = simulate(PMSM(M), servo, 1000.0, 0.3)
    assert tr.u_q_V[0] == 0.0 and np.all(np.isnan(tr.u_q_V[1:]))  # applied during the previous period
    assert abs(tr.speed_rpm[-1] - 1000.0) < 50


def test_reset_restores_the_initial_state():
    servo = SpeedServo(servo_config(), PISpeed())
    plant = PMSM(M)
    a = simulate(plant, servo, Piecewise((0.0, 0.02), (200.0, 400.0)), 0.04)
    plant.reset()
    servo.reset()
    b = simulate(plant, servo, Piecewise((0.0, 0.02), (200.0, 400.0)), 0.04)
    assert np.array_equal(a.speed_rpm, b.speed_rpm)
    assert np.array_equal(a.t_s, b.t_s)


def test_identified_speed_loop_plant_matches_eq_45_within_2_percent():
    fit = identify_speed_loop_plant()
    errs = fit.coefficient_errors(PAPER_SPEED_LOOP_PLANT)
    assert all(abs(e) < 0.02 for e in errs.values()), errs
    assert abs(errs["b"]) < 1e-3 and fit.fit_error < 0.01
    # the per-unit input choice multiplies b by 1/K2 = 9.9
    fit_pu = identify_speed_loop_plant(iq_unit="pu", period_s=0.5, settle_s=0.3, lines=10)
    assert fit_pu.num[0] == pytest.approx(9.9 * fit.num[0], rel=2e-3)


def section5_pair(kind="ifo"):
    from ifoadrc_core.controllers import ADRCConfig, ADRCServo
    from ifoadrc_core.observers import ESOConfig
    from ifoadrc_core.plants import LTIPlantTick

    eso = ESOConfig(kind, 383.635, 1 / 8000, omega_o_rad_s=700.0, gamma=0.75, **PAPER_SECTION5_OBSERVER)
    return LTIPlantTick(section5_plant()), ADRCServo(ADRCConfig(eso, 356.0))


def test_section5_lti_tick_objects_equal_the_plain_loop():
    from ifoadrc_core.controllers import ADRCController

    plant, servo = section5_pair()
    ch = (ScheduledChange(0.1, "plant", {"disturbance": 5.0}),)
    tr = simulate(plant, servo, 1.0, 0.2, changes=ch)
    assert plant.ts_s == 1 / 8000 and len(tr) == 1600
    # the same loop written out by hand with the core objects
    p = section5_plant()
    c = ADRCController(servo.controller.config)
    ys = []
    for k in range(1600):
        y = p.output
        ys.append(y)
        p.step(c.step(1.0, y), 5.0 if k >= 800 else 0.0)
    assert np.array_equal(tr.y, np.array(ys))
    assert np.all(np.isfinite(tr.f_hat)) and tr.disturbance[799] == 0.0 and tr.disturbance[800] == 5.0
    assert abs(tr.y[799] - 1.0) < 0.05


def test_lti_tick_safe_command_and_bad_changes():
    plant, _ = section5_pair()
    plant.step(None)
    assert plant.measure().y == 0.0 and plant.tick == 1
    with pytest.raises(ValueError, match="only 'disturbance'"):
        plant.reconfigure(b=1.0)


def test_vectorized_batch_equals_single_runs_to_rounding():
    from ifoadrc_core.presets import section6_scenario
    from ifoadrc_core.simulation import vectorizable

    scs = []
    for i, alg in enumerate(("io", "fo", "ifo", "ifo")):
        kw = {} if alg == "io" else {"realization": ("faithful", "integral")[i % 2]}
        scs.append(section6_scenario(alg, (0.6, 1.0, 1.4, 1.0)[i], duration_s=0.06,
                                     plant_motor=M.scaled(j_kg_m2=0.8 + 0.2 * i),
                                     load_torque_N_m=Step(0.03, 0.0, 0.1 * i), **kw)
                   .with_(log_estimates=False, sensors=SensorParams(encoder_counts_per_rev=(0, 10000)[i % 2])))
    assert vectorizable(scs) is None
    vec = run_batch(scs, vectorize=True)
    for sc, tv in zip(scs, vec):
        ts = run_scenario(sc)
        assert set(ts.columns) == set(tv.columns)
        for col in ("speed_rpm", "speed_true_rpm", "i_q_true_A", "u_q_V", "cmd_u_d_V", "i_q_ref_A", "angle_rad"):
            # batch arrays vs scalar objects: the same formulas in another order (numpy over the batch,
            # matrix products), a few eps per tick, amplified by the loops' gains (IFO up to w_o^3) and
            # 1000 ticks of feedback; 1e-7 of the column's scale. (A flip of one encoder count, 6e-4 rad,
            # would show; a last-bit difference crosses a count boundary with chance ~2e-12 per tick.)
            scale = np.max(np.abs(ts[col])) + 1e-12
            assert np.max(np.abs(tv[col] - ts[col])) < 1e-7 * scale, col
    with pytest.raises(ValueError, match="not vectorizable: a scenario logs observer estimates"):
        run_batch([scs[0].with_(log_estimates=True)], vectorize=True)
    with pytest.raises(ValueError, match="not vectorizable: a scenario changes parameters"):
        run_batch([scs[0].with_(changes=(ScheduledChange(0.01, "plant", {"load_torque": 0.1}),))], vectorize=True)


def test_servo_validate_rejects_bad_changes_without_applying_them():
    from ifoadrc_core.controllers import SpeedServo
    from ifoadrc_core.presets import section6_servo_config

    servo = SpeedServo(section6_servo_config("ifo"))
    with pytest.raises(ValueError, match="omega_o_rad_s=-1"):
        servo.schedule(omega_o_rad_s=-1.0)
    with pytest.raises(ValueError, match="bandwidth_rad_s=1000000.0 is out of range"):
        servo.validate(bandwidth_rad_s=1e6)
    with pytest.raises(ValueError, match="rated_speed_rpm=0"):
        servo.validate(rated_speed_rpm=0)
    assert servo._pending == {}
    servo.schedule(kp=500.0, bandwidth_rad_s=4000.0)
    servo.step(PMSM(M).measure(), 100.0)
    assert servo.speed_controller.config.kp == 500.0 and servo.config.current_loop.bandwidth_rad_s == 4000.0


def _hand_loop(plant, servo, reference, ticks, log_every):
    """The closed loop written out (no engine): rows of the measurement, command and logs."""
    rows = []
    for k in range(ticks):
        m = plant.measure()
        log = plant.log_row()
        c = servo.step(m, reference)
        if k % log_every == 0:
            rows.append((k * plant.ts_s, m.speed_rpm, m.i_q_A, c.u_q_V) + log + servo.log_row())
        plant.step(c)
    return np.array(rows)


@pytest.mark.parametrize("log_every", [1, 3, 700])
def test_trace_across_chunks_equals_the_written_out_loop(monkeypatch, log_every):
    from ifoadrc_core.simulation import _engine

    monkeypatch.setattr(_engine, "CHUNK_TICKS", 64)  # many chunk boundaries in a short run
    ticks = 1000
    tr = simulate(PMSM(M), SpeedServo(servo_config(), PISpeed()), 700.0, ticks * 62.5e-6, log_every=log_every)
    ref = _hand_loop(PMSM(M), SpeedServo(servo_config(), PISpeed()), 700.0, ticks, log_every)
    cols = ["t_s", "speed_rpm", "i_q_A", "cmd_u_q_V"] + list(PMSM.LOG_FIELDS) + list(SpeedServo.LOG_FIELDS)
    got = np.column_stack([tr[c] for c in cols])
    assert got.shape == ref.shape == (len(range(0, ticks, log_every)), len(cols))
    assert np.array_equal(got, ref, equal_nan=True)


class LateServo:
    """Gates off (command None) for the first ticks, then a current command, once a voltage."""

    def __init__(self, start):
        self.start, self.k = start, 0

    def step(self, m, r):
        self.k += 1
        if self.k <= self.start:
            return None
        if self.k == self.start + 5:
            from ifoadrc_core.plants import VoltageCommand

            return VoltageCommand(0.0, 0.0)
        return CurrentCommand(0.0, 0.5)


def test_command_columns_start_with_nan_while_there_is_no_command(monkeypatch):
    from ifoadrc_core.simulation import _engine

    monkeypatch.setattr(_engine, "CHUNK_TICKS", 50)
    tr = simulate(PMSM(M), LateServo(start=120), 0.0, 200 * 62.5e-6)  # no command in chunks 0-1
    assert len(tr.cmd_i_q_A) == 200 and "cmd_u_q_V" not in tr.columns  # the first command decides the type
    # the column order of a single chunk: reference, measurement, command, plant log
    assert tr.columns.index("i_q_A") < tr.columns.index("cmd_i_q_A") < tr.columns.index("speed_true_rpm")
    assert np.all(np.isnan(tr.cmd_i_q_A[:120])) and np.isnan(tr.cmd_i_q_A[124])  # None, then the other type
    assert np.all(tr.cmd_i_q_A[120:124] == 0.5) and np.all(tr.cmd_i_q_A[125:] == 0.5)
