# Robustness of the Section VI speed servo with the accurate discretization (Oustaloup order 7
# over [0.01, 1e4] rad/s, integral realization of 1/s^gamma): seeded random samples over K,
# b/b0, omega_o and a constant load torque; maps show the worst case per 2-D bin.
#   ifoadrc sweep config/sweep_section6_accurate.yaml --out out/sweep_section6_accurate
# Format and outputs: docs/sweeps.md.
name: sweep_section6_accurate
description: >
  Section VI PMSM servo, 1000 r/min step from rest against a constant load, accurate
  discretization of s^gamma: random K, b/b0, omega_o and load torque (log-uniform where marked).
preset: section6
algorithms: [io, fo, ifo]
discretization: accurate
seed: 2026
samples: 100
chunk_size: 25
bins: 5
run: {duration_s: 0.3, step: 1000.0, tail_fraction: 0.2, tail_error_max: 0.02}
requirement: {overshoot_pct_max: 25.0, settling_time_5pct_s_max: 0.2}
axes:
  gain_scale: {range: [0.5, 3.0], log: true, nominal: 1.0}
  b_ratio: {range: [0.5, 2.0], log: true, nominal: 1.0}
  omega_o_rad_s: {range: [400.0, 1400.0], nominal: 700.0}
  load_torque_N_m: {range: [0.0, 0.5], nominal: 0.0}
maps: [[gain_scale, b_ratio], [omega_o_rad_s, load_torque_N_m]]
