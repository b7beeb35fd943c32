"""Loop analysis: closed forms vs the numeric solve, margins, fair PD, stability, discrete loops.

Tolerances (see tolerances.py). The numeric loop solve (analysis._loop) is Ruiz-equilibrated and
refined with extended-precision residuals: its result is accurate to a few eps whatever the BLAS
kernel. The closed forms are rational functions of s, s^gamma with coefficients up to w_o^3 that
cancel at low w: measured 1.5e-15 .. 6.5e-12 relative (P: ~3e4 eps), so 1e-9 is > 100x the
rounding of either side and < 1e-1 of every misprint checked. Delta = 1 - (jw)^o P inherits P's
relative error times |1 - Delta| (not |Delta|: it is small where the ESO is accurate), hence
rel_to(.., 1 - Delta). Margins: brentq to 1e-14 relative on smooth scalar functions (no BLAS),
pinned values to their printed digits.
"""
import math

import numpy as np
import pytest
from scipy import signal

from ifoadrc_core import analysis as A
from ifoadrc_core.statespace import feedback_compose, ss_freqresp
from tolerances import eig_tol

AO, B0, WO, G = 26.08, 383.635, 700.0, 0.75
W = np.geomspace(1e-1, 1e5, 300)


def sec5(kind, b=B0, kp=356.0, kd=()):
    return A.ADRCLoop(kind, (0.0, AO), b, B0, WO, None if kind == "io" else G, kp=kp, kd=kd)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))))


def rel_to(a, b, scale):
    """max |a - b| / |scale|: the error relative to the quantity whose rounding it inherits."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(scale))))


# ---------------------------------------------------------------- closed forms == numeric solve

def test_closed_forms_equal_numeric_solve_b_equals_b0():
    r = {k: A.loop_response(sec5(k), W) for k in ("io", "fo", "ifo")}
    assert rel(A.p_ifo(W, AO, WO, G, B0), r["ifo"].p) < 1e-9
    assert rel(A.p_fo(W, AO, WO, G, B0), r["fo"].p) < 1e-9
    assert rel(A.p_io(W, AO, WO), r["io"].p) < 1e-9
    assert rel(A.z1_over_y_ifo(W, AO, WO, G), r["ifo"].z1_over_y) < 1e-9
    assert rel(A.z1_over_y_fo(W, AO, WO, G), r["fo"].z1_over_y) < 1e-9
    assert rel(A.z1_over_y_io(W, AO, WO), r["io"].z1_over_y) < 1e-9
    # Delta = 1 - (jw)^o P: an error eps_P in P is an error eps_P |1 - Delta| in Delta (measured
    # 2.9e-10 relative to |Delta| itself); e_o = |Delta|^2 errs by 2 |Delta| |dDelta|
    d_ifo, d_fo = r["ifo"].delta, r["fo"].delta
    assert rel_to(A.delta_ifo(W, AO, WO, G), d_ifo, 1 - d_ifo) < 1e-9
    assert rel_to(A.delta_fo(W, AO, WO, G), d_fo, 1 - d_fo) < 1e-9
    assert rel_to(A.mse(A.delta_ifo(W, AO, WO, G)), r["ifo"].mse, 2 * np.abs(d_ifo) * np.abs(1 - d_ifo)) < 1e-9
    # Delta from its definition eq_43 with the closed-form P
    assert rel_to(A.delta_o(W, A.p_ifo(W, AO, WO, G, B0), 2 * G), A.delta_ifo(W, AO, WO, G), 1 - d_ifo) < 1e-9


def test_misprints_for_b_not_b0():
    b = 1.3 * B0
    r = {k: A.loop_response(sec5(k, b=b), W) for k in ("io", "fo", "ifo")}
    # eq_57_ is right for any b
    assert rel(A.p_ifo(W, AO, WO, G, b, B0), r["ifo"].p) < 1e-9
    # eq_60 as printed is wrong for b != b0 (first term of D2 must carry b0) ...
    assert rel(A.p_fo(W, AO, WO, G, b, B0, form="printed"), r["fo"].p) > 0.1
    assert rel(A.p_fo(W, AO, WO, G, b, B0, form="general"), r["fo"].p) < 1e-9
    # ... and P_io, Z1/Y are printed for b = b0 only
    assert rel(A.p_io(W, AO, WO, b, B0, form="printed"), r["io"].p) > 0.1
    assert rel(A.p_io(W, AO, WO, b, B0, form="general"), r["io"].p) < 1e-9
    assert rel(A.z1_over_y_ifo(W, AO, WO, G, b, B0, form="general"), r["ifo"].z1_over_y) < 1e-9
    assert rel(A.z1_over_y_io(W, AO, WO, b, B0, form="general"), r["io"].z1_over_y) < 1e-9
    assert rel(A.z1_over_y_fo(W, AO, WO, G, b, B0), r["fo"].z1_over_y) < 1e-9


def test_fo_eso_z3_misprint():
    """eq_57_1: the FO-ESO's Z3 = w^3 (s^{2g} Y - b0 U)/(s^g + w)^3, printed with s^2 Y."""
    lp = sec5("fo")
    sol = A.solve_loop(lp, W, mode="controller")
    z3_per_y = sol.transfer("z3", "y_in")
    u_per_y = sol.transfer("u", "y_in")
    s, S = 1j * W, (1j * W) ** G
    right = WO ** 3 * (S ** 2 - B0 * u_per_y) / (S + WO) ** 3
    printed = WO ** 3 * (s ** 2 - B0 * u_per_y) / (S + WO) ** 3
    assert rel(right, z3_per_y) < 1e-9
    assert rel(printed, z3_per_y) > 0.1


