"""Tables from truth6.json + conv6.jsonl (servo) / lin6.jsonl, lin5.jsonl (linear discrete loops).
Usage: analyze.py conv6.jsonl truth6.json [--k1]"""
import json, sys, math
from collections import defaultdict

src, truthf = sys.argv[1], sys.argv[2]
T = json.load(open(truthf))
truth = {(r["algorithm"], r["gain_scale"]): r for r in T["rows"]}
KS = sorted({k for _, k in truth})
tfl = T["fluctuation"]
rows = [json.loads(l) for l in open(src)]
io = {r["K"]: r for r in rows if r["alg"] == "io"}
groups = defaultdict(dict)
for r in rows:
    if r["alg"] == "io":
        continue
    opt = r["opts"]
    optname = ("w" + str(opt["window"])) if "window" in opt else ("[%g,%g]" % tuple(opt["band"])) + (" pw%g" % opt["prewarp_rad_s"] if "prewarp_rad_s" in opt else "")
    groups[(r["method"], optname, r["realization"], r["order"], r["alg"])][r["K"]] = r


def fmt_ts(x):
    return "never" if x is None else f"{x:.3f}"


def summarize(g, alg):
    if any("error" in g.get(K, {"error": 1}) for K in KS):
        e = next(g[K]["error"] for K in KS if K in g and "error" in g[K]) if any("error" in g.get(K, {}) for K in KS) else "missing"
        return None, e
    tr = {K: truth[(alg, K)] for K in KS}
    d_os = {K: g[K]["overshoot_pct"] - tr[K]["overshoot_pct"] for K in KS}
    d_sse = {K: g[K]["steady_state_error"] - tr[K]["steady_state_error"] for K in KS}
    never = sum(g[K]["settling_time_s"] is None for K in KS)
    ts1 = g[1.0]["settling_time_s"]
    d_ts = None if ts1 is None else ts1 - tr[1.0]["settling_time_s"]
    peaks = [g[K]["peak"] for K in KS]
    fl = max(peaks) - min(peaks)
    ia = all(abs(g[K]["dist_gain"]) < 1e-12 and abs(g[K]["one_minus_y_over_r"]) <= 1e-5 for K in KS)
    return dict(d_os1=d_os[1.0], d_os_max=max(abs(v) for v in d_os.values()), d_sse1=d_sse[1.0],
                d_sse_max=max(abs(v) for v in d_sse.values()), never=never, d_ts1=d_ts, fl=fl, d_fl=fl - tfl[alg],
                ia=ia, max_1yr=max(abs(g[K]["one_minus_y_over_r"]) for K in KS),
                max_dist=max(abs(g[K]["dist_gain"]) for K in KS), rho=max(g[K]["spectral_radius"] for K in KS),
                os1=g[1.0]["overshoot_pct"], sse1=g[1.0]["steady_state_error"], ts1=ts1,
                iq1=g[1.0].get("max_iq_A")), None


print(f"# source {src}\n")
print("IO floor (IO-ADRC, no fractional operator) vs truth:")
for K in KS:
    if K in io:
        print(f"  K={K}: overshoot {io[K]['overshoot_pct']:.2f} vs {truth[('io', K)]['overshoot_pct']:.2f} "
              f"(d {io[K]['overshoot_pct'] - truth[('io', K)]['overshoot_pct']:+.2f} pp); ts2 {fmt_ts(io[K]['settling_time_s'])} vs "
              f"{truth[('io', K)]['settling_time_s']:.3f}; sse {io[K]['steady_state_error']:.2e} vs {truth[('io', K)]['steady_state_error']:.2e}")
if all(K in io for K in KS):
    p = [io[K]["peak"] for K in KS]
    print(f"  fluctuation {max(p) - min(p):.4f} vs {tfl['io']:.4f}")
print()
hdr = ("| method | band/window | realization | N | alg | d overshoot K=1 (pp) | max abs d overshoot over K | d ts2 K=1 (s) | "
       "never (of 3) | fluct (d) | d sse K=1 | max abs d sse | integral action all K | max abs(1-y/r) | max abs(d->y) | max rho |")
print(hdr)
print("|" + "---|" * 16)
for key in sorted(groups, key=lambda k: (k[0], k[1], k[2], k[4], k[3])):
    method, optname, real, order, alg = key
    s, err = summarize(groups[key], alg)
    if s is None:
        print(f"| {method} | {optname} | {real} | {order} | {alg} | {err[:60]} |" + " |" * 10)
        continue
    dts = "never" if s["d_ts1"] is None else f"{s['d_ts1']:+.3f}"
    print(f"| {method} | {optname} | {real} | {order} | {alg} | {s['d_os1']:+.2f} | {s['d_os_max']:.2f} | {dts} | {s['never']} | "
          f"{s['fl']:.3f} ({s['d_fl']:+.3f}) | {s['d_sse1']:+.4f} | {s['d_sse_max']:.4f} | {'yes' if s['ia'] else 'no'} | "
          f"{s['max_1yr']:.1e} | {s['max_dist']:.1e} | {s['rho']:.7f} |")
json.dump({"|".join(map(str, k)): summarize(v, k[4])[0] for k, v in groups.items()}, open(src + ".summary.json", "w"), indent=0)
