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


def injection_bounds(ctrl: ADRCController, ref: dict) -> dict[str, float]:
    """First-order bound of |s_compiled - s_reference| per signal (module docstring), for the
    controller after the change (the larger gains: the worse conditioning of the two)."""
    real = ctrl._real
    A, B, c, d = real.A, real.B[:, :3], real.c_u, real.d_u[:2]
    K = A.shape[0]
    phi, gam = zoh_matrices(LTIPlantParams(a=(0.0, A_O), b=B0, ts_s=TS))
    m = phi.shape[0]
    # worst per-sample rounding injected into x (K) and into u (1), from the reference run
    e = np.column_stack([np.ones(N), ref["y"], ref["u"]])
    xs = ref["x"]
    dx = reduction_tol(K + 3, 1.0) * np.max(np.abs(xs) @ np.abs(A).T + np.abs(e) @ np.abs(B).T, axis=0)
    du = reduction_tol(K + 2, 1.0) * np.max(np.abs(xs) @ np.abs(c) + np.abs(e[:, :2]) @ np.abs(d))
    # closed loop z = [xp; xc], u = c xc + d_y xp_0 (+ d_r r) + delta_u
    Cu = np.concatenate([[d[1]], np.zeros(m - 1), c])
    Acl = np.zeros((m + K, m + K))
    Acl[:m, :m] = phi
    Acl[:m] += B0 * np.outer(gam, Cu)
    Acl[m:, m:] = A
    Acl[m:, 0] += B[:, 1]
    Acl[m:] += np.outer(B[:, 2], Cu)
    E = np.zeros((m + K, K + 1))
    E[m:, :K] = np.eye(K)
    E[:m, K] = B0 * gam
    E[m:, K] = B[:, 2]
    est = real.est  # rows [z_1..z_{n+1}, q, u0] over the record [x, u, r, y, dr]
    rows = {"y": np.concatenate([[1.0], np.zeros(m - 1 + K)]), "u": Cu}
    for name, i in (("z1", 0), ("f_hat", est.shape[0] - 3)):
        rows[name] = np.concatenate([[est[i, K + 2]], np.zeros(m - 1), est[i, :K]]) + est[i, K] * Cu
    direct = {"y": 0.0, "u": 1.0, "z1": est[0, K], "f_hat": est[-3, K]}
    delta = np.concatenate([dx, [du]])
    R = np.array(list(rows.values()))  # signal rows times Acl^k, k = 0..N-1
    gain = np.zeros((len(rows), K + 1))
    for _ in range(N):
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
    """One compiled parallel loop over mixed scenarios (IO K=5 and IFO K=37 padded into one array)
    equals ADRCController + LTIPlant run one by one, bit for bit (the same kernels)."""
    from ifoadrc_core.simulation._compiled_batch import run_lti_batch

    cfgs = [config("io", "irid", "faithful"), config("ifo", "oustaloup", "integral"),
            config("fo", "irid", "faithful").replace(kp=300.0)]
    params = [LTIPlantParams(a=(0.0, A_O * f), b=B0 * g, ts_s=TS) for f, g in ((1.0, 1.0), (1.5, 0.9), (0.7, 1.0))]
    n = 400
    dist = np.where(np.arange(n) >= n // 2, 0.3 * B0, 0.0)
    Y, U = run_lti_batch(cfgs, params, n, 1.0, dist)
    for s, (cfg, p) in enumerate(zip(cfgs, params)):
        ctrl, plant = ADRCController(cfg), LTIPlant(p)
        for k in range(n):
            y = plant.output
            u = ctrl.step(1.0, y)
            assert (Y[s, k], U[s, k]) == (y, u), (s, k)
            plant.step(u, dist[k])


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
