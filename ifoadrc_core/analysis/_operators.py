"""Operators ``op(r)`` giving ``s^r`` on a set of points, for the loop equations of ``_loop``:
continuous ``(jw)^r``, ``s^r`` at complex points, and the frequency response of a discretized
``s^r`` (``ifoadrc_core.fractional.discretize``).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..fractional import discretize

Operator = Callable[[float], np.ndarray]


class ContinuousOperator:
    """``op(r) = (j w)^r`` on the grid ``w`` (rad/s, > 0), principal branch.

    ``row_form = "derivative"``: the solver writes the observer rows as ``s^rho Z_i = ...``.
    """

    row_form = "derivative"

    def __init__(self, w_rad_s: np.ndarray) -> None:
        self.w_rad_s = np.asarray(w_rad_s, dtype=float)
        if np.any(self.w_rad_s <= 0):
            raise ValueError("w_rad_s has entries <= 0: frequencies must be positive")
        self._cache: dict[float, np.ndarray] = {}

    def at(self, w_rad_s: np.ndarray) -> "ContinuousOperator":
        """The operator on another frequency grid.

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        ContinuousOperator
        """
        return ContinuousOperator(w_rad_s)

    def __call__(self, r: float) -> np.ndarray:
        r = float(r)
        if r not in self._cache:
            if r == round(r):
                self._cache[r] = (1j * self.w_rad_s) ** int(round(r))
            else:
                self._cache[r] = self.w_rad_s ** r * np.exp(0.5j * np.pi * r)
        return self._cache[r]


class LaplaceOperator:
    """``op(r) = s^r`` (principal branch) at complex points ``s`` off the negative real axis, for
    evaluating the loop anywhere in the s-plane (e.g. on a Laplace-inversion contour)."""

    row_form = "derivative"

    def __init__(self, s: np.ndarray) -> None:
        self.s = np.asarray(s, dtype=complex)
        self._log = np.log(self.s)
        self._cache: dict[float, np.ndarray] = {}

    def __call__(self, r: float) -> np.ndarray:
        r = float(r)
        if r not in self._cache:
            self._cache[r] = self.s ** int(round(r)) if r == round(r) else np.exp(r * self._log)
        return self._cache[r]


class DiscreteOperator:
    """``op(r)`` = frequency response of a discretized ``s^r`` at ``z = exp(j w ts)``.

    Uses ``ifoadrc_core.fractional.discretize(r, ts_s, method, order, **options)``.
    integer: ``"rule"`` (the whole ``s^r`` from ``discretize``, integer parts by its
    ``integer_rule``) or ``"continuous"`` (integer parts ``(jw)^k`` exact, only the fractional
    part ``s^(r-k)`` discretized, ``k = trunc(r)``: isolates the fractional approximation).
    """

    _INTEGER = ("rule", "continuous")
    row_form = "integral"  # observer rows Z_i = s^-rho (...): the discrete integrators themselves

    def __init__(self, w_rad_s: np.ndarray, ts_s: float, method: str = "irid", order: int | None = 7,
                 integer: str = "rule", **options) -> None:
        if integer not in self._INTEGER:
            raise ValueError(f"integer={integer!r} is not allowed: choose one of {', '.join(self._INTEGER)}")
        if not ts_s > 0:
            raise ValueError(f"ts_s={ts_s!r} is out of range: the sample time must be > 0")
        self.w_rad_s = np.asarray(w_rad_s, dtype=float)
        self.ts_s, self.method, self.order, self.integer = float(ts_s), method, order, integer
        self.options = options
        self._cont = ContinuousOperator(self.w_rad_s)
        self._cache: dict[float, np.ndarray] = {}
        self.filters: dict[float, object] = {}

    def at(self, w_rad_s: np.ndarray) -> "DiscreteOperator":
        """The same discretized operators on another frequency grid (filters are shared).

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        DiscreteOperator
        """
        new = object.__new__(DiscreteOperator)
        new.__dict__.update(self.__dict__)
        new.w_rad_s = np.asarray(w_rad_s, dtype=float)
        new._cont = ContinuousOperator(new.w_rad_s)
        new._cache = {}
        return new

    def _discrete(self, r: float) -> np.ndarray:
        if r not in self.filters:
            self.filters[r] = discretize(r, self.ts_s, method=self.method, order=self.order, **self.options)
        return np.asarray(self.filters[r].freqresp(self.w_rad_s), dtype=complex)

    def __call__(self, r: float) -> np.ndarray:
        r = float(r)
        if r in self._cache:
            return self._cache[r]
        k = math.trunc(r)
        if r == 0.0:
            out = np.ones_like(self.w_rad_s, dtype=complex)
        elif self.integer == "rule":
            out = self._discrete(r)
        else:
            out = self._cont(k) * (self._discrete(r - k) if r != k else 1.0)
        self._cache[r] = out
        return out
