"""``ifoadrc study observers``: results.json structure and key numbers against independent
computations (hand-composed closed loops from ``linear_realization()`` and the ZOH matrices, the
Section V characteristic polynomial written out by hand, roots of ``eq_32_`` by ``np.roots``,
the controller's |u/y| composed from the observer's own continuous response)."""
import contextlib
import io
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from ifoadrc_core import analysis as A
from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.observers import continuous_freqresp
from ifoadrc_core.plants import LTIPlantParams, zoh_matrices
from ifoadrc_core.studies import observers_study as OS
from ifoadrc_core.studies import study
from ifoadrc_core.studies.observers_study import closed_loop_characteristic_b
from ifoadrc_core.studies.section5 import controller_config
from tolerances import functional_solve_tol, spectral_radius_tol

CFG = OS.ObserversStudyConfig()
B = CFG.base


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("observers")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert OS.main(["--out", str(out)]) == 0
    return out, json.loads((out / "results.json").read_text()), buf.getvalue()


def _lin(alg, method="irid", realization="faithful", **kw):
    return ADRCController(controller_config(B, alg, 1.0, method, realization)).linear_realization(**kw)


def _closed_loop(lin, b, r_col=0):
    """Controller [r, y] -> u around the ZOH plant b/(s(s+a_o)), composed by hand: inputs r, output y."""
    Ac, Bc, Cc, Dc = lin
    phi, gam = zoh_matrices(LTIPlantParams(a=(0.0, B.a_o), b=b, ts_s=B.ts_s))
    g, cp = (gam * b)[:, None], np.array([[1.0, 0.0]])
    Acl = np.block([[phi + g @ Dc[:, [1]] @ cp, g @ Cc], [Bc[:, [1]] @ cp, Ac]])
    Bcl = np.vstack([g @ Dc[:, [r_col]], Bc[:, [r_col]]])
    Ccl = np.hstack([cp, np.zeros((1, Ac.shape[0]))])
    return Acl, Bcl, Ccl


def _section5_min_arg_deg(ratio):
    """min |arg w| (deg) of the Section V IFO-ADRC characteristic polynomial in w = s^(1/4), written
    out by hand for any b (s^gamma = w^3, s = w^4):
    s(s+a)[b0 lambda + (S - s^(2-g)) b0 (S^2 + 3 wo S) - b0 wo^3 + kp b0 S]
    + b[(S - s^(2-g))(3 wo^2 S^2 + wo^3 S) + wo^3 s^2 + kp (3 wo s^2 + 3 wo^2 S + wo^3)]."""
    P = np.polynomial.polynomial
    wo, kp, a, b0 = B.omega_o_rad_s, B.kfp, B.a_o, B.b0

    def mono(k, c=1.0):
        return np.eye(k + 1)[k] * c

    def add(*ps):
        out = np.zeros(1)
        for p in ps:
            out = P.polyadd(out, p)
        return out

    lam = add(mono(11), mono(8, 3 * wo), mono(3, 3 * wo ** 2), mono(0, wo ** 3))
    q = P.polysub(mono(3), mono(5))
    t1 = add(lam * b0, P.polymul(q, add(mono(6, b0), mono(3, 3 * wo * b0))), mono(0, -b0 * wo ** 3), mono(3, kp * b0))
    t2 = add(P.polymul(q, add(mono(6, 3 * wo ** 2), mono(3, wo ** 3))), mono(8, wo ** 3),
             mono(8, 3 * wo * kp), mono(3, 3 * wo ** 2 * kp), mono(0, wo ** 3 * kp))
    chi = add(P.polymul(add(mono(8), mono(4, a)), t1), t2 * ratio * b0)
    c = wo ** 0.25
    roots = P.polyroots(chi * c ** np.arange(chi.size)) * c
    return math.degrees(np.min(np.abs(np.angle(roots))))