def test_ideal_model_error_vanishes_without_disturbance():
    """With b = b0 and a plant that *is* the ideal structure the IFO model error is zero:
    Delta_ifo = a_o s (...)/D3 vanishes for a_o = 0 (eq_44)."""
    lp = A.ADRCLoop("ifo", (0.0, 0.0), B0, B0, WO, G, kp=1.0)
    assert np.max(np.abs(A.loop_response(lp, W).delta)) < 1e-9  # exactly 0; rounding ~ eps_P |1 - Delta| ~ 1e-11


# ---------------------------------------------------------------- margins and fair PD

def test_margin_against_analytic_loops():
    # brentq to 1e-14 relative on a smooth scalar |L(jw)| (well conditioned: d|L|/dw ~ |L|/w): 1e-10
    K = 5.0
    m = A.margin(lambda w: K / (1j * w * (1j * w + 1)))
    wc = math.sqrt((-1 + math.sqrt(1 + 4 * K ** 2)) / 2)
    assert m.omega_c_rad_s == pytest.approx(wc, rel=1e-10)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc)), rel=1e-10)
    assert math.isinf(m.gain_margin)
    m3 = A.margin(lambda w: 2.0 / (1j * w + 1) ** 3)
    assert m3.omega_pc_rad_s == pytest.approx(math.sqrt(3), rel=1e-10)
    assert m3.gain_margin == pytest.approx(4.0, rel=1e-10)
    assert m3.as_tuple()[0] == m3.gain_margin


def test_section5_margins_and_fair_pd_exact():
    ifo = A.loop_margins(sec5("ifo"))
    fo = A.loop_margins(sec5("fo"))
    # exact continuous values (computed); the paper prints 42 rad/s and 39.9 deg
    assert ifo.omega_c_rad_s == pytest.approx(42.8312444097, rel=1e-8)
    assert ifo.phase_margin_deg == pytest.approx(40.616997947, rel=1e-8)
    assert abs(ifo.omega_c_rad_s - 42.0) < 1.0 and abs(ifo.phase_margin_deg - 39.9) < 1.0
    assert fo.omega_c_rad_s == pytest.approx(45.0643656412, rel=1e-8)
    assert fo.phase_margin_deg == pytest.approx(20.288047837, rel=1e-8)
    pd = A.fair_pd_for(sec5("io", kp=0.0), ifo.omega_c_rad_s, ifo.phase_margin_deg)
    assert pd.kip == pytest.approx(1562.68935137, rel=1e-8)
    assert pd.kid_s == pytest.approx(0.0195328216805, rel=1e-8)
    # the paper: C_pd = 1559.83 (1 + 0.0199 s): K_ip within 0.2 %, K_id within 2 %
    assert abs(pd.kip / 1559.83 - 1) < 2e-3 and abs(pd.kid_s / 0.0199 - 1) < 2e-2
    io = A.loop_margins(sec5("io", kp=pd.kip, kd=(pd.kd,)))
    assert io.omega_c_rad_s == pytest.approx(ifo.omega_c_rad_s, rel=1e-9)
    assert io.phase_margin_deg == pytest.approx(ifo.phase_margin_deg, abs=1e-7)
    assert io.gain_crossovers_rad_s == (io.omega_c_rad_s,)
    # the paper's PD in the exact IO loop
    paper = A.loop_margins(sec5("io", kp=1559.83, kd=(1559.83 * 0.0199,)))
    assert paper.omega_c_rad_s == pytest.approx(42.9924336, rel=1e-6)
    assert paper.phase_margin_deg == pytest.approx(41.2518657, rel=1e-6)


