"""Oustaloup's recursive approximation of s^r, 0 < |r| < 1, on a band [w_b, w_h].

Continuous law (N pole/zero pairs, k = 1..N):

    s^r ~ K * prod_k (s + w_z,k) / (s + w_p,k),
    w_z,k = w_b (w_h/w_b)^((2k - 1 - r) / (2N)),  w_p,k = w_b (w_h/w_b)^((2k - 1 + r) / (2N)),

with K = w_h^r (then |H(j sqrt(w_b w_h))| = sqrt(w_b w_h)^r by symmetry). Discretized factor by
factor with Tustin prewarped at w_0 (default sqrt(w_b w_h)):
s = c (1 - z^-1)/(1 + z^-1), c = w_0 / tan(w_0 ts / 2), so every pole and zero maps to a real
z in (-1, 1) computed in closed form, (c - w)/(c + w), and the factors are paired into
second-order sections. (Multiplying out the order-7 polynomials instead and rounding them moves
poles outside the unit circle at 8 kHz; see DESIGN.md.)
"""
from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["oustaloup_analog", "oustaloup_fraction"]


def oustaloup_analog(rf: float, order: int, band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, float]:
    """The continuous Oustaloup filter of s^rf.

    Parameters
    ----------
    rf : float
        Fractional order.
    order : int
        Number N of zero/pole pairs.
    band : (float, float)
        ``(w_b, w_h)`` (rad/s).

    Returns
    -------
    (w_z, w_p, K) : (ndarray, ndarray, float)
        Corner frequencies (rad/s) and gain.
    """
    wb, wh = band
    k = np.arange(1, order + 1, dtype=float)
    ratio = wh / wb
    wz = wb * ratio ** ((2 * k - 1 - rf) / (2 * order))
    wp = wb * ratio ** ((2 * k - 1 + rf) / (2 * order))
    return wz, wp, wh ** rf


def oustaloup_fraction(rf: float, ts_s: float, order: int, band: tuple[float, float],
                       prewarp_rad_s: float) -> tuple[np.ndarray, dict]:
    """Second-order sections of the prewarped-Tustin Oustaloup filter for s^rf.

    Parameters
    ----------
    rf : float
        Fractional order.
    ts_s : float
        Sampling period (s).
    order : int
        Number N of zero/pole pairs.
    band : (float, float)
        ``(w_b, w_h)`` (rad/s).
    prewarp_rad_s : float
        Tustin prewarp frequency (rad/s).

    Returns
    -------
    (sos, info) : (ndarray, dict)
    """
    wz, wp, gain = oustaloup_analog(rf, order, band)
    c = prewarp_rad_s / np.tan(prewarp_rad_s * ts_s / 2.0)
    # (s + w) -> ((c + w) - (c - w) z^-1) / (1 + z^-1): zero/pole at z = (c - w)/(c + w).
    zd = (c - wz) / (c + wz)
    pd = (c - wp) / (c + wp)
    kd = gain * float(np.prod((c + wz) / (c + wp)))
    sos = signal.zpk2sos(zd, pd, kd, pairing="nearest")
    return sos, {"w_z_rad_s": wz, "w_p_rad_s": wp, "K": gain, "c": c}
