"""LTI plant ``G(s) = b / (s^m + a_{m-1} s^{m-1} + ... + a_0)`` (``eq_6``) with a disturbance, exact ZOH.

Continuous law (``eq_7``), states ``x = (y, y', ..., y^(m-1))``:

    y^(m) = -a_{m-1} y^(m-1) - ... - a_0 y + b u + d_in          (input side, d at the m-th derivative)
    y_meas = y + d_out                                             (output side)

Both u and d_in are held over a sample (ZOH), so ``x[k+1] = Phi x[k] + Gamma (b u[k] + d_in[k])``
is exact (``Phi = exp(A ts)``, ``Gamma = int_0^ts exp(A t) dt e_m``, from one matrix exponential).
Sample convention: ``y_k = output`` is measured, u_k computed, then ``step(u_k)`` advances one ts.
The Section V plant ``b/(s (s + a_o))`` (``eq_53_``) is ``ifoadrc_core.presets.section5_plant()``.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.linalg import expm

from .._jit import entry, jit
from ..validation import check_real

__all__ = ["LTIPlantParams", "LTIPlant", "BatchLTIPlant", "zoh_matrices", "DISTURBANCE_SIDES"]

DISTURBANCE_SIDES = ("input", "output")


@dataclass(frozen=True)
class LTIPlantParams:
    """``b / (s^m + a_{m-1} s^{m-1} + ... + a_0)``.

    a : ``(a_0, a_1, ..., a_{m-1})`` (m = len(a) >= 1); Section V: ``(0, a_o)``.
    b : high-frequency gain (nonzero), units of y / (u s^m).
    ts_s : sampling period of the ZOH discretization, s.
    disturbance_side : ``"input"`` (d added to y^(m) as in ``eq_7``, i.e. an input disturbance
        d/b) or ``"output"`` (d added to the measured y).
    """

    a: tuple[float, ...]
    b: float
    ts_s: float
    disturbance_side: str = "input"

    def __post_init__(self) -> None:
        a = tuple(self.a) if not isinstance(self.a, numbers.Real) else (self.a,)
        if len(a) < 1:
            raise ValueError("a=() is out of range: the plant needs m >= 1 coefficients a_0..a_{m-1}")
        object.__setattr__(self, "a", tuple(check_real(f"a[{i}]", v, "plant coefficients must be finite")
                                            for i, v in enumerate(a)))
        b = check_real("b", self.b, "the plant gain b must be a finite nonzero number")
        if b == 0.0:
            raise ValueError("b=0.0 is out of range: the plant gain b must be a finite nonzero number")
        object.__setattr__(self, "b", b)
        ts = check_real("ts_s", self.ts_s, "the sampling period must be a finite number > 0 s")
        if ts <= 0:
            raise ValueError(f"ts_s={self.ts_s!r} is out of range: the sampling period must be a finite number > 0 s")
        object.__setattr__(self, "ts_s", ts)
        if self.disturbance_side not in DISTURBANCE_SIDES:
            raise ValueError(f"disturbance_side={self.disturbance_side!r} is out of range: choose 'input' or 'output'")

    @property
    def m(self) -> int:
        """Plant order."""
        return len(self.a)

    def continuous_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The continuous plant as a state space.

        Returns
        -------
        tuple of ndarray
            ``(A, B, C, D)`` in the states (y, ..., y^(m-1)), input u, output y.
        """
        m = self.m
        A = np.zeros((m, m))
        A[:-1, 1:] = np.eye(m - 1)
        A[-1, :] = -np.asarray(self.a)
        B = np.zeros((m, 1))
        B[-1, 0] = self.b
        C = np.zeros((1, m))
        C[0, 0] = 1.0
        return A, B, C, np.zeros((1, 1))

    def freqresp(self, w_rad_s: np.ndarray) -> np.ndarray:
        """Continuous ``G(j w) = b / ((jw)^m + ... + a_0)``.

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        ndarray, complex
        """
        s = 1j * np.asarray(w_rad_s, dtype=float)
        return self.b / (s ** self.m + sum(a * s ** i for i, a in enumerate(self.a)))


