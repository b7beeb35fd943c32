"""ADRC controllers: laws (``eq_8_``, ``eq_12``, ``eq_13``), integral action, disturbance rejection,
anti-windup, feed-forward, batch == loop, bumpless reconfiguration, and IO-ADRC against an
independent textbook linear ADRC (Gao 2006)."""
import copy
import math

import numpy as np
import pytest

from ifoadrc_core.controllers import ADRCConfig, ADRCController, BatchADRC, pd_gains
from ifoadrc_core.observers import ESOConfig, make_observer
from ifoadrc_core.plants import BatchLTIPlant, LTIPlant, LTIPlantParams, zoh_matrices
from ifoadrc_core.presets import ACCURATE_OBSERVER, section5_plant
from tolerances import functional_solve_tol, spectral_radius_tol

TS = 1.0 / 8000.0
A_O, B0, WO, G = 26.08, 383.635, 700.0, 0.75
KIP, KID = 1559.83, 0.0199  # the paper's C_pd of Section V
KFP = 356.0


def eso(kind="ifo", **kw):
    # pinned: the paper's Section V observer (IRID 7, faithful; discretize's own Oustaloup band when
    # a test asks for Oustaloup), not the ESOConfig defaults (tested in test_defaults.py)
    base = dict(kind=kind, b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=None if kind == "io" else G,
                method="irid", realization="faithful", fractional_options=())
    base.update(kw)
    return ESOConfig(**base)


def paper_cfg(kind="ifo", **kw):
    ctrl = {k: kw.pop(k) for k in list(kw) if k in ("kp", "kd", "derivative", "u_min", "u_max",
                                                     "bumpless_tau_s", "warm_start_samples")}
    if kind == "io":
        kp, kd = pd_gains(KIP, KID)
        ctrl.setdefault("kp", kp)
        ctrl.setdefault("kd", kd)
    else:
        ctrl.setdefault("kp", KFP)
    return ADRCConfig(eso=eso(kind, **kw), **ctrl)


def simulate(ctrl, plant, n, r=1.0):
    y = np.zeros(n)
    u = np.zeros(n)
    for k in range(n):
        y[k] = plant.output
        u[k] = ctrl.step(r, y[k])
        plant.step(u[k])
    return y, u


def closed_loop(ctrl: ADRCController, a=(0.0, A_O), b=B0):
    """Discrete loop of the controller's linear realization and the ZOH plant: inputs [r, d]
    (d: the eq_7 disturbance), output y."""
    A, B, C, D = ctrl.linear_realization()
    phi, gam = zoh_matrices(LTIPlantParams(a=a, b=b, ts_s=TS))
    m = len(a)
    cp = np.zeros((1, m))
    cp[0, 0] = 1.0
    g = gam[:, None]
    Acl = np.block([[phi + b * g @ D[:, [1]] @ cp, b * g @ C], [B[:, [1]] @ cp, A]])
    Bcl = np.block([[b * g @ D[:, [0]], g], [B[:, [0]], np.zeros((A.shape[0], 1))]])
    Ccl = np.hstack([cp, np.zeros((1, A.shape[0]))])
    return Acl, Bcl, Ccl


def dc_gain(Acl, Bcl, Ccl):
    return (Ccl @ np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl))[0]


# ------------------------------------------------------------------------------- laws

def test_pd_gains_of_the_paper():
    kp, kd = pd_gains(KIP, KID)
    assert kp == KIP and kd == (pytest.approx(KIP * KID),)


def test_ifo_command_is_eq_8_from_the_estimates():
    """u = (u0 - q_hat - f_hat)/b0 with u0 = kp (r - z1), from the estimates of each sample."""
    ctrl = ADRCController(paper_cfg("ifo"))
    plant = section5_plant(TS)
    for _ in range(300):
        u = ctrl.step(1.0, plant.output)
        e = ctrl.estimates
        # the law recomputed from the logged estimates (another order of the same sum, terms up to
        # w_o^3 |x| that cancel): measured 2e-10 relative; rel 1e-7 (~5e8 eps) covers any order
        assert e["u0"] == pytest.approx(KFP * (1.0 - e["z"][0]), rel=1e-9, abs=1e-9)
        assert u == pytest.approx((e["u0"] - e["q_hat"] - e["f_hat"]) / B0, rel=1e-7, abs=1e-9)
        assert e["f_hat"] == e["z"][-1] and e["u"] == u
        plant.step(u)


