"""Compiled kernels (issue 15 item 2) against the former pure-Python engine (``engine="python" | "numpy"``,
``controllers/_reference``): the same closed-loop traces within a bound derived from each realization.

Why not bit for bit: the compiled ``adrc_sample`` sums each row of ``x <- A x + B e`` left to right;
the reference's numpy kernel (K > 8: every FO/IFO controller) runs one fused BLAS product over the
deferred buffer (``[x_{k-1}; u; r; y] -> [x_k; c x_k]``, another order and ``c A`` precomputed), so
each sample differs by rounding. (The IO reference is straight-line Python in the compiled order:
there the traces are equal bit for bit, tested below.)

The bound, to first order in the rounding: a sample of the controller commits at most
``delta_x,i = n eps (sum_j |A_ij x_j| + sum_j |B_ij e_j|)`` (``tolerances.reduction_tol``, two orders
of n = K + 3 terms) in each state and ``delta_u = n eps (sum |c_j x_j| + |d_r r| + |d_y y|)`` in u.
Injected into the linear closed loop (controller realization + exact ZOH plant), an injection at
sample k reaches a signal s at k' > k through ``C_s Acl^(k'-k-1) E``, so over an N-sample run

    |s_a - s_b| <= sum_{k < N} |C_s Acl^k E| delta_max        (the N-sample l1 gain times the worst injection)

Both factors are the conditioning of the realization: the composed matrices have entries up to
5e4 (IRID) and 1.7e9 (Oustaloup, integral realization: B), nearly cancelling, so the per-sample
rounding is large in absolute terms, and the loop amplifies it; a fixed 1e-12 would be wrong. The
tests compare max|a - b| / max|b| per signal with 10x that bound over max|b| (both runs err, plus
the linearization). Measured on these cases: 3e-15..1.5e-10 relative against bounds of
1.4e-10..3.5e-7 (u, y, z1, f_hat). The limiter is 1-Lipschitz, so saturation only shrinks the
propagation; a limiter decision may differ only where the other run's u lies within the bound of
the limit (checked; none differed in these runs).
"""
import numpy as np
import pytest

from ifoadrc_core.controllers import ADRCConfig, ADRCController, pd_gains
from ifoadrc_core.observers import ESOConfig
from ifoadrc_core.plants import LTIPlant, LTIPlantParams, zoh_matrices
from tolerances import reduction_tol

TS = 1.0 / 8000.0
A_O, B0, WO, G = 26.08, 383.635, 700.0, 0.75
N = 1200  # 0.15 s: step, parameter change (replay), limits, disturbance, noise
U_LIM = 4.0


def config(kind: str, method: str, realization: str, **kw) -> ADRCConfig:
    eso = ESOConfig(kind=kind, b0=B0, ts_s=TS, omega_o_rad_s=WO, gamma=None if kind == "io" else G,
                    method=method, order=None if method == "gl" else 7,
                    fractional_options=(("memory", 48),) if method == "gl" else (),
                    realization="faithful" if kind == "io" else realization)
    if kind == "io":
        kp, kd = pd_gains(1559.83, 0.0199)
        return ADRCConfig(eso=eso, kp=kp, kd=kd, u_min=-U_LIM, u_max=U_LIM, **kw)
    return ADRCConfig(eso=eso, kp=356.0, u_min=-U_LIM, u_max=U_LIM, **kw)


