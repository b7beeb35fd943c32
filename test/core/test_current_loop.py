"""dq PI current loop (issue 4 item 3): tracking, G_i(s) ~ 1, decoupling, limits, anti-windup."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from ifoadrc_core.controllers import CurrentController, CurrentLoopConfig, current_loop_bandwidth, current_loop_response
from ifoadrc_core.plants import MOTOR_60ST_M00630C
from ifoadrc_core.plants import PMSM, VoltageCommand

M = MOTOR_60ST_M00630C
TS = 62.5e-6


def closed_loop(plant, cc, iq_ref, n, id_ref=0.0):
    out = []
    for k in range(n):
        m = plant.measure()
        ref = iq_ref(k) if callable(iq_ref) else iq_ref
        ud, uq = cc.step(id_ref, ref, m.i_d_A, m.i_q_A, M.pole_pairs * m.speed_raw_rpm * math.pi / 30)
        plant.step(VoltageCommand(ud, uq))
        out.append((plant.i_d_A, plant.i_q_A))
    return np.array(out)


@pytest.mark.parametrize("delay", [False, True])
def test_locked_rotor_step_equals_the_discrete_closed_loop(delay):
    cfg = CurrentLoopConfig.from_motor(M)
    plant = PMSM(M, locked_rotor=True, computation_delay=delay)
    x = closed_loop(plant, CurrentController(cfg), 1.0, 400)
    # the same loop as a transfer function: T(z) = CGz^-d / (1 + CGz^-d)
    kp, ki = cfg.gains[2], cfg.gains[3]
    a = math.exp(-M.rs_ohm * TS / M.lq_H)
    g = (1 - a) / M.rs_ohm
    c_num, c_den = [kp, ki * TS - kp], [1.0, -1.0]
    p_num, p_den = [g], [1.0, -a]
    num = np.polymul(c_num, p_num)
    den = np.polymul(c_den, p_den)
    if delay:
        den = np.polymul(den, [1.0, 0.0])
    cl_den = np.polyadd(den, num)
    _, y = signal.dstep((num, cl_den, TS), n=401)
    # dstep (tf2ss + matrix recursion) vs the plant/PI objects: other order, stable loop (rounding
    # ~ 400 eps |i| at most = 1e-13 for |i| ~ 1); 1e-9 generous, a wrong delay is O(0.1)
    assert np.max(np.abs(x[:, 1] - np.squeeze(y)[1:])) < 1e-9
    # and the frequency-response helper agrees with the transfer function
    w = np.array([42.0, 700.0, 3000.0])
    _, h = signal.dfreqresp((num, cl_den, TS), w * TS)
    assert np.allclose(current_loop_response(cfg, w, computation_delay=delay), h, rtol=1e-9)


def test_gi_is_close_to_one_in_the_speed_loop_band():
    cfg = CurrentLoopConfig.from_motor(M)
    g = current_loop_response(cfg, [42.0, 700.0])
    assert abs(abs(g[0]) - 1) < 1e-4 and abs(math.degrees(np.angle(g[0]))) < 0.6
    assert abs(abs(g[1]) - 1) < 0.01 and abs(math.degrees(np.angle(g[1]))) < 9.0
    bw = current_loop_bandwidth(cfg)
    assert 0.9 * cfg.bandwidth_rad_s < bw < 1.3 * cfg.bandwidth_rad_s
    # parameter error: +30 % L_q and R_s keeps G_i near 1 at 42 rad/s
    g2 = current_loop_response(cfg, [42.0], replace(M, lq_H=1.3 * M.lq_H, rs_ohm=1.3 * M.rs_ohm))
    assert abs(g2[0] - 1) < 0.02


def test_decoupling_keeps_id_near_zero_at_speed():
    def run(decoupling):
        cfg = CurrentLoopConfig.from_motor(M, decoupling=decoupling)
        plant = PMSM(replace(M, j_kg_m2=1e3), initial_speed_rpm=2000.0)  # speed ~ constant
        cc = CurrentController(cfg)
        x = closed_loop(plant, cc, lambda k: 0.0 if k < 400 else 2.0, 1600)
        return x
    with_ff, without = run(True), run(False)
    assert with_ff[-1, 1] == pytest.approx(2.0, abs=1e-3)
    assert np.max(np.abs(with_ff[:, 0])) < 0.2 * np.max(np.abs(without[:, 0]))


def test_current_limit_and_anti_windup():
    cfg = CurrentLoopConfig.from_motor(M, voltage_limit_V=30.0)
    cc = CurrentController(cfg)
    plant = PMSM(M, locked_rotor=True)
    # 100 A asked: limited to I_max; 30 V only reaches 30/11.6 = 2.59 A -> voltage saturates
    x = closed_loop(plant, cc, 100.0, 2000)
    assert cc.saturated
    assert x[-1, 1] == pytest.approx(30.0 / M.rs_ohm, rel=1e-3)
    # when the request drops to 1 A the loop recovers without wind-up overshoot
    y = closed_loop(plant, cc, 1.0, 400)
    assert not cc.saturated
    assert np.min(y[:, 1]) > 0.9 and abs(y[-1, 1] - 1.0) < 1e-3
    assert np.argmax(np.abs(y[:, 1] - 1.0) < 0.02) < 40  # within 2.5 ms
    # current limit: with enough voltage the current settles at the limit
    cc2 = CurrentController(CurrentLoopConfig.from_motor(M))
    z = closed_loop(PMSM(M, locked_rotor=True), cc2, 100.0, 2000)
    assert z[-1, 1] == pytest.approx(M.current_limit_A, rel=1e-6)


def test_reconfigure_and_bad_values():
    cc = CurrentController(CurrentLoopConfig.from_motor(M))
    cc.reconfigure(bandwidth_rad_s=3000.0)
    assert cc.config.gains[2] == pytest.approx(3000.0 * M.lq_H)
    cc.reconfigure(kp_q_V_per_A=50.0)
    assert cc.config.gains[2] == 50.0
    with pytest.raises(ValueError, match="unknown current-loop parameter"):
        cc.reconfigure(kp=1.0)
    with pytest.raises(ValueError, match=r"bandwidth_rad_s=20000.0 is out of range.*1/ts_s = 16000"):
        CurrentLoopConfig.from_motor(M, bandwidth_rad_s=20000.0)
    with pytest.raises(ValueError, match="kp_q_V_per_A=-1.0 is out of range"):
        CurrentLoopConfig.from_motor(M, kp_q_V_per_A=-1.0)
    with pytest.raises(ValueError, match="pole_pairs=0 is out of range"):
        CurrentLoopConfig.from_motor(M, pole_pairs=0)
