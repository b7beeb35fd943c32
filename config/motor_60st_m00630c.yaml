# Default motor of the Section VI study: 60ST-M00630C class (the paper's table_3 is an image that
# is not available). Phase values, SI units, amplitude-invariant dq frame. Load with
# ifoadrc_core.plants.load_motor_yaml(path); fields not given keep the defaults.
# Sources (see ifoadrc_core/plants/_motors.py, MOTOR_SOURCES):
#   catalog class 60ST-M00630 (220 V, 200 W, 3000 r/min, 0.637 N*m, 1.5 A rms, 4 pole pairs,
#   11.6 ohm, 22 mH): rs_ohm, ld_H, lq_H, pole_pairs, rated_*; psi_f_Wb from rated torque / current.
#   eq_45 (G = 2380.9/(s^2 + 138.1 s + 3819.7)): C_m/J = 2991.93 1/(A s^2) and B/J = 38.18 1/s
#   give j_kg_m2 (motor + bench load) and b_N_m_s.  Assumptions: u_dc_V (220 V AC rectified),
#   current_limit_A (3 x rated 1.5 A rms as a dq amplitude), L_d = L_q.
motor:
  rs_ohm: 11.6
  ld_H: 0.022
  lq_H: 0.022
  psi_f_Wb: 0.05
  pole_pairs: 4
  j_kg_m2: 1.0026982e-04
  b_N_m_s: 3.8283017e-03
  coulomb_N_m: 0.0
  u_dc_V: 311.0
  rated_speed_rpm: 3000.0
  rated_torque_N_m: 0.637
  current_limit_A: 6.3639610
  name: 60ST-M00630C (catalog class + eq_45 bench; assumed values)