def test_structure_files_and_registry(results):
    out, res, printed = results
    for key in ("integral_action", "y_over_u0", "plant_gain", "theorem_eso", "reconfiguration",
                "high_frequency_gain", "config", "runtime_s"):
        assert key in res
    for name in OS.TABLES:
        text = (out / f"{name}.md").read_text()
        assert text.startswith("| ") and text.count("\n|") >= 2
        assert text in (out / "observers.md").read_text()
    assert len(res["integral_action"]) == 1 + 2 * 2 * 2  # IO once; FO, IFO x 2 methods x 2 realizations
    assert {(r["algorithm"], r["method"], r["realization"]) for r in res["integral_action"]} >= {
        ("io", "ZOH", "-"), ("ifo", "irid", "faithful"), ("fo", "oustaloup", "integral")}
    ws = res["y_over_u0"]["w_rad_s"]
    assert ws == list(CFG.yu0_w_rad_s)
    assert all(len(r["ratio_db"]) == len(ws) == len(r["ratio_deg"]) for r in res["y_over_u0"]["rows"])
    pg = res["plant_gain"]
    assert all(len(r["spectral_radius"]) == len(pg["b_ratios"]) for r in pg["spectral_radius"])
    assert {r["model"] for r in pg["limits"] if r["algorithm"] == "ifo"} == {
        "discrete, irid 7", "discrete, oustaloup 7", "continuous, exact s^gamma"}
    assert len(res["reconfiguration"]["rows"]) == 8
    assert "observers" in study.STUDIES and study.STUDIES["observers"][0] == "ifoadrc_core.studies.observers_study"
    assert printed == (out / "observers.md").read_text() + "\n"  # stdout: the tables
    tables = OS.render_tables(CFG, res)  # the tables follow from results.json alone
    assert all(tables[name] == (out / f"{name}.md").read_text() for name in OS.TABLES)


@pytest.mark.parametrize("alg", ["fo", "ifo"])
def test_irid_steady_state_error_is_one_minus_independent_dc_gain(results, alg):
    _, res, _ = results
    rows = {(r["algorithm"], r["method"], r["realization"]): r for r in res["integral_action"]}
    dc_tols = {}
    for real in ("faithful", "integral"):
        Acl, Bcl, Ccl = _closed_loop(_lin(alg, "irid", real), B.b)
        dc = float((Ccl @ np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl))[0, 0])
        row = rows[(alg, "irid", real)]
        # two solves of I - A near-singular (poles ~1e-3 from z = 1, an integrator at z = 1): the DC
        # gain's componentwise conditioning (~2e6 integral, ~8e4 faithful) bounds the difference
        dc_tols[real] = functional_solve_tol(np.eye(Acl.shape[0]) - Acl, Bcl, Ccl)
        assert row["steady_state_error"] == pytest.approx(1.0 - dc, rel=1e-6, abs=dc_tols[real])
        # the study composes the loop another way (analysis.feedback_compose); the loop is non-normal
        # (balanced kappa of the dominant eigenvalue up to 1e4): kappa eps ||A|| rounding, not 1e-12
        assert row["spectral_radius"] == pytest.approx(np.max(np.abs(np.linalg.eigvals(Acl))),
                                                       abs=spectral_radius_tol(Acl))
    assert 0.03 < rows[(alg, "irid", "faithful")]["steady_state_error"] < 0.04  # IRID's finite DC gain of 1/s^0.75
    assert not rows[(alg, "irid", "faithful")]["integral_action"]
    # exactly 0 for an integral loop; the computed value carries the DC solve's rounding (< dc_tol ~ 2e-7,
    # the faithful loop's 0.035 is 5 decades away)
    assert abs(rows[(alg, "irid", "integral")]["steady_state_error"]) < dc_tols["integral"]
    assert rows[(alg, "irid", "integral")]["integral_action"]
    # the simulated step (1.5 s) ends at the DC gain for the fast IRID loops
    assert rows[(alg, "irid", "faithful")]["y_end"] == pytest.approx(1.0 - rows[(alg, "irid", "faithful")]
                                                                     ["steady_state_error"], abs=1e-4)


def test_ifo_b_limits_bracket_stable_and_unstable(results):
    _, res, _ = results
    lim = {(r["model"], r["method"].split(" ")[0]): r for r in res["plant_gain"]["limits"] if r["algorithm"] == "ifo"}
    up = lim[("discrete, irid 7", "eigenvalues")]["upper"]
    assert up["unstable"] / up["stable"] - 1 <= CFG.limit_rtol
    lin = _lin("ifo")
    loops = [_closed_loop(lin, x * B.b0)[0] for x in (up["stable"], up["unstable"])]
    rho = [np.max(np.abs(np.linalg.eigvals(a))) for a in loops]
    # the 1e-6 bracket puts rho within ~7e-8 of 1: resolvable only because the eigenvalue rounding
    # (spectral_radius_tol, ~2e-11) is 3 decades smaller; the verdict must hold beyond it
    assert rho[0] < 1.0 - spectral_radius_tol(loops[0]) and rho[1] > 1.0 + spectral_radius_tol(loops[1])
    assert 1.06 < up["stable"] < 1.07
    # gain-margin estimate vs the eigenvalue bracket: two methods, agreeing to the bracket width and the
    # margin's frequency-grid refinement, not to rounding
    assert lim[("discrete, irid 7", "gain")]["upper"]["estimate"] == pytest.approx(up["stable"], rel=1e-5)
    cont = lim[("continuous, exact s^gamma", "roots")]["upper"]
    # roots of the polynomial in w = s^(1/4) (companion eig, scaled to unit root modulus): the bracket
    # puts the angles 6e-6 / 3e-5 deg from 22.5, far above the rounding of simple, scaled roots
    assert _section5_min_arg_deg(cont["stable"]) > 22.5 > _section5_min_arg_deg(cont["unstable"])
    assert lim[("continuous, exact s^gamma", "gain")]["upper"]["estimate"] == pytest.approx(cont["stable"], rel=1e-5)
    assert lim[("continuous, exact s^gamma", "roots")]["lower"]["stable"] is None  # stable down to the scan bound
    assert _section5_min_arg_deg(CFG.limit_bounds[0]) > 22.5


