"""PMSM plant (issue 4 items 1, 2, 7): analytic validations, inverter, sensors, bad input."""
import math
from dataclasses import replace

import numpy as np
import pytest

from ifoadrc_core.plants import KV_RPM_PER_RAD_S, MOTOR_60ST_M00630C, load_motor_yaml, speed_loop_b0, speed_loop_plant
from ifoadrc_core.presets import PAPER_SCALING, PAPER_SPEED_LOOP_PLANT
from ifoadrc_core.plants import PMSM, CurrentCommand, SensorParams, VoltageCommand

M = MOTOR_60ST_M00630C
TS = 62.5e-6


def run_voltage(plant, ud, uq, n):
    out = []
    for _ in range(n):
        plant.step(VoltageCommand(ud, uq))
        out.append((plant.i_d_A, plant.i_q_A, plant.omega_m_rad_s))
    return np.array(out)


@pytest.mark.parametrize("integrator", ["etd2", "rk4"])
def test_locked_rotor_current_step_is_the_rl_response(integrator):
    motor = replace(M, ld_H=0.015)  # L_d != L_q: both axes are checked
    plant = PMSM(motor, locked_rotor=True, integrator=integrator)
    n = 800
    x = run_voltage(plant, 20.0, 30.0, n)
    t = TS * np.arange(1, n + 1)
    i_d = 20.0 / motor.rs_ohm * (1 - np.exp(-t * motor.rs_ohm / motor.ld_H))
    i_q = 30.0 / motor.rs_ohm * (1 - np.exp(-t * motor.rs_ohm / motor.lq_H))
    # etd2 is exact for this linear RL case: rounding only, accumulated over the RL time constant
    # (L / (R ts) = 30 steps): ~30 eps |i| = 2e-14, and the closed form's 1 - exp() a few eps |i|;
    # 3e-12 leaves 100x. rk4: its truncation error (h R / L)^5 / 120 per step sets 1e-7
    tol = 1e-12 if integrator == "etd2" else 1e-7
    assert np.max(np.abs(x[:, 0] - i_d)) < tol * 3
    assert np.max(np.abs(x[:, 1] - i_q)) < tol * 3
    assert np.all(x[:, 2] == 0.0)


@pytest.mark.parametrize("b", [M.b_N_m_s, 0.0])
def test_free_acceleration_with_imposed_current(b):
    motor = replace(M, b_N_m_s=b)
    plant = PMSM(motor)
    iq = 2.0
    n = 4000
    w, th = [], []
    for _ in range(n):
        plant.step(CurrentCommand(0.0, iq))
        w.append(plant.omega_m_rad_s)
        th.append(plant.angle_rad)
    t = TS * np.arange(1, n + 1)
    kt, j = motor.torque_constant_N_m_per_A, motor.j_kg_m2
    if b > 0:
        a = b / j
        w_ref = kt * iq / b * (1 - np.exp(-a * t))
        th_ref = kt * iq / b * (t - (1 - np.exp(-a * t)) / a)
    else:
        w_ref = kt * iq / j * t
        th_ref = 0.5 * kt * iq / j * t ** 2
    # exact discretization (etd2) of a linear mechanical part: n = 4000 steps of rounding accumulate
    # <= n eps = 9e-13 relative (reduction_tol), the closed forms a few eps; 1e-9 is generous
    assert np.max(np.abs(np.array(w) - w_ref)) < 1e-9 * np.max(w_ref)
    assert np.max(np.abs(np.array(th) - th_ref)) < 1e-9 * np.max(th_ref)


