"""Argument validation shared by the discretization methods and the core's configurations
(``observers``, ``controllers``, ``plants``), with one-line ``ValueError`` messages."""
from __future__ import annotations

import math
import numbers
from typing import Any, Callable

import numpy as np

__all__ = ["check_real", "check_r", "check_ts", "check_int", "check_positive", "check_band", "check_choice"]


def check_real(name: str, value: Any, rule: str, ok: Callable[[float], bool] | None = None) -> float:
    """Return value as float if it is a finite real number (and ``ok(value)``), else raise
    ``ValueError("<name>=<value> is out of range: <rule>")``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or (ok is not None and not ok(float(value))):
        raise ValueError(f"{name}={value!r} is out of range: {rule}")
    return float(value)


def check_r(r: float) -> float:
    """Return r as float; refuse non-finite, non-real and zero orders."""
    return check_real("r", r, "the fractional order must be a finite real number other than 0", lambda v: v != 0)


def check_ts(ts_s: float) -> float:
    """Return the sampling period in s as float; refuse ts <= 0 and non-finite values."""
    return check_real("ts_s", ts_s, "the sampling period must be a finite number > 0 s", lambda v: v > 0)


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
    bound = f"0 < {name} < {upper:.6g}{unit}" if upper is not None else f"a finite number > 0{unit}"
    return check_real(name, value, f"{what} must be {bound}", lambda v: v > 0 and (upper is None or v < upper))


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
