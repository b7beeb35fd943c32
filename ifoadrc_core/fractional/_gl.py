"""Grünwald–Letnikov discretization of s^r with a short memory of M samples (FIR).

Continuous law: D^r x(t) = lim_{h->0} h^-r sum_{j>=0} (-1)^j binom(r, j) x(t - j h). With h = ts
and the sum cut after M terms ("short memory principle"):

    y[n] = ts^-r sum_{j=0}^{M-1} w_j x[n - j],  w_0 = 1,  w_j = w_{j-1} (1 - (r + 1) / j),

i.e. the truncated power series of ((1 - z^-1)/ts)^r. Valid for any r; here used for the
fractional part 0 < |r| < 1 of s^r = s^k s^(r-k).
"""
from __future__ import annotations

import numpy as np

__all__ = ["gl_weights"]


def gl_weights(rf: float, memory: int) -> np.ndarray:
    """Grünwald–Letnikov weights of ``(1 - z^-1)^rf`` by ``w_j = w_{j-1} (1 - (rf + 1)/j)``.

    Parameters
    ----------
    rf : float
        Order.
    memory : int
        Number M of weights.

    Returns
    -------
    ndarray, shape (M,)
        w_0..w_{M-1}.
    """
    j = np.arange(1, memory, dtype=float)
    return np.concatenate([[1.0], np.cumprod(1.0 - (rf + 1.0) / j)])