@pytest.mark.parametrize("kind", ["io", "fo"])
def test_io_fo_command_has_no_q_hat(kind):
    ctrl = ADRCController(paper_cfg(kind))
    plant = section5_plant(TS)
    for _ in range(200):
        u = ctrl.step(1.0, plant.output)
        e = ctrl.estimates
        assert e["q_hat"] == 0.0
        assert u == pytest.approx((e["u0"] - e["f_hat"]) / B0, rel=1e-7, abs=1e-9)
        plant.step(u)


@pytest.mark.parametrize("kind", ["io", "fo", "ifo"])
def test_signals_are_the_estimates_of_the_last_sample(kind):
    """``signals()`` (what traces log) is (z1, f_hat, q_hat, u0) of ``estimates``, bit for bit."""
    ctrl = ADRCController(paper_cfg(kind))
    plant = section5_plant(TS)
    for k in range(120):
        u = ctrl.step(1.0 if k > 10 else 0.0, plant.output)
        e = ctrl.estimates
        assert ctrl.signals() == (float(e["z"][0]), e["f_hat"], e["q_hat"], e["u0"])
        plant.step(u)
    assert ctrl.signals()[0] != 0.0


def test_linear_realization_equals_the_stepped_controller():
    ctrl = ADRCController(paper_cfg("ifo"))
    A, B, C, D = ctrl.linear_realization()
    x = np.zeros(A.shape[0])
    rng = np.random.default_rng(7)
    for _ in range(200):
        r, y = rng.standard_normal(2)
        u = ctrl.step(r, y)
        u_lin = float((C @ x + D @ [r, y])[0])
        # two evaluation orders of the same linear map, the states propagated separately (stable A:
        # their rounding stays ~1e-13 relative); u = sum c_i x_i with gains up to w_o^3 cancels
        # (n eps sum|c_i x_i| / |u|): measured 4e-11, 1e-9 = 4.5e6 eps
        assert u == pytest.approx(u_lin, rel=1e-9, abs=1e-9 * max(1.0, abs(u_lin)))
        x = A @ x + B @ [r, y]
    np.testing.assert_allclose(ctrl.state, x, rtol=1e-9, atol=1e-9 * np.max(np.abs(x)))


# ------------------------------------------------------------------------------- integral action

@pytest.mark.parametrize("kind, realization, method", [
    ("io", "faithful", "irid"), ("fo", "integral", "irid"), ("ifo", "integral", "irid"),
])
def test_zero_steady_state_error_where_the_realization_keeps_integral_action(kind, realization, method):
    ctrl = ADRCController(paper_cfg(kind, realization=realization, method=method))
    Acl, Bcl, Ccl = closed_loop(ctrl)
    assert np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0 - spectral_radius_tol(Acl)
    dc = dc_gain(Acl, Bcl, Ccl)
    # exactly 1 and 0; I - A is near-singular (cond 1e18, balanced 5e8): the rounding of the DC solve is
    # bounded by the componentwise condition of C (I - A)^-1 B (~2e-7 for the integral IFO loop), far
    # below the 0.035 that a loop without integral action shows (test below)
    tol = max(1e-8, functional_solve_tol(np.eye(Acl.shape[0]) - Acl, Bcl, Ccl))
    assert abs(dc[0] - 1.0) <= tol  # r -> y
    assert abs(dc[1]) <= tol  # a constant disturbance is rejected
    # (with Oustaloup the loop has modes near its 0.01 rad/s band edge: cond(I - A) ~ 1e23 makes the
    # DC solve inexact (1e-6) and y needs ~300 s to settle, so it is not in this list)
    y, _ = simulate(ctrl, section5_plant(TS), 12000)
    assert abs(y[-1] - 1.0) <= 1e-5


