"""Benchmark of ``ifoadrc sweep``: throughput locally and on a Dask LocalCluster. Prints, asserts nothing.

    .venv/bin/python bench/bench_sweep.py [--scenarios N] [--chunk C] [--full]

1. a Section VI sweep (PMSM servo, 1000 r/min step, 0.3 s, IO/FO/IFO over K x b/b0, paper
   discretization) of N scenarios (default 150) in chunks of C (default 25), best of
   ``--repeat`` interleaved rounds: scenarios per
   second of the plain vectorized batch engine (``simulation.run_batch(vectorize=True)`` per
   chunk: no eigenvalue check, metrics or files), of the sweep run locally with 1 and 2 worker
   processes, and of the sweep on a ``distributed.LocalCluster`` of two worker processes (TCP on
   localhost); each as a ratio to the plain batch in the same run;
2. the overhead per task: 40 tasks of one 20-tick Section V scenario each, (wall - compute) per
   task for every backend;
3. a 10,000-scenario sweep's wall time: measured with ``--full``, else extrapolated from the
   throughput of row 1 (said so in the output).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifoadrc_core.simulation import run_batch  # noqa: E402
from ifoadrc_core.sweeps import chunk_points, n_chunks, parse_sweep, run_sweep  # noqa: E402
from ifoadrc_core.sweeps._evaluate import _section6  # noqa: E402  (the scenarios the sweep builds)


def section6_spec(scenarios: int, chunk: int):
    """A Section VI grid of about ``scenarios`` runs (3 algorithms x K x b/b0)."""
    points = max(1, scenarios // 3)
    nk = max(1, int(round(points ** 0.5)))
    nb = max(1, -(-points // nk))
    ks = [0.6 + 2.4 * i / max(1, nk - 1) for i in range(nk)]
    bs = [0.5 + 1.5 * i / max(1, nb - 1) for i in range(nb)]
    return parse_sweep({"preset": "section6", "algorithms": ["io", "fo", "ifo"], "discretization": "paper",
                        "chunk_size": chunk, "run": {"duration_s": 0.3, "step": 1000.0},
                        "axes": {"gain_scale": {"values": ks}, "b_ratio": {"values": bs}}}, "bench",
                       max_scenarios=10**6)


def plain_batch(spec) -> float:
    """Wall time of the plain vectorized batch over the sweep's chunks (scenarios built as the sweep does)."""
    t0 = time.perf_counter()
    for c in range(n_chunks(spec)):
        scs = [_section6(spec, p)[0] for p in chunk_points(spec, c)]
        run_batch(scs, vectorize=True)
    return time.perf_counter() - t0


def timed_sweep(spec, **kw) -> tuple[float, float]:
    """(wall, compute) seconds of a sweep into a fresh directory."""
    with tempfile.TemporaryDirectory() as d:
        run = run_sweep(spec, d, progress=False, **kw)
    return run.wall_s, run.compute_s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=150)
    ap.add_argument("--chunk", type=int, default=25)
    ap.add_argument("--repeat", type=int, default=2, help="rounds over the engines; the best wall time counts")
    ap.add_argument("--full", action="store_true", help="also run the 10,000-scenario sweep (long)")
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    spec = section6_spec(args.scenarios, args.chunk)
    n = spec.scenarios
    print(f"# bench_sweep: {os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.2f}; Section VI sweep of "
          f"{n} scenarios (0.3 s, 4800 ticks each), chunks of {spec.chunk_size}\n")
    tiny = parse_sweep({"preset": "section5", "algorithms": ["io"], "chunk_size": 1,
                        "run": {"duration_s": 20 / 8000.0, "step": 1.0},
                        "axes": {"gain_scale": {"values": [0.5 + 0.05 * i for i in range(40)]}}}, "tiny")
    names = ("plain vectorized batch (run_batch per chunk, 1 process)", "sweep, local, 1 process",
             "sweep, local, 2 processes", "sweep, Dask LocalCluster, 2 worker processes (TCP)")
    onames = ("local, 1 process", "local, 2 processes", "Dask LocalCluster, 2 workers")
    best: dict[str, tuple[float, float]] = {}
    obest: dict[str, tuple[float, float]] = {}

    def keep(table, name, wall, comp):
        if name not in table or wall < table[name][0]:
            table[name] = (wall, comp)

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None, silence_logs=40) as cluster:
        addr = cluster.scheduler_address
        timed_sweep(tiny, scheduler=addr)  # warm-up: the workers import the project
        for _ in range(max(1, args.repeat)):  # interleaved rounds: a change of the machine's load hits every row
            t = plain_batch(spec)
            keep(best, names[0], t, t)
            keep(best, names[1], *timed_sweep(spec, processes=1))
            keep(best, names[2], *timed_sweep(spec, processes=2))
            keep(best, names[3], *timed_sweep(spec, scheduler=addr))
            keep(obest, onames[0], *timed_sweep(tiny, processes=1))
            keep(obest, onames[1], *timed_sweep(tiny, processes=2))
            keep(obest, onames[2], *timed_sweep(tiny, scheduler=addr))
    t_plain = best[names[0]][0]
    rows = [(name, *best[name]) for name in names]
    over = [(name, *obest[name]) for name in onames]
    print(f"Best of {max(1, args.repeat)} interleaved rounds. The sweep adds per scenario the eigenvalue check "
          "(controller realization, composition, eigenvalues), the metrics and the Parquet chunk.\n")
    print("| engine | wall s | scenarios/s | ratio to the plain batch |")
    print("|---|---|---|---|")
    for name, wall, _ in rows:
        print(f"| {name} | {wall:.2f} | {n / wall:.1f} | {t_plain / wall:.2f} |")
    print(f"\nOverhead per task ({tiny.scenarios} tasks of one 20-tick Section V run each): (wall - compute) / tasks, "
          "compute summed over workers\n")
    print("| backend | wall s | overhead per task ms |")
    print("|---|---|---|")
    for name, wall, comp in over:
        workers = 1 if "1 process" in name else 2
        print(f"| {name} | {wall:.2f} | {1000 * (wall - comp / workers) / tiny.scenarios:.1f} |")
    best = min(rows[1:], key=lambda r: r[1])
    if args.full:
        big = section6_spec(10_000, 100)
        wall, _ = timed_sweep(big, processes=2)
        print(f"\n10,000-scenario sweep ({big.scenarios} runs, local, 2 processes): {wall:.0f} s measured")
    else:
        print(f"\n10,000-scenario sweep: {10_000 / (n / best[1]):.0f} s extrapolated from the best row above "
              f"({best[0]}: {n / best[1]:.1f} scenarios/s; not measured: run with --full)")
    print(f"load average at the end {os.getloadavg()[0]:.2f} (other processes share the CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
