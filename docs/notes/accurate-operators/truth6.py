"""Q1: Section VI continuous truth by Laplace inversion + validation."""
import json, sys, time
import numpy as np
from scipy import signal
from common import *
from ifoadrc_core.analysis import invert_laplace, solve_loop_at

out = {"plant": {"num": NUM, "den": DEN, "b0": B0}, "rows": [], "validation": {}}
print("plant", NUM, DEN, "b0", B0)
runs = {}
for alg in ("io", "fo", "ifo"):
    for K in KS:
        t0 = time.time()
        t, y = truth_step(alg, K)
        runs[(alg, K)] = (t, y)
        m = metrics(t, y)
        out["rows"].append(dict(algorithm=alg, gain_scale=K, **m))
        print(alg, K, {k: (round(v, 5) if isinstance(v, float) else v) for k, v in m.items()}, f"{time.time()-t0:.1f}s")
fl = {a: max(r["peak"] for r in out["rows"] if r["algorithm"] == a) - min(r["peak"] for r in out["rows"] if r["algorithm"] == a)
      for a in ("io", "fo", "ifo")}
out["fluctuation"] = fl
print("fluctuation", fl)

# ---- validation 1: rational IO loop by hand as continuous state space, scipy.signal.step
def io_ss(K):
    a0, a1 = A_PLANT
    kp = K * KIP; kd = kp * KID
    b1, b2, b3 = 3 * 700.0, 3 * 700.0 ** 2, 700.0 ** 3
    # states x=[p1,p2,z1,z2,z3]; plant p1'=p2, p2'=-a0 p1 -a1 p2 + B u
    # ESO: z1'=z2+b1(y-z1), z2'=z3+b0 u+b2(y-z1), z3'=b3(y-z1); y=p1
    # u0 = kp(r-z1) - kd z1' ; u=(u0-z3)/b0
    # z1' = z2 + b1(p1 - z1)
    # u = [kp r - kp z1 - kd(z2 + b1 p1 - b1 z1) - z3]/b0
    cu = np.array([-kd * b1, 0.0, -kp + kd * b1, -kd, -1.0]) / B0
    du = kp / B0
    Am = np.zeros((5, 5)); Bm = np.zeros((5, 1))
    Am[0, 1] = 1
    Am[1, :] = np.array([-a0, -a1, 0, 0, 0]) + B * cu; Bm[1, 0] = B * du
    Am[2, :] = [b1, 0, -b1, 1, 0]
    Am[3, :] = np.array([b2, 0, -b2, 0, 1]) + B0 * cu; Bm[3, 0] = B0 * du
    Am[4, :] = [b3, 0, -b3, 0, 0]
    C = np.array([[1.0, 0, 0, 0, 0]])
    return Am, Bm, C, np.zeros((1, 1))
val = {}
for K in KS:
    t, y = runs[("io", K)]
    _, ys = signal.step(io_ss(K), T=t)
    m_ss = metrics(t, ys)
    val[f"io K={K}"] = dict(max_abs_diff=float(np.max(np.abs(y - ys))), overshoot_ss=m_ss["overshoot_pct"],
                            overshoot_inv=metrics(t, y)["overshoot_pct"], ts_ss=m_ss["settling_time_s"],
                            ts_inv=metrics(t, y)["settling_time_s"], sse_ss=m_ss["steady_state_error"],
                            sse_inv=metrics(t, y)["steady_state_error"])
    print("validate IO vs scipy.signal.step", K, val[f"io K={K}"])
# ---- validation 2: inversion settings (terms, a_T) for FO/IFO
for alg in ("fo", "ifo"):
    for K in (1.0,):
        t, y = runs[(alg, K)]
        lp = loop6(alg, K)
        F = lambda s: solve_loop_at(lp, s, mode="closed", refine=0).transfer("y", "r") / s
        for terms, aT in ((2 ** 17, 10.0), (2 ** 15, 7.0), (2 ** 15, 13.0)):
            t2, y2 = invert_laplace(F, 0.6, terms, aT)
            yi = np.interp(t, t2, y2)
            m2 = metrics(t2, y2)
            val[f"{alg} K={K} terms={terms} aT={aT}"] = dict(max_abs_diff=float(np.max(np.abs(yi - y)[t > 1e-3])),
                overshoot=m2["overshoot_pct"], ts=m2["settling_time_s"], sse=m2["steady_state_error"])
            print("validate", alg, terms, aT, val[f"{alg} K={K} terms={terms} aT={aT}"])
        # refine=3 (extended precision) vs refine=0
        F3 = lambda s: solve_loop_at(lp, s, mode="closed", refine=3).transfer("y", "r") / s
        t3, y3 = invert_laplace(F3, 0.6, 2 ** 15)
        val[f"{alg} K={K} refine=3"] = dict(max_abs_diff=float(np.max(np.abs(y3 - y))))
        print("validate refine3", alg, val[f"{alg} K={K} refine=3"])
# long-time behaviour of the exact loop: y at 0.6, 1, 2, 5 s (creep)
creep = {}
for alg in ("fo", "ifo"):
    t5, y5 = A.step_response(loop6(alg, 1.0), 5.0, 2 ** 16)
    creep[alg] = {f"y({tt}s)": float(np.interp(tt, t5, y5)) for tt in (0.3, 0.6, 1.0, 2.0, 4.9)}
    print("creep", alg, creep[alg])
out["creep"] = creep
out["validation"] = val
# continuous crossover/margins at u0 for K=1
marg = {}
for alg in ("io", "fo", "ifo"):
    mm = A.loop_margins(loop6(alg, 1.0))
    marg[alg] = dict(w_c=mm.omega_c_rad_s, pm=mm.phase_margin_deg, gm=mm.gain_margin)
    print("margins", alg, marg[alg])
out["margins_u0"] = marg
np.savez("truth6_traces.npz", **{f"{a}_{k}": np.vstack(runs[(a, k)]) for a, k in runs})
json.dump(out, open("truth6.json", "w"), indent=1, default=float)
