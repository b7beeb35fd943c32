# ROS parameters of the Section VI speed servo (paper gains; accurate observer) for the plant and controller nodes:
#   ifoadrc stack --params-file config/servo_section6.yaml --duration 0.5
#   ros2 run ifoadrc_ros controller --ros-args --params-file config/servo_section6.yaml
# The node keys use wildcards, so the file also works in a namespace (--namespace NS).
# Every parameter is documented by `ros2 run ifoadrc_ros controller --help` (and plant --help).
/**/controller:
  ros__parameters:
    algorithm: ifo            # io | fo | ifo (live, bumpless)
    gain_scale: 1.0           # K of Section VI (0.6, 1.0, 1.4 in the gain-variation study)
    io:
      kp: 2314.69             # K_ip of C_pd(s) = 2314.69 (1 + 0.0185 s)
      kd: 0.0185              # K_id (s)
    fo:
      kp: 750.0               # K_fp
    ifo:
      kp: 750.0               # K_fp
    omega_o: 700.0            # rad/s
    gamma: 0.75
    b0: 0.0                   # 0: from the nominal motor (2380.9, eq_45 numerator)
    preset: accurate          # FO/IFO-ESO: Oustaloup 7 on [0.01, 1e4] rad/s, integral (the design);
                              # preset: paper = the paper's IRID order 5, faithful (Section VI)
    current_loop:
      bandwidth_rad_s: 5000.0
    reference:                # piecewise-constant speed reference in simulation time
      initial_rpm: 0.0
      times_s: [0.0]
      values_rpm: [1000.0]
/**/plant:
  ros__parameters:
    timing: lockstep
    rate_hz: 16000.0
    load_torque_N_m: 0.0
    sensors:
      encoder_counts_per_rev: 0
      current_noise_std_A: 0.0
      speed_filter_tc_s: 0.01
      seed: 0
    lockstep:
      timeout_s: 2.0
      safe_command: inverter_off
      on_timeout: continue
