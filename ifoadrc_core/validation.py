"""Argument validation of the whole core, with one error format.

Every check returns the validated value (converted) or raises a one-line ``ValueError``::

    name=value is out of range: rule

(or ``name=value is not allowed: rule`` for a value outside a set of choices or a combination
that is not allowed). The bottom layer: it imports nothing of the project.
"""
from __future__ import annotations

import math
import numbers
from typing import Any, Callable

import numpy as np

__all__ = ["ALGORITHMS", "out_of_range", "check_real", "check_finite", "check_positive", "check_nonneg",
           "check_int", "check_choice", "check_rated_speed"]

#: The three ADRC algorithms (observer kinds): IO-ADRC (linear ESO), FO-ADRC (FO-ESO), IFO-ADRC (IFO-ESO).
ALGORITHMS = ("io", "fo", "ifo")


def out_of_range(name: str, value: Any, rule: str) -> ValueError:
    """The error ``"name=value is out of range: rule"`` (returned, to be raised by the caller).

    Parameters
    ----------
    name : str
        Parameter name as the user wrote it.
    value : object
        The rejected value (shown with ``repr``).
    rule : str
        What an accepted value satisfies.

    Returns
    -------
    ValueError
    """
    return ValueError(f"{name}={value!r} is out of range: {rule}")


def check_real(name: str, value: Any, rule: str, ok: Callable[[float], bool] | None = None) -> float:
    """A finite real number (``bool`` excluded) that satisfies ``ok``.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    rule : str
        The rule stated in the error.
    ok : callable, optional
        Extra condition on ``float(value)``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or (ok is not None and not ok(float(value))):
        raise out_of_range(name, value, rule)
    return float(value)


def check_finite(name: str, value: Any, rule: str = "it must be a finite number") -> float:
    """``float(value)`` if it is finite (any value ``float()`` accepts, e.g. numpy scalars).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        Converted with ``float``.
    rule : str
        The rule stated in the error.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"`` (value after conversion).
    """
    value = float(value)
    if not math.isfinite(value):
        raise out_of_range(name, value, rule)
    return value


def check_positive(name: str, value: Any, what: str, upper: float | None = None, unit: str = "") -> float:
    """A finite number > 0 (and < ``upper`` if given).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check (an ``int`` or ``float``).
    what : str
        What the parameter is, e.g. ``"the sampling period"``.
    upper : float, optional
        Exclusive upper bound.
    unit : str
        Unit appended to the rule, with its leading space (``" s"``, ``" rad/s"``).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: <what> must be a finite number > 0<unit>"`` or
        ``"... must be 0 < name < upper<unit>"``.
    """
    bound = f"0 < {name} < {upper:.6g}{unit}" if upper is not None else f"a finite number > 0{unit}"
    return check_real(name, value, f"{what} must be {bound}", lambda v: v > 0 and (upper is None or v < upper))


def check_nonneg(name: str, value: Any, what: str, unit: str = "") -> float:
    """A finite number >= 0.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    what : str
        What the parameter is.
    unit : str
        Unit appended to the rule, with its leading space.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: <what> must be a finite number >= 0<unit>"``.
    """
    return check_real(name, value, f"{what} must be a finite number >= 0{unit}", lambda v: v >= 0)


def check_int(name: str, value: Any, lo: int, hi: int | None = None, rule: str | None = None, *,
              integral_float: bool = False) -> int:
    """An integer in ``lo..hi`` (``bool`` excluded).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check (Python or numpy integer).
    lo : int
        Smallest accepted value.
    hi : int, optional
        Largest accepted value (no upper bound if None).
    rule : str, optional
        The rule stated in the error; default ``"it must be an integer in lo..hi"`` (or
        ``">= lo"``).
    integral_float : bool
        Also accept a float with an integer value (``7.0``).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"``.
    """
    ok = isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, bool)
    if not ok and integral_float and isinstance(value, float) and value.is_integer():
        ok = True
    if not ok or int(value) < lo or (hi is not None and int(value) > hi):
        if rule is None:
            rule = f"it must be an integer in {lo}..{hi}" if hi is not None else f"it must be an integer >= {lo}"
        raise out_of_range(name, value, rule)
    return int(value)


def check_choice(name: str, value: Any, choices: tuple[str, ...], rule: str | None = None) -> str:
    """One of ``choices``.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    choices : tuple of str
        The accepted values.
    rule : str, optional
        The rule stated in the error; default ``"choose one of 'a', 'b'"``.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        ``"name=value is out of range: choose one of ..."``.
    """
    if not isinstance(value, str) or value not in choices:
        raise out_of_range(name, value, rule or f"choose one of {', '.join(repr(c) for c in choices)}")
    return value


def check_rated_speed(name: str, speed_rpm: float, rated_speed_rpm: float, allow_over_rated_speed: bool) -> float:
    """A speed reference within the motor's rated speed (or any speed when allowed).

    Parameters
    ----------
    name : str
        Parameter name (``"speed_ref_rpm"``).
    speed_rpm : float
        Speed reference (r/min); for a profile its largest magnitude.
    rated_speed_rpm : float
        Rated speed of the motor (r/min).
    allow_over_rated_speed : bool
        Accept any speed.

    Returns
    -------
    float
        ``speed_rpm``.

    Raises
    ------
    ValueError
        ``"name=value is out of range: |name| must be <= the rated speed R r/min unless
        allow_over_rated_speed=True"``.
    """
    if not allow_over_rated_speed and abs(speed_rpm) > rated_speed_rpm:
        raise out_of_range(name, speed_rpm, f"|{name}| must be <= the rated speed {rated_speed_rpm:g} r/min unless "
                                            f"allow_over_rated_speed=True")
    return speed_rpm
