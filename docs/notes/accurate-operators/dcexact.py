"""Is |1 - y/r| of the Oustaloup loops rounding in the DC solve?  Exact DC gain of the float
realization in mpmath (60 digits) vs the project's dc_gain."""
import sys, json
import numpy as np
from decimal import Decimal as Dm, getcontext
getcontext().prec = 60
from ifoadrc_core import analysis as A
from ifoadrc_core.controllers import ADRCController
import common as C

def solve(M, b):
    n = len(M); M = [row[:] + [b[i]] for i, row in enumerate(M)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(M[r][c])); M[c], M[p] = M[p], M[c]
        for r in range(c + 1, n):
            f = M[r][c] / M[c][c]
            if f != 0:
                M[r] = [a - f * bb for a, bb in zip(M[r], M[c])]
    x = [Dm(0)] * n
    for r in range(n - 1, -1, -1):
        x[r] = (M[r][n] - sum(M[r][j] * x[j] for j in range(r + 1, n))) / M[r][r]
    return x
cases = [("ifo", "oustaloup", 9, "integral", {"band": (1e-3, 2e4)}), ("ifo", "oustaloup", 9, "integral", {"band": (1e-2, 1e4)}),
         ("fo", "oustaloup", 9, "integral", {"band": (1e-3, 2e4)}), ("ifo", "irid", 5, "integral", {}),
         ("ifo", "oustaloup", 12, "integral", {"band": (1e-3, 2e4)})]
for alg, meth, N, real, opts in cases:
    c = C.adrc6(alg, 1.0, meth, N, real, opts)
    lin = ADRCController(c).linear_realization()
    cl = A.feedback_compose(lin, A.plant_with_disturbance_zoh(C.loop6(alg, 1.0), C.TS))
    Acl, Bcl, Ccl, Dcl = cl
    k = Acl.shape[0]
    M = [[(Dm(1) if i == j else Dm(0)) - Dm(float(Acl[i, j])) for j in range(k)] for i in range(k)]
    X = solve(M, [Dm(float(Bcl[i, 0])) for i in range(k)]); Xd = solve(M, [Dm(float(Bcl[i, 1])) for i in range(k)])
    yr = sum(Dm(float(Ccl[0, i])) * X[i] for i in range(k)) + Dm(float(Dcl[0, 0]))
    yd = sum(Dm(float(Ccl[0, i])) * Xd[i] for i in range(k)) + Dm(float(Dcl[0, 1]))
    ss = A.discrete_steady_state(lin, C.loop6(alg, 1.0), C.TS)
    ev = np.linalg.eigvals(Acl); rho = np.max(np.abs(ev))
    print(alg, meth, N, real, opts, "states", k, "| project 1-y/r", f"{ss.steady_state_error:.3e}", "dist", f"{ss.disturbance_gain:.2e}",
          "| mpmath 1-y/r", f"{float(1 - yr):.3e}", "dist", f"{float(yd):.2e}", "| max|eig|", f"{rho:.12f}",
          "min|1-eig|", f"{np.min(np.abs(1-ev)):.3e}", "cond(I-A)", f"{np.linalg.cond(np.eye(k)-Acl):.2e}", flush=True)
