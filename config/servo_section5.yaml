# ROS parameters of the Section V loop: the LTI plant G(s) = 383.635 / (s (s + 26.08)) (eq_53_)
# and the IO/FO/IFO-ADRC at 8 kHz (paper values), for the plant and controller nodes:
#   ifoadrc stack --params-file config/servo_section5.yaml --duration 1.0
# Measurement y and command u are dimensionless; reference.values_rpm holds values of y here.
/**/controller:
  ros__parameters:
    plant: lti
    rate_hz: 8000.0
    algorithm: ifo
    gain_scale: 1.0           # K of Section V (0.8, 1.0, 1.2)
    io:
      kp: 1559.83             # C_pd(s) = 1559.83 (1 + 0.0199 s)
      kd: 0.0199
    fo:
      kp: 356.0               # K_fp
    ifo:
      kp: 356.0
    omega_o: 700.0
    gamma: 0.75
    b0: 383.635
    preset: accurate          # FO/IFO-ESO: Oustaloup 7 on [0.01, 1e4] rad/s, integral (the design);
                              # preset: paper = the paper's IRID order 7, faithful (Section V)
    lti:
      a: [0.0, 26.08]         # nominal (a_0, a_1)
      b: 383.635
    reference:
      initial_rpm: 0.0
      times_s: [0.0]
      values_rpm: [1.0]       # unit step of y
/**/plant:
  ros__parameters:
    plant: lti
    rate_hz: 8000.0
    lti:
      a: [0.0, 26.08]
      b: 383.635
      disturbance: 0.0
