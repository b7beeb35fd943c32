"""Section VI servo (issue 4 items 4, 6, 8): ADRC speed loops on the PMSM, the study command."""
import json

import numpy as np
import pytest
from scipy import signal

from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.plants import speed_loop_b0, speed_loop_plant
from ifoadrc_core.presets import ACCURATE_OBSERVER, PAPER_SECTION6_OBSERVER, section6_adrc_config, section6_scenario
from ifoadrc_core.simulation import ScheduledChange, Step, run_scenario

ALGS = ("io", "fo", "ifo")
#: the paper's IRID-5 discretization without its realization (the tests below choose it)
IRID5 = {k: v for k, v in PAPER_SECTION6_OBSERVER.items() if k != "realization"}


def linear_prediction(adrc_cfg, r, n):
    """Discrete linear loop: the controller's linear realization with the ZOH of G(s) (eq_45 form)."""
    num, den = speed_loop_plant()
    ac, bc, cc, dc = ADRCController(adrc_cfg).linear_realization()
    a, b, c, d, _ = signal.cont2discrete(signal.tf2ss(num, den), adrc_cfg.ts_s, "zoh")
    xp = np.zeros((a.shape[0], 1))
    xc = np.zeros((ac.shape[0], 1))
    ys = []
    for _ in range(n):
        y = (c @ xp).item()
        ys.append(y)
        u = (cc @ xc + dc[:, :1] * r + dc[:, 1:2] * y).item()
        xc = ac @ xc + bc[:, :1] * r + bc[:, 1:2] * y
        xp = a @ xp + b * u
    return np.array(ys)


@pytest.mark.parametrize("alg", ALGS)
def test_engine_equals_the_linear_discrete_loop_with_an_ideal_current_loop(alg):
    """Multi-rate scheduling check: speed loop every 2nd tick, output held, feedback sampled."""
    sc = section6_scenario(alg, 1.0, step_rpm=100.0, duration_s=0.2, ideal_current_loop=True)
    tr = run_scenario(sc)
    y_engine = tr.speed_rpm[::2] / 1200.0
    y_lin = linear_prediction(sc.servo.speed_loop, 100.0 / 1200.0, y_engine.size)
    # scheduling check: a scheduling error is O(1) of the step; rounding of the two recursions ~1e-12
    assert np.max(np.abs(y_engine - y_lin)) < 1e-5 * (100.0 / 1200.0)


@pytest.mark.parametrize("alg", ALGS)
def test_speed_tracking_and_load_rejection(alg):
    # IRID-5 with the integral realization: tracks within 5 r/min by 0.4 s (the accurate default
    # creeps like the design, 0.8 % at 0.6 s: see test_defaults.py)
    kw = {} if alg == "io" else {**IRID5, "realization": "integral"}
    sc = section6_scenario(alg, 1.0, duration_s=0.8, load_torque_N_m=Step(0.45, 0.0, 0.3), **kw)
    tr = run_scenario(sc)
    t, n = tr.t_s, tr.speed_rpm
    before = (t > 0.4) & (t < 0.45)
    assert np.all(np.abs(n[before] - 1000.0) < 5.0)       # tracked the step
    after = t > 0.45
    assert 30.0 < 1000.0 - np.min(n[after]) < 400.0        # the load step is felt ...
    assert abs(np.mean(n[-160:]) - 1000.0) < 10.0          # ... and rejected
    assert np.max(np.abs(tr.i_q_ref_A)) <= sc.servo.current_loop.current_limit_A + 1e-12


@pytest.mark.parametrize("alg", ("fo", "ifo"))
def test_paper_faithful_fractional_observers_track_with_a_finite_dc_gain_error(alg):
    """1/s^gamma by IRID has a finite DC gain: the loop settles, but off the reference."""
    tr = run_scenario(section6_scenario(alg, 1.0, duration_s=0.5, **PAPER_SECTION6_OBSERVER))
    tail = tr.speed_rpm[-800:]
    assert np.ptp(tail) < 2.0                      # settled
    assert 700.0 < np.mean(tail) < 990.0           # but with a steady-state error


