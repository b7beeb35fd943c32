"""Checks of the discretization arguments (order r, sampling period, Oustaloup band), on top of
:mod:`ifoadrc_core.validation`."""
from __future__ import annotations

import math

from ..validation import check_real

__all__ = ["check_r", "check_ts", "check_band"]


def check_r(r: float) -> float:
    """The fractional order r as float: a finite real number other than 0.

    Parameters
    ----------
    r : float
        Order of ``s^r``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"r=... is out of range: ..."``.
    """
    return check_real("r", r, "the fractional order must be a finite real number other than 0", lambda v: v != 0)


def check_ts(ts_s: float) -> float:
    """The sampling period as float: a finite number > 0.

    Parameters
    ----------
    ts_s : float
        Sampling period (s).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"ts_s=... is out of range: ..."``.
    """
    return check_real("ts_s", ts_s, "the sampling period must be a finite number > 0 s", lambda v: v > 0)


def check_band(name: str, band: object) -> tuple[float, float]:
    """A frequency band ``(w_b, w_h)`` with ``0 < w_b < w_h``, both finite.

    Parameters
    ----------
    name : str
        Parameter name.
    band : pair of float
        Band edges (rad/s).

    Returns
    -------
    tuple of float
        ``(w_b, w_h)``.

    Raises
    ------
    ValueError
        ``"name=... is out of range: ..."``.
    """
    try:
        lo, hi = (float(v) for v in band)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        lo = hi = float("nan")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"{name}={band!r} is out of range: the band must be a pair (w_b, w_h) with 0 < w_b < w_h rad/s, finite")
    return lo, hi
