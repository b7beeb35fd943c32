"""Benchmark of offline scoring: messages/s of ``ifoadrc score`` on a bag of
>= 10^6 messages.

Run: ``.venv/bin/python bench/bench_scoring.py`` (about 1 min; ``--quick``: 2*10^5 messages).

The bag is synthetic but in the stack's wire format (``test/scoring_helpers.write_stack_bag``):
``/measurement`` at 16 kHz (JointState, 5 entries), ``/estimates`` at 8 kHz (12 entries), the
parameter snapshot and one ``/parameter_events`` gain change before every step; the speed
follows second-order step responses, a reference step every 0.5 s (0 <-> 1000 r/min) with K
cycling 0.6, 1.0, 1.4. Timed, median of ``--repeats`` (interleaved):

* ``read``: ``Bag.read_series`` of the two loop topics (the reader alone, same-run baseline);
* ``run_from_bag``: reading + dedupe + parameter epochs + reference -> typed ``Run``;
* ``score_run``: segmentation + metrics of every step response + gain groups;
* ``total`` = run_from_bag + score_run (what ``ifoadrc score BAG`` does, without printing).

Throughput = messages in the bag / time. Printed, never asserted.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))
from ifoadrc_core.bags import open_bag  # noqa: E402
from ifoadrc_core.scoring import run_from_bag, score_run  # noqa: E402
from scoring_helpers import CONTROLLER, second_order_step, write_stack_bag  # noqa: E402

RATE = 16000.0
STEP_TICKS = 8000  # a reference step every 0.5 s


def make_bag(path: Path, messages: int) -> tuple[Path, int]:
    ticks = int(np.ceil(messages / 1.5))  # measurement every tick + estimates every 2nd
    ticks = int(np.ceil(ticks / STEP_TICKS) * STEP_TICKS)
    t = np.arange(ticks) / RATE
    n_steps = ticks // STEP_TICKS
    levels = np.array([1000.0 if i % 2 == 0 else 0.0 for i in range(n_steps)])
    before = np.concatenate(([0.0], levels[:-1]))
    zetas = (0.7, 0.5, 0.35)
    speed = np.empty(ticks)
    local = np.arange(STEP_TICKS) / RATE
    for i in range(n_steps):
        x = second_order_step(local, zetas[i % 3], 90.0)
        speed[i * STEP_TICKS:(i + 1) * STEP_TICKS] = before[i] + (levels[i] - before[i]) * x
    times = [i * STEP_TICKS / RATE for i in range(n_steps)]
    ctrl = dict(CONTROLLER, **{"reference.times_s": times, "reference.values_rpm": levels.tolist()})
    changes = [(i * STEP_TICKS, "controller", {"gain_scale": (0.6, 1.0, 1.4)[i % 3]}) for i in range(1, n_steps)]
    ctrl["gain_scale"] = 0.6
    write_stack_bag(path, speed, controller=ctrl, changes=changes)
    with open_bag(path) as bag:
        count = bag.message_count
    return path, count


def timed(fn, repeats: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="2*10^5 messages, 2 repeats")
    args = ap.parse_args()
    if args.quick:
        args.messages, args.repeats = 200_000, 2
    with tempfile.TemporaryDirectory(prefix="bench_scoring_") as tmp:
        t0 = time.perf_counter()
        bag, count = make_bag(Path(tmp) / "bag", args.messages)
        t_make = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in bag.iterdir())

        def read():
            with open_bag(bag) as b:
                return b.read_series(["/measurement", "/estimates"])

        # interleaved repeats, so the stages see the same load of the shared host
        samples: dict[str, list[float]] = {"read": [], "run": [], "score": []}
        for _ in range(args.repeats):
            t_r, _ = timed(read, 1)
            t_b, run = timed(lambda: run_from_bag(bag), 1)
            t_s, scores = timed(lambda: score_run(run), 1)
            for key, value in (("read", t_r), ("run", t_b), ("score", t_s)):
                samples[key].append(value)
        t_read, t_run, t_score = (statistics.median(samples[k]) for k in ("read", "run", "score"))
    n_meas = len(run)
    print(f"# bench_scoring ({platform.python_implementation()} {platform.python_version()}, "
          f"{platform.machine()}, numpy {np.__version__})\n")
    print(f"bag: {count} messages ({n_meas} /measurement, {count - n_meas} others), {size / 1e6:.1f} MB zstd, "
          f"written in {t_make:.1f} s; {len(scores.segments)} segments, {len(scores.scored)} step responses "
          f"scored, {len(scores.groups())} gain groups; median of {args.repeats}\n")
    print("| stage | time (s) | messages/s | vs read |")
    print("|:---|---:|---:|---:|")
    total = t_run + t_score
    for name, t in (("read (Bag.read_series, baseline)", t_read), ("run_from_bag", t_run),
                    ("score_run", t_score), ("total (run_from_bag + score_run)", total)):
        print(f"| {name} | {t:.3f} | {count / t:,.0f} | {t / t_read:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
