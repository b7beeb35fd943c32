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


STEP_KEYS = {"algorithm", "gain_scale", "overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s",
             "peak", "steady_state_error"}
RUNS = ("continuous", "accurate", "paper", "integral")


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    """The quick study once for the module (about 9 s): results.json and the output directory."""
    from ifoadrc_core.studies import section6

    out = tmp_path_factory.mktemp("s6") / "s6"
    assert section6.main(["--out", str(out), "--quick", "--gain-scales", "0.6,1.0", "--no-figures"]) == 0
    return json.loads((out / "results.json").read_text()), out


def test_study_command_quick(quick_study):
    res, out = quick_study
    assert len(res["table"]) == 6 and all(STEP_KEYS <= set(r) for r in res["table"])
    assert set(res["overshoot_fluctuation"]) == set(ALGS)
    fit = res["speed_loop_plant_fit"]
    assert len(fit["num"]) == 1 and len(fit["den"]) == 3 and fit["den"][0] == 1.0
    assert all(abs(e) < 0.02 for e in fit["coefficient_errors"].values())
    for name in ("table_2.md", "table_2.csv", "table_2_integral.md", "table_2_accurate.md", "table_2_continuous.md",
                 "table_2_continuous.csv", "claims.md", "load_rejection.md", "robustness.md",
                 "robustness_continuous.md", "saturation.md", "summary.md"):
        assert (out / name).exists()
    assert {r["algorithm"] for r in res["load_rejection"]} == set(ALGS)
    assert "paper_claims_hold" not in res


def test_study_schema_of_the_discretizations_and_the_continuous_truth(quick_study):
    res, _ = quick_study
    tables = res["tables_by_discretization"]
    assert set(tables) == set(res["overshoot_fluctuation_by_discretization"]) == {"paper", "integral", "accurate"}
    assert tables["paper"] == res["table"]
    assert res["overshoot_fluctuation_by_discretization"]["paper"] == res["overshoot_fluctuation"]
    for name, rows in tables.items():
        assert len(rows) == 6 and {r["discretization"] for r in rows} == {name}
    assert res["config"]["discretizations"]["paper"] == {"method": "irid", "order": 5, "fractional_options": [],
                                                         "realization": "faithful"}
    assert res["config"]["discretizations"]["accurate"]["method"] == "oustaloup"
    cont = res["table_continuous"]
    assert len(cont) == 6 and all(STEP_KEYS <= set(r) for r in cont)
    assert {(r["algorithm"], r["gain_scale"]) for r in cont} == {(a, k) for a in ALGS for k in (0.6, 1.0)}
    fl = res["overshoot_fluctuation_continuous"]
    for alg in ALGS:
        peaks = [r["peak"] for r in cont if r["algorithm"] == alg]
        assert fl[alg] == pytest.approx(max(peaks) - min(peaks), abs=1e-12)
    k1 = {r["algorithm"]: r for r in cont if r["gain_scale"] == 1.0}
    # the design at K = 1 (research: 15.91 / 23.31 / 15.36 %); the quick mode inverts with 2^13 terms
    for alg, os_ in (("io", 15.9055), ("fo", 23.3110), ("ifo", 15.3572)):
        assert k1[alg]["overshoot_pct"] == pytest.approx(os_, abs=0.01)
    rob = {(r["plant"], r["algorithm"]): r for r in res["robustness_continuous"]}
    assert not rob[("J x 0.5", "ifo")]["stable"] and rob[("J x 0.5", "ifo")]["overshoot_pct"] is None
    assert all(rob[(p, a)]["stable"] for p in ("nominal", "J x 2") for a in ALGS)
    assert rob[("nominal", "ifo")]["overshoot_pct"] == k1["ifo"]["overshoot_pct"]
    servo = {(r["plant"], r["algorithm"], r["discretization"]): r for r in res["robustness"]}
    assert not servo[("J x 0.5", "ifo", "accurate")]["stable"]
    assert servo[("J x 0.5", "ifo", "accurate")]["discrete_spectral_radius"] > 1.0
    assert servo[("nominal", "ifo", "accurate")]["stable"]