@pytest.mark.parametrize("kind", ["fo", "ifo"])
def test_faithful_irid_realization_has_a_finite_dc_gain(kind):
    """A finite approximation of 1/s^gamma (IRID, DC gain 0.28) leaves a steady-state error."""
    ctrl = ADRCController(paper_cfg(kind))
    dc = dc_gain(*closed_loop(ctrl))
    assert 0.9 < dc[0] < 0.99  # measured 0.9655 (FO), 0.9650 (IFO): a 3.5 % error
    y, _ = simulate(ctrl, section5_plant(TS), 12000)
    assert y[-1] == pytest.approx(dc[0], rel=1e-4)


@pytest.mark.parametrize("kind, realization", [("io", "faithful"), ("fo", "integral"), ("ifo", "integral")])
def test_rejects_a_step_disturbance(kind, realization):
    d = 0.2 * B0  # eq_7 units: an input disturbance of 0.2 units of u
    ctrl = ADRCController(paper_cfg(kind, realization=realization))
    plant = section5_plant(TS, disturbance=lambda t: d if t >= 0.6 else 0.0)
    y, u = simulate(ctrl, plant, 14400)
    k0 = int(0.6 / TS)
    assert abs(y[k0 - 1] - 1.0) < 2e-3
    assert np.max(np.abs(y[k0:] - 1.0)) < 0.03  # measured 0.0043 (IO), 0.016 (FO), 0.012 (IFO)
    assert abs(y[-1] - 1.0) < 1e-5
    assert u[-1] == pytest.approx(-0.2, abs=1e-5)  # u settles at -d/b


# ------------------------------------------------------------------------------- limits, feed-forward

def test_observer_is_fed_the_limited_u():
    cfg = paper_cfg("ifo", u_min=-0.3, u_max=0.3)
    ctrl = ADRCController(cfg)
    obs = make_observer(cfg.eso)
    plant = section5_plant(TS)
    saturated = 0
    for _ in range(3000):
        y = plant.output
        u = ctrl.step(1.0, y)
        assert -0.3 <= u <= 0.3
        saturated += abs(u) == 0.3
        z = obs.step(u, y)
        # the controller's fused observer update vs the observer alone: same map, other grouping
        np.testing.assert_allclose(ctrl.estimates["z"], z[:3], rtol=1e-8, atol=1e-8 * np.max(np.abs(z)))
        plant.step(u)
    assert saturated > 50
    assert abs(plant.output - 1.0) < 0.05


def test_output_update_split_equals_step_and_feeds_the_realized_input():
    """output()/update(u) (motulator's compute_output/update): with the command applied it equals
    step(); with an external limit it equals the controller's own limit (the ESO sees the realized u)."""
    a = ADRCController(paper_cfg("ifo"))
    b = ADRCController(paper_cfg("ifo"))
    c = ADRCController(paper_cfg("ifo", u_min=-0.3, u_max=0.3))
    d = ADRCController(paper_cfg("ifo"))
    pa, pc = section5_plant(TS), section5_plant(TS)
    dev = []
    for _ in range(2000):
        ya, yc = pa.output, pc.output
        ua = a.step(1.0, ya)
        ub = b.output(1.0, ya)
        b.update(ub)
        uc = c.step(1.0, yc)
        ud = min(max(d.output(1.0, yc), -0.3), 0.3)
        d.update(ud)
        dev.append((abs(ub - ua), abs(ud - uc), abs(ua)))
        pa.step(ua)
        pc.step(uc)
    dev = np.array(dev)
    # output/update evaluate c x apart from the fused update of step: equal to rounding, which the
    # IFO law (gains up to omega_o^3) amplifies; relative to the largest command of the run
    assert dev[:, 0].max() <= 1e-9 * dev[:, 2].max()
    assert dev[:, 1].max() <= 1e-9 * dev[:, 2].max()
    with pytest.raises(ValueError, match="update\\(\\) is out of order"):
        d.update(0.0)


def test_reference_derivative_feedforward_removes_the_ramp_tracking_error():
    # IO (m = 2): dr = (r', r''); a ramp r = t with r' = 1, r'' = 0. Without the feed-forward the
    # PD on r - z1 settles at kp e = kd r', e = K_id r' = 0.0199; with it only the sampling lag
    # remains (measured 3.5e-4 = 2.8 samples of the ramp).
    errs = []
    for ff in (False, True):
        ctrl = ADRCController(paper_cfg("io"))
        plant = section5_plant(TS)
        for k in range(8000):
            r = k * TS
            u = ctrl.step(r, plant.output, dr=(1.0, 0.0) if ff else None)
            plant.step(u)
        errs.append(abs(plant.output - 8000 * TS))
    assert errs[0] == pytest.approx(KID, rel=0.05)
    assert errs[1] < 5 * TS and errs[1] < 0.05 * errs[0]
    with pytest.raises(ValueError, match=r"dr of length 1 is out of range"):
        ADRCController(paper_cfg("io")).step(0.0, 0.0, dr=(1.0,))