def run(cfg: ADRCConfig, engine: str) -> dict[str, np.ndarray]:
    """Section V loop: unit step, +20 % kp and omega_o 700 -> 800 rad/s at N/4 (bumpless, history
    replay), step disturbance at N/2, measurement noise; records u, y, f_hat, z1 and |terms|."""
    ctrl = ADRCController(cfg, engine=engine)
    plant = LTIPlant(LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS))
    noise = np.random.default_rng(3).normal(0.0, 1e-5, N)
    out = {k: np.zeros(N) for k in ("u", "y", "f_hat", "z1")}
    xs = np.zeros((N, ctrl._K))
    for k in range(N):
        if k == N // 4:
            ctrl.reconfigure(kp=cfg.kp * 1.2, omega_o_rad_s=800.0)
        y = plant.output + noise[k]
        xs[k] = ctrl.state
        u = ctrl.step(1.0, y)
        z1, f_hat, _, _ = ctrl.signals()
        out["u"][k], out["y"][k], out["f_hat"][k], out["z1"][k] = u, y, f_hat, z1
        plant.step(u, 0.3 * B0 if k >= N // 2 else 0.0)
    out["x"] = xs
    out["ctrl"] = ctrl
    return out


def injection_bounds(ctrl: ADRCController, ref: dict, plant: LTIPlantParams | None = None,
                     terms: tuple | None = None) -> dict[str, float]:
    """First-order bound of |s_compiled - s_reference| per signal (module docstring), for the
    controller after the change (the larger gains: the worse conditioning of the two).

    ``terms``: the magnitudes ``(|A|, |B|, |c|, |d|)`` of the terms each sample sums (default the
    composed matrices; the structured kernel's are :func:`structured_terms`); ``plant``: the loop's
    plant (default the Section V one). The run length is that of ``ref``."""
    real = ctrl._real
    A, B, c, d = real.A, real.B[:, :3], real.c_u, real.d_u[:2]
    tA, tB, tc, td = terms or (np.abs(A), np.abs(B), np.abs(c), np.abs(d))
    K = A.shape[0]
    plant = plant or LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS)
    phi, gam = zoh_matrices(plant)
    bp = plant.b
    m = phi.shape[0]
    n = len(ref["u"])
    # worst per-sample rounding injected into x (K) and into u (1), from the reference run
    e = np.column_stack([np.ones(n), ref["y"], ref["u"]])
    xs = ref["x"]
    dx = reduction_tol(K + 3, 1.0) * np.max(np.abs(xs) @ tA.T + np.abs(e) @ tB.T, axis=0)
    du = reduction_tol(K + 2, 1.0) * np.max(np.abs(xs) @ tc + np.abs(e[:, :2]) @ td)
    # closed loop z = [xp; xc], u = c xc + d_y xp_0 (+ d_r r) + delta_u
    Cu = np.concatenate([[d[1]], np.zeros(m - 1), c])
    Acl = np.zeros((m + K, m + K))
    Acl[:m, :m] = phi
    Acl[:m] += bp * np.outer(gam, Cu)
    Acl[m:, m:] = A
    Acl[m:, 0] += B[:, 1]
    Acl[m:] += np.outer(B[:, 2], Cu)
    E = np.zeros((m + K, K + 1))
    E[m:, :K] = np.eye(K)
    E[:m, K] = bp * gam
    E[m:, K] = B[:, 2]
    est = real.est  # rows [z_1..z_{n+1}, q, u0] over the record [x, u, r, y, dr]
    rows = {"y": np.concatenate([[1.0], np.zeros(m - 1 + K)]), "u": Cu}
    for name, i in (("z1", 0), ("f_hat", est.shape[0] - 3)):
        rows[name] = np.concatenate([[est[i, K + 2]], np.zeros(m - 1), est[i, :K]]) + est[i, K] * Cu
    direct = {"y": 0.0, "u": 1.0, "z1": est[0, K], "f_hat": est[-3, K]}
    delta = np.concatenate([dx, [du]])
    R = np.array(list(rows.values()))  # signal rows times Acl^k, k = 0..N-1
    gain = np.zeros((len(rows), K + 1))
    for _ in range(n):
        gain += np.abs(R @ E)
        R = R @ Acl
    gains = dict(zip(rows, gain))
    out = {s: float(gains[s] @ delta + direct[s] * du) for s in rows}
    out["rho"] = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    return out


CASES = [("io", "irid", "faithful")] + [(k, meth, rz) for k in ("fo", "ifo") for meth in ("irid", "oustaloup", "gl")
                                         for rz in ("faithful", "integral")]


