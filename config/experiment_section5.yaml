# Section V gain-variation experiment on the ROS stack: the LTI plant G(s) = b/(s (s + a_o))
# (eq_53_), b = b0 = 383.635, a_o = 26.08, 8 kHz, IO/FO/IFO-ADRC with omega_o = 700 rad/s,
# gamma = 0.75 (FO/IFO-ESO: the accurate preset; the paper used IRID order 7), K_fp = 356, C_pd = 1559.83 (1 + 0.0199 s), unit step from rest,
# K in {0.8, 1.0, 1.2} (paper table_1):
#   ifoadrc experiment config/experiment_section5.yaml --out results/section5
# Each run: a fresh lockstep stack with plant:=lti (plant node: LTIPlant; controller node: the
# ADRC on y every tick), the algorithm and gains set live at t = 0 while the plant holds, the
# unit step at 10 ms, 1 s of response (the t_end of `ifoadrc study section5`).
name: section5-gain-variation
description: >
  LTI plant of Section V with IO/FO/IFO-ADRC, unit step from rest at 10 ms, K in {0.8, 1.0, 1.2}
  on K_ip and K_fp (paper table_1, figures 5-7).
plant: lti
rate_hz: 8000.0           # the loop rate (plant and ADRC step together)
duration_s: 1.01          # 10 ms at rest + 1 s step response
algorithms: [io, fo, ifo]
gain_scales: [0.8, 1.0, 1.2]
gains:
  io: {kp: 1559.83, kd_s: 0.0199}
  fo: {kp: 356.0}
  ifo: {kp: 356.0}
reference:                # units of y
  initial: 0.0
  steps:
    - {t_s: 0.01, value: 1.0}
load:                     # input-side disturbance d of eq_7 (added to y''), units of y/s^2
  initial: 0.0
  steps: []
controller:
  omega_o: 700.0
  gamma: 0.75
  b0: 383.635
  preset: accurate        # FO/IFO-ESO: Oustaloup 7 on [0.01, 1e4] rad/s, integral (the design);
                          # preset: paper = the paper's IRID order 7, faithful (Section V)
plant_params:             # b/(s^2 + a_1 s + a_0) with (a_0, a_1) = (0, a_o); the controller's nominal
  lti:                    # model lti.a/lti.b defaults to these
    a: [0.0, 26.08]
    b: 383.635
compare:                  # columns beside the runs (tables design_vs_realization.md, figures compare_<alg>.png)
  continuous: true        # the continuous-time design: exact fractional operators (Laplace inversion)
  in_process:             # the same runs in-process with the paper's observer
    - {label: paper, controller: {preset: paper}}
