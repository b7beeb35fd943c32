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
