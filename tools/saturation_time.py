"""How long the speed loop's current reference i_q* stays at the current limit in a step from rest
(in-process engine, the controller node's default configuration): the figure the controller
watchdog's ``watchdog.saturation_time_s`` default is chosen above.

    .venv/bin/python tools/saturation_time.py                  # IO/FO/IFO-ADRC, K = 0.6/1/1.4, 1000 and 3000 r/min
    .venv/bin/python tools/saturation_time.py --step-rpm 3000 --algorithm ifo --preset paper
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ifoadrc_core.presets import PAPER_SECTION6_OBSERVER, section6_scenario  # noqa: E402
from ifoadrc_core.simulation import run_scenario  # noqa: E402
from ifoadrc_ros._watchdog import AT_LIMIT_RTOL  # noqa: E402


def longest_at_limit_s(i_q_ref_A: np.ndarray, limit_A: float, ts_s: float) -> float:
    """Longest uninterrupted time |i_q*| >= (1 - AT_LIMIT_RTOL) x ``limit_A`` (the watchdog's rule), s."""
    at = np.abs(i_q_ref_A) >= (1.0 - AT_LIMIT_RTOL) * limit_A
    best = run = 0
    for a in at:
        run = run + 1 if a else 0
        best = max(best, run)
    return best * ts_s


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithm", nargs="+", default=["io", "fo", "ifo"])
    p.add_argument("--gain-scale", nargs="+", type=float, default=[0.6, 1.0, 1.4])
    p.add_argument("--step-rpm", nargs="+", type=float, default=[1000.0, 3000.0])
    p.add_argument("--duration", type=float, default=0.4, help="simulated time per run (s)")
    p.add_argument("--preset", choices=("accurate", "paper"), default="accurate",
                   help="observer discretization (the controller node's preset parameter)")
    args = p.parse_args(argv)
    print(f"{'algorithm':9s} {'K':>5s} {'step r/min':>10s} {'at limit (ms)':>13s}")
    for alg in args.algorithm:
        for k in args.gain_scale:
            for step in args.step_rpm:
                obs = PAPER_SECTION6_OBSERVER if args.preset == "paper" and alg != "io" else {}
                sc = section6_scenario(alg, k, step_rpm=step, duration_s=args.duration, **obs)
                tr = run_scenario(sc)
                lim = sc.servo.current_loop.current_limit_A
                ts = 1.0 / sc.servo.current_loop_rate_hz
                t = longest_at_limit_s(np.asarray(tr["i_q_ref_A"]), lim, ts)
                print(f"{alg:9s} {k:5g} {step:10g} {t * 1e3:13.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
