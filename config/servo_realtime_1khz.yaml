# Realtime stack at 1 kHz: the rate at which this shared 2-core box kept the p99 period jitter
# below 10 % in every benchmark run (with SCHED_FIFO; 2 kHz only when the box was quieter; see
# bench/bench_ros.py and the README). Plant and current loop at
# 1 kHz (the PI needs bandwidth < 1/ts: 500 rad/s), speed loop every tick (1 kHz):
#   ifoadrc stack --params-file config/servo_realtime_1khz.yaml --duration 5
# realtime.priority asks for SCHED_FIFO (needs CAP_SYS_NICE; refused -> normal scheduling, logged).
/**/controller:
  ros__parameters:
    timing: realtime
    rate_hz: 1000.0
    speed_loop_divider: 1
    current_loop:
      bandwidth_rad_s: 500.0
    # The accurate observer (the default preset) realizes the continuous IFO-ESO, and with
    # omega_o = 700 rad/s sampled at 1 kHz (omega_o*ts = 0.7) the IFO loop it closes is unstable
    # (spectral radius 1.0235: the node's stability check refuses it); the paper's IRID-5 is
    # stable here (0.982), as are IO (0.989) and FO with either preset. At 8 kHz
    # (servo_section6.yaml) the accurate preset is the default.
    preset: paper
    realtime:
      priority: 40
    reference:
      initial_rpm: 0.0
      times_s: [0.5]
      values_rpm: [500.0]
/**/plant:
  ros__parameters:
    timing: realtime
    rate_hz: 1000.0
    realtime:
      priority: 50
