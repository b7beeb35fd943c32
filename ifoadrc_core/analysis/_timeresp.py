"""Time responses of the *continuous* (exactly fractional) loop by numerical Laplace inversion.

Fourier-series inversion (Durbin / Crump) on the line ``Re s = a > 0``, right of every pole and
of the branch cut of ``s^gamma``:

    f(t) = e^{a t}/T [ F(a)/2 + sum_{k=1}^{K-1} Re( F(a + i k pi/T) e^{i k pi t/T} ) ],  0 <= t < 2T,

evaluated with one FFT. The aliasing error is about ``e^{-2 a T} max|f|`` (``a T = 10``:
~2e-9 relative); only ``t <= T`` is returned so rounding is amplified by at most ``e^{a T}``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ._loop import ADRCLoop, solve_loop_at


def invert_laplace(F: Callable[[np.ndarray], np.ndarray], t_end_s: float, terms: int = 2 ** 16,
                   a_T: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``(t, f(t))`` on ``[0, t_end_s]`` (``terms/2`` points) of the inverse Laplace
    transform of ``F`` (a vectorized function of complex s, analytic for ``Re s > 0``).

    Parameters
    ----------
    F : callable
        ``F(s)`` vectorized over complex s.
    t_end_s : float
        End of the interval (s).
    terms : int
        Fourier terms (``terms/2`` output samples).
    a_T : float
        Product of the abscissa a and the period (accuracy against aliasing).

    Returns
    -------
    (t, f) : tuple of ndarray
    """
    if not t_end_s > 0:
        raise ValueError(f"t_end_s={t_end_s!r} is out of range: need t_end_s > 0")
    if terms < 16 or terms & (terms - 1):
        raise ValueError(f"terms={terms!r} is out of range: need a power of two >= 16")
    T = float(t_end_s)
    a = a_T / T
    k = np.arange(terms)
    Fk = np.asarray(F(a + 1j * k * np.pi / T), dtype=complex)
    Fk[0] *= 0.5
    # sum_k F_k exp(2 pi i k n / K) at t_n = 2 T n / K
    series = np.fft.ifft(Fk) * terms
    n = np.arange(terms // 2 + 1)
    t = 2 * T * n / terms
    return t, np.exp(a * t) / T * series.real[: n.size]


def step_response(loop: ADRCLoop, t_end_s: float, terms: int = 2 ** 15) -> tuple[np.ndarray, np.ndarray]:
    """Unit-step response ``y(t)`` of the continuous closed loop ``Y/R`` (``loop_response``'s
    ``closed_loop``) on ``[0, t_end_s]``, by :func:`invert_laplace` of ``T(s)/s``
    (``terms/2`` samples; ~1e-6 absolute for the Section V loops, whose ``T(s)/s`` decays like
    ``s^-2.5`` or faster).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    t_end_s : float
        End of the interval (s).
    terms : int
        Fourier terms (``terms/2`` output samples).

    Returns
    -------
    (t, y) : tuple of ndarray
    """
    def F(s: np.ndarray) -> np.ndarray:
        return solve_loop_at(loop, s, mode="closed", refine=0).transfer("y", "r") / s

    return invert_laplace(F, t_end_s, terms)