def test_characteristic_function_with_b_equals_loop_determinant():
    """chi_b(s) = det M(s) A(s) / b0 of the loop equations, for Section V and a third-order case."""
    s = np.array([1 + 2j, 30 + 100j, -5 + 700j, 3000 + 10j, 0.3 - 40j])
    cases = [replace(B.loop("ifo"), plant_b=1.3 * B.b0),
             A.ADRCLoop("ifo", (5.0, 3.0, 2.0), 1.7, 1.0, 50.0, 0.9, n=3, kp=10.0, kd=(1.0,))]
    for loop in cases:
        chi = A.evaluate(closed_loop_characteristic_b(loop), s)
        den = s ** loop.m + sum(a * s ** i for i, a in enumerate(loop.plant_a))
        ref = A.solve_loop_at(loop, s).m_det * den / loop.b0
        # det by LU (refined solve, unrefined det: ~ n eps cond) vs a polynomial evaluation at |s| up to
        # 3000 with coefficients up to 1e11: measured 7e-13, 1e-9 generous; a missing term is O(1)
        assert np.max(np.abs(chi / ref - 1)) < 1e-9
    nominal = B.loop("ifo")
    p, q = closed_loop_characteristic_b(nominal), A.closed_loop_characteristic(nominal)
    # sums of products of positive parameters (no cancellation): a few eps (identical here)
    assert set(p) == set(q) and all(p[e] == pytest.approx(q[e], rel=1e-13) for e in q)


def test_spectral_radius_table_matches_hand_composed_loop(results):
    _, res, _ = results
    row = next(r for r in res["plant_gain"]["spectral_radius"] if r["algorithm"] == "ifo" and r["method"] == "irid 7")
    lin = _lin("ifo")
    for ratio, rho in zip(res["plant_gain"]["b_ratios"], row["spectral_radius"]):
        Acl = _closed_loop(lin, ratio * B.b0)[0]  # composed another way than the study's: see spectral_radius_tol
        assert rho == pytest.approx(np.max(np.abs(np.linalg.eigvals(Acl))), abs=spectral_radius_tol(Acl))


def test_y_over_u0_matches_hand_composed_loop(results):
    _, res, _ = results
    w = np.array(res["y_over_u0"]["w_rad_s"])
    for r in res["y_over_u0"]["rows"]:
        if r["algorithm"] != "ifo":
            continue
        method = r["method"].split(" ")[0]
        lin = ADRCController(controller_config(B, "ifo", 0.0, method, "faithful")).linear_realization(feedforward=True)
        Acl, Bcl, Ccl = _closed_loop(lin, B.b, r_col=-1)  # kp = 0: the last input (r^(top)) is u0
        z = np.exp(1j * w * B.ts_s)
        p = np.array([(Ccl @ np.linalg.solve(zk * np.eye(Acl.shape[0]) - Acl, Bcl))[0, 0] for zk in z])
        # resolvent solves of a badly scaled zI - A vs the study's operator solve. The componentwise
        # first-order bound (functional_solve_tol) is useless here (Oustaloup's band-edge poles make
        # zI - A nearly singular at low w: bound ~4e4 relative, IRID 5e-3); measured 1.2e-8 dB and
        # 7e-8 deg (Oustaloup), 5e-10 dB (IRID): 1e-6 dB (1.2e-7 relative) / 1e-5 deg keep ~100x
        ratio = p / A.p_ifo(w, B.a_o, B.omega_o_rad_s, B.gamma, B.b, B.b0)
        assert np.allclose(20 * np.log10(np.abs(ratio)), r["ratio_db"], atol=1e-6)
        assert np.allclose(np.degrees(np.angle(ratio)), r["ratio_deg"], atol=1e-5)
        assert r["max_rel_diff_operator_solve"] < 1e-6
    ous = next(r for r in res["y_over_u0"]["rows"] if r["algorithm"] == "ifo" and r["method"] == "oustaloup 7")
    i42 = w.tolist().index(42.0)
    assert abs(ous["ratio_db"][i42]) < 0.3 and abs(ous["ratio_deg"][i42]) < 2.0  # accurate at the crossover


