"""Chen's impulse-response-invariant discretization (IRID) of s^r, 0 < |r| < 1.

Continuous law: the integrator s^-a (a = |r|) has the impulse response g(t) = t^(a-1) / Gamma(a).
IRID samples it, h[n] = ts * g(n ts) = ts^a n^(a-1) / Gamma(a) for n = 1..L-1, replaces the
singular h[0] by a finite value (Chen: h[0] = (7 ts / 8)^a), and fits H(z) = B(z)/A(z) of
numerator and denominator order N to h by Prony's method (MATLAB ``prony(h, N, N)``: A from the
least-squares linear prediction of h[N+1..L-1], B from the exact match of h[0..N]). The
differentiator s^+a is 1/H(z), allowed only if H is minimum phase. This is the discretization the
paper uses for s^gamma (8000 Hz, N = 7 in Section V (sec:TDS), N = 5 on the motor). Reference:
Y. Q. Chen, irid_fod.m (MATLAB Central 21342), 2008.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import linalg, signal

__all__ = ["sampled_impulse_response", "prony", "irid_fraction"]


def sampled_impulse_response(a: float, ts_s: float, window: int, h0: float) -> np.ndarray:
    """Sampled impulse response of ``s^-a``: h[0] = h0, h[n] = ts^a n^(a-1) / Gamma(a).

    Parameters
    ----------
    a : float
        Order of the integrator (0 < a < 1).
    ts_s : float
        Sampling period (s).
    window : int
        Number of samples.
    h0 : float
        h[0].

    Returns
    -------
    ndarray, shape (window,)
    """
    n = np.arange(1, window, dtype=float)
    return np.concatenate([[h0], ts_s ** a * n ** (a - 1.0) / math.gamma(a)])


def prony(h: np.ndarray, nb: int, na: int) -> tuple[np.ndarray, np.ndarray]:
    """Prony fit B(z)/A(z) to an impulse response (as MATLAB ``prony``).

    Parameters
    ----------
    h : ndarray
        Impulse response.
    nb, na : int
        Numerator and denominator orders.

    Returns
    -------
    (b, a) : tuple of ndarray
        Coefficients in z^-1, ``a[0] = 1``.
    """
    h = np.asarray(h, dtype=float)
    conv = linalg.toeplitz(h, np.concatenate([[h[0]], np.zeros(na)]))  # conv[i, j] = h[i - j]
    rhs = conv[nb + 1:, 0]
    mat = conv[nb + 1:, 1:]
    a = np.concatenate([[1.0], -np.linalg.lstsq(mat, rhs, rcond=None)[0]])
    b = conv[: nb + 1, :] @ a
    return b, a


def irid_fraction(rf: float, ts_s: float, order: int, window: int, h0: float) -> tuple[np.ndarray, dict]:
    """Second-order sections of the IRID approximation of s^rf (0 < |rf| < 1).

    Parameters
    ----------
    rf : float
        Fractional order.
    ts_s : float
        Sampling period (s).
    order : int
        Prony order N.
    window : int
        Samples of the fitted impulse response.
    h0 : float
        h[0] of the sampled impulse response.

    Returns
    -------
    (sos, info) : (ndarray, dict)

    Raises
    ------
    ValueError
        For an unstable or (differentiator) non-minimum-phase fit.
    """
    a_ = abs(rf)
    h = sampled_impulse_response(a_, ts_s, window, h0)
    b, a = prony(h, order, order)
    z, p, k = signal.tf2zpk(b, a)
    where = f"for method 'irid' (order={order}, window={window}, h0={h0:.6g}, ts_s={ts_s:g})"
    if rf < 0 and np.any(np.abs(p) >= 1.0):
        raise ValueError(f"r={rf:g} is out of range {where}: the Prony fit of s^-{a_:g} has a pole with "
                         f"|z| = {np.abs(p).max():.6g} >= 1; the fractional part must have all poles |z| < 1")
    if rf > 0:
        if np.any(np.abs(z) >= 1.0):
            raise ValueError(f"r={rf:g} is out of range {where}: the Prony fit of s^-{a_:g} is not minimum phase "
                             f"(zero |z| = {np.abs(z).max():.6g} >= 1), so it cannot be inverted into s^{rf:g}; "
                             f"inversion needs all zeros |z| < 1")
        z, p, k = p, z, 1.0 / k
    sos = signal.zpk2sos(z, p, k, pairing="nearest")
    return sos, {"b_fit": b, "a_fit": a, "h": h}
