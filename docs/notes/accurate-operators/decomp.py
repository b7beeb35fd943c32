"""Decomposition table (K = 1 and max over K): truth -> linear discrete loop -> PMSM servo variants."""
import json
T = {(r["algorithm"], r["gain_scale"]): r for r in json.load(open("truth6.json"))["rows"]}
S = [json.loads(l) for l in open("sat6.jsonl")]
L = [json.loads(l) for l in open("lin6.jsonl")]
def lin(alg, meth, N, real, opts, K):
    for r in L:
        if r["alg"] == alg and r["K"] == K and (alg == "io" or (r["method"] == meth and r["order"] == N and r["realization"] == real and r["opts"] == opts)):
            return r
cfgs = []
for r in S:
    c = (r["alg"], r["method"], r["order"], r["realization"], json.dumps(r["opts"]))
    if c not in cfgs: cfgs.append(c)
modes = ["ideal, 1e4 A", "ideal, 6.36 A", "PI, 100 A", "PI, 6.36 A"]
print("| alg | s^r | truth os K=1 (%) | linear discrete (ZOH eq_45, no limit) | PMSM, ideal i-loop, no limit | ideal i-loop, 6.36 A | PI i-loop, 100 A | PI i-loop, 6.36 A (shipped) | max i_q* (A), no limit |")
print("|:---|:---|---:|---:|---:|---:|---:|---:|---:|")
for alg, meth, N, real, opts in cfgs:
    o = json.loads(opts) if opts != "null" else None
    K = 1.0
    tr = T[(alg, K)]["overshoot_pct"]
    lr = lin(alg, meth, N, real, None, K) if alg == "io" else lin(alg, meth, N, real, {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in (o or {}).items()} or {"window": 200}, K)
    cells = [f"{lr['overshoot_pct'] - tr:+.2f}" if lr else "-"]
    iq = None
    for m in modes:
        r = next(x for x in S if (x["alg"], x["method"], x["order"], x["realization"], json.dumps(x["opts"])) == (alg, meth, N, real, opts) and x["mode"] == m and x["K"] == K)
        cells.append(f"{r['overshoot_pct'] - tr:+.2f}")
        if m == "ideal, 1e4 A": iq = r["max_iq_A"]
    name = "ZOH (IO-ESO)" if alg == "io" else f"{meth}-{N} {real} {'' if not o else o}"
    print(f"| {alg} | {name} | {tr:.2f} | " + " | ".join(cells) + f" | {iq:.1f} |")
