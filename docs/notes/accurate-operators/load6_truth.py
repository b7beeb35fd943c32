"""Continuous truth of the load step: T_L = 0.3 N m  ->  d = -b * T_L / C_m in eq_7 units (y = n_r in pu, 1 pu = 1200 r/min)."""
import numpy as np
from common import *
from ifoadrc_core.analysis import invert_laplace, solve_loop_at
cm = MOTOR_60ST_M00630C.torque_constant_N_m_per_A
dpu = -B * 0.3 / cm
for alg in ("io", "fo", "ifo"):
    lp = loop6(alg, 1.0)
    F = lambda s: solve_loop_at(lp, s, mode="closed", refine=0).transfer("y", "d") * dpu / s
    t, y = invert_laplace(F, 0.4, 2 ** 15)
    n = y * 1200.0
    tail = t >= 0.38
    print(alg, f"dip {-(n.min()):.1f} r/min, shift at 0.38-0.4 s {np.mean(n[tail]):+.2f} r/min, at 0.2 s {np.interp(0.2, t, n):+.2f}")
