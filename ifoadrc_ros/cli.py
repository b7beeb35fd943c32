"""The ``ifoadrc`` command: one entry point, one subcommand per job.

Each subcommand lives in its own module with ``main(argv: list[str]) -> int`` and is imported
only when it runs, so commands that need no ROS (``accuracy``, ``study``, ``score``) never
import rclpy.
"""
from __future__ import annotations

import importlib
import sys

# name -> (module with main(argv), one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "accuracy": ("ifoadrc_core.reports.accuracy", "accuracy table of the s^r discretizations"),
    "study": ("ifoadrc_core.reports.study", "paper studies: section5, section6, observers"),
    "bag": ("ifoadrc_core.reports.bag", "recorded bags: info | check | repair BAG"),
    "score": ("ifoadrc_core.reports.score", "step-response tables (table_1/table_2 layout) from bags"),
    "experiment": ("ifoadrc_ros.experiment", "run a gain-variation protocol on the stack, record, score"),
    "stack": ("ifoadrc_ros.stack", "run plant + controller nodes as processes (lockstep | realtime)"),
    "param": ("ifoadrc_ros.param", "ROS parameters of a node: list | get | set | describe"),
}


def _usage() -> str:
    lines = ["usage: ifoadrc COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<11} {help_}" for name, (_, help_) in COMMANDS.items()]
    lines.append("\n'ifoadrc COMMAND --help' shows the options of a command.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"ifoadrc: unknown command {name!r}; choose one of {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    try:
        return int(module.main(rest) or 0)
    except KeyboardInterrupt:
        print("ifoadrc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
