"""ifoadrc_ros: ROS 2 nodes, launcher and command line of the IFO-ADRC speed-servo stack."""
