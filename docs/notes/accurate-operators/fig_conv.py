import json, sys
import matplotlib; matplotlib.use("Agg")
import matplotlib.pyplot as plt
fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True)
for col, (src, title, floor) in enumerate((("conv6.jsonl.summary.json", "Section VI servo (PI current loop)", 0.36),
                                           ("lin6.jsonl.summary.json", "Section VI linear discrete loop (ZOH eq_45)", 0.30),
                                           ("lin5.jsonl.summary.json", "Section V LTI loop", 0.71))):
    S = json.load(open(src))
    series = {}
    for k, v in S.items():
        m, on, real, N, alg = k.split("|")
        if v is None or v["rho"] >= 1.0: continue
        series.setdefault((m, on, real, alg), []).append((int(N), v))
    for row, q in enumerate(("d_os1", "d_sse1")):
        ax = axes[row, col]
        for (m, on, real, alg), pts in sorted(series.items()):
            pts.sort()
            ls = "-" if real == "integral" else "--"
            ax.plot([p[0] for p in pts], [abs(p[1][q]) for p in pts], ls, marker="o" if alg == "ifo" else "s", ms=3,
                    label=f"{alg} {m} {on} {real}")
        ax.set_yscale("log"); ax.grid(True, which="both", alpha=0.3); ax.set_ylim((1e-2, 60) if q == "d_os1" else (1e-6, 0.5))
        if q == "d_os1":
            ax.axhline(floor, color="k", lw=1); ax.axhline(1.5, color="r", lw=1)
            ax.set_title(title + "\n|overshoot - truth| (pp), K = 1 (black: IO floor, red: 1.5 pp)", fontsize=9)
        else:
            ax.axhline(0.003, color="r", lw=1); ax.set_title("|sse - truth's sse|, K = 1 (red: 0.003)", fontsize=9)
        ax.set_xlabel("order N")
axes[0, 0].legend(fontsize=5, ncol=2)
fig.tight_layout(); fig.savefig("convergence.png", dpi=110)
