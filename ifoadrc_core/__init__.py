"""ifoadrc_core: numerics of the IFO-ADRC speed-servo stack (no ROS; rclpy is never imported).

Layers (each imports only the ones above it in this list):

* ``validation`` (argument checks, ``ALGORITHMS``), ``statespace`` (realizations ``(A, B, C, D)``:
  frequency response, composition, DC gain, discrete stability);
* ``fractional`` (s^r discretizations), ``observers`` (IO/FO/IFO-ESO), ``plants`` (LTI plant,
  PMSM, motor catalogue, per-tick plant objects), ``controllers`` (ADRC laws, current-loop PI,
  the servo objects ``SpeedServo`` and ``ADRCServo``), ``analysis`` (loop responses, MSE,
  margins, fair PD design, stability), ``simulation`` (multi-rate closed loop, scenarios, batch
  runs), ``presets`` (the paper's Sections V and VI), ``metrics`` (step metrics and tables);
* ``bags`` (read and write rosbag2 MCAP bags without rclpy), ``scoring`` (bags and traces ->
  segments -> metrics), ``studies`` (the paper's studies, figures and command entry points).

Dependencies: the numeric subpackages (everything but ``bags``, ``scoring`` and ``studies``) need
numpy and scipy only (PyYAML to read a motor file with ``plants.load_motor_yaml``); ``bags`` and
``scoring`` need mcap, rosbags, zstandard and lz4; ``studies`` needs matplotlib.
"""

__version__ = "0.1.0"
