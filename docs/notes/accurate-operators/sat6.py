"""Decomposition of the servo-vs-truth distance at all K: current-loop / saturation / sampling.
Modes: PI current loop + 6.36 A (shipped), PI + 100 A, ideal current loop + 6.36 A, ideal + 1e4 A.
Usage: sat6.py  -> sat6.jsonl"""
import json, sys, time
from common import *
CFGS = [("io", None, None, None, None),
        ("fo", "irid", 5, "faithful", {}), ("ifo", "irid", 5, "faithful", {}),
        ("fo", "irid", 5, "integral", {}), ("ifo", "irid", 5, "integral", {}),
        ] + [(a, "oustaloup", N, "integral", {"band": band}) for band in ((1e-2, 1e4),) for N in (6, 7, 9)
             for a in ("fo", "ifo")]
if len(sys.argv) > 1:
    CFGS = [c for c in CFGS if sys.argv[1] in str(c)]
MODES = [("PI, 6.36 A", False, None), ("PI, 100 A", False, 100.0), ("ideal, 6.36 A", True, None), ("ideal, 1e4 A", True, 1e4)]
f = open("sat6.jsonl", "a")
for alg, meth, N, real, opts in CFGS:
    for mode, ideal, lim in MODES:
        for K in KS:
            t0 = time.time()
            c = adrc6(alg, K, meth or "irid", N or 5, real or "faithful", opts)
            tr = run6(c, alg, K, ideal=ideal, current_limit_A=lim)
            d = dict(alg=alg, method=meth, order=N, realization=real, opts=opts, mode=mode, K=K, **trace_metrics(tr))
            d["max_uq_V"] = float(np.nanmax(np.abs(tr.u_q_V))) if hasattr(tr, "u_q_V") else None
            f.write(json.dumps(d, default=float) + "\n"); f.flush()
            print(alg, meth, N, real, opts, mode, K, f"os {d['overshoot_pct']:.2f} ts {d['settling_time_s']} sse {d['steady_state_error']:.4f} "
                  f"iq {d['max_iq_A']:.2f} {time.time() - t0:.1f}s", flush=True)