# ------------------------------------------------------------------------------- textbook LADRC

def _rk4(f, x, h, n):
    """n classical Runge-Kutta steps of x' = f(x) (x a tuple of floats)."""
    for _ in range(n):
        k1 = f(x)
        k2 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k1)))
        k3 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k2)))
        k4 = f(tuple(a + h * b for a, b in zip(x, k3)))
        x = tuple(a + h / 6.0 * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4))
    return x


@pytest.mark.parametrize("derivative", ["observer", "z1"])
def test_io_adrc_equals_textbook_linear_adrc(derivative):
    """Gao (2006): continuous LESO z' = [z2 + b1 e; z3 + b0 u + b2 e; b3 e], e = y_k - z1, with u and the
    sampled y held over a sample; u = (kp (r - z1) - kd D - z3)/b0 with D = z2 (textbook) or the
    BDF2 derivative of z1 (3 z1_k - 4 z1_(k-1) + z1_(k-2))/(2 ts) (the paper's C_pd acting on r - z1).
    Plant and observer integrated by RK4 (20 substeps per sample), independently of the library."""
    kp, (kd,) = pd_gains(KIP, KID)
    b1, b2, b3 = 3 * WO, 3 * WO ** 2, WO ** 3
    b_true, a_true = 1.1 * B0, 20.0  # model error: the ESO must estimate it
    ctrl = ADRCController(ADRCConfig(eso=eso("io"), kp=kp, kd=(kd,), derivative=derivative))
    plant = LTIPlant(LTIPlantParams(a=(0.0, a_true), b=b_true, ts_s=TS))
    xp = (0.0, 0.0)
    z = (0.0, 0.0, 0.0)
    z1_hist = [0.0, 0.0]
    sub = 20
    for k in range(1600):
        r = 1.0 if k >= 8 else 0.0
        y = xp[0]
        dz1 = z[1] if derivative == "observer" else (3 * z[0] - 4 * z1_hist[-1] + z1_hist[-2]) / (2 * TS)
        z1_hist.append(z[0])
        u_ref = (kp * (r - z[0]) - kd * dz1 - z[2]) / B0
        u = ctrl.step(r, plant.output)
        # u_ref from the RK4-integrated LESO (20 substeps, h w_o = 0.0044): RK4 truncation
        # ~ (h w_o)^5 / 120 ~ 1e-14 per substep, rounding a few eps; 1e-8 relative is generous
        assert u == pytest.approx(u_ref, rel=1e-8, abs=1e-10)
        plant.step(u)
        xp = _rk4(lambda x: (x[1], -a_true * x[1] + b_true * u_ref), xp, TS / sub, sub)
        z = _rk4(lambda q: (q[1] + b1 * (y - q[0]), q[2] + B0 * u_ref + b2 * (y - q[0]), b3 * (y - q[0])),
                 z, TS / sub, sub)
        assert plant.output == pytest.approx(xp[0], rel=1e-9, abs=1e-12)


# ------------------------------------------------------------------------------- batch