@pytest.mark.parametrize("integrator", ["etd2", "rk4"])
def test_torque_balance_at_steady_state_under_voltage_drive(integrator):
    """Constant voltages chosen for (omega, i_d = 0, load) give exactly that steady state."""
    load = 0.2
    w_target = 1500.0 / KV_RPM_PER_RAD_S
    kt = M.torque_constant_N_m_per_A
    iq = (M.b_N_m_s * w_target + load) / kt
    we = M.pole_pairs * w_target
    uq = M.rs_ohm * iq + we * M.psi_f_Wb
    ud = -we * M.lq_H * iq
    plant = PMSM(M, load_torque=load, integrator=integrator)
    x = run_voltage(plant, ud, uq, int(1.0 / TS))
    assert x[-1, 2] == pytest.approx(w_target, rel=1e-6)
    assert x[-1, 1] == pytest.approx(iq, rel=1e-5)
    assert abs(x[-1, 0]) < 1e-5
    assert plant.torque_N_m == pytest.approx(M.b_N_m_s * w_target + load, rel=1e-5)


@pytest.mark.parametrize("ld_H", [M.ld_H, 0.018])
def test_etd2_is_second_order_against_fine_rk4_on_a_hard_transient(ld_H):
    motor = replace(M, ld_H=ld_H)

    def run(**kw):
        p = PMSM(motor, load_torque=lambda t: 0.3 if t > 0.02 else 0.0, **kw)
        out = []
        for k in range(1600):
            ud, uq = (40.0, 170.0) if k < 800 else (-60.0, 20.0)
            p.step(VoltageCommand(ud, uq))
            out.append((p.i_d_A, p.i_q_A, p.omega_m_rad_s))
        return np.array(out)

    ref = run(integrator="rk4", substeps=8)
    scale = np.max(np.abs(ref), axis=0)
    e1 = np.max(np.abs(run() - ref) / scale)
    e2 = np.max(np.abs(run(substeps=2) - ref) / scale)
    assert e1 < 3e-4  # 16 kHz, up to 3000 r/min electrical speed 700 rad/s
    assert 0.15 < e2 / e1 < 0.35  # second order: halving h divides the error by ~4


def test_inverter_voltage_limit_projects_onto_the_circle():
    plant = PMSM(M)
    plant.step(VoltageCommand(300.0, 400.0))
    ud, uq = plant.applied_voltage_V
    assert math.hypot(ud, uq) == pytest.approx(M.u_dc_V / math.sqrt(3))
    assert ud / uq == pytest.approx(300.0 / 400.0)
    plant.step(VoltageCommand(10.0, -20.0))
    assert plant.applied_voltage_V == (10.0, -20.0)


def test_computation_delay_shifts_the_input_by_one_tick():
    a, b = PMSM(M), PMSM(M, computation_delay=True)
    cmds = [VoltageCommand(5.0 * math.sin(0.01 * k), 50.0 + k * 0.01) for k in range(300)]
    b.step(cmds[0])  # the first tick of b applies the reset command (zero voltage)
    assert b.i_q_A == 0.0
    for k in range(299):
        a.step(cmds[k])
        b.step(cmds[k + 1])
        # the same commands one tick later: the same arithmetic up to the plant time t (|i_q| <= 5 A,
        # so 1e-12 ~ 1000 eps of it)
        assert b.i_q_A == pytest.approx(a.i_q_A, rel=0, abs=1e-12) or k == 0
    assert b.applied_voltage_V == (cmds[298].u_d_V, cmds[298].u_q_V)


def test_speed_filter_and_encoder():
    # filtered speed of an exponential free acceleration against the closed form of 1/(T s + 1)
    plant = PMSM(M)
    iq = 1.5
    n = 3000
    nf = []
    for _ in range(n):
        plant.step(CurrentCommand(0.0, iq))
        nf.append(plant.measure().speed_rpm)
    t = TS * np.arange(1, n + 1)
    big_w = M.torque_constant_N_m_per_A * iq / M.b_N_m_s * KV_RPM_PER_RAD_S
    a, c = M.b_N_m_s / M.j_kg_m2, 1.0 / PAPER_SCALING.speed_filter_tc_s
    ref = big_w * (1 - c / (c - a) * np.exp(-a * t) + a / (c - a) * np.exp(-c * t))
    assert np.max(np.abs(np.array(nf) - ref)) < 1e-3 * big_w
    # encoder: the measured angle is a whole number of counts, at most one count below the truth
    counts = 10000
    enc = PMSM(M, SensorParams(encoder_counts_per_rev=counts))
    for _ in range(2000):
        enc.step(CurrentCommand(0.0, 2.0))
        m = enc.measure()
        q = m.angle_rad / (2 * math.pi / counts)
        assert abs(q - round(q)) < 1e-6
        assert 0.0 <= enc.angle_rad - m.angle_rad < 2 * math.pi / counts + 1e-12
    assert enc.measure().speed_rpm == pytest.approx(enc.speed_rpm, rel=0.05)


