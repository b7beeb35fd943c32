"""Q5: accuracy of the s^r approximations used by the FO/IFO-ESO at the loop's crossover."""
import json, sys, math
import numpy as np
from ifoadrc_core.fractional import discretize
from common import TS, loop6
from ifoadrc_core import analysis as A

wc = {a: A.loop_margins(loop6(a, 1.0)).omega_c_rad_s for a in ("fo", "ifo")}
w_hi = math.pi / (2 * TS)


def resp(r, method, order, opts, w):
    return discretize(r, TS, method, order, **opts).freqresp(w)


def operators(method, order, opts, realization):
    """name -> function(w) of the discrete operators of the ESO (eso._integrator/_differentiator, D_chi)."""
    if realization == "integral":
        I = lambda w: resp(0.25, method, order, opts, w) * discretize(-1.0, TS, "irid", 7).freqresp(w)
        D = lambda w: resp(-0.25, method, order, opts, w) * discretize(1.0, TS, "irid", 7).freqresp(w)
    else:
        I = lambda w: resp(-0.75, method, order, opts, w)
        D = lambda w: resp(0.75, method, order, opts, w)
    X = lambda w: resp(1.25, method, order, opts, w)
    return {"s^-0.75 (I_gamma)": (-0.75, I), "s^0.75 (D_gamma)": (0.75, D), "s^1.25 (D_chi)": (1.25, X)}


def err(r, f, w):
    h = f(np.atleast_1d(w)); ideal = (1j * np.atleast_1d(w)) ** r
    q = h / ideal
    return 20 * np.log10(np.abs(q)), np.degrees(np.angle(q))


DEFB = (1e-2, 0.8 * math.pi / TS)
CASES = [("paper IRID-5 faithful", "irid", 5, {}, "faithful"),
         ("IRID-5 integral", "irid", 5, {}, "integral"),
         ("IRID-7 faithful", "irid", 7, {}, "faithful"),
         ] + [(f"oustaloup-{N} [1e-3,2e4] {real}", "oustaloup", N, {"band": (1e-3, 2e4)}, real)
              for N in (5, 7, 8, 9, 10, 12) for real in ("integral", "faithful")] + \
        [(f"oustaloup-{N} [1e-2,1e4] {real}", "oustaloup", N, {"band": (1e-2, 1e4)}, real)
         for N in (7, 9, 12) for real in ("integral",)] + \
        [(f"oustaloup-{N} default band [1e-2,20106] integral", "oustaloup", N, {"band": DEFB}, "integral") for N in (6, 7, 8, 9)] + \
        [("oustaloup-6 [1e-2,1e4] integral", "oustaloup", 6, {"band": (1e-2, 1e4)}, "integral"),
         ("oustaloup-7 [1e-2,1e4] faithful", "oustaloup", 7, {"band": (1e-2, 1e4)}, "faithful")] + \
        [(f"irid-{N} w{W} {real}", "irid", N, {"window": W}, real) for N in (5, 7, 9) for W in (800, 3200)
         for real in ("integral",)]
if len(sys.argv) > 1:
    CASES = [c for c in CASES if sys.argv[1] in c[0]]
rows = []
for name, method, order, opts, real in CASES:
    try:
        ops = operators(method, order, opts, real)
        for alg in ("fo", "ifo"):
            w0 = wc[alg]
            grid = np.geomspace(w0 / 10, w_hi, 2000)
            for oname, (r, f) in ops.items():
                if alg == "fo" and oname != "s^-0.75 (I_gamma)":
                    continue
                dbc, phc = err(r, f, w0)
                db, ph = err(r, f, grid)
                dc = complex(f(np.array([1e-9]))[0])
                g2 = np.geomspace(w0 / 10, 700.0, 1000)
                db2, ph2 = err(r, f, g2)
                rows.append(dict(case=name, alg=alg, op=oname, w_c=w0, db_wc=float(dbc[0]), deg_wc=float(phc[0]),
                                 worst_db=float(np.max(np.abs(db))), w_worst_db=float(grid[np.argmax(np.abs(db))]),
                                 worst_deg=float(np.max(np.abs(ph))), w_worst_deg=float(grid[np.argmax(np.abs(ph))]),
                                 dc_gain=abs(dc), worst_db_to_wo=float(np.max(np.abs(db2))), worst_deg_to_wo=float(np.max(np.abs(ph2)))))
    except Exception as exc:
        rows.append(dict(case=name, error=str(exc)[:200]))
for r in rows:
    if "error" in r:
        print(r); continue
    print(f"{r['case']:38s} {r['alg']:3s} {r['op']:18s} wc={r['w_c']:.2f} {r['db_wc']:+.3f} dB {r['deg_wc']:+.3f} deg | "
          f"worst {r['worst_db']:.3f} dB @{r['w_worst_db']:.0f} {r['worst_deg']:.3f} deg @{r['w_worst_deg']:.0f} | to 700: {r['worst_db_to_wo']:.3f} dB {r['worst_deg_to_wo']:.3f} deg | DC {r['dc_gain']:.4g}")
json.dump(rows, open("accuracy5.json" if len(sys.argv) == 1 else f"accuracy5_{sys.argv[1]}.json", "w"), indent=1)
