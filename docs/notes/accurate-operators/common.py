"""Shared helpers for research12 (Section VI continuous truth / convergence)."""
import math, time
from dataclasses import replace
import numpy as np
from ifoadrc_core import analysis as A
from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.motors import speed_loop_plant, speed_loop_b0, MOTOR_60ST_M00630C
from ifoadrc_core.simulation import section6_adrc_config, section6_servo_config, Scenario, Step, run_scenario, SECTION6

NUM, DEN = speed_loop_plant()          # adopted factorisation of eq_45, i_q* in A -> n_r
B = NUM[0]; A_PLANT = (DEN[2], DEN[1])  # (a0, a1)
B0 = speed_loop_b0()                    # 2380.9
TS = 1.0 / SECTION6["speed_loop_rate_hz"]
KS = (0.6, 1.0, 1.4)
KFP, KIP, KID = SECTION6["kfp"], SECTION6["kip"], SECTION6["kid_s"]


def loop6(alg, K=1.0, b=B, a=A_PLANT):
    """Continuous (exactly fractional) loop of Section VI, ideal current loop."""
    if alg == "io":
        kp = K * KIP
        return A.ADRCLoop("io", a, b, B0, 700.0, kp=kp, kd=(kp * KID,))
    return A.ADRCLoop(alg, a, b, B0, 700.0, 0.75, kp=K * KFP)


def adrc6(alg, K=1.0, method="irid", order=5, realization="faithful", opts=None):
    if alg == "io":
        return section6_adrc_config("io", K)
    cfg = section6_adrc_config(alg, K, method=method, order=order, realization=realization)
    if opts:
        cfg = replace(cfg, eso=replace(cfg.eso, fractional_options=tuple(sorted(opts.items()))))
    return cfg


def run6(adrc, alg, K, duration=0.6, step_rpm=1000.0, ideal=False, current_limit_A=None, plant_motor=None,
         load=0.0):
    kw = {}
    if current_limit_A is not None:
        kw["current_limit_A"] = current_limit_A
    servo = section6_servo_config(alg, K, ideal_current_loop=ideal, **kw)
    if current_limit_A is not None:
        adrc = replace(adrc, u_min=-current_limit_A, u_max=current_limit_A)
    servo = replace(servo, speed_loop=adrc)
    sc = Scenario(servo=servo, motor=plant_motor, duration_s=duration, speed_ref_rpm=Step(0.0, 0.0, step_rpm),
                  load_torque_N_m=load, name="r12")
    sc = replace(sc, log_estimates=False)
    tr = run_scenario(sc)
    return tr


def metrics(t, y):
    m = step_metrics(t, y, 1.0)
    return dict(overshoot_pct=m.overshoot_pct, settling_time_s=m.settling_time_s,
                settling_time_5pct_s=m.settling_time_5pct_s, rise_time_s=m.rise_time_s, peak=m.peak,
                steady_state_error=m.steady_state_error, final=m.final_value)


def trace_metrics(tr, step_rpm=1000.0):
    d = metrics(tr.t_s, tr.speed_rpm / step_rpm)
    d["max_iq_A"] = float(np.max(np.abs(tr.i_q_ref_A)))
    d["iq_limited_frac"] = float(np.mean(np.abs(tr.i_q_ref_A) >= 0.999 * MOTOR_60ST_M00630C.current_limit_A))
    return d


def discrete_checks(adrc, alg, K):
    lin = ADRCController(adrc).linear_realization()
    ss = A.discrete_steady_state(lin, loop6(alg, K), TS)
    st = A.discrete_loop_stability(lin, A.plant_ss_zoh(B, A_PLANT, TS))
    return dict(ref_gain=ss.reference_gain, one_minus_y_over_r=ss.steady_state_error,
                dist_gain=ss.disturbance_gain, integral_action=ss.integral_action,
                zero_sse=ss.zero_steady_state_error, spectral_radius=st.spectral_radius, stable=st.stable)


def truth_step(alg, K, t_end=0.6, terms=2 ** 15):
    return A.step_response(loop6(alg, K), t_end, terms)
