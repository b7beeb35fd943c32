# Section VI gain-variation experiment on the ROS stack (the README main job):
#   ifoadrc experiment config/experiment_section6.yaml --out results/section6
# Each run: a fresh lockstep stack (plant, controller, recorder processes) that holds at t = 0;
# the algorithm and gains below are set live through the controller's parameter services, the
# plant resumes, the speed steps 0 -> 1000 r/min at 10 ms (the first 10 ms are at rest, so the
# live change meets a loop at rest and the response equals a controller built with these gains),
# and the run ends 0.6 s after the step (the step duration of `ifoadrc study section6`).
# Runs: every algorithm x every gain scale K (K multiplies io.kp = K_ip and fo.kp/ifo.kp = K_fp).
name: section6-gain-variation
description: >
  PMSM speed servo of Section VI (current loop 16 kHz, IO/FO/IFO-ADRC speed loop 8 kHz), speed step
  0 -> 1000 r/min from rest, K in {0.6, 1.0, 1.4} on K_ip and K_fp (paper table_2, figures 11, 12, 14).
plant: pmsm
rate_hz: 16000.0          # plant / current-loop rate (the speed loop runs at 8 kHz)
duration_s: 0.61          # simulated time of each run: 10 ms at rest + 0.6 s step response
algorithms: [io, fo, ifo]
gain_scales: [0.6, 1.0, 1.4]
gains:                    # base gains of the paper; K multiplies kp
  io: {kp: 2314.69, kd_s: 0.0185}   # C_pd = 2314.69 (1 + 0.0185 s), eq_13
  fo: {kp: 750.0}                   # K_fp, eq:CP
  ifo: {kp: 750.0}
reference:                # speed reference, r/min (piecewise constant in simulation time)
  initial: 0.0
  steps:
    - {t_s: 0.01, value: 1000.0}
load:                     # load torque T_L, N*m (each step: the plant holds, T_L is set, it resumes)
  initial: 0.0
  steps: []               # e.g. [{t_s: 0.45, value: 0.3}]
controller:               # other controller parameters (names of `ros2 run ifoadrc_ros controller --help`)
  omega_o: 700.0
  gamma: 0.75
  preset: accurate        # FO/IFO-ESO: Oustaloup 7 on [0.01, 1e4] rad/s, integral (the design);
                          # preset: paper = the paper's IRID order 5, faithful (Section VI)
plant_params: {}          # other plant parameters (`ros2 run ifoadrc_ros plant --help`)
compare:                  # columns beside the runs (tables design_vs_realization.md, figures compare_<alg>.png)
  continuous: true        # the continuous-time design: exact fractional operators (Laplace inversion)
  in_process:             # the same runs in-process with the paper's observer
    - {label: paper, controller: {preset: paper}}