def test_open_loop_matches_paper_formula():
    """G_ifo = K_fp P_ifo Z1/Y and G_io = C_pd P_io Z1/Y (Section V) equal the numeric loop gain at u0."""
    g_ifo = 356.0 * A.p_ifo(W, AO, WO, G, B0) * A.z1_over_y_ifo(W, AO, WO, G)
    assert rel(A.open_loop(sec5("ifo"), W), g_ifo) < 1e-9
    g_io = 1559.83 * (1 + 0.0199j * W) * A.p_io(W, AO, WO) * A.z1_over_y_io(W, AO, WO)
    assert rel(A.open_loop(sec5("io", kp=1559.83, kd=(1559.83 * 0.0199,)), W), g_io) < 1e-9


def test_section6_margins_and_fair_pd_exact():
    a6, b6 = (3819.7, 138.1), 2380.9
    ifo = A.loop_margins(A.ADRCLoop("ifo", a6, b6, b6, WO, G, kp=750.0))
    assert ifo.omega_c_rad_s == pytest.approx(41.841469535, rel=1e-8)
    assert ifo.phase_margin_deg == pytest.approx(53.6110895, rel=1e-7)
    pd = A.fair_pd_for(A.ADRCLoop("io", a6, b6, b6, WO), ifo.omega_c_rad_s, ifo.phase_margin_deg)
    assert pd.kip == pytest.approx(2243.99038094, rel=1e-8)
    assert pd.kid_s == pytest.approx(0.01803782406, rel=1e-8)
    # paper: 2314.69 (1 + 0.0185 s): 3 % and 2.5 % away
    assert abs(pd.kip / 2314.69 - 1) < 0.04 and abs(pd.kid_s / 0.0185 - 1) < 0.03


# ---------------------------------------------------------------- stability

def test_commensurate_roots_matignon():
    """s^a + 1 is stable iff a < 2."""
    from fractions import Fraction as F
    assert A.commensurate_stability({F(3, 2): 1.0, F(0): 1.0}).stable
    v = A.commensurate_stability({F(5, 2): 1.0, F(0): 1.0})
    assert not v.stable and v.q == 2 and v.degree == 5
    assert v.root_margin_rad == pytest.approx(math.pi / 5 - math.pi / 4, rel=1e-9)
    # integer case = Hurwitz: (s+1)(s+2) stable with roots -1, -2; s^2 - s + 1 unstable
    ok = A.commensurate_stability({F(2): 1.0, F(1): 3.0, F(0): 2.0})
    # simple, well-separated roots: np.roots errs ~ 1e-15; allclose's default 1e-5 rtol is generous
    assert ok.stable and np.allclose(np.sort(ok.s_roots.real), [-2, -1])
    assert not A.commensurate_stability({F(2): 1.0, F(1): -1.0, F(0): 1.0}).stable


def test_eq19_is_the_characteristic_function_of_the_loop():
    """det(loop matrix) * plant denominator = b * P(s) of eq-19, for m = n = 2 and m = n = 3."""
    loops = [sec5("ifo"), A.ADRCLoop("ifo", (2.0, 5.0, 3.0), 1.5, 1.5, 50.0, 0.9, n=3, kp=400.0, kd=(30.0,))]
    w = np.geomspace(0.1, 1e4, 9)
    for lp in loops:
        sol = A.solve_loop(lp, w, mode="closed")
        s = 1j * w
        den = s ** lp.m + sum(a * s ** i for i, a in enumerate(lp.plant_a))
        ratio = sol.m_det * den / A.evaluate(A.closed_loop_characteristic(lp), s)
        # det by unrefined LU (relative error ~ n eps cond(M)) against a polynomial evaluation with
        # cancellation (coefficients up to w_o^3); measured 6e-14 relative: 1e-9 leaves > 1e4x
        assert np.allclose(ratio, lp.plant_b, rtol=1e-9)