def test_amperes_and_per_unit_outputs_are_the_same_loop():
    assert section6_adrc_config("ifo", iq_unit="pu").eso.b0 == pytest.approx(9.9 * speed_loop_b0())
    a = run_scenario(section6_scenario("ifo", 1.0, duration_s=0.05))
    b = run_scenario(section6_scenario("ifo", 1.0, duration_s=0.05, iq_unit="pu"))
    # the same loop scaled by 9.9 (b0 and the output): each scaling rounds once (<= eps), then the
    # IFO law's cancellation (gains up to w_o^3) and the feedback amplify it; rtol 1e-9 = 4.5e6 eps
    assert np.allclose(a.speed_rpm, b.speed_rpm, rtol=1e-9, atol=1e-9)
    assert np.allclose(a.i_q_ref_A, b.i_q_ref_A, rtol=1e-9, atol=1e-9)


def test_gain_scale_and_paper_parameters():
    io = section6_adrc_config("io", 1.4)
    assert io.kp == pytest.approx(1.4 * 2314.69) and io.kd[0] == pytest.approx(1.4 * 2314.69 * 0.0185)
    assert io.eso.omega_o_rad_s == 700.0 and io.ts_s == 1 / 8000
    ifo = section6_adrc_config("ifo", 0.6, **PAPER_SECTION6_OBSERVER)
    assert ifo.kp == pytest.approx(0.6 * 750) and ifo.eso.gamma == 0.75 and ifo.eso.order == 5
    assert (ifo.eso.method, ifo.eso.realization) == ("irid", "faithful")
    default = section6_adrc_config("ifo", 0.6).eso  # the accurate observer by default
    assert {"method": default.method, "order": default.order, "fractional_options": default.fractional_options,
            "realization": default.realization} == ACCURATE_OBSERVER
    assert ifo.u_max == pytest.approx(6.3639610306789285)
    with pytest.raises(ValueError, match="algorithm='pid' is out of range"):
        section6_adrc_config("pid")


def test_live_algorithm_switch_through_the_servo():
    base = section6_scenario("io", 1.0, duration_s=0.6)
    sc = base.with_(changes=(ScheduledChange(0.3, "controller", {"kind": "fo", "gamma": 0.75, "kp": 750.0,
                                                                  **IRID5, "realization": "integral"}),))
    tr = run_scenario(sc)
    k = int(round(0.3 / 62.5e-6))
    di = np.abs(np.diff(tr.i_q_ref_A[k - 4:k + 40]))
    assert np.max(di) < 0.5                                   # no bump at the switch
    assert abs(np.mean(tr.speed_rpm[-400:]) - 1000.0) < 10.0  # still tracking after it


def test_study_command_quick(tmp_path):
    from ifoadrc_core.studies import section6

    out = tmp_path / "s6"
    assert section6.main(["--out", str(out), "--quick", "--gain-scales", "0.6,1.0", "--no-figures"]) == 0
    res = json.loads((out / "results.json").read_text())
    keys = {"algorithm", "gain_scale", "overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s",
            "peak", "steady_state_error"}
    assert len(res["table"]) == 6 and all(keys <= set(r) for r in res["table"])
    assert set(res["overshoot_fluctuation"]) == set(ALGS)
    fit = res["speed_loop_plant_fit"]
    assert len(fit["num"]) == 1 and len(fit["den"]) == 3 and fit["den"][0] == 1.0
    assert all(abs(e) < 0.02 for e in fit["coefficient_errors"].values())
    for name in ("table_2.md", "table_2.csv", "load_rejection.md", "robustness.md", "saturation.md", "summary.md"):
        assert (out / name).exists()
    assert {r["algorithm"] for r in res["load_rejection"]} == set(ALGS)


def test_study_rejects_steps_beyond_rated_speed(tmp_path, capsys):
    from ifoadrc_core.studies import section6

    assert section6.main(["--out", str(tmp_path), "--amplitude", "3500"]) == 2
    err = capsys.readouterr().err
    assert "amplitude=3500.0 is out of range" in err and "3000 r/min" in err
    assert section6.main(["--out", str(tmp_path), "--gain-scales", "a,b"]) == 2
    assert "gain_scales='a,b' is not allowed" in capsys.readouterr().err