def zoh_matrices(p: LTIPlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of the plant.

    Parameters
    ----------
    p : LTIPlantParams
        The plant and its sample period.

    Returns
    -------
    (Phi, Gamma) : tuple of ndarray
        ``x[k+1] = Phi x + Gamma v`` with ``v = b u + d_in`` held over the sample.
    """
    A, _, _, _ = p.continuous_ss()
    m = p.m
    big = np.zeros((m + 1, m + 1))
    big[:m, :m] = A * p.ts_s
    big[m - 1, m] = p.ts_s
    e = expm(big)
    return e[:m, :m], e[:m, m].copy()


@jit
def lti_advance(buf, v):
    """``x <- Phi x + Gamma v`` on the packed ``buf = [m, Phi (row-major), Gamma, x, scratch (m)]``;
    returns y = x_0.

    Row i: ``Phi[i, 0] x_0 + ... + Phi[i, m-1] x_{m-1} + Gamma[i] v``, summed left to right.
    """
    m = int(buf[0])
    og = 1 + m * m
    ox = og + m
    on = ox + m
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += buf[1 + i * m + j] * buf[ox + j]
        acc += buf[og + i] * v
        buf[on + i] = acc
    for i in range(m):
        buf[ox + i] = buf[on + i]
    return buf[ox]


_ADVANCE_SIG = "float64(float64[::1], float64)"


def _first_advance(buf: np.ndarray, v: float) -> float:
    """Compile (or load) :func:`lti_advance` on the first sample of the process, then use it."""
    global _advance
    _advance = entry(lti_advance, _ADVANCE_SIG)
    return _advance(buf, v)


_advance = _first_advance


class LTIPlant:
    """Sampled LTI plant (see the module docstring).

    ``output`` is y_k (measured, with an output disturbance if that side is chosen); ``step(u, d)``
    advances one sample under ZOH u_k (and d_k) and returns y_{k+1}. The disturbance is ``d`` given
    to :meth:`step` (default 0) plus ``disturbance(t_k)`` if a function of time (s) was given.
    """

    def __init__(self, params: LTIPlantParams, disturbance: Callable[[float], float] | None = None,
                 x0: Sequence[float] | None = None) -> None:
        self.params = params
        self._phi, self._gam = zoh_matrices(params)
        self._b = params.b
        self._d_fun = disturbance
        self._out = params.disturbance_side == "output"
        self._x0 = np.zeros(params.m) if x0 is None else np.asarray(x0, dtype=float).copy()
        if self._x0.shape != (params.m,):
            raise ValueError(f"x0 of shape {self._x0.shape} is out of range: expected {params.m} values "
                             f"(y, ..., y^(m-1))")
        m = params.m
        self._buf = np.concatenate([[m], self._phi.ravel(), self._gam, np.zeros(2 * m)])
        self._x = self._buf[1 + m * m + m:1 + m * m + 2 * m]  # (y, ..., y^(m-1)), a view of the kernel's array
        self.reset()

    def __getstate__(self) -> dict:
        st = dict(self.__dict__)
        del st["_x"]  # a view of _buf: rebuilt
        return st

    def __setstate__(self, st: dict) -> None:
        self.__dict__.update(st)
        m = self.params.m
        self._x = self._buf[1 + m * m + m:1 + m * m + 2 * m]

    def reset(self) -> None:
        """Back to x0 at t = 0."""
        self._x[:] = self._x0
        self._k = 0
        self._d_out = 0.0

    @property
    def t_s(self) -> float:
        """Time of the current sample, s."""
        return self._k * self.params.ts_s

    @property
    def state(self) -> np.ndarray:
        """``(y, y', ..., y^(m-1))`` at the current sample (without output disturbance)."""
        return self._x.copy()

    @property
    def output(self) -> float:
        """Measured y_k (plus the output disturbance when ``disturbance_side="output"``)."""
        if not self._out:
            return self._x.item(0)
        y = self._x.item(0) + self._d_out
        if self._d_fun is not None:
            y += self._d_fun(self.t_s)
        return y

    def step(self, u: float, d: float = 0.0) -> float:
        """Advance one sample with u_k held.

        Input side: d_k (plus ``disturbance(t_k)``) is held with u_k. Output side: d is the output
        disturbance of the new sample k+1 (``disturbance(t_{k+1})`` is added by ``output``).

        Parameters
        ----------
        u : float
            Input u_k.
        d : float
            Disturbance (units of y / s^m on the input side, of y on the output side).

        Returns
        -------
        float
            y_{k+1}.
        """
        if self._out:
            v = self._b * u
            self._d_out = d
        else:
            v = self._b * u + d
            if self._d_fun is not None:
                v += self._d_fun(self.t_s)
        _advance(self._buf, v)
        self._k += 1
        return self.output

    def simulate(self, u: np.ndarray, d: np.ndarray | None = None) -> np.ndarray:
        """Step through an input sequence (continues the state).

        Parameters
        ----------
        u : ndarray, shape (N,)
            u_0..u_{N-1}.
        d : ndarray, shape (N,), optional
            Disturbances, zero if not given.

        Returns
        -------
        ndarray, shape (N,)
            y_1..y_N.
        """
        u = np.asarray(u, dtype=float)
        dd = np.zeros_like(u) if d is None else np.asarray(d, dtype=float)
        return np.array([self.step(ui, di) for ui, di in zip(u, dd)])


class BatchLTIPlant:
    """Many LTI plants of the same order m, stepped together: ``step(u (S,), d (S,)) -> y (S,)``."""

    def __init__(self, params: Sequence[LTIPlantParams]) -> None:
        params = list(params)
        if not params:
            raise ValueError("params=[] is out of range: give at least one plant")
        m = params[0].m
        if any(p.m != m for p in params) or any(p.ts_s != params[0].ts_s for p in params):
            raise ValueError("params is out of range: all plants of a batch need the same order m and ts_s")
        if any(p.disturbance_side != "input" for p in params):
            raise ValueError("disturbance_side is out of range: the batch plant models input disturbances only")
        self.params = params
        mats = [zoh_matrices(p) for p in params]
        self._phi = np.stack([m_[0] for m_ in mats])
        self._gam = np.stack([m_[1] for m_ in mats])
        self._b = np.array([p.b for p in params])
        self._x = np.zeros((len(params), m))

    def reset(self) -> None:
        """All plants at rest."""
        self._x[:] = 0.0

    @property
    def output(self) -> np.ndarray:
        """y_k of every plant (copy)."""
        return self._x[:, 0].copy()

    def step(self, u: np.ndarray, d: np.ndarray | None = None) -> np.ndarray:
        """Advance every plant one sample.

        Parameters
        ----------
        u : ndarray, shape (S,)
            Inputs.
        d : ndarray, shape (S,), optional
            Input disturbances.

        Returns
        -------
        ndarray, shape (S,)
            y_{k+1} of every plant.
        """
        v = self._b * u if d is None else self._b * u + d
        x = self._x
        m = x.shape[1]
        new = self._gam * v[:, None]
        for j in range(m):
            new += self._phi[:, :, j] * x[:, j:j + 1]
        self._x = new
        return new[:, 0].copy()