def test_eso_characteristic_is_the_eso_denominator():
    lam = A.eso_characteristic(sec5("ifo"))
    # (S + w_o)^3 expanded vs evaluated as a power: positive coefficients, no cancellation at s = jw
    # beyond the phase of S: a few terms of size |S + w_o|^3, rounding ~ 10 eps (measured 2.2e-15)
    assert rel(A.evaluate(lam, 1j * W), A.eso_den_ifo(W, WO, G)) < 1e-12


def test_theorem_verdicts():
    v_eso = A.theorem_eso(sec5("ifo"))
    v_cl = A.theorem_closed_loop(sec5("ifo"))
    assert v_eso.stable and v_cl.stable and v_cl.q == 4 and v_cl.degree == 17
    assert v_cl.root_margin_rad == pytest.approx(0.0516, abs=1e-3)
    # the paper's q = q1 q2 = 8 gives the same verdict
    assert A.theorem_closed_loop(sec5("ifo"), paper_q=True).stable
    # dominant closed-loop poles near the 42 rad/s crossover
    dom = min(v_cl.s_roots, key=abs)
    assert 30 < abs(dom) < 60 and dom.real < 0
    # known unstable: negative gain, unstable plant
    assert not A.theorem_closed_loop(sec5("ifo", kp=-5.0)).stable
    unstable_plant = A.ADRCLoop("ifo", (-3000.0, -50.0), B0, B0, WO, G, kp=356.0)
    assert not A.theorem_closed_loop(unstable_plant).stable
    # continuous IFO has no phase crossover: a very large K_fp stays stable in continuous time
    assert A.theorem_closed_loop(sec5("ifo", kp=1e6)).stable


def test_theorem_refuses():
    with pytest.raises(ValueError, match="simple rational"):
        A.theorem_eso(A.ADRCLoop("ifo", (0.0, AO), B0, B0, WO, 1 / math.sqrt(2), kp=1.0))
    with pytest.raises(ValueError, match="max_degree"):
        A.theorem_closed_loop(A.ADRCLoop("ifo", (0.0, AO), B0, B0, WO, 0.99, kp=1.0))
    with pytest.raises(ValueError, match="b = b0"):
        A.theorem_closed_loop(sec5("ifo", b=1.2 * B0))
    with pytest.raises(ValueError, match="IFO"):
        A.theorem_eso(sec5("fo"))


def test_routh_and_proposition():
    col = A.routh_first_column(np.poly([-1, -2, -3, -4, -5]))
    assert np.all(col > 0)
    col = A.routh_first_column([1, 1, 2, 8])  # s^3 + s^2 + 2 s + 8: two RHP roots
    assert np.sum(np.diff(np.sign(col)) != 0) == 2
    p = A.proposition_stable(0.0, AO, 356.0, WO)
    assert p.stable_printed and p.stable_routh
    # printed closed forms vs the Routh recursion: a few scalar products and quotients of positive
    # terms (no BLAS, no cancellation): ~ 5 eps each (measured 6.7e-16), 1e-12 = 4500 eps
    assert np.allclose(p.printed, p.routh, rtol=1e-12)
    # a0 != 0: printed N6 misses w_o factors in -3 a1 a0 kp - 9 a0 kp
    q = A.proposition_stable(3819.7, 138.1, 750.0, WO)
    assert q.printed[1] != pytest.approx(q.routh[1], rel=1e-9)
    assert q.printed[0] == pytest.approx(q.routh[0], rel=1e-12)
    assert q.printed[2] == pytest.approx(q.routh[2], rel=1e-12)


# ---------------------------------------------------------------- discrete loops

TS = 1.0 / 8000


