"""Sensitivity of the truth to the plant factorisation: eq_45 as printed (138.1, 3819.7) vs adopted (138.18, 3818.0), K = 1."""
from common import *
for alg in ("io", "fo", "ifo"):
    for name, a in (("adopted", A_PLANT), ("printed", (3819.7, 138.1))):
        t, y = A.step_response(loop6(alg, 1.0, a=a), 0.6)
        m = metrics(t, y)
        print(alg, name, f"os {m['overshoot_pct']:.3f} ts2 {m['settling_time_s']:.4f} ts5 {m['settling_time_5pct_s']:.4f} sse {m['steady_state_error']:.5f}")