def test_theorem_eso_counterexample_by_np_roots(results):
    """eq_32_ for m = n = 3, gamma = 0.8 (q = 5): w^19 + b1 w^15 + b2 w^11 + b3 w^4 + b4, roots by np.roots."""
    _, res, _ = results
    wo = 700.0
    beta = [math.comb(4, i) * wo ** i for i in range(1, 5)]
    c = np.zeros(20)
    for k, v in ((19, 1.0), (15, beta[0]), (11, beta[1]), (4, beta[2]), (0, beta[3])):
        c[19 - k] = v / (wo ** 0.2) ** k
    ang = math.degrees(np.min(np.abs(np.angle(np.roots(c)))))
    case = next(r for r in res["theorem_eso"]["cases"] if (r["m"], r["n"], r["gamma"]) == (3, 3, 0.8))
    # np.roots (companion eig) of a degree-19 polynomial, scaled to unit root modulus: simple roots,
    # angle error ~ kappa eps; 1e-6 deg = 1.7e-8 rad, the verdict margin (18 deg) is far larger
    assert case["min_arg_w_deg"] == pytest.approx(ang, abs=1e-6)
    assert case["required_deg"] == 18.0 and ang < 18.0 and not case["stable"]
    assert max(case["discrete_radius"].values()) > 1.0  # the implemented observer is unstable too
    m2 = next(r for r in res["theorem_eso"]["cases"] if (r["m"], r["n"], r["gamma"]) == (2, 2, 0.75))
    assert m2["stable"] and 22.5 < m2["min_arg_w_deg"] < 25.0
    crit = res["theorem_eso"]["counterexample"]["critical"]
    assert crit["stable_below"] and 100.0 < crit["omega_o_rad_s"] < 700.0


def test_reconfiguration_bounds(results):
    _, res, _ = results
    rc = res["reconfiguration"]
    for r in rc["rows"]:
        assert r["switch_sample_error"] < 1e-9
        assert r["bumpless"] <= 4.0 * rc["unswitched"]
        assert r["fresh"] > 100.0 * r["bumpless"]


def test_high_frequency_gain_against_observer_response(results):
    """|U/Y| of IFO-ADRC composed from the observer's continuous law (observers.continuous_freqresp):
    U = (U0 - Q - Z3)/b0, U0 = -kp Z1, with [Z; Q] = H_u U + H_y Y."""
    _, res, _ = results
    w = np.array(res["high_frequency_gain"]["w_rad_s"])
    cfg = controller_config(B, "ifo", 1.0, "irid", "faithful")
    H = continuous_freqresp(cfg.eso, w)  # (n+2, 2, N): rows z1, z2, z3, q_hat; columns u, y
    z1, z3, q = 0, 2, 3
    num = -(cfg.kp * H[z1, 1] + H[q, 1] + H[z3, 1])
    den = B.b0 + cfg.kp * H[z1, 0] + H[q, 0] + H[z3, 0]
    row = next(r for r in res["high_frequency_gain"]["rows"] if r["algorithm"] == "ifo" and r["method"] == "irid 7")
    # elementwise complex algebra of the same continuous responses (no solve): a few eps times the
    # cancellation in den; rtol 1e-6 is generous, a wrong sign or term is O(1)
    assert np.allclose(row["continuous"], np.abs(num / den), rtol=1e-6)
    assert row["continuous"][w.tolist().index(5000.0)] > 1e4  # IFO's large high-frequency gain
    io = next(r for r in res["high_frequency_gain"]["rows"] if r["algorithm"] == "io")
    assert io["feedthrough_y"] == 0.0 and max(io["continuous"]) < 1e3


def test_bad_configuration_is_one_line_value_error():
    with pytest.raises(ValueError, match=r"^methods=\('gl',\) is out of range"):
        OS.ObserversStudyConfig(methods=("gl",))
    with pytest.raises(SystemExit):
        OS.main(["--out", "/nonexistent", "--t-end", "0"])
