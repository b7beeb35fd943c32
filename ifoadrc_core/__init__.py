"""ifoadrc_core: numerics of the IFO-ADRC speed-servo stack (numpy/scipy only, never ROS).

Modules: ``fractional`` (s^r discretizations), ``observers`` (IO/FO/IFO-ESO), ``controllers``
(ADRC laws, current-loop PI), ``plants`` (LTI plant, PMSM), ``simulation`` (multi-rate closed
loop), ``analysis`` (loop responses, MSE, margins, fair PD design, stability), ``metrics``
(step metrics and tables), ``bags`` (read and score rosbag2 MCAP bags without rclpy).
"""

__version__ = "0.1.0"