def test_claims_are_computed_from_the_tables(quick_study):
    res, _ = quick_study
    claims = res["claims"]
    assert all(set(c) >= {"claim", "run", "holds", "numbers"} and isinstance(c["holds"], bool) for c in claims)
    assert [r for r in RUNS if any(c["run"] == r for c in claims)] == list(RUNS)
    tables = {**res["tables_by_discretization"], "continuous": res["table_continuous"]}
    fls = {**res["overshoot_fluctuation_by_discretization"], "continuous": res["overshoot_fluctuation_continuous"]}
    for run in RUNS:
        mine = [c for c in claims if c["run"] == run]
        assert len(mine) == 2 + 2 + 1 + 1   # overshoot and settling per K, fluctuation, robustness
        for c in mine:
            if c["claim"].startswith("IFO-ADRC has a smaller overshoot"):
                os_ = {r["algorithm"]: r["overshoot_pct"] for r in tables[run] if r["gain_scale"] == c["gain_scale"]}
                assert c["holds"] == (os_["ifo"] < min(os_["io"], os_["fo"]))
            elif "fluctuation" in c["claim"]:
                assert c["holds"] == (fls[run]["ifo"] < min(fls[run]["io"], fls[run]["fo"]))
    # the numbers decide: in the design and with the accurate operator IFO is not the most robust
    # (unstable with half the inertia), and its fluctuation is not the smallest
    for run in ("continuous", "accurate"):
        assert not next(c for c in claims if c["run"] == run and "robust" in c["claim"])["holds"]


def test_claims_follow_the_numbers_both_ways():
    from ifoadrc_core.studies._section6_claims import claims

    def table(os_by_alg, ts_by_alg):
        return [{"algorithm": a, "gain_scale": 1.0, "overshoot_pct": os_by_alg[a], "settling_time_s": ts_by_alg[a]}
                for a in ALGS]

    def rob(worst):
        return [{"plant": p, "algorithm": a, "stable": True, "overshoot_pct": 10.0 + (worst[a] if p != "nominal" else 0)}
                for a in ALGS for p in ("nominal", "J x 2")]

    good = claims({"paper": table({"io": 20, "fo": 30, "ifo": 10}, {"io": 0.3, "fo": None, "ifo": 0.2})},
                  {"paper": {"io": 0.2, "fo": 0.3, "ifo": 0.1}}, {"paper": rob({"io": 5, "fo": 6, "ifo": 1})})
    bad = claims({"paper": table({"io": 20, "fo": 30, "ifo": 40}, {"io": 0.3, "fo": 0.25, "ifo": None})},
                 {"paper": {"io": 0.2, "fo": 0.3, "ifo": 0.4}}, {"paper": rob({"io": 5, "fo": 6, "ifo": 9})})
    assert [c["holds"] for c in good] == [True] * 4 and [c["holds"] for c in bad] == [False] * 4
    unstable = rob({"io": 5, "fo": 6, "ifo": 1})
    unstable[-1] = dict(unstable[-1], stable=False)   # IFO with J x 2
    c = claims({"paper": table({"io": 20, "fo": 30, "ifo": 10}, {"io": 0.3, "fo": 0.4, "ifo": 0.2})},
               {"paper": {"io": 0.2, "fo": 0.3, "ifo": 0.1}}, {"paper": unstable})[-1]
    assert not c["holds"] and "IFO unstable with J x 2" in c["numbers"]
    assert "IO max overshoot change 5.00 pp (J x 2)" in c["numbers"]