def pd_controller_ss(kp, kd, tau, ts):
    """C(s) = kp + kd s/(tau s + 1) on e = r - y, Tustin-discretized, inputs [r, y]."""
    num, den = np.polyadd(kp * np.array([tau, 1.0]), [kd, 0.0]), np.array([tau, 1.0])
    Ac, Bc, Cc, Dc = signal.tf2ss(num, den)
    Bc2, Dc2 = np.hstack([Bc, -Bc]), np.hstack([Dc, -Dc])
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((Ac, Bc2, Cc, Dc2), ts, method="bilinear")
    return (Ac, Bc2, Cc, Dc2), (Ad, Bd, Cd, Dd)


def test_feedback_compose_against_transfer_function_algebra():
    cont, disc = pd_controller_ss(800.0, 20.0, 1e-3, TS)
    plant_c = A.plant_ss_continuous(B0, (0.0, AO))
    plant_d = A.plant_ss_zoh(B0, (0.0, AO), TS)
    for ctrl, plant, dt in ((cont, plant_c, None), (disc, plant_d, TS)):
        Acl, Bcl, Ccl, Dcl = feedback_compose(ctrl, plant)
        cn, cd = signal.ss2tf(ctrl[0], ctrl[1][:, :1], ctrl[2], ctrl[3][:, :1])
        pn, pd_ = signal.ss2tf(*plant)
        char = np.polyadd(np.polymul(cd, pd_), np.polymul(cn[0], pn[0]))
        # eigenvalues of the composed A vs roots of the characteristic polynomial (companion matrix):
        # both within C kappa eps ||A_bal|| (eig_tol), checked against the 1e-7 relative used here
        ev = np.sort_complex(np.linalg.eigvals(Acl))
        assert np.max(eig_tol(Acl)) < 1e-7 * np.min(np.abs(ev))
        assert np.allclose(ev, np.sort_complex(np.roots(char)), rtol=1e-7)
        # closed loop y/r = CG/(1 + CG)
        w = np.geomspace(1, 2e4, 50)
        x = 1j * w if dt is None else np.exp(1j * w * dt)
        Cx = np.polyval(cn[0], x) / np.polyval(cd, x)
        Gx = np.polyval(pn[0], x) / np.polyval(pd_, x)
        T = ss_freqresp((Acl, Bcl, Ccl, Dcl), w, dt)[0, 0]
        # resolvent solve (x I - A)^-1 vs polynomial ratios from ss2tf: relative error ~ n eps
        # cond(xI - A); near z = 1 at low w (dt: |z - 1| ~ w ts ~ 1e-4) cond ~ 1e4..1e8: 1e-7
        assert rel(T, Cx * Gx / (1 + Cx * Gx)) < 1e-7
    assert A.discrete_loop_stability(disc, plant_d).stable
    # far too large a gain destabilizes the sampled loop
    _, big = pd_controller_ss(8e6, 2e4, 1e-3, TS)
    assert not A.discrete_loop_stability(big, plant_d).stable


def test_feedback_compose_with_feedthrough_plant_and_disturbance():
    ctrl = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.array([[2.0, -2.0]]))
    plant = (np.array([[0.5]]), np.array([[1.0, 0.3]]), np.array([[1.0]]), np.array([[0.25, 0.1]]))
    Acl, Bcl, Ccl, Dcl = feedback_compose(ctrl, plant)
    # y = x + 0.25 u + 0.1 d, u = 2 (r - y) -> y = (x + 0.5 r + 0.1 d)/1.5
    # a 1x1 solve and a few products: a few eps; allclose's default 1e-5 / 1e-8 is generous
    assert np.allclose(Ccl[0], [1 / 1.5]) and np.allclose(Dcl[0], [0.5 / 1.5, 0.1 / 1.5])
    assert np.allclose(Acl, 0.5 + 1.0 * 2 * (-1 / 1.5))
    bad = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.array([[1.0, 4.0]]))
    with pytest.raises(ValueError, match="singular"):
        feedback_compose(bad, plant)


