"""Benchmark of the s^r filters: per-sample ``step`` and block ``filter``.

Run: ``.venv/bin/python bench/bench_fractional.py`` (about 20 s). Prints a Markdown table:

* ``step`` median microseconds per call (median over ``--repeats`` blocks of ``--calls`` calls
  each, on a fixed pseudo-random input), for irid/oustaloup at N = 7 and gl at M = 200, 1000;
* two same-run baselines that compute the same output one sample at a time: a numpy state-space
  step on ``f.ss`` (``y = C x + D u; x = A x + B u``) and ``scipy.signal.sosfilt`` called per
  sample with ``zi`` (``lfilter`` per sample for the GL FIR), and the speed-up ratio;
* ``filter`` throughput in samples/s on 10^5 samples (median of 5).

The target is an order-7 ``step`` <= 2 us median; it is printed here, never asserted in tests.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np
import scipy
from scipy import signal

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ifoadrc_core.fractional import discretize  # noqa: E402

TS = 1.0 / 8000.0
CASES = (  # (label, r, method, kwargs)
    ("irid N=7", 0.75, "irid", {"order": 7}),
    ("irid N=7", 1.25, "irid", {"order": 7}),
    ("irid N=7", -1.25, "irid", {"order": 7}),
    ("oustaloup N=7", 0.75, "oustaloup", {"order": 7}),
    ("oustaloup N=7", -1.25, "oustaloup", {"order": 7}),
    ("gl M=200", 0.75, "gl", {"memory": 200}),
    ("gl M=1000", 0.75, "gl", {"memory": 1000}),
)


def _median_us(fn, xs: list[float], calls: int, repeats: int) -> float:
    """Median over ``repeats`` blocks of the mean time per call of fn(x) (microseconds)."""
    per_call = []
    n = len(xs)
    for rep in range(repeats):
        block = [xs[(rep * calls + i) % n] for i in range(calls)]
        t0 = time.perf_counter_ns()
        for x in block:
            fn(x)
        per_call.append((time.perf_counter_ns() - t0) / calls / 1000.0)
    return statistics.median(per_call)


def _ss_stepper(f):
    A, B, C, D = f.ss
    state = [np.zeros((A.shape[0], 1))]
    d = float(D[0, 0])

    def step(u: float) -> float:
        x = state[0]
        y = float((C @ x)[0, 0]) + d * u
        state[0] = A @ x + B * u
        return y

    return step


def _scipy_stepper(f):
    if f.fir is not None and f.sos.shape[0] == 0:
        b = np.array(f.fir)
        zi = [np.zeros(b.size - 1)]

        def step(u: float) -> float:
            y, zi[0] = signal.lfilter(b, [1.0], [u], zi=zi[0])
            return float(y[0])

        return step
    sos = np.array(f.sos)
    zi = [np.zeros((sos.shape[0], 2))]
    g = f.gain

    def step(u: float) -> float:
        y, zi[0] = signal.sosfilt(sos, [u], zi=zi[0])
        return g * float(y[0])

    return step


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="benchmark of ifoadrc_core.fractional")
    parser.add_argument("--calls", type=int, default=2000, help="calls per timed block (default 2000)")
    parser.add_argument("--repeats", type=int, default=31, help="timed blocks per figure (default 31)")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(7)
    xs = rng.standard_normal(4096).tolist()
    x_block = rng.standard_normal(100_000)

    print(f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"{platform.machine()}, {os.cpu_count()} CPUs; ts = {TS:g} s; step: median of {args.repeats} blocks "
          f"x {args.calls} calls; filter: 1e5 samples, median of 5\n")
    print("| method | r | state dim | step (us) | numpy ss step (us) | scipy per-sample (us) "
          "| speed-up vs ss | speed-up vs scipy | filter (Msamples/s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, r, method, kw in CASES:
        f = discretize(r, TS, method, **kw)
        t_step = _median_us(f.step, xs, args.calls, args.repeats)
        base_calls = max(200, args.calls // 4)
        t_ss = _median_us(_ss_stepper(f), xs, base_calls, max(5, args.repeats // 3))
        if f.fir is not None and f.sos.shape[0]:
            t_sp = float("nan")
        else:
            t_sp = _median_us(_scipy_stepper(f), xs, base_calls, max(5, args.repeats // 3))
        rates = []
        for _ in range(5):
            f.reset()
            t0 = time.perf_counter()
            f.filter(x_block)
            rates.append(x_block.size / (time.perf_counter() - t0))
        sp, sp_ratio = ("n/a", "n/a") if np.isnan(t_sp) else (f"{t_sp:.2f}", f"{t_sp / t_step:.0f}x")
        print(f"| {label} | {r:g} | {f.state_dim} | {t_step:.2f} | {t_ss:.2f} | {sp} | "
              f"{t_ss / t_step:.1f}x | {sp_ratio} | {statistics.median(rates) / 1e6:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
