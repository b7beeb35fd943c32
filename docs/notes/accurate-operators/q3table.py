import json
T = {(r["algorithm"], r["gain_scale"]): r for r in json.load(open("truth6.json"))["rows"]}
R = [json.loads(l) for l in open("conv6.jsonl")] + [json.loads(l) for l in open("conv6b.jsonl")]
C = [("oustaloup", {"band": [0.01, 10000.0]}, 6), ("oustaloup", {"band": [0.01, 10000.0]}, 7), ("oustaloup", {"band": [0.01, 10000.0]}, 9),
     ("oustaloup", {"band": [0.01, 20106.19298297468]}, 6), ("oustaloup", {"band": [0.01, 20106.19298297468]}, 7), ("oustaloup", {"band": [0.01, 20106.19298297468]}, 8),
     ("oustaloup", {"band": [0.001, 20000.0]}, 7), ("oustaloup", {"band": [0.001, 20000.0]}, 9), ("oustaloup", {"band": [0.001, 20000.0]}, 12)]
print("| config (integral realization) | alg | K | overshoot % (truth) | d pp | ts2 s (truth) | sse (truth) | d sse | 1 - y/r | d->y DC gain | spectral radius | pass |")
print("|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---|")
for m, o, N in C:
    for alg in ("fo", "ifo"):
        for K in (0.6, 1.0, 1.4):
            r = next((x for x in R if x["alg"] == alg and x["K"] == K and x.get("method") == m and x.get("opts") == o and x.get("order") == N and x.get("realization") == "integral"), None)
            t = T[(alg, K)]
            if r is None or "error" in r:
                print(f"| {m}-{N} {o['band']} | {alg} | {K} | {r and r.get('error')} |"); continue
            dos = r["overshoot_pct"] - t["overshoot_pct"]; dss = r["steady_state_error"] - t["steady_state_error"]
            ok = abs(r["one_minus_y_over_r"]) <= 1e-5 and abs(r["dist_gain"]) < 1e-12 and r["spectral_radius"] < 1 and (K != 1.0 or (abs(dos) <= 1.5 and abs(dss) <= 0.003))
            ts = r["settling_time_s"]
            print(f"| {m}-{N} [{o['band'][0]:g}, {o['band'][1]:g}] | {alg} | {K} | {r['overshoot_pct']:.2f} ({t['overshoot_pct']:.2f}) | {dos:+.2f} | "
                  f"{'never' if ts is None else f'{ts:.3f}'} ({t['settling_time_s']:.3f}) | {r['steady_state_error']:.4f} ({t['steady_state_error']:.4f}) | {dss:+.4f} | "
                  f"{r['one_minus_y_over_r']:.1e} | {r['dist_gain']:.1e} | {r['spectral_radius']:.7f} | {'yes' if ok else '**no**'} |")
