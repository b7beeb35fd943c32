"""Compact pivot tables (rows: method/band/realization/alg; columns: order N) from analyze.py summaries.
Usage: pivot.py SRC.jsonl.summary.json QUANTITY [orders]"""
import json, sys
S = json.load(open(sys.argv[1]))
q = sys.argv[2]
orders = [int(x) for x in sys.argv[3].split(",")] if len(sys.argv) > 3 else list(range(3, 13))
src = sys.argv[1].replace(".summary.json", "")
raw = [json.loads(l) for l in open(src)]
unstable = set()
for r in raw:
    if r["alg"] != "io" and ("error" in r or r.get("spectral_radius", 0) >= 1.0):
        opt = r["opts"]
        on = ("w" + str(opt["window"])) if "window" in opt else ("[%g,%g]" % tuple(opt["band"]))
        unstable.add((r["method"], on, r["realization"], r["order"], r["alg"], "U" if r.get("spectral_radius", 0) >= 1.0 or "unstable" in r.get("error", "") else "E"))
rows = {}
for k, v in S.items():
    m, on, real, N, alg = k.split("|")
    rows.setdefault((m, on, real, alg), {})[int(N)] = v
print("| method | band / window | realization | alg | " + " | ".join(f"N={N}" for N in orders) + " |")
print("|:---|:---|:---|:---|" + "---:|" * len(orders))
for key in sorted(rows, key=lambda k: (k[0] != "oustaloup", k[1], k[2], k[3])):
    cells = []
    for N in orders:
        v = rows[key].get(N)
        flag = next((u[5] for u in unstable if u[:5] == key[:3] + (N, key[3])), None)
        if flag == "U":
            cells.append("unstable"); continue
        if v is None:
            cells.append("err" if flag else "-"); continue
        if q == "os":
            cells.append(f"{v['d_os1']:+.2f}")
        elif q == "osmax":
            cells.append(f"{v['d_os_max']:.2f}")
        elif q == "sse":
            cells.append(f"{v['d_sse1']:+.4f}")
        elif q == "ts":
            cells.append("never" if v["d_ts1"] is None else f"{v['d_ts1']:+.3f}")
        elif q == "fl":
            cells.append(f"{v['d_fl']:+.3f}")
        elif q == "ia":
            cells.append(("IA" if v["ia"] else "no") + f" {v['max_1yr']:.0e}/{v['max_dist']:.0e}")
        elif q == "ok":  # candidate criteria at K=1 + integral action for all K + stable
            ok = abs(v["d_os1"]) <= 1.5 and abs(v["d_sse1"]) <= 0.003 and v["ia"] and v["rho"] < 1
            cells.append("**PASS**" if ok else "fail")
    print(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | " + " | ".join(cells) + " |")
