"""ifoadrc_ros: ROS 2 nodes, launcher and command line of the IFO-ADRC speed-servo stack.

Nodes (rclpy; ``ros2 run ifoadrc_ros EXE``): ``plant``, ``controller``, ``recorder``, ``replay``;
``composed`` runs plant and controller in one process.

Free of rclpy:

* ``parameters``: the ``Spec`` parameter system (check, ``--help`` text, Markdown table);
  ``controller_params``, ``plant_params``, ``bag_params``: the nodes' tables and the core
  configurations they describe; ``tables``: every table by executable.
* ``timing``: the plant's lockstep / realtime state machine.
* ``topics``: topic names, types and field mapping; ``cdr``: the hot-path message bytes.
* ``observe``: ``ifoadrc observe BAG``, the offline observer replay.
* ``processes``: child processes with ordered shutdown (launcher, tests).

Commands (``ifoadrc``, ``cli``): ``stack``, ``param``, ``experiment``, ``observe`` and the core's
offline commands. ``transport`` holds the rclpy message classes, QoS and raw publishing.
"""

import sys as _sys

#: Modules that run as node programs (``python -m ifoadrc_ros.<name>``; the ``ros2 run`` launchers).
_NODE_PROGRAMS = frozenset({"ifoadrc_ros.plant", "ifoadrc_ros.controller", "ifoadrc_ros.recorder",
                            "ifoadrc_ros.replay", "ifoadrc_ros.composed"})


def _node_program(argv: list[str]) -> bool:
    """Whether the interpreter's command line ``argv`` runs a node program (``-m ifoadrc_ros.X``)."""
    return any(a == "-m" and b in _NODE_PROGRAMS for a, b in zip(argv, argv[1:]))


if _node_program(getattr(_sys, "orig_argv", [])):
    # The package is imported before the module runs (and the module is compiled, and rclpy
    # imported, before the module's own first line): install the stop flag here, so a signal
    # from the program's first line on only sets it (_signals). Earlier is the interpreter's start-up.
    from ._signals import STOP as _STOP

    _STOP.install()
