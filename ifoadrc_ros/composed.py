"""Plant and controller as two nodes in ONE process and one executor (``ifoadrc stack
--composed``): the same nodes and topics over DDS (intra-process discovery, no shared state),
a faster lockstep than separate processes."""
from __future__ import annotations

import sys

from ._runtime import run_nodes
from .controller import ControllerNode
from .plant import PlantNode

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run plant and controller in one process until the plant finishes or a signal; the exit code."""
    return run_nodes(lambda stop: [ControllerNode(stop), PlantNode(stop)], sys.argv if argv is None else argv,
                     executables=("controller", "plant"))


if __name__ == "__main__":
    sys.exit(main())
