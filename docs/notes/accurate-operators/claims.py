"""Q4: the paper's Section VI claims on the truth, the candidate default and IRID-5 (servo runs of conv6.jsonl)."""
import json, sys
T = json.load(open("truth6.json"))
truth = {(r["algorithm"], r["gain_scale"]): r for r in T["rows"]}
rows = [json.loads(l) for l in open("conv6.jsonl")] + [json.loads(l) for l in open("conv6b.jsonl")]
KS = (0.6, 1.0, 1.4)


def pick(method, opts, order, real):
    out = {}
    for r in rows:
        if r["alg"] == "io":
            out[("io", r["K"])] = r
        elif r.get("method") == method and r.get("opts") == opts and r.get("order") == order and r.get("realization") == real:
            out[(r["alg"], r["K"])] = r
    return out


RUNS = {"continuous truth": truth,
        "candidate: oustaloup N=7 [1e-2,1e4] integral": pick("oustaloup", {"band": [0.01, 10000.0]}, 7, "integral"),
        "oustaloup N=6 [1e-2,1e4] integral": pick("oustaloup", {"band": [0.01, 10000.0]}, 6, "integral"),
        "oustaloup N=12 [1e-3,2e4] integral": pick("oustaloup", {"band": [0.001, 20000.0]}, 12, "integral"),
        "paper: IRID-5 (w200) faithful": pick("irid", {"window": 200}, 5, "faithful"),
        "IRID-5 (w200) integral (README)": pick("irid", {"window": 200}, 5, "integral")}
print("| Claim | Run | Holds | Numbers |\n|:---|:---|:---|:---|")
summary = {}
for name, d in RUNS.items():
    g = lambda a, K, k: d[(a, K)][k]
    os1 = {a: g(a, 1.0, "overshoot_pct") for a in ("io", "fo", "ifo")}
    ts = {a: g(a, 1.0, "settling_time_s") for a in ("io", "fo", "ifo")}
    ts5 = {a: g(a, 1.0, "settling_time_5pct_s") for a in ("io", "fo", "ifo")}
    fl = {a: max(g(a, K, "peak") for K in KS) - min(g(a, K, "peak") for K in KS) for a in ("io", "fo", "ifo")}
    c1 = os1["ifo"] < min(os1["io"], os1["fo"])
    f = lambda v: "never" if v is None else f"{v:.3f} s"
    c2 = ts["ifo"] is not None and all(ts[a] is None or ts["ifo"] < ts[a] for a in ("io", "fo"))
    c2b = ts5["ifo"] is not None and all(ts5[a] is None or ts5["ifo"] < ts5[a] for a in ("io", "fo"))
    c3 = fl["ifo"] < min(fl["io"], fl["fo"])
    print(f"| IFO smaller overshoot than FO and IO (K=1) | {name} | {'yes' if c1 else '**no**'} | IO {os1['io']:.2f} %, FO {os1['fo']:.2f} %, IFO {os1['ifo']:.2f} % (IFO-IO {os1['ifo'] - os1['io']:+.2f} pp) |")
    print(f"| IFO settles fastest, 2 % (K=1) | {name} | {'yes' if c2 else '**no**'} | IO {f(ts['io'])}, FO {f(ts['fo'])}, IFO {f(ts['ifo'])} |")
    print(f"| (5 % band) | {name} | {'yes' if c2b else '**no**'} | IO {f(ts5['io'])}, FO {f(ts5['fo'])}, IFO {f(ts5['ifo'])} |")
    print(f"| IFO smallest overshoot fluctuation over K | {name} | {'yes' if c3 else '**no**'} | IO {fl['io']:.4f}, FO {fl['fo']:.4f}, IFO {fl['ifo']:.4f} |")
    summary[name] = dict(os1=os1, ts=ts, ts5=ts5, fl=fl, c1=c1, c2=c2, c2b=c2b, c3=c3)
json.dump(summary, open("claims.json", "w"), indent=1, default=float)
