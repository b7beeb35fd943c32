#!/usr/bin/env python3
"""Print the ROS parameter tables of the nodes as Markdown, generated from their Spec tables.

    python tools/param_tables.py              # every node, each under "### `<node>`"
    python tools/param_tables.py controller   # one node's table only

The output is what docs/ros.md embeds; a test compares the two so they cannot drift.
"""
from __future__ import annotations

import argparse
import sys

from ifoadrc_ros.tables import NODE_SPECS, parameter_table, parameter_tables


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("node", nargs="?", choices=tuple(NODE_SPECS), help="print only this node's table")
    p.add_argument("--heading", default="###", help="heading prefix of each node's section (default ###)")
    args = p.parse_args(argv)
    sys.stdout.write(parameter_table(args.node) + "\n" if args.node else parameter_tables(args.heading))
    return 0


if __name__ == "__main__":
    sys.exit(main())
