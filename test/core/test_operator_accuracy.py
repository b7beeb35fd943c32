"""Operator accuracy at the loop (``analysis.loop_operator_accuracy``, ``ifoadrc accuracy`` per configuration).

Analytic anchors: the Grünwald–Letnikov differentiator of long memory has the error of its
infinite-memory limit ((1 - e^{-j theta})/ts)^r = (j w)^r (sin(theta/2)/(theta/2))^r e^{-j r theta/2},
theta = w ts; the Oustaloup filter's DC gain is K prod(w_z/w_p) = w_b^r (Tustin maps s = 0 to z = 1);
the integral realization has an exact pole (1/s^gamma) or zero (s^gamma) at z = 1.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cli_helpers import assert_refused, run_cli
from ifoadrc_core import analysis as A
from ifoadrc_core.fractional import discretize
from ifoadrc_core.observers import ESOConfig, eso_operators
from ifoadrc_core.presets import ACCURATE_OBSERVER, PAPER_SECTION6_OBSERVER, section6_adrc_config
from ifoadrc_core.statespace import ss_freqresp
from ifoadrc_core.studies._continuous import section6_loop
from ifoadrc_core.studies._loop_accuracy import section6_nominal_plant

TS = 1.0 / 8000.0
B, A_COEF = section6_nominal_plant()


def _eso(kind="ifo", **kw) -> ESOConfig:
    kw.setdefault("realization", "faithful")  # the operators as fitted (not the library's integral default)
    return ESOConfig(kind, 2380.9, TS, omega_o_rad_s=700.0, gamma=0.75, **kw)


@pytest.mark.parametrize("alg", ["io", "fo", "ifo"])
def test_crossover_is_that_of_the_section6_continuous_loop(alg):
    # nominal_loop(ADRCConfig + plant) and the studies' hand-built Section VI loop are the same loop
    cfg = section6_adrc_config(alg, 1.4)
    wc = A.crossover_rad_s(A.nominal_loop(cfg, B, A_COEF))
    assert wc == pytest.approx(A.loop_margins(section6_loop(alg, 1.4)).omega_c_rad_s, rel=1e-9)
    assert abs(A.open_loop(section6_loop(alg, 1.4), np.array([wc]))[0]) == pytest.approx(1.0, rel=1e-8)


def test_paper_irid5_is_inaccurate_at_the_crossover_and_below():
    res = A.loop_operator_accuracy(section6_adrc_config("ifo", 1.0, **PAPER_SECTION6_OBSERVER), B, A_COEF)
    assert res.omega_c_rad_s == pytest.approx(41.84, abs=0.01)
    ops = {op.name: op for op in res.operators}
    assert list(ops) == ["I_gamma", "D_gamma", "D_chi"]
    i_g = ops["I_gamma"]
    assert 1.2 < i_g.mag_error_db < 1.5 and i_g.exceeds()  # README: IRID-5 inaccurate below ~30-40 rad/s
    assert ops["D_chi"].phase_error_deg < -A.CROSSOVER_TOLERANCE_DEG
    # the error grows towards low frequency: the worst is at the band's lower edge omega_c/10
    assert i_g.worst_phase_omega_rad_s == pytest.approx(res.omega_c_rad_s / 10.0, rel=1e-12)
    assert i_g.worst_phase_error_deg > 45.0 and i_g.worst_mag_error_db > 4.0
    # a finite fit of 1/s^gamma has a finite DC gain (no integral action); D_gamma is its inverse
    assert 0.1 < i_g.dc_gain < 1.0
    assert ops["D_gamma"].dc_gain == pytest.approx(1.0 / i_g.dc_gain, rel=1e-9)
    assert {op.name for op in res.flagged()} == {"I_gamma", "D_gamma", "D_chi"}


@pytest.mark.parametrize("k", [0.6, 1.0, 1.4])
def test_accurate_preset_is_within_the_tolerance_at_every_gain(k):
    res = A.loop_operator_accuracy(section6_adrc_config("ifo", k, **ACCURATE_OBSERVER), B, A_COEF)
    assert res.flagged() == ()
    for op in res.operators:
        assert abs(op.mag_error_db) < 0.1 and abs(op.phase_error_deg) < 0.6, op
    ops = {op.name: op for op in res.operators}
    assert math.isinf(ops["I_gamma"].dc_gain)  # exact integrator pole at z = 1: integral action
    assert ops["D_gamma"].dc_gain == 0.0 and ops["D_chi"].dc_gain == 0.0  # exact zero at z = 1


def test_long_gl_differentiator_has_the_analytic_error_of_its_limit():
    w_c = 41.8
    res = A.operator_accuracy(_eso(method="gl", order=None, fractional_options=(("memory", 100_000),)), w_c)
    d = {op.name: op for op in res.operators}["D_gamma"]
    th = w_c * TS
    mag = 20 * 0.75 * math.log10(math.sin(th / 2) / (th / 2))
    # memory 1e5 samples = 12.5 s: the truncated tail of s^0.75 (weights ~ j^-1.75) is below 1e-3 deg here
    assert d.mag_error_db == pytest.approx(mag, abs=1e-3)
    assert d.phase_error_deg == pytest.approx(-math.degrees(0.75 * th / 2), abs=2e-3)


def test_high_order_oustaloup_has_almost_no_error():
    res = A.operator_accuracy(_eso(method="oustaloup", order=12, fractional_options=(("band", (0.01, 1e4)),),
                                   realization="integral"), 41.8)
    for op in res.operators:  # 2 pole/zero pairs per decade: ripple ~0.06 deg
        assert abs(op.mag_error_db) < 0.01 and abs(op.phase_error_deg) < 0.1, op


def test_oustaloup_dc_gain_is_the_band_edge_power():
    res = A.operator_accuracy(_eso(method="oustaloup", order=7, fractional_options=(("band", (0.01, 1e4)),)), 41.8)
    i_g = res.operators[0]
    # K prod(w_z/w_p) = w_b^r; the SOS denominator (1-p1)(1-p2) ~ 1e-12 at z = 1 is formed from O(1)
    # coefficients, so the realized DC gain carries a relative rounding up to ~1e-4
    assert i_g.dc_gain == pytest.approx(0.01 ** -0.75, rel=1e-3)


@pytest.mark.parametrize("kw", [dict(method="irid", order=5), dict(method="oustaloup", order=7, realization="integral"),
                                dict(method="irid", order=7, realization="integral",
                                     fractional_options=(("window", 800),))])
def test_operator_response_two_ways(kw):
    # product of the factors' SOS responses == frequency response of the state-space block the ESO runs.
    # Poles near z = 1 (Oustaloup w_b = 0.01 rad/s) make the companion blocks' solve conditioned like
    # 1/(w ts)^2 = 1.6e7 at 2 rad/s (below every omega_c/10 here): relative agreement eps * 1.6e7 ~ 4e-9
    w = A.log_grid(2.0, 0.99 * math.pi / TS, 50)
    for op in eso_operators(_eso(**kw)):
        h_sos = op.freqresp(w)
        h_ss = ss_freqresp(op.ss(), w, TS)[0, 0]
        assert np.max(np.abs(h_ss / h_sos - 1.0)) < 1e-8, op.name


def test_errors_against_a_direct_evaluation():
    res = A.operator_accuracy(_eso("fo", method="irid", order=5), 44.4, points_per_decade=20)
    (op,) = res.operators
    f = discretize(-0.75, TS, "irid", 5)
    e = f.freqresp(np.array([44.4]))[0] / (1j * 44.4) ** -0.75
    assert op.mag_error_db == pytest.approx(20 * math.log10(abs(e)), rel=1e-10)
    assert op.phase_error_deg == pytest.approx(math.degrees(np.angle(e)), rel=1e-10)
    w = A.log_grid(4.44, math.pi / (2 * TS), 20)
    mag, _ = A.operator_error(f.freqresp(w), w, -0.75)
    assert op.worst_mag_error_db == pytest.approx(np.max(np.abs(mag)), rel=1e-12)


def test_io_has_no_fractional_operator_and_bad_input_is_refused():
    res = A.loop_operator_accuracy(section6_adrc_config("io", 1.0), B, A_COEF)
    assert res.operators == () and res.discretization == "none" and res.omega_c_rad_s > 0
    json.dumps(res.as_dict())
    with pytest.raises(ValueError, match="omega_c_rad_s=20000.0 is out of range"):
        A.operator_accuracy(_eso(), 20000.0)
    with pytest.raises(ValueError, match="plant_a=.* is out of range"):
        A.nominal_loop(section6_adrc_config("fo", 1.0), B, (1.0,))


def test_cli_reports_a_configuration(tmp_path):
    r = run_cli(["accuracy", "--algorithm", "ifo", "--preset", "paper", "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    (rep,) = json.loads(r.stdout)
    assert rep["algorithm"] == "ifo" and rep["gain_scale"] == 1.0 and set(rep["exceeds"]) == {"I_gamma", "D_gamma",
                                                                                              "D_chi"}
    r = run_cli(["accuracy", "--algorithm", "fo", "io", "--gain-scale", "0.6", "--preset", "accurate",
                 "--order", "9"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "oustaloup N=9 (band=(0.01, 10000.0)), integral" in r.stdout
    assert "| io | 0.6 |" in r.stdout and "EXCEEDS" not in r.stdout


@pytest.mark.parametrize("args, option, value", [
    (["--gain-scale", "0"], "--gain-scale", "0"),
    (["--order", "13"], "--order", "13"),
    (["--preset", "accurate", "--window", "400"], "window", "400"),
    (["--method", "irid", "--band", "1", "100"], "band", "(1.0, 100.0)"),
    (["--method", "oustaloup", "--band", "100", "1"], "band", "(100.0, 1.0)"),
    (["--method", "gl", "--order", "5"], "order", "5"),
])
def test_cli_bad_configuration_is_one_line(args, option, value, tmp_path):
    assert_refused(run_cli(["accuracy", *args], tmp_path), option, value)