@pytest.mark.parametrize("kind,method,realization", CASES)
def test_compiled_traces_equal_the_python_engine(kind, method, realization):
    cfg = config(kind, method, realization)
    a = run(cfg, "compiled")
    b = run(cfg, "auto")
    assert a["ctrl"].engine == "compiled" and b["ctrl"].engine in ("python", "numpy")
    if kind == "io":  # same operations in the same order: the same bits
        for s in ("u", "y", "f_hat", "z1"):
            np.testing.assert_array_equal(a[s], b[s])
        return
    bound = injection_bounds(a["ctrl"], b)
    # the N-sample bound holds for any loop that stays linear; it is informative where the loop's modes
    # grow < 10x over the run. IFO with a 48-tap GL, faithful: the linear loop is unstable (rho 1.019,
    # the run is a limit cycle on the limiter), so only the limiter decisions are compared there
    linear = bound["rho"] ** N < 10.0
    assert linear or (kind, method, realization) == ("ifo", "gl", "faithful")
    for s in ("u", "y", "f_hat", "z1") if linear else ():
        rel = np.max(np.abs(a[s] - b[s])) / np.max(np.abs(b[s]))
        rel_bound = 10.0 * bound[s] / np.max(np.abs(b[s]))  # C = 10: both runs err, plus the linearization
        assert rel <= rel_bound, f"{s}: {rel:.3g} > bound {rel_bound:.3g}"
        assert rel_bound < 1e-5  # the bound itself is far below any real difference of the laws
    # limiter decisions: equal except where the other run is within rounding of the limit
    sat_a, sat_b = np.abs(a["u"]) >= U_LIM, np.abs(b["u"]) >= U_LIM
    assert sat_b.any()  # the scenario exercises the limits
    differ = np.flatnonzero(sat_a != sat_b)
    assert differ.size == 0 if not linear else np.all(np.abs(np.abs(b["u"][differ]) - U_LIM) <= 10.0 * bound["u"])


