"""Plant and controller as two nodes in ONE process and one executor (``ifoadrc stack
--composed``): the same nodes and topics over DDS (intra-process discovery, no shared state),
about twice the lockstep rate of separate processes (bench/bench_ros.py)."""
from __future__ import annotations

import sys

from ._runtime import run_nodes


def main(argv: list[str] | None = None) -> int:
    from .controller import ControllerNode
    from .plant import PlantNode

    return run_nodes(lambda stop: [ControllerNode(stop), PlantNode(stop)], sys.argv if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
