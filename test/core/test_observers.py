"""IO/FO/IFO-ESO: configuration rules, continuous law against the paper's closed forms (``eq_57``,
``eq_57_1``), discrete against continuous responses, and the IFO realization against ``eq_57_``."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from ifoadrc_core.controllers import ADRCConfig, ADRCController
from ifoadrc_core.observers import ESOConfig, LinearNetwork, binomial_gains, continuous_freqresp, fractional_ss, make_observer
from ifoadrc_core.plants import LTIPlantParams, zoh_matrices
from ifoadrc_core.statespace import delay_feedthrough, ss_freqresp
from tolerances import reduction_tol, solve_entry_rtol, spectral_radius_tol

TS = 1.0 / 8000.0
A_O, B0, WO, G = 26.08, 383.635, 700.0, 0.75


def cfg(kind="ifo", **kw):
    # pinned: the configuration these unit tests were built on (IRID, faithful, discretize's own
    # Oustaloup band), not the ESOConfig defaults (tested in test_defaults.py)
    base = dict(kind=kind, b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=None if kind == "io" else G,
                method="irid", realization="faithful", fractional_options=())
    base.update(kw)
    return ESOConfig(**base)


def S(w, r):
    return w ** r * np.exp(0.5j * np.pi * r)


# ------------------------------------------------------------------------------- configuration

def test_binomial_gains():
    assert binomial_gains(2, 700.0) == (2100.0, 3 * 700.0 ** 2, 700.0 ** 3)
    assert cfg().betas == (3 * WO, 3 * WO ** 2, WO ** 3)
    assert cfg(omega_o_rad_s=None, gains=(1.0, 2.0, 3.0)).betas == (1.0, 2.0, 3.0)


def test_ifo_orders_chi_nu():
    c = cfg()
    assert c.chi == pytest.approx(2 - G) and c.nu == pytest.approx(2 - 2 * G) and c.model_order == 1.5
    c3 = cfg(plant_order=3, observer_order=3, gamma=0.9)
    assert c3.chi == pytest.approx(3 - 2 * 0.9)


@pytest.mark.parametrize("kw, match", [
    (dict(gamma=0.6), r"rule n < n\*gamma/\(m - n\*gamma\) is broken .*m/\(n\+1\) = 0.666667"),
    (dict(gamma=2 / 3), r"rule n < n\*gamma/\(m - n\*gamma\)"),
    (dict(gamma=0.45), r"rule m-1 < n\*gamma < m is broken"),
    (dict(gamma=1.0), r"gamma=1.0 is out of range: .*open interval \(0, 1\)"),
    (dict(gamma=-0.5), r"open interval \(0, 1\)"),
    (dict(gamma=None), r"gamma=None is out of range"),
    (dict(omega_o_rad_s=0.0), r"omega_o_rad_s=0.0 is out of range: the observer bandwidth must be .* > 0"),
    (dict(omega_o_rad_s=-5.0), r"omega_o_rad_s=-5.0 is out of range"),
    (dict(omega_o_rad_s=None), r"give exactly one of"),
    (dict(gains=(1.0, 2.0, 3.0)), r"give exactly one of"),
    (dict(omega_o_rad_s=None, gains=(1.0, 2.0)), r"needs n\+1 = 3 gains"),
    (dict(b0=0.0), r"b0=0.0 is out of range: the nominal gain b0 must be a finite nonzero number"),
    (dict(b0=math.inf), r"b0=inf is out of range"),
    (dict(ts_s=0.0), r"ts_s=0.0 is out of range"),
    (dict(plant_order=0), r"plant_order=0 is out of range"),
    (dict(method="euler"), r"method='euler' is out of range"),
    (dict(realization="exact"), r"realization='exact' is out of range"),
    (dict(order=15), r"order=15 is out of range: the IIR order must be an integer in 2..12"),
])
def test_bad_configuration_raises_naming_the_rule(kw, match):
    with pytest.raises(ValueError, match=match):
        cfg("ifo", **kw)


def test_fo_needs_only_the_first_rule_and_io_has_order_one():
    cfg("fo", gamma=0.6)  # n gamma = 1.2 in (1, 2): a valid FO-ESO, not a valid IFO-ESO
    with pytest.raises(ValueError, match=r"rule m-1 < n\*gamma < m"):
        cfg("fo", gamma=0.4)
    with pytest.raises(ValueError, match=r"gamma=0.75 is out of range: the IO-ESO is of order 1"):
        cfg("io", gamma=0.75)
    with pytest.raises(ValueError, match=r"observer_order=3 is out of range: the IO-ESO has n = m = 2"):
        cfg("io", observer_order=3)
    with pytest.raises(ValueError, match=r"kind='lo' is out of range"):
        cfg("lo")


# ------------------------------------------------------------------------------- continuous law

def _law_rtol(c, w):
    """Per-entry relative tolerance (rows z_1..z_(n+1), q; columns u, y; frequency last) for
    ``continuous_freqresp``, a plain LU solve of the law s^rho z_i = z_(i+1) + beta_i (y - z_1)
    (+ b0 u, + q in row n) per frequency. Its entries span 1 .. w_o^3 against |s^rho| ~ 0.2 at
    0.1 rad/s: the componentwise condition reaches ~1e8 there, and another BLAS kernel
    (OPENBLAS_CORETYPE=Prescott) moved the result by 1.5e-8 relative, so a fixed rtol of 1e-9
    (the closed forms themselves round ~1e-15) is not justified at low w; solve_entry_rtol is."""
    n, rho = c.n, c.rho
    sr = S(w, rho)
    k = n + 2
    M = np.zeros((w.size, k, k), dtype=complex)
    R = np.zeros((w.size, k, 2), dtype=complex)
    for i in range(n + 1):
        M[:, i, i] += sr
        if i < n:
            M[:, i, i + 1] -= 1.0
        M[:, i, 0] += c.betas[i]
        R[:, i, 1] = c.betas[i]
    R[:, n - 1, 0] = c.b0
    M[:, n + 1, n + 1] = 1.0
    if c.kind == "ifo":
        M[:, n - 1, n + 1] -= 1.0
        M[:, n + 1, n - 1] = -(sr - S(w, c.chi))
    return np.maximum(1e-9, np.moveaxis(np.nan_to_num(solve_entry_rtol(M, R), nan=0.0, posinf=0.0), 0, -1))


def _close(actual, desired, rtol):
    """|actual - desired| <= rtol |desired| entrywise, rtol an array (assert_allclose takes scalars)."""
    err = np.abs(actual - desired) / (rtol * np.abs(desired))
    assert np.all(err <= 1.0), f"max error {np.max(err):.3g} x its tolerance at index {np.argmax(err)}"


def test_continuous_ifo_law_equals_the_paper_eq_57():
    w = np.logspace(-1, 4, 40)
    s, Sg = 1j * w, S(w, G)
    den = s ** 2 * Sg + 3 * WO * s ** 2 + 3 * WO ** 2 * Sg + WO ** 3
    H = continuous_freqresp(cfg(), w)  # rows z1, z2, z3, q; columns u, y
    tol = _law_rtol(cfg(), w)  # 5e-6 at 0.1 rad/s, 5e-8 at 1 rad/s, the old 1e-9 from 10 rad/s on
    _close(H[0, 1], (3 * WO * s ** 2 + 3 * WO ** 2 * Sg + WO ** 3) / den, tol[0, 1])
    _close(H[0, 0], B0 * Sg / den, tol[0, 0])
    _close(H[1, 1], (3 * WO ** 2 * Sg ** 2 + WO ** 3 * Sg) / den, tol[1, 1])
    _close(H[1, 0], B0 * (Sg ** 2 + 3 * WO * Sg) / den, tol[1, 0])
    _close(H[2, 1], WO ** 3 * s ** 2 / den, tol[2, 1])
    _close(H[2, 0], -B0 * WO ** 3 / den, tol[2, 0])
    # Q = (s^g - s^(2-g)) Z2: H[3] is computed by the same solve (q is an unknown), so the tolerance of q
    _close(H[3], (Sg - S(w, 2 - G)) * H[1], tol[3] + tol[1])


def test_continuous_fo_law_equals_eq_57_1_with_corrected_z3():
    w = np.logspace(-1, 4, 40)
    Sg = S(w, G)
    den = (Sg + WO) ** 3
    H = continuous_freqresp(cfg("fo"), w)
    tol = _law_rtol(cfg("fo"), w)
    _close(H[0, 1], (3 * WO * Sg ** 2 + 3 * WO ** 2 * Sg + WO ** 3) / den, tol[0, 1])
    _close(H[1, 0], B0 * (Sg ** 2 + 3 * WO * Sg) / den, tol[1, 0])
    _close(H[2, 0], -B0 * WO ** 3 / den, tol[2, 0])
    # eq_57_1 prints w_o^3 s^2 Y for Z3 (copied from eq_57); the FO-ESO gives w_o^3 s^(2 gamma) Y
    _close(H[2, 1], WO ** 3 * Sg ** 2 / den, tol[2, 1])
    assert np.all(H[3] == 0)


# ------------------------------------------------------------------------------- discrete realization

def test_io_eso_is_the_exact_zoh_of_the_linear_eso():
    c = cfg("io")
    obs = make_observer(c)
    A, B, C, D = obs.ss
    beta = np.array(c.betas)
    Ac = np.eye(3, k=1)
    Ac[:, 0] -= beta
    Bc = np.column_stack([[0.0, B0, 0.0], beta])
    big = np.zeros((5, 5))
    big[:3, :3], big[:3, 3:] = Ac * TS, Bc * TS
    E = expm(big)
    # the observer runs this same scipy expm on the same augmented matrix (one code path: bit-identical
    # on every kernel), so this checks the ESO matrices Ac, Bc, not rounding; an independent path
    # would need atol ~ C eps ||E||_1 = 1e-10 for the small entries (||E||_1 = 3.8e4)
    np.testing.assert_allclose(A, E[:3, :3], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(B, E[:3, 3:], rtol=1e-12, atol=1e-14)
    assert np.all(D == 0.0)


@pytest.mark.parametrize("kind, method, extra, band, tol", [
    ("io", "irid", {}, (30.0, 300.0), 0.025),
    ("fo", "oustaloup", {}, (1.0, 100.0), 0.035),
    ("ifo", "oustaloup", {}, (1.0, 100.0), 0.035),
    ("ifo", "irid", {}, (100.0, 1000.0), 0.12),
    ("ifo", "oustaloup", {"realization": "integral"}, (3.0, 100.0), 0.05),
    ("ifo", "oustaloup", {"plant_order": 3, "observer_order": 3, "gamma": 0.9}, (1.0, 100.0), 0.05),
    ("ifo", "oustaloup", {"plant_order": 1, "observer_order": 2, "gamma": 0.4}, (1.0, 300.0), 0.05),
])
def test_discrete_observer_matches_the_continuous_law_in_band(kind, method, extra, band, tol):
    c = cfg(kind, method=method, **extra)
    obs = make_observer(c)
    w = np.geomspace(*band, 12)
    Hd, Hc = obs.freqresp(w), obs.continuous_freqresp(w)
    nz = np.abs(Hc) > 0
    rel = np.abs(Hd[nz] / Hc[nz] - 1.0)
    assert rel.max() <= tol, f"max relative error {rel.max():.4f} > {tol}"
    assert np.max(np.abs(obs.poles)) < 1.0  # discrete observer stable (Theorem th_IFO-ESO)


def test_step_estimate_update_use_the_composed_state_space():
    obs = make_observer(cfg())
    A, B, C, D = obs.ss
    rng = np.random.default_rng(3)
    x = np.zeros(A.shape[0])
    for _ in range(50):
        u, y = rng.standard_normal(2)
        z = obs.step(u, y)
        # the observer's own update vs this re-evaluation of (A, B, C, D): another grouping of the
        # same sums, rounding n eps sum |terms| (reduction_tol) on top of rtol 1e-12
        atol = max(1e-12, reduction_tol(x.size + 2, float(np.max(np.abs(C) @ np.abs(x) + np.abs(D) @ np.abs([u, y])))))
        np.testing.assert_allclose(z, C @ x + D @ [u, y], rtol=1e-12, atol=atol)
        x = A @ x + B @ [u, y]
    obs.reset()
    assert np.all(obs.x == 0)


# ------------------------------------------------------------------------------- loop Y/U0 vs the paper

def _loop_u0(kind: str, method: str, realization: str = "faithful"):
    """Discrete loop from u0 (the r^(top) feed-forward with kp = 0) to y with the ZOH plant eq_53_."""
    ctrl = ADRCController(ADRCConfig(eso=cfg(kind, method=method, realization=realization), kp=0.0))
    A, B, C, D = ctrl.linear_realization(feedforward=True)
    phi, gam = zoh_matrices(LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS))
    gb, cp = (gam * B0)[:, None], np.array([[1.0, 0.0]])
    By, Bf, Dy, Df = B[:, [1]], B[:, [-1]], D[:, [1]], D[:, [-1]]
    Acl = np.block([[phi + gb @ Dy @ cp, gb @ C], [By @ cp, A]])
    return Acl, np.vstack([gb @ Df, Bf]), np.hstack([cp, np.zeros((1, A.shape[0]))]), np.zeros((1, 1))


def P_ifo(w):
    """eq_57_ (b = b0)."""
    s, Sg = 1j * w, S(w, G)
    N1 = B0 * (s ** 2 * Sg + 3 * s ** 2 * WO + 3 * Sg * WO ** 2 + WO ** 3)
    D1 = (B0 * WO ** 2 * Sg * (-3 * s ** 2 + 3 * Sg ** 2 + Sg * WO)
          + A_O * B0 * s * Sg * (Sg ** 2 + 3 * Sg * WO + 3 * WO ** 2)
          + B0 * s ** 2 * Sg * (Sg ** 2 + 3 * Sg * WO + 3 * WO ** 2))
    return N1 / D1


def P_fo(w):
    """eq_60 (b = b0)."""
    s, Sg = 1j * w, S(w, G)
    return (Sg + WO) ** 3 / (s * (A_O + s) * (Sg + WO) ** 3 + (Sg ** 2 - s ** 2 - A_O * s) * WO ** 3)


@pytest.mark.parametrize("kind, method, band, tol", [
    ("ifo", "oustaloup", (1.0, 150.0), 0.04),
    ("ifo", "irid", (80.0, 150.0), 0.08),
    ("fo", "oustaloup", (1.0, 300.0), 0.04),
])
def test_discrete_loop_reproduces_the_paper_y_over_u0(kind, method, band, tol):
    w = np.geomspace(*band, 15)
    ss = _loop_u0(kind, method)
    H = ss_freqresp(ss, w, TS)[0, 0]
    P = P_ifo(w) if kind == "ifo" else P_fo(w)
    rel = np.abs(H / P - 1.0)
    assert rel.max() <= tol, f"max relative error {rel.max():.4f} > {tol}"


@pytest.mark.parametrize("method", ["irid", "oustaloup"])
@pytest.mark.parametrize("realization", ["faithful", "integral"])
def test_ifo_closed_loop_is_discrete_stable(method, realization):
    """Section V: IFO-ESO + P law (K_fp = 356) + ZOH plant, eigenvalues of the composed discrete loop."""
    ctrl = ADRCController(ADRCConfig(eso=cfg("ifo", method=method, realization=realization), kp=356.0))
    A, B, C, D = ctrl.linear_realization()
    phi, gam = zoh_matrices(LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS))
    gb, cp = (gam * B0)[:, None], np.array([[1.0, 0.0]])
    Acl = np.block([[phi + gb @ D[:, [1]] @ cp, gb @ C], [B[:, [1]] @ cp, A]])
    # a stability margin (1 - rho ~ 2e-3), not a comparison; rounding (spectral_radius_tol) is < 1e-9
    assert np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0 - max(1e-6, spectral_radius_tol(Acl))


# ------------------------------------------------------------------------------- rejected alternatives

def _ifo_variant(variant: str, closed: bool, method: str = "irid"):
    """Section V IFO-ESO + plant with row 2 realized as ``variant``; ``closed``: u from eq_8_ with
    u0 the input, else u an external input (as when u is limited). Returns A of the composition."""
    c = cfg(method=method)
    b1, b2, b3 = c.betas
    integ = fractional_ss(c, -G)
    row2 = {"z3": 1.0, "y": b2, "z1": -b2, "u": B0, "q": 1.0}
    ss2 = {"chosen": integ, "row_n_strictly_proper": delay_feedthrough(integ),
           "all_strictly_proper": delay_feedthrough(integ)}[variant]
    ss13 = delay_feedthrough(integ) if variant == "all_strictly_proper" else integ
    net = LinearNetwork(("v",))
    net.add("r1", ss13, [{"z2": 1.0, "y": b1, "z1": -b1}], ["z1"])
    net.add("r2", ss2, [row2], ["z2"])
    net.add("r3", ss13, [{"y": b3, "z1": -b3}], ["z3"])
    net.add("dg", fractional_ss(c, G), [{"z2": 1.0}], ["qg"])
    net.add("dc", fractional_ss(c, c.chi), [{"z2": 1.0}], ["qc"])
    static = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1))
    net.add("qsum", static, [{"qg": 1.0, "qc": -1.0}], ["q"])
    law = {"v": 1 / B0, "z3": -1 / B0, "q": -1 / B0} if closed else {"v": 1.0}
    net.add("law", static, [law], ["u"])
    phi, gam = zoh_matrices(LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS))
    net.add("plant", (phi, (gam * B0)[:, None], np.array([[1.0, 0.0]]), np.zeros((1, 1))), [{"u": 1.0}], ["y"])
    return net.compose([{"y": 1.0}])[0]


def test_strictly_proper_alternatives_fail_and_the_chosen_realization_does_not():
    """Documented in ifoadrc_core.observers: making row n strictly proper (so that u[k] could not
    reach the estimates of sample k) makes the observer with an independent u unstable (|z| ~ 239),
    and making every row strictly proper destabilizes the closed loop (|z| ~ 2.1)."""
    loops = {(v, c): _ifo_variant(v, c) for v in ("chosen", "row_n_strictly_proper", "all_strictly_proper")
             for c in (False, True)}
    rho = {key: np.max(np.abs(np.linalg.eigvals(a))) for key, a in loops.items()}
    # the plant integrator is an eigenvalue at exactly 1, computed to within kappa eps ||A_bal||
    assert all(rho["chosen", c] <= 1.0 + spectral_radius_tol(loops["chosen", c]) for c in (False, True))
    assert rho["row_n_strictly_proper", False] > 10.0
    assert rho["all_strictly_proper", True] > 1.5
