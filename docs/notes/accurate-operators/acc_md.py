import json
rows = json.load(open("accuracy5.json"))
keep = ["paper IRID-5 faithful", "IRID-5 integral", "IRID-7 faithful", "oustaloup-6 [1e-2,1e4] integral", "oustaloup-7 [1e-2,1e4] integral",
        "oustaloup-9 [1e-2,1e4] integral", "oustaloup-7 default band [1e-2,20106] integral", "oustaloup-9 default band [1e-2,20106] integral",
        "oustaloup-12 [1e-3,2e4] integral", "oustaloup-7 [1e-2,1e4] faithful", "irid-9 w3200 integral"]
print("| s^r realization | loop | operator | w_c (rad/s) | error at w_c: dB / deg | worst over [w_c/10, pi/(2 ts)] = [%.1f, 12566]: dB / deg (at rad/s) | worst over [w_c/10, 700]: dB / deg | DC gain (ideal: inf for s^-0.75, 0 for s^+r) |" % (41.84/10))
print("|:---|:---|:---|---:|---:|---:|---:|---:|")
for k in keep:
    for r in rows:
        if r.get("case") == k:
            dc = r["dc_gain"]
            dcs = "inf (pole z=1)" if dc > 1e7 else ("0 (zero z=1)" if dc < 1e-7 else f"{dc:.4g}")
            print(f"| {k} | {r['alg'].upper()} | {r['op']} | {r['w_c']:.2f} | {r['db_wc']:+.3f} / {r['deg_wc']:+.2f} | {r['worst_db']:.2f} (@{r['w_worst_db']:.0f}) / {r['worst_deg']:.1f} (@{r['w_worst_deg']:.0f}) | {r['worst_db_to_wo']:.2f} / {r['worst_deg_to_wo']:.2f} | {dcs} |")
