import json, sys
T = json.load(open(sys.argv[1]))
print("| Algorithm | K | Overshoot (%) | Settling 2% (s) | Settling 5% (s) | Rise 10-90% (s) | Peak | SS error (0.6 s record) |")
print("|:---|---:|---:|---:|---:|---:|---:|---:|")
for r in T["rows"]:
    f = lambda x, p: "never" if x is None else f"{x:.{p}f}"
    print(f"| {r['algorithm']} | {r['gain_scale']:.1f} | {r['overshoot_pct']:.2f} | {f(r['settling_time_s'], 4)} | {f(r['settling_time_5pct_s'], 4)} | "
          f"{f(r['rise_time_s'], 4)} | {r['peak']:.4f} | {r['steady_state_error']:.3g} |")
print()
print("Overshoot fluctuation (max M_K - min M_K): " + ", ".join(f"{a.upper()} {v:.4f}" for a, v in T["fluctuation"].items()))