def test_discrete_pd_loop_matches_continuous_at_low_frequency():
    cont, disc = pd_controller_ss(50.0, 0.5, 1e-3, TS)  # crossover ~ 190 rad/s
    w = np.geomspace(1, 100, 30)
    Tc = ss_freqresp(feedback_compose(cont, A.plant_ss_continuous(B0, (0.0, AO))), w)[0, 0]
    r = A.discrete_loop_response(disc, A.plant_ss_zoh(B0, (0.0, AO), TS), TS, w)
    # a ZOH loop lags by about half a sample: |T_d - T_c| = O(w ts)
    assert np.max(np.abs(r.closed_loop - Tc)) < 5 * 100 * TS
    md = A.discrete_margins(disc, A.plant_ss_zoh(B0, (0.0, AO), TS), TS)
    mc = A.margin(lambda x: -ss_freqresp(cont, x)[0, 1] * B0 / (1j * x * (1j * x + AO)))
    assert md.omega_c_rad_s == pytest.approx(mc.omega_c_rad_s, rel=1e-3)
    # the ZOH delay ts/2 costs w_c ts/2 rad of phase
    assert mc.phase_margin_deg - md.phase_margin_deg == pytest.approx(
        math.degrees(mc.omega_c_rad_s * TS / 2), rel=0.1)


def test_discrete_operator_approaches_continuous_loop():
    """The loop solved with discretized s^r (Oustaloup N = 7, accurate to ~1.5 % over 1-1000
    rad/s) stays within a few % of the continuous loop below the crossover region."""
    w = np.geomspace(5, 100, 12)
    op = A.DiscreteOperator(w, TS, method="oustaloup", order=7)
    for kind in ("fo", "ifo"):
        cont = A.open_loop(sec5(kind), w)
        disc = A.open_loop(sec5(kind), w, operator=op)
        assert np.max(np.abs(disc / cont - 1)) < 0.04
    # the ZOH plant response differs from the continuous one by about the half-sample delay
    g_zoh = A.plant_freqresp(sec5("ifo"), w, TS)
    assert np.allclose(g_zoh / A.plant_freqresp(sec5("ifo"), w), np.exp(-0.5j * w * TS), rtol=1e-3)


# ---------------------------------------------------------------- the implemented controllers

def implemented(kind, ts=TS, method="irid", realization="faithful", kp=None):
    from ifoadrc_core.controllers import ADRCConfig, ADRCController, pd_gains
    from ifoadrc_core.observers import ESOConfig

    eso = ESOConfig(kind=kind, b0=B0, ts_s=ts, omega_o_rad_s=WO, gamma=None if kind == "io" else G,
                    method=method, order=7, realization="faithful" if kind == "io" else realization)
    if kind == "io":
        kp_, kd = pd_gains(1559.83 if kp is None else kp, 0.0199)
    else:
        kp_, kd = (356.0 if kp is None else kp), ()
    cfg = ADRCConfig(eso=eso, kp=kp_, kd=kd)
    return cfg, ADRCController(cfg).linear_realization()


def test_implemented_io_converges_to_continuous_loop():
    """The sampled IO-ADRC (exact ZOH observer) differs from the continuous loop by O(ts)."""
    from ifoadrc_core.plants import LTIPlantParams

    w = np.array([1.0, 10.0, 31.6, 100.0])
    errs = []
    for ts in (1 / 8000, 1 / 80000):
        cfg, ss = implemented("io", ts)
        lp = A.ADRCLoop.from_config(cfg, LTIPlantParams(a=(0.0, AO), b=B0, ts_s=ts))
        cont = A.loop_response(lp, w)
        disc = A.discrete_loop_response(ss, A.plant_ss_zoh(B0, (0.0, AO), ts), ts, w)
        errs.append(np.max(np.abs(disc.controller_y / cont.controller_y - 1)))
        assert np.max(np.abs(disc.closed_loop - cont.closed_loop)) < 2e3 * ts
    assert errs[1] < errs[0] / 8  # first order in ts


def test_implemented_fractional_loops_near_continuous_in_band():
    """Oustaloup N = 7 (accurate over 1-1000 rad/s): the implemented FO/IFO loops follow the
    continuous ones to a few % in the controller response and 0.05 in Y/R."""
    w = np.array([3.0, 10.0, 31.6, 100.0])
    for kind in ("fo", "ifo"):
        cfg, ss = implemented(kind, method="oustaloup")
        cont = A.loop_response(sec5(kind), w)
        disc = A.discrete_loop_response(ss, A.plant_ss_zoh(B0, (0.0, AO), TS), TS, w)
        assert np.max(np.abs(disc.controller_y / cont.controller_y - 1)) < 0.05
        assert np.max(np.abs(disc.closed_loop - cont.closed_loop)) < 0.05


