"""Time profiles for references and load torques: steps, ramps, piecewise-constant tables, sums.

Every profile is a callable ``f(t_s) -> float`` and a frozen dataclass (so scenarios stay
hashable and printable); any other ``Callable[[float], float]`` works wherever a profile does.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Callable, Union

from ..validation import check_finite

__all__ = ["Constant", "Step", "Ramp", "Piecewise", "Sum", "ProfileLike", "as_profile"]

ProfileLike = Union[float, int, Callable[[float], float]]


@dataclass(frozen=True)
class Constant:
    """f(t) = value."""

    value: float

    def __post_init__(self) -> None:
        check_finite("value", self.value)

    def __call__(self, t_s: float) -> float:
        return self.value


@dataclass(frozen=True)
class Step:
    """f(t) = initial for t < t0_s, final for t >= t0_s."""

    t0_s: float = 0.0
    initial: float = 0.0
    final: float = 1.0

    def __post_init__(self) -> None:
        check_finite("t0_s", self.t0_s), check_finite("initial", self.initial), check_finite("final", self.final)

    def __call__(self, t_s: float) -> float:
        return self.final if t_s >= self.t0_s else self.initial


@dataclass(frozen=True)
class Ramp:
    """Linear from ``initial`` at t0_s to ``final`` at t1_s, constant outside."""

    t0_s: float
    t1_s: float
    initial: float
    final: float

    def __post_init__(self) -> None:
        if not (check_finite("t1_s", self.t1_s) > check_finite("t0_s", self.t0_s)):
            raise ValueError(f"t1_s={self.t1_s!r} is out of range: a ramp needs t1_s > t0_s={self.t0_s!r}")
        check_finite("initial", self.initial), check_finite("final", self.final)

    def __call__(self, t_s: float) -> float:
        if t_s <= self.t0_s:
            return self.initial
        if t_s >= self.t1_s:
            return self.final
        return self.initial + (self.final - self.initial) * (t_s - self.t0_s) / (self.t1_s - self.t0_s)


@dataclass(frozen=True)
class Piecewise:
    """Piecewise-constant table: value ``values[i]`` from ``times_s[i]`` on (``initial`` before)."""

    times_s: tuple[float, ...]
    values: tuple[float, ...]
    initial: float = 0.0

    def __post_init__(self) -> None:
        times = tuple(check_finite("times_s", t) for t in self.times_s)
        values = tuple(check_finite("values", v) for v in self.values)
        if len(times) != len(values):
            raise ValueError(f"times_s has {len(times)} entries and values {len(values)}: they must be equal")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"times_s={times!r} is not allowed: the times must be strictly increasing")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "values", values)

    def __call__(self, t_s: float) -> float:
        i = bisect.bisect_right(self.times_s, t_s)
        return self.values[i - 1] if i else self.initial


@dataclass(frozen=True)
class Sum:
    """f(t) = sum of the parts."""

    parts: tuple[Callable[[float], float], ...]

    def __call__(self, t_s: float) -> float:
        return sum(p(t_s) for p in self.parts)


def as_profile(value: ProfileLike) -> Callable[[float], float]:
    """A profile from a number or a callable.

    Parameters
    ----------
    value : float or callable
        A number (finite) becomes :class:`Constant`; a callable ``f(t_s)`` is returned as is.

    Returns
    -------
    callable
        ``f(t_s) -> float``.
    """
    if callable(value):
        return value
    return Constant(check_finite("value", value))