def io_state_space(loop):
    """The continuous IO-ADRC loop built by hand (plant + linear ESO + PD on z1, eq_13): 5 states."""
    a0, a1 = loop.plant_a
    b, b0, kp, kd = loop.plant_b, loop.b0, loop.kp, loop.kd[0]
    b1, b2, b3 = loop.gains
    # x = [y, y', z1, z2, z3]; u = (kp (r - z1) - kd z1' - z3) / b0 with z1' = z2 + b1 (y - z1)
    cu = np.array([-kd * b1, 0.0, -kp + kd * b1, -kd, -1.0]) / b0
    am = np.zeros((5, 5))
    bm = np.zeros((5, 1))
    am[0, 1] = 1.0
    am[1] = np.array([-a0, -a1, 0, 0, 0]) + b * cu
    bm[1, 0] = b * kp / b0
    am[2] = [b1, 0, -b1, 1, 0]
    am[3] = np.array([b2, 0, -b2, 0, 1]) + b0 * cu
    bm[3, 0] = kp
    am[4] = [b3, 0, -b3, 0, 0]
    return am, bm, np.array([[1.0, 0, 0, 0, 0]]), np.zeros((1, 1))


def test_continuous_truth_equals_an_independent_rational_io_loop():
    """The study's inversion (Durbin/Crump FFT, 2^15 terms) against scipy.signal.step of the same
    IO loop as a rational state space: research measured 5e-9; 5e-8 leaves the margin of the
    inversion's aliasing error e^(-aT) ~ 5e-5 damped by the FFT's sampling."""
    from ifoadrc_core.metrics import step_metrics
    from ifoadrc_core.studies._continuous import continuous_rows, section6_loop

    loop = section6_loop("io", 1.0)
    rows, traces = continuous_rows({("io", 1.0): loop}, 0.6)
    t, y = traces[("io", 1.0)]
    _, ys = signal.step(io_state_space(loop), T=t)
    assert np.max(np.abs(y - ys)) < 5e-8
    m = step_metrics(t, ys, 1.0)
    assert rows[0]["overshoot_pct"] == pytest.approx(m.overshoot_pct, abs=1e-5)
    assert rows[0]["settling_time_s"] == pytest.approx(m.settling_time_s, abs=1e-4)


def test_argument_principle_counts_the_unstable_roots():
    """rhp_zero_count against two independent verdicts: the eigenvalues of the hand-built IO loop
    (stable, and b = 20 b0 beyond IO's gain margin 17.5) and Matignon for IFO (J x 0.5 unstable)."""
    from dataclasses import replace

    from ifoadrc_core.plants import MOTOR_60ST_M00630C
    from ifoadrc_core.studies._continuous import section6_loop
    from ifoadrc_core.studies._observers_study_loops import continuous_stability_b
    from ifoadrc_core.studies._section6_claims import continuous_stability, rhp_zero_count

    io = section6_loop("io", 1.0)
    for lp in (io, replace(io, plant_b=20.0 * io.b0)):
        rhp = int(np.sum(np.linalg.eigvals(io_state_space(lp)[0]).real > 0))
        assert rhp_zero_count(lp) == pytest.approx(rhp, abs=1e-2)
    assert rhp > 0   # the second loop is unstable: the count is not trivially zero
    for fj, stable in ((1.0, True), (0.5, False), (2.0, True)):
        lp = section6_loop("ifo", 1.0, plant_motor=MOTOR_60ST_M00630C.scaled(j_kg_m2=fj))
        assert continuous_stability_b(lp).stable is stable
        assert (round(rhp_zero_count(lp)) == 0) is stable
        assert continuous_stability(lp)[0] is stable


def test_study_rejects_steps_beyond_rated_speed(tmp_path, capsys):
    from ifoadrc_core.studies import section6

    assert section6.main(["--out", str(tmp_path), "--amplitude", "3500"]) == 2
    err = capsys.readouterr().err
    assert "amplitude=3500.0 is out of range" in err and "3000 r/min" in err
    assert section6.main(["--out", str(tmp_path), "--gain-scales", "a,b"]) == 2
    assert "gain_scales='a,b' is not allowed" in capsys.readouterr().err


def test_step_family_draws_the_continuous_truth_dashed(tmp_path):
    from ifoadrc_core.studies import _section6_figures as fig

    t = np.linspace(0.0, 0.1, 50)
    path = tmp_path / "f.png"
    fig.step_family(path, [("servo", t, 1000.0 * (1 - np.exp(-50 * t)))], 1000.0, "title",
                    dashed=[("continuous", t, 1000.0 * (1 - np.exp(-60 * t)))])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