def test_discrete_verdicts_and_plant_gain_tolerance_of_ifo():
    pz = A.plant_ss_zoh(B0, (0.0, AO), TS)
    for kind in ("io", "fo", "ifo"):
        assert A.discrete_loop_stability(implemented(kind)[1], pz).stable
    # K_fp far too large: the continuous IFO loop has no phase crossover at u0 (stable for any
    # K_fp), the sampled one is stable up to K = 12579 (its discrete gain margin at u0)
    assert A.discrete_loop_stability(implemented("ifo", kp=356.0 * 1.2e4)[1], pz).stable
    assert not A.discrete_loop_stability(implemented("ifo", kp=356.0 * 1.3e4)[1], pz).stable
    op = A.DiscreteOperator(np.array([1.0]), TS, "irid", 7)
    gm = A.loop_margins(sec5("ifo"), operator=op, plant_ts_s=TS).gain_margin
    assert gm == pytest.approx(12578.93, rel=1e-5)  # pinned to its printed digits
    # FO-ADRC: K = 3 is already too much (continuous gain margin 2.66, sampled 2.38)
    assert not A.discrete_loop_stability(implemented("fo", kp=356.0 * 3)[1], pz).stable
    assert A.loop_margins(sec5("fo")).gain_margin == pytest.approx(2.6648840, rel=1e-6)
    assert not A.discrete_loop_stability(implemented("io", kp=1559.83 * 1e3)[1], pz).stable
    # IFO-ADRC tolerates only b/b0 < 1.063 (continuous gain margin at the plant input) ...
    m = A.loop_margins(sec5("ifo"), at="u")
    assert m.gain_margin_upper == pytest.approx(1.0630, abs=5e-4)
    _, ss = implemented("ifo")
    assert A.discrete_loop_stability(ss, A.plant_ss_zoh(1.05 * B0, (0.0, AO), TS)).stable
    assert not A.discrete_loop_stability(ss, A.plant_ss_zoh(1.10 * B0, (0.0, AO), TS)).stable
    # ... while IO-ADRC tolerates b/b0 up to 12
    assert A.loop_margins(sec5("io", kp=1559.83, kd=(1559.83 * 0.0199,)), at="u").gain_margin_upper > 10


def test_integral_action_of_the_realizations():
    loop = sec5("ifo")
    faithful = A.discrete_steady_state(implemented("ifo")[1], loop, TS)
    integral = A.discrete_steady_state(implemented("ifo", realization="integral")[1], loop, TS)
    # IRID 7's 1/s^gamma has a finite DC gain: the paper-faithful ESO loses integral action
    assert not faithful.integral_action and 0.01 < faithful.steady_state_error < 0.1
    assert integral.integral_action and abs(integral.steady_state_error) < 1e-8
    io = A.discrete_steady_state(implemented("io")[1], sec5("io", kp=1559.83, kd=(1559.83 * 0.0199,)), TS)
    assert io.integral_action and abs(io.steady_state_error) < 1e-9
    assert A.continuous_steady_state(loop).integral_action


def test_laplace_inversion_against_analytic_pairs():
    from scipy.special import erfcx

    # numerical inversion (its discretization error, not rounding, sets these bounds)
    t, f = A.invert_laplace(lambda s: 100 / (s * ((s + 5) ** 2 + 100)), 2.0)
    exact = (1 - np.exp(-5 * t) * (np.cos(10 * t) + 0.5 * np.sin(10 * t))) / 1.25
    assert np.max(np.abs(f - exact)) < 1e-8
    # 1/(s (s^0.5 + 1)): 1 - E_{1/2}(-t^{1/2}) = 1 - erfcx(sqrt t)
    t, f = A.invert_laplace(lambda s: 1 / (s * (np.sqrt(s) + 1)), 2.0)
    assert np.max(np.abs(f[1:] - (1 - erfcx(np.sqrt(t[1:]))))) < 5e-4
