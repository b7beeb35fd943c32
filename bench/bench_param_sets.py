"""Cost of a live parameter set on the controller node: every settable parameter at each of its
extreme admissible values (``Spec.extremes``), set on an in-process node that runs the costliest
observer (IFO-ESO, ``fo_method gl`` at ``fo_gl_memory`` = ``GL_MEMORY_MAX``), timed around
``set_parameters_atomically`` (the validating callback, the stability check, the post-set
callback with the operator-accuracy check). Each set is undone before the next.

    .venv/bin/python bench/bench_param_sets.py            # table of every parameter, the slowest first
    .venv/bin/python bench/bench_param_sets.py --top 10

Target: every set <= 1 s. Figures are printed, never asserted (the bound is structural: the
check's realization has at most ``CHECK_STATES_MAX`` states, asserted by ``test_param_cost.py``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the costliest admissible observer: the base every set is made on
BASE = {"algorithm": "ifo", "fo_method": "gl"}


def measure() -> list[tuple[str, object, bool, float]]:
    """``(name, value, accepted, seconds)`` of every set."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode
    from ifoadrc_ros.controller_params import CONTROLLER_SPECS

    rclpy.init(args=[])
    rows = []
    try:
        node = ControllerNode(Future(), parameter_overrides=[Parameter(k, value=v) for k, v in BASE.items()])
        try:
            for spec in CONTROLLER_SPECS:
                if spec.read_only:
                    continue
                for value in spec.extremes():
                    before = node._values[spec.name]
                    if value == before:
                        continue
                    t0 = time.perf_counter()
                    ok = node.set_parameters_atomically([Parameter(spec.name, value=value)]).successful
                    rows.append((spec.name, value, ok, time.perf_counter() - t0))
                    if ok:
                        node.set_parameters_atomically([Parameter(spec.name, value=before)])
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--top", type=int, default=0, help="print only the N slowest sets (0: all)")
    args = p.parse_args(argv)
    rows = sorted(measure(), key=lambda r: -r[3])
    print(f"{'parameter':36s} {'value':>14s} {'accepted':>8s} {'s':>7s}")
    for name, value, ok, dt in rows[:args.top or None]:
        print(f"{name:36s} {value!s:>14.14s} {'yes' if ok else 'no':>8s} {dt:7.3f}")
    print(f"{len(rows)} sets, slowest {rows[0][3]:.3f} s ({rows[0][0]}={rows[0][1]!r}), "
          f"total {sum(r[3] for r in rows):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
