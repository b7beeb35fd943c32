"""Argument validation shared by the discretization methods (one-line ``ValueError`` messages)."""
from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["check_r", "check_ts", "check_int", "check_positive", "check_band", "check_choice"]


def check_r(r: float) -> float:
    """Return r as float; refuse non-finite, non-real and zero orders."""
    if isinstance(r, bool) or not isinstance(r, numbers.Real) or not math.isfinite(float(r)) or r == 0:
        raise ValueError(f"r={r!r} is out of range: the fractional order must be a finite real number other than 0")
    return float(r)


def check_ts(ts_s: float) -> float:
    """Return the sampling period in s as float; refuse ts <= 0 and non-finite values."""
    if isinstance(ts_s, bool) or not isinstance(ts_s, numbers.Real) or not math.isfinite(float(ts_s)) or ts_s <= 0:
        raise ValueError(f"ts_s={ts_s!r} is out of range: the sampling period must be a finite number > 0 s")
    return float(ts_s)


def check_int(name: str, value: object, lo: int, hi: int, what: str) -> int:
    """Return value as int if it is an integer in lo..hi, else raise naming ``name``."""
    ok = isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, bool)
    if not ok and isinstance(value, float) and value.is_integer():
        ok = True
    if not ok or not lo <= int(value) <= hi:
        raise ValueError(f"{name}={value!r} is out of range: {what} must be an integer in {lo}..{hi}")
    return int(value)


def check_positive(name: str, value: object, what: str, upper: float | None = None, unit: str = "") -> float:
    """Return value as float if finite and > 0 (and < upper if given), else raise naming ``name``."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(float(value)) and value > 0
    if ok and upper is not None and not value < upper:
        ok = False
    if not ok:
        bound = f"0 < {name} < {upper:.6g}{unit}" if upper is not None else f"a finite number > 0{unit}"
        raise ValueError(f"{name}={value!r} is out of range: {what} must be {bound}")
    return float(value)


def check_band(name: str, band: object) -> tuple[float, float]:
    """Return (w_b, w_h) in rad/s if it is a pair 0 < w_b < w_h, finite; else raise."""
    try:
        lo, hi = (float(v) for v in band)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        lo = hi = float("nan")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"{name}={band!r} is out of range: the band must be a pair (w_b, w_h) with 0 < w_b < w_h rad/s, finite")
    return lo, hi


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """Return value if it is one of ``choices``, else raise listing them."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name}={value!r} is out of range: choose one of {', '.join(repr(c) for c in choices)}")
    return value
