# Robustness map of the Section VI speed servo with the paper's discretization (IRID order 5,
# faithful realization): a full grid over the gain scale K, b/b0 and the true inertia.
#   ifoadrc sweep config/sweep_section6_paper.yaml --out out/sweep_section6_paper
# Format and outputs: docs/sweeps.md.
name: sweep_section6_paper
description: >
  Section VI PMSM servo, 1000 r/min step from rest, paper discretization of s^gamma (IRID 5,
  faithful): K x b/b0 x J/J_nominal, every algorithm at every point.
preset: section6
algorithms: [io, fo, ifo]
discretization: paper
seed: 2026
chunk_size: 25
run: {duration_s: 0.3, step: 1000.0, tail_fraction: 0.2, tail_error_max: 0.02}
requirement: {overshoot_pct_max: 25.0, settling_time_5pct_s_max: 0.2}
axes:
  gain_scale: {values: [0.6, 1.0, 1.4, 2.0, 3.0], nominal: 1.0}
  b_ratio: {values: [0.5, 0.75, 1.0, 1.5, 2.0], nominal: 1.0}
  inertia_scale: {values: [0.5, 1.0, 2.0], nominal: 1.0}
maps: [[gain_scale, b_ratio], [gain_scale, inertia_scale]]