def test_current_noise_is_seeded_and_measure_is_pure():
    def trace(seed):
        p = PMSM(M, SensorParams(current_noise_std_A=0.05, seed=seed))
        out = []
        for _ in range(500):
            m = p.measure()
            assert p.measure() == m
            out.append((m.i_d_A, m.i_q_A))
            p.step(VoltageCommand(0.0, 10.0))
        return np.array(out), p
    a, pa = trace(7)
    b, _ = trace(7)
    c, _ = trace(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    pa.reset()
    d = [pa.measure().i_d_A]
    assert d[0] == a[0, 0]
    noise = a[1:, 0]  # i_d stays ~0 with zero u_d at low speed
    assert 0.03 < np.std(noise) < 0.07


def test_coulomb_friction_sticks_and_breaks_away():
    motor = replace(M, coulomb_N_m=0.1, b_N_m_s=0.0)
    kt = motor.torque_constant_N_m_per_A
    p = PMSM(motor)
    for _ in range(100):
        p.step(CurrentCommand(0.0, 0.09 / kt))
    assert p.omega_m_rad_s == 0.0
    p.reset()
    n = 400
    for _ in range(n):
        p.step(CurrentCommand(0.0, 0.3 / kt))
    assert p.omega_m_rad_s == pytest.approx(0.2 / motor.j_kg_m2 * n * TS, rel=1e-9)  # n eps accumulation: 1e-13
    # coasting down with friction: stops and stays
    for _ in range(4000):
        p.step(CurrentCommand(0.0, 0.0))
    assert p.omega_m_rad_s == 0.0
    # same under voltage drive (stuck while the torque is small)
    q = PMSM(motor)
    q.step(VoltageCommand(0.0, 0.5))
    assert q.omega_m_rad_s == 0.0 and q.i_q_A > 0


def test_load_profile_and_live_load_change():
    p = PMSM(M, load_torque=lambda t: 0.5 * t)
    for _ in range(100):
        p.step(CurrentCommand(0.0, 0.0))
    # load ramp from rest: J w' = -B w - 0.5 t
    assert p.omega_m_rad_s < 0
    p.reconfigure(load_torque=0.25)
    assert p.log_row()[-1] == 0.25
    p.reconfigure(j_kg_m2=2 * M.j_kg_m2)
    assert p.params.j_kg_m2 == 2 * M.j_kg_m2
    with pytest.raises(ValueError, match="unknown plant parameter"):
        p.reconfigure(inertia=1.0)


def test_inverter_disabled():
    p = PMSM(M)
    for _ in range(400):
        p.step(VoltageCommand(0.0, 150.0))
    assert p.i_q_A > 1.0
    w0 = p.omega_m_rad_s
    for _ in range(2000):
        p.step(None)
    assert p.i_d_A == 0.0 and p.i_q_A == 0.0
    assert 0 < p.omega_m_rad_s < w0 * 1.05  # coasts, no torque


def test_default_motor_matches_eq_45_and_units():
    num, den = speed_loop_plant()
    (b_ref,), (_, a1_ref, a0_ref) = PAPER_SPEED_LOOP_PLANT
    assert num[0] == pytest.approx(b_ref, rel=1e-12)  # a few scalar products of the motor constants
    assert den[1] == pytest.approx(a1_ref, rel=2e-3)
    assert den[2] == pytest.approx(a0_ref, rel=2e-3)
    assert speed_loop_b0(iq_unit="pu") == pytest.approx(9.9 * 2380.9)
    # the torque constant over J and B over J are what eq_45 pins
    kt = M.torque_constant_N_m_per_A
    assert kt / M.j_kg_m2 == pytest.approx(2380.9 * 0.01 * 1200 / KV_RPM_PER_RAD_S)
    assert M.b_N_m_s / M.j_kg_m2 == pytest.approx(38.18)


def test_motor_yaml(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("motor:\n  rs_ohm: 5.0\n  pole_pairs: 2\n")
    m = load_motor_yaml(f)
    assert m.rs_ohm == 5.0 and m.pole_pairs == 2 and m.lq_H == M.lq_H
    f.write_text("motor:\n  resistance: 5.0\n")
    with pytest.raises(ValueError, match="unknown field"):
        load_motor_yaml(f)


def test_shipped_motor_yaml_equals_the_default():
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "config" / "motor_60st_m00630c.yaml"
    m = load_motor_yaml(path)
    for name in ("rs_ohm", "ld_H", "lq_H", "psi_f_Wb", "pole_pairs", "u_dc_V", "rated_speed_rpm"):
        assert getattr(m, name) == getattr(M, name)
    assert m.j_kg_m2 == pytest.approx(M.j_kg_m2, rel=1e-6)
    assert m.b_N_m_s == pytest.approx(M.b_N_m_s, rel=1e-6)


@pytest.mark.parametrize("field,value,words", [
    ("rs_ohm", 0.0, "rs_ohm=0.0 is out of range"),
    ("ld_H", -1e-3, "ld_H=-0.001 is out of range"),
    ("lq_H", float("nan"), "lq_H=nan is out of range"),
    ("j_kg_m2", 0.0, "j_kg_m2=0.0 is out of range"),
    ("pole_pairs", 0, "pole_pairs=0 is out of range"),
    ("pole_pairs", 2.5, "pole_pairs=2.5 is out of range"),
    ("pole_pairs", True, "pole_pairs=True is out of range"),
    ("b_N_m_s", -1.0, "b_N_m_s=-1.0 is out of range"),
    ("u_dc_V", 0, "u_dc_V=0 is out of range"),
])
def test_bad_motor_values_raise(field, value, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(".", r"\.")) as info:
        replace(M, **{field: value})
    assert "\n" not in str(info.value)
    assert "must be" in str(info.value)


def test_bad_plant_options_raise():
    with pytest.raises(ValueError, match="ts_s=0"):
        PMSM(M, ts_s=0)
    with pytest.raises(ValueError, match="substeps=0"):
        PMSM(M, substeps=0)
    with pytest.raises(ValueError, match="integrator='euler'"):
        PMSM(M, integrator="euler")
    with pytest.raises(ValueError, match="encoder_counts_per_rev=-1"):
        SensorParams(encoder_counts_per_rev=-1)
    with pytest.raises(ValueError, match="load_torque=inf"):
        PMSM(M, load_torque=float("inf"))


def test_inlined_fast_path_equals_the_general_etd2_path():
    fast = PMSM(M, load_torque=lambda t: 0.1 if t > 0.005 else 0.0)
    slow = PMSM(M, load_torque=lambda t: 0.1 if t > 0.005 else 0.0)
    slow._fast = False  # force _integrate + _update_sensors
    for k in range(400):
        c = VoltageCommand(30.0 * math.cos(0.01 * k), 150.0)
        fast.step(c)
        slow.step(c)
        assert fast.measure() == slow.measure()
        assert (fast.i_d_A, fast.i_q_A, fast.omega_m_rad_s) == (slow.i_d_A, slow.i_q_A, slow.omega_m_rad_s)
