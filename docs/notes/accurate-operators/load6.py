"""Load-torque step (0.3 N m at 0.4 s, K = 1): candidate vs IRID-5 faithful (as reports/section6.load_rejection)."""
import json
from common import *
out = {}
for name, alg, meth, N, real, opts in (("IO", "io", None, None, None, None),
                                       ("FO oustaloup-7 [1e-2,1e4] integral", "fo", "oustaloup", 7, "integral", {"band": (1e-2, 1e4)}),
                                       ("IFO oustaloup-7 [1e-2,1e4] integral", "ifo", "oustaloup", 7, "integral", {"band": (1e-2, 1e4)}),
                                       ("IFO IRID-5 faithful", "ifo", "irid", 5, "faithful", {})):
    c = adrc6(alg, 1.0, meth or "irid", N or 5, real or "faithful", opts)
    tr = run6(c, alg, 1.0, duration=0.8, load=Step(0.4, 0.0, 0.3))
    t, n = tr.t_s, tr.speed_rpm
    pre = float(np.mean(n[(t >= 0.35) & (t < 0.4)])); after = t >= 0.4
    d = dict(speed_before_rpm=pre, dip_rpm=pre - float(np.min(n[after])), final_shift_rpm=float(np.mean(n[-320:]) - pre),
             final_rpm=float(np.mean(n[-320:])))
    out[name] = d; print(name, {k: round(v, 2) for k, v in d.items()}, flush=True)
json.dump(out, open("load6.json", "w"), indent=1)
