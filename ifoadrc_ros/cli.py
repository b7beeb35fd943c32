"""The ``ifoadrc`` command: one entry point, one subcommand per job.

Each subcommand lives in its own module with ``main(argv: list[str]) -> int`` and is imported
only when it runs, so commands that need no ROS (``accuracy``, ``study``, ``score``, ``sweep``) never
import rclpy.
"""
from __future__ import annotations

import sys

from ifoadrc_core.studies.registry import Registry

# name -> (module with main(argv), one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "accuracy": ("ifoadrc_core.studies.accuracy", "accuracy table of the s^r discretizations"),
    "study": ("ifoadrc_core.studies.study", "paper studies: section5, section6, observers, convergence"),
    "bag": ("ifoadrc_core.studies.bag", "recorded bags: info | check | repair BAG"),
    "score": ("ifoadrc_core.studies.score", "step-response tables (table_1/table_2 layout) from bags"),
    "sweep": ("ifoadrc_core.studies.sweep", "robustness maps over gains, observer and plant (local or Dask)"),
    "experiment": ("ifoadrc_ros.experiment", "run a gain-variation protocol on the stack, record, score"),
    "stack": ("ifoadrc_ros.stack", "run plant + controller nodes as processes (lockstep | realtime)"),
    "param": ("ifoadrc_ros.param", "ROS parameters of a node: list | get | set | describe"),
    "observe": ("ifoadrc_ros.observe", "replay an extended state observer offline over a bag, estimates to CSV"),
}


def main(argv: list[str] | None = None) -> int:
    try:
        return Registry("ifoadrc", "COMMAND", "[ARGS...]", "command", "commands", COMMANDS).run(
            sys.argv[1:] if argv is None else argv)
    except KeyboardInterrupt:
        print("ifoadrc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