def test_batch_equals_per_scenario_loop():
    rng = np.random.default_rng(0)
    cfgs, plants = [], []
    for i in range(12):
        kind = ("io", "fo", "ifo")[i % 3]
        method = ("irid", "oustaloup")[(i // 3) % 2]
        c = eso(kind, b0=B0 * rng.uniform(0.8, 1.2), omega_o_rad_s=rng.uniform(400, 1000), method=method,
                realization="integral" if i >= 9 else "faithful")
        if kind == "io":
            kp, kd = pd_gains(KIP * rng.uniform(0.8, 1.2), KID)
        else:
            kp, kd = KFP * rng.uniform(0.8, 1.2), ()
        cfgs.append(ADRCConfig(eso=c, kp=kp, kd=kd, u_min=-2.0, u_max=2.0))
        plants.append(LTIPlantParams(a=(0.0, A_O * rng.uniform(0.5, 2)), b=B0 * rng.uniform(0.8, 1.2), ts_s=TS))
    n = 1500
    out = {}
    for engine in ("auto", "dense"):
        bat, bp = BatchADRC(cfgs, engine=engine), BatchLTIPlant(plants)
        U = np.zeros((n, len(cfgs)))
        for k in range(n):
            U[k] = bat.step(np.ones(len(cfgs)), bp.output)
            bp.step(U[k])
        out[engine] = U
    loop = np.zeros((n, len(cfgs)))
    for i, (c, p) in enumerate(zip(cfgs, plants)):
        ctrl, pl = ADRCController(c), LTIPlant(p)
        for k in range(n):
            loop[k, i] = ctrl.step(1.0, pl.output)
            pl.step(loop[k, i])
    scale = np.max(np.abs(loop))
    # batched matrix products vs per-scenario filter objects (other order, BLAS-3 vs scalar): each
    # sample errs ~ n eps sum|c_i x_i| amplified by gains up to w_o^3 and 1500 samples of feedback;
    # relative to the largest command, 1e-7 (4.5e8 eps)
    assert np.any(np.abs(loop) == 2.0)  # the limits are active in some scenarios
    assert np.max(np.abs(out["auto"] - loop)) <= 1e-7 * scale
    assert np.max(np.abs(out["dense"] - loop)) <= 1e-7 * scale


# ------------------------------------------------------------------------------- reconfiguration

SWITCH_K = 240  # 30 ms into the step response: the loop is moving


def _run_switch(changes, naive=False, n=1200, **kw):
    ctrl = ADRCController(paper_cfg("ifo", **kw))
    plant = section5_plant(TS)
    u = np.zeros(n)
    predicted = None
    for k in range(n):
        y = plant.output
        if k == SWITCH_K:
            predicted = copy.deepcopy(ctrl).step(1.0, y)  # what the old controller would output now
            if naive:
                ctrl = ADRCController(ctrl.config.replace(**changes))
            else:
                ctrl.reconfigure(**changes)
        u[k] = ctrl.step(1.0, y)
        plant.step(u[k])
    return u, predicted


@pytest.mark.parametrize("changes", [
    dict(kind="io", kp=KIP, kd=(KIP * KID,)), dict(kind="fo"), dict(omega_o_rad_s=900.0), dict(gamma=0.8),
    dict(method="oustaloup"), dict(order=5), dict(kp=400.0), dict(realization="integral"),
    dict(omega_o_rad_s=None, gains=(2000.0, 1.5e6, 3.0e8)),
])
def test_reconfiguration_is_bumpless(changes):
    """Bound: at the switching sample u equals the old controller's output (to rounding); the
    difference delta to the new controller then fades as delta exp(-t/tau), adding at most
    |delta| ts/tau to a sample-to-sample change. Measured here (Section V loop, switch 30 ms into
    the step): the largest |u_k - u_(k-1)| within 50 samples after the switch stays below 4x the
    unswitched run's largest change around that time, against 10^1..10^5 for a fresh controller."""
    u_ref, _ = _run_switch({}, n=SWITCH_K + 60)
    du_ref = np.max(np.abs(np.diff(u_ref[SWITCH_K - 20:SWITCH_K + 50])))
    u, predicted = _run_switch(changes)
    # the switched controller evaluates the old law through the new one's state mapping (another
    # grouping of the same sum): rounding ~ n eps sum|terms|, 1e-9 relative
    assert u[SWITCH_K] == pytest.approx(predicted, rel=1e-9, abs=1e-12)
    du = np.max(np.abs(np.diff(u[SWITCH_K - 1:SWITCH_K + 50])))
    assert du <= 4.0 * du_ref
    u_naive, _ = _run_switch(changes, naive=True)
    assert np.max(np.abs(np.diff(u_naive[SWITCH_K - 1:SWITCH_K + 50]))) > 100 * du
    assert np.all(np.isfinite(u))


def test_switch_at_steady_state_keeps_u():
    """With integral action (IO, integral IFO) a switch at steady state under a constant disturbance
    leaves u at -d/b."""
    d = 0.2 * B0
    ctrl = ADRCController(paper_cfg("ifo", realization="integral"))
    plant = section5_plant(TS, disturbance=lambda t: d)
    simulate(ctrl, plant, 12000)
    ctrl.reconfigure(kind="io", kp=KIP, kd=(KIP * KID,))
    _, u = simulate(ctrl, plant, 800)
    assert np.max(np.abs(u + 0.2)) < 1e-4


def test_reconfigure_rejects_bad_changes_and_keeps_the_controller():
    ctrl = ADRCController(paper_cfg("ifo"))
    for _ in range(10):
        ctrl.step(1.0, 0.0)
    state = ctrl.state
    with pytest.raises(ValueError, match=r"gamma=0.6 is out of range: rule n < n\*gamma"):
        ctrl.reconfigure(gamma=0.6)
    with pytest.raises(ValueError, match=r"omega_o_rad_s=0.0 is out of range"):
        ctrl.reconfigure(omega_o_rad_s=0.0)
    with pytest.raises(ValueError, match=r"speed=1 is out of range: not a parameter"):
        ctrl.reconfigure(speed=1)
    with pytest.raises(ValueError, match=r"ts_s=0.001 is out of range: the sampling period cannot change"):
        ctrl.reconfigure(ts_s=1e-3)
    assert ctrl.config == paper_cfg("ifo")
    np.testing.assert_array_equal(ctrl.state, state)


# ------------------------------------------------------------------------------- configuration

@pytest.mark.parametrize("kw, match", [
    (dict(kd=(1.0,)), r"kd=\(1.0,\) is out of range: kind='ifo' with m=2 takes p = 0"),
    (dict(u_min=1.0, u_max=1.0), r"need u_min < u_max"),
    (dict(derivative="observer"), r"derivative='observer' is out of range for kind='ifo'"),
    (dict(bumpless_tau_s=0.0), r"bumpless_tau_s=0.0 is out of range"),
    (dict(warm_start_samples=-1), r"warm_start_samples=-1 is out of range"),
    (dict(kp=math.nan), r"kp=nan is out of range"),
])
def test_bad_controller_configuration_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        ADRCConfig(eso=eso("ifo"), **{"kp": 1.0, **kw})


def test_from_dict_flat_and_nested():
    flat = ADRCConfig.from_dict(dict(kind="ifo", b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=G, kp=KFP))
    nested = ADRCConfig.from_dict(dict(eso=dict(kind="ifo", b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=G),
                                       kp=KFP))
    assert flat == nested == paper_cfg("ifo", **ACCURATE_OBSERVER)  # the ESOConfig defaults
    assert flat.ts_s == TS and flat.kind == "ifo"
    with pytest.raises(ValueError, match="not a parameter"):
        ADRCConfig.from_dict(dict(kind="ifo", b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=G, kp=KFP, foo=1))


def test_reset_and_state_reproduce_a_run():
    ctrl = ADRCController(paper_cfg("ifo"))
    plant = section5_plant(TS)
    simulate(ctrl, plant, 200)
    x, xp = ctrl.state, plant.state
    y1, u1 = simulate(ctrl, plant, 100)
    ctrl.state = x
    plant2 = LTIPlant(plant.params, x0=xp)
    y2, u2 = simulate(ctrl, plant2, 100)
    # the first step after setting a state evaluates c x directly instead of the fused update:
    # same value to rounding, which the IFO law (gains up to omega_o^3) amplifies to ~1e-8
    np.testing.assert_allclose(u1, u2, rtol=1e-7, atol=1e-9)
    ctrl.reset()
    assert np.all(ctrl.state == 0.0)


@pytest.mark.parametrize("kind", ["io", "ifo"])
def test_copies_continue_identically(kind):
    import pickle

    ctrl = ADRCController(paper_cfg(kind))
    plant = section5_plant(TS)
    simulate(ctrl, plant, 300)
    twin = copy.deepcopy(ctrl)
    thawed = pickle.loads(pickle.dumps(ctrl))
    rng = np.random.default_rng(5)
    for _ in range(100):
        r, y = rng.standard_normal(2)
        u = ctrl.step(r, y)
        assert twin.step(r, y) == u and thawed.step(r, y) == u
    assert ctrl.engine == "compiled"