def test_compiled_lti_batch_equals_single_runs():
    """The dense kernel's compiled parallel loop over mixed scenarios (IO K=5 and IFO K=45 padded into
    one array) equals ADRCController + LTIPlant run one by one, bit for bit (the same kernels)."""
    from ifoadrc_core.simulation._compiled_batch import run_lti_batch

    cfgs = [config("io", "irid", "faithful"), config("ifo", "oustaloup", "integral"),
            config("fo", "irid", "faithful").replace(kp=300.0)]
    params = [LTIPlantParams(a=(0.0, A_O * f), b=B0 * g, ts_s=TS) for f, g in ((1.0, 1.0), (1.5, 0.9), (0.7, 1.0))]
    n = 400
    dist = np.where(np.arange(n) >= n // 2, 0.3 * B0, 0.0)
    Y, U = run_lti_batch(cfgs, params, n, 1.0, dist, kernel="dense")
    for s, (cfg, p) in enumerate(zip(cfgs, params)):
        ctrl, plant = ADRCController(cfg), LTIPlant(p)
        for k in range(n):
            y = plant.output
            u = ctrl.step(1.0, y)
            assert (Y[s, k], U[s, k]) == (y, u), (s, k)
            plant.step(u, dist[k])


def structured_terms(cfg: ADRCConfig) -> tuple:
    """``(|A|, |B|, |c|, |d|)`` of the structured batch kernel (``controllers._structured``): the
    magnitudes of the terms it sums per sample, in the composed controller's state coordinates (its
    filters step the same states: ``_structured._cascade``). Its sample multiplies out as
    ``x' = Ab x + Bb v``, ``v = M w + N e``, ``w = G Cb x + H e``, ``u = loop (P_w w + Q e)``; with
    every factor in absolute value, and each filter realized from |coefficients| (TDF-II computes
    ``s1' = b1 x - a1 (b0 x + s1) + s2``: the input enters with |b1| + |a1 b0|, not |b1 - a1 b0|):

        tA = |Ab| + |Bb| |M| |G| |Cb|,  tB = |Bb| (|M| |H| + |N|),  tc = |loop| |P_w| |G| |Cb|, ...

    ``|A| <= tA`` entrywise; the ratio is the cancellation (conditioning) of the composition, which
    the dense kernel's rounding does not see and the structured one's does."""
    from scipy.linalg import block_diag

    from ifoadrc_core.controllers._adrc import realization_of
    from ifoadrc_core.controllers._structured import _LOOP, pack_structured, structured_blocks
    from ifoadrc_core.fractional import FractionalFilter

    real = realization_of(cfg)
    so = real.open
    mats = [tuple(np.abs(a) for a in so.blocks[0])] if cfg.eso.kind == "io" else []  # the ZOH ESO: Phi, Gamma
    for f in structured_blocks(cfg)[0]:
        if f is not None:
            sos = np.abs(f.sos)
            sos[:, 4:] *= -1.0  # y + a1 y[-1] + ...: -|a_i| makes every product add
            fa = FractionalFilter(r=f.r, ts_s=f.ts_s, method=f.method, order=f.order, integer_order=0, sos=sos,
                                  gain=abs(f.gain), fir=None if f.fir is None else np.abs(f.fir))
            mats.append(tuple(np.abs(a) for a in fa.ss))
    Ab, Bb, Cb, _ = (block_diag(*[mt[i] for mt in mats]) for i in range(4))
    G, H = so.output_gains()
    aG, aH, aM, aN = np.abs(G), np.abs(H), np.abs(so.M), np.abs(so.N)
    loop = abs(pack_structured(cfg, real)[_LOOP])
    law_w, law_e = np.abs(so.P[0]), np.abs(so.Q[0])  # u_cmd = P_w w + Q e (inputs [r, y, u, dr])
    tA = Ab + Bb @ aM @ aG @ Cb
    tB = (Bb @ (aM @ aH + aN))[:, :3]
    tc = loop * (law_w @ aG @ Cb)
    td = loop * (law_w @ aH + law_e)[:2]
    return tA, tB, tc, td


def reference_runs(cfgs, params, d: np.ndarray) -> list[dict]:
    """ADRCController + LTIPlant per scenario from rest (the composed realization), with the states."""
    out = []
    for cfg, p, ds in zip(cfgs, params, d):
        ctrl, plant = ADRCController(cfg), LTIPlant(p)
        n = ds.size
        ref = {"u": np.zeros(n), "y": np.zeros(n), "x": np.zeros((n, ctrl._K)), "ctrl": ctrl}
        for k in range(n):
            ref["x"][k] = ctrl.state
            ref["y"][k] = plant.output
            ref["u"][k] = ctrl.step(1.0, ref["y"][k])
            plant.step(ref["u"][k], ds[k])
        out.append(ref)
    return out


def structured_scenarios(kind: str, method: str, realization: str):
    """Three scenarios of one filter structure (different kp, omega_o and plants: one lane group), a
    step disturbance at N/2 plus input noise, limits +-U_LIM."""
    base = config(kind, method, realization)
    cfgs = [base, base.replace(kp=base.kp * 1.2, omega_o_rad_s=800.0), base.replace(kp=base.kp * 0.8)]
    params = [LTIPlantParams(a=(0.0, A_O * f), b=B0 * g, ts_s=TS) for f, g in ((1.0, 1.0), (1.5, 0.9), (0.7, 1.0))]
    rng = np.random.default_rng(7)
    d = np.where(np.arange(N) >= N // 2, 0.3 * B0, 0.0) + rng.normal(0.0, 1e-3 * B0, (3, N))
    return cfgs, params, d


@pytest.mark.parametrize("kind,method,realization", CASES)
def test_structured_batch_equals_the_composed_controller(kind, method, realization):
    """The structured batch kernel (the block diagram, another order of operations) equals
    ADRCController + LTIPlant per signal within 10x the first-order injection bound of its own term
    magnitudes (``structured_terms``: both kernels err, the structured one by more), the limiter
    decisions equal except within that bound of a limit (counted)."""
    from ifoadrc_core.simulation._compiled_batch import pack_lanes, run_lti_batch

    cfgs, params, d = structured_scenarios(kind, method, realization)
    assert len(pack_lanes(cfgs, params)) == 1  # one group: lanes with different gains share the filters
    Y, U = run_lti_batch(cfgs, params, N, 1.0, d)
    saturated = 0
    for s, ref in enumerate(reference_runs(cfgs, params, d)):
        bound = injection_bounds(ref["ctrl"], ref, params[s], structured_terms(cfgs[s]))
        linear = bound["rho"] ** N < 10.0
        assert linear or (kind, method, realization) == ("ifo", "gl", "faithful")
        sat_a, sat_b = np.abs(U[s]) >= U_LIM, np.abs(ref["u"]) >= U_LIM
        saturated += int(sat_b.sum())
        differ = np.flatnonzero(sat_a != sat_b)
        if not linear:  # an unstable linear loop (a limit cycle on the limiter): decisions only, as above
            assert differ.size == 0
            continue
        assert np.all(np.abs(np.abs(ref["u"][differ]) - U_LIM) <= 10.0 * bound["u"]), differ
        for name, a in (("y", Y[s]), ("u", U[s])):
            rel = np.max(np.abs(a - ref[name])) / np.max(np.abs(ref[name]))
            rel_bound = 10.0 * bound[name] / np.max(np.abs(ref[name]))
            assert rel <= rel_bound, f"scenario {s} {name}: {rel:.3g} > bound {rel_bound:.3g}"
            # Oustaloup with the integral realization: terms up to 2e10 (|Bb| |M| |H|) make 10x the bound
            # ~0.1 (measured 3e-10); the other cases run the same wiring under bounds <= 1e-3
            assert rel_bound < 1e-3 or (method, realization) == ("oustaloup", "integral")
    assert saturated  # the scenarios exercise the limits


def test_structured_batch_lanes_are_independent():
    """Grouping, lane width, padding and threads change nothing: a mixed batch (IO, FO, IFO: three
    groups) on two threads equals each scenario run alone, bit for bit."""
    from ifoadrc_core.simulation._compiled_batch import run_lti_batch

    cfgs, params, d = [], [], []
    for case in (("io", "irid", "faithful"), ("fo", "oustaloup", "integral"), ("ifo", "irid", "faithful")):
        c, p, dd = structured_scenarios(*case)
        cfgs += c
        params += p
        d.append(dd[:, :300])
    d = np.vstack(d)
    Y, U = run_lti_batch(cfgs, params, 300, 1.0, d, threads=2)
    for s in range(len(cfgs)):
        y1, u1 = run_lti_batch(cfgs[s:s + 1], params[s:s + 1], 300, 1.0, d[s:s + 1], threads=1)
        np.testing.assert_array_equal(Y[s], y1[0])
        np.testing.assert_array_equal(U[s], u1[0])


def test_compiled_lti_batch_refuses_bad_input_in_one_line():
    """Each refusal names the parameter, the value and the rule."""
    from ifoadrc_core.simulation._compiled_batch import run_lti_batch

    cfg, p = config("io", "irid", "faithful"), LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS)
    for kwargs, text in (({"kernel": "modal"}, "kernel='modal' is out of range"),
                         ({"n_samples": 0}, "n_samples=0 is out of range"),
                         ({"plants": [p, p]}, "plants of length 2 is out of range")):
        args = {"controllers": [cfg], "plants": [p], "n_samples": 10, **kwargs}
        with pytest.raises(ValueError, match=text) as err:
            run_lti_batch(**args)
        assert "\n" not in str(err.value)


def test_cache_dir_next_to_the_sources_else_user_cache_else_none(monkeypatch, tmp_path):
    """The kernel cache: in the package's __pycache__ when writable, else $XDG_CACHE_HOME/ifoadrc/numba
    (read-only install prefix), else no cache; NUMBA_CACHE_DIR wins; always under a hash of the kernel
    sources (numba would not see an edit of a kernel that another file's kernel calls)."""
    from pathlib import Path

    from ifoadrc_core import _jit

    pkg = Path(_jit.__file__).resolve().parent
    tag = _jit._sources_hash()
    writable = _jit._writable
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _jit.cache_dir() == str(pkg / "__pycache__" / "numba" / tag)
    monkeypatch.setattr(_jit, "_writable", lambda d: not Path(d).is_relative_to(pkg) and writable(d))
    assert _jit.cache_dir() == str(tmp_path / "xdg" / "ifoadrc" / "numba" / tag)
    assert (tmp_path / "xdg" / "ifoadrc" / "numba" / tag).is_dir()
    monkeypatch.setattr(_jit, "_writable", lambda d: False)
    assert _jit.cache_dir() is None
    monkeypatch.setattr(_jit, "_writable", writable)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "user"))
    assert _jit.cache_dir() == str(tmp_path / "user" / "ifoadrc" / tag)
