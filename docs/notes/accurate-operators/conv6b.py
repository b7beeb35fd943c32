"""Q2: convergence of the Section VI servo (PI current loop, 8 kHz) to the continuous truth.
Writes one JSON line per (config, alg, K) to conv6.jsonl (appends; skips done keys)."""
import json, sys, time, os, traceback
from common import *

CONFIGS = []
if os.environ.get("R12SET") == "b":
    CONFIGS = [("oustaloup", {"band": (1e-2, 20106.19298297468)}, N, "integral") for N in (5, 6, 7, 8, 9, 12)]
    CONFIGS += [("oustaloup", {"band": (1e-2, 1e4), "prewarp_rad_s": 42.0}, N, "integral") for N in (6, 7, 9)]
for order in (range(3, 13) if not os.environ.get("R12SET") else []):
    for real in ("faithful", "integral"):
        CONFIGS.append(("oustaloup", {"band": (1e-2, 1e4)}, order, real))
        CONFIGS.append(("oustaloup", {"band": (1e-3, 2e4)}, order, real))
        CONFIGS.append(("irid", {"window": 200}, order, real))
        CONFIGS.append(("irid", {"window": 800}, order, real))
        CONFIGS.append(("irid", {"window": 3200}, order, real))
only = sys.argv[1] if len(sys.argv) > 1 else None
fn = "conv6%s.jsonl" % os.environ.get("R12SET", "")
done = set()
if os.path.exists(fn):
    for line in open(fn):
        d = json.loads(line); done.add(d["key"])
f = open(fn, "a")
if "io" not in {k.split("|")[0] for k in done}:
    for K in KS:
        t0 = time.time()
        c = adrc6("io", K)
        tr = run6(c, "io", K)
        d = dict(key=f"io|{K}", alg="io", K=K, **trace_metrics(tr), **discrete_checks(c, "io", K), wall=time.time() - t0)
        f.write(json.dumps(d, default=float) + "\n"); f.flush()
for method, opts, order, real in CONFIGS:
    tag = f"{method}|{json.dumps(opts)}|{order}|{real}"
    if only and only not in tag:
        continue
    for alg in ("fo", "ifo"):
        for K in KS:
            key = f"{alg}|{K}|{tag}"
            if key in done:
                continue
            t0 = time.time()
            base = dict(key=key, alg=alg, K=K, method=method, opts=opts, order=order, realization=real)
            try:
                c = adrc6(alg, K, method, order, real, opts)
                dc = discrete_checks(c, alg, K)
                if dc["spectral_radius"] >= 1.0:
                    d = dict(base, error="unstable discrete loop", **dc)
                else:
                    tr = run6(c, alg, K)
                    d = dict(base, **trace_metrics(tr), **dc)
            except Exception as exc:
                d = dict(base, error=f"{type(exc).__name__}: {str(exc)[:300]}")
            d["wall"] = time.time() - t0
            f.write(json.dumps(d, default=float) + "\n"); f.flush()
            print(key, d.get("overshoot_pct"), d.get("steady_state_error"), d.get("error", ""), f"{d['wall']:.1f}s",
                  flush=True)
