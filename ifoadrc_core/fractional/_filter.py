"""The stateful discrete filter every discretization of s^r returns.

A :class:`FractionalFilter` is the cascade

    H(z) = gain * F(z) * prod_i (b0_i + b1_i z^-1 + b2_i z^-2) / (1 + a1_i z^-1 + a2_i z^-2)

of an optional FIR part F(z) = sum_j w_j z^-j (Grünwald–Letnikov) and second-order sections in
transposed direct form II (the fractional part of IRID/Oustaloup first, then the integer part).
Sections whose z^-2 (and z^-1) coefficients are all zero are first-order (zeroth-order) and carry
one (no) state, so the state dimension equals the order of H.

State coordinates (``state``, get/set) are those of the realization ``ss``:
``[x[n-1], ..., x[n-M+1]]`` (FIR past inputs, newest first) followed by the transposed-direct-form
states ``s1[, s2]`` of each section. ``step`` (pure Python, generated straight-line code, no numpy
for IIR cascades) and ``filter`` (scipy.signal.sosfilt with explicit ``zi``) continue the same state.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy import signal

from ..statespace import series

__all__ = ["FractionalFilter"]

#: Largest FIR memory for which dense ss/poles/zeros are formed (a (M-1)x(M-1) matrix).
DENSE_FIR_LIMIT = 4096


def _section_order(sec: np.ndarray) -> int:
    b0, b1, b2, _, a1, a2 = (float(c) for c in sec)
    if b2 != 0.0 or a2 != 0.0:
        return 2
    if b1 != 0.0 or a1 != 0.0:
        return 1
    return 0


def _lit(c: float) -> str:
    """Exact Python literal for a float (repr round-trips)."""
    return repr(float(c))


def _term(coef: float, var: str) -> str | None:
    if coef == 0.0:
        return None
    if coef == 1.0:
        return var
    if coef == -1.0:
        return f"-{var}"
    return f"{_lit(coef)}*{var}"


def _sum(terms: list[str | None]) -> str:
    """Join terms left to right (the same association as scipy's sosfilt)."""
    out = ""
    for t in terms:
        if t is None:
            continue
        if not out:
            out = t
        elif t.startswith("-"):
            out = f"{out} - {t[1:]}"
        else:
            out = f"{out} + {t}"
    return out or "0.0"


def _step_source(sos: np.ndarray, orders: list[int], offset: int, gain: float, fir: bool) -> str:
    """Straight-line Python for one sample through the cascade (TDF-II, sosfilt's operation order)."""
    lines = ["def step(x, s=s" + (", _fir=_fir" if fir else "") + "):"]
    if fir:
        lines.append("    x = _fir(x)")
    k = offset
    for sec, o in zip(sos, orders):
        b0, b1, b2, _, a1, a2 = (float(c) for c in sec)
        if o == 0:
            lines.append(f"    x = {_sum([_term(b0, 'x')])}")
            continue
        lines.append(f"    y = {_sum([_term(b0, 'x'), f's[{k}]'])}")
        if o == 2:
            lines.append(f"    s[{k}] = {_sum([_term(b1, 'x'), _term(-a1, 'y'), f's[{k + 1}]'])}")
            lines.append(f"    s[{k + 1}] = {_sum([_term(b2, 'x'), _term(-a2, 'y')])}")
        else:
            lines.append(f"    s[{k}] = {_sum([_term(b1, 'x'), _term(-a1, 'y')])}")
        lines.append("    x = y")
        k += o
    lines.append(f"    return {_sum([_term(gain, 'x')])}")
    return "\n".join(lines)


def _section_ss(sec: np.ndarray, o: int) -> tuple:
    """TDF-II section: y = b0 x + s1; s1' = (b1 - a1 b0) x - a1 s1 + s2; s2' = (b2 - a2 b0) x - a2 s1."""
    b0, b1, b2, _, a1, a2 = (float(c) for c in sec)
    D = np.array([[b0]])
    if o == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), D
    if o == 1:
        return np.array([[-a1]]), np.array([[b1 - a1 * b0]]), np.array([[1.0]]), D
    A = np.array([[-a1, 1.0], [-a2, 0.0]])
    B = np.array([[b1 - a1 * b0], [b2 - a2 * b0]])
    return A, B, np.array([[1.0, 0.0]]), D


class FractionalFilter:
    """Discrete approximation H(z) of s^r (see module docstring for the cascade and its state).

    Attributes: ``r`` (order of s^r), ``ts_s`` (sampling period, s), ``method``, ``order``
    (fit/filter order N; for ``gl`` the memory M), ``integer_order`` k and ``fractional_order``
    r - k of the split s^r = s^k * s^(r-k), ``options`` (the resolved design options),
    ``sos`` ((n, 6) sections, scipy layout), ``fir`` (GL taps or None) and ``gain``.
    Built by :func:`ifoadrc_core.fractional.discretize`; not normally constructed directly.
    """

    def __init__(self, *, r: float, ts_s: float, method: str, order: int, integer_order: int,
                 sos: np.ndarray, gain: float, fir: np.ndarray | None = None,
                 options: dict[str, Any] | None = None) -> None:
        self.r = float(r)
        self.ts_s = float(ts_s)
        self.method = method
        self.order = int(order)
        self.integer_order = int(integer_order)
        self.fractional_order = self.r - self.integer_order
        self.options = dict(options or {})
        sos = np.array(sos, dtype=float).reshape(-1, 6)
        if sos.shape[0] and not np.all(sos[:, 3] == 1.0):
            raise ValueError("sos: every section must be normalized to a0 = 1")
        self._sos = sos
        self._sos.setflags(write=False)
        self.gain = float(gain)
        self._fir = None if fir is None else np.array(fir, dtype=float).ravel()
        if self._fir is not None:
            self._fir.setflags(write=False)
        self._orders = [_section_order(sec) for sec in sos]
        self._n_fir = 0 if self._fir is None else self._fir.size - 1
        self._n_sec = sum(self._orders)
        self._ss: tuple | None = None
        self._build_step()

    # ----------------------------------------------------------------- construction helpers
    def _build_step(self) -> None:
        n_state = self._n_fir + self._n_sec
        self._s: list[float] = [0.0] * n_state  # section states live at [n_fir:]
        namespace: dict[str, Any] = {"s": self._s}
        if self._fir is not None:
            namespace["_fir"] = self._make_fir_step()
        src = _step_source(self._sos, self._orders, self._n_fir, self.gain, self._fir is not None)
        exec(compile(src, f"<FractionalFilter.step {self.method} r={self.r:g}>", "exec"), namespace)
        self._step_src = src
        #: one sample: y[n] = H(z) x[n]; pure Python, O(order) (FIR: one numpy dot of M taps).
        self.step = namespace["step"]

    def _make_fir_step(self):
        """FIR y = sum_j w_j x[n-j] on a doubled ring buffer (one contiguous slice, one dot)."""
        taps = self._fir
        m = taps.size
        self._ring = np.zeros(2 * m)
        self._pos = [0]  # index of the newest sample x[n] in the ring
        ring, pos, dot, fl = self._ring, self._pos, np.dot, float

        def fir(x: float) -> float:
            i = pos[0] - 1
            if i < 0:
                i = m - 1
            ring[i] = x
            ring[i + m] = x
            pos[0] = i
            return fl(dot(taps, ring[i:i + m]))

        return fir

    # ----------------------------------------------------------------- state
    @property
    def state(self) -> np.ndarray:
        """State vector in the coordinates of ``ss`` (copy)."""
        out = np.array(self._s, dtype=float)
        if self._n_fir:
            i, m = self._pos[0], self._fir.size
            out[: self._n_fir] = self._ring[i:i + m - 1]
        return out

    @state.setter
    def state(self, value: np.ndarray) -> None:
        v = np.asarray(value, dtype=float).ravel()
        n = self._n_fir + self._n_sec
        if v.size != n or not np.all(np.isfinite(v)):
            raise ValueError(f"state of size {v.size} is out of range: expected {n} finite values")
        self._s[:] = v.tolist()
        if self._n_fir:
            m = self._fir.size
            self._pos[0] = 0
            self._ring[:] = 0.0
            self._ring[: m - 1] = v[: self._n_fir]
            self._ring[m: 2 * m - 1] = v[: self._n_fir]

    def reset(self) -> None:
        """Zero the state (filter at rest)."""
        for i in range(len(self._s)):
            self._s[i] = 0.0
        if self._n_fir:
            self._ring[:] = 0.0
            self._pos[0] = 0

    # ----------------------------------------------------------------- block processing
    def filter(self, x: np.ndarray) -> np.ndarray:
        """Filter a block x (1-D) from the current state and leave the state at the block's end.

        Equals repeated :meth:`step` (to rounding, ~1e-12 relative): FIR by direct convolution
        (FFT convolution for M*len(x) > 5e7), sections by ``scipy.signal.sosfilt`` with ``zi``.

        Parameters
        ----------
        x : ndarray, shape (N,)
            Input block.

        Returns
        -------
        ndarray, shape (N,)
            Output block.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"x with shape {x.shape} is out of range: filter takes a 1-D array")
        if x.size == 0:
            return np.zeros(0)
        v = x
        if self._n_fir:
            m = self._fir.size
            past = self.state[: self._n_fir][::-1]  # oldest first
            ext = np.concatenate([past, x])
            if m * x.size > 5e7:
                v = signal.fftconvolve(ext, self._fir, mode="valid")
            else:
                v = np.convolve(ext, self._fir, mode="valid")
            newest_first = ext[::-1][: m - 1]
            i = 0
            self._pos[0] = i
            self._ring[: m - 1] = newest_first
            self._ring[m: 2 * m - 1] = newest_first
        if self._sos.shape[0]:
            zi = np.zeros((self._sos.shape[0], 2))
            k = self._n_fir
            for j, o in enumerate(self._orders):
                zi[j, :o] = self._s[k:k + o]
                k += o
            v, zf = signal.sosfilt(np.array(self._sos), v, zi=zi)
            k = self._n_fir
            for j, o in enumerate(self._orders):
                self._s[k:k + o] = zf[j, :o].tolist()
                k += o
        return v * self.gain if self.gain != 1.0 else np.array(v, dtype=float)

    def impulse(self, n: int) -> np.ndarray:
        """The impulse response from rest (this filter's state is not touched).

        Parameters
        ----------
        n : int
            Number of samples.

        Returns
        -------
        ndarray, shape (n,)
        """
        x = np.zeros(int(n))
        x[0] = 1.0
        return self._fresh().filter(x)

    def _fresh(self) -> "FractionalFilter":
        return FractionalFilter(r=self.r, ts_s=self.ts_s, method=self.method, order=self.order,
                                integer_order=self.integer_order, sos=self._sos, gain=self.gain,
                                fir=self._fir, options=self.options)

    # ----------------------------------------------------------------- linear-system views
    @property
    def sos(self) -> np.ndarray:
        """Second-order sections (n, 6) [b0 b1 b2 1 a1 a2] of the IIR part (read-only)."""
        return self._sos

    @property
    def fir(self) -> np.ndarray | None:
        """GL taps w_0..w_{M-1} (already scaled by ts^-r), or None (read-only)."""
        return self._fir

    def freqresp(self, w_rad_s: np.ndarray | float) -> np.ndarray:
        """Discrete frequency response ``H(e^{j w ts})``.

        Parameters
        ----------
        w_rad_s : float or ndarray
            Angular frequencies (rad/s).

        Returns
        -------
        complex or ndarray, complex
            H at ``w_rad_s`` (inf on an integrator pole).
        """
        w = np.asarray(w_rad_s, dtype=float)
        zinv = np.exp(-1j * w * self.ts_s)
        h = np.full(w.shape, self.gain, dtype=complex)
        if self._fir is not None:
            h *= np.polyval(self._fir[::-1], zinv)
        den = np.ones(w.shape, dtype=complex)
        for b0, b1, b2, _, a1, a2 in self._sos:
            h *= b0 + zinv * (b1 + zinv * b2)
            den *= 1.0 + zinv * (a1 + zinv * a2)
        pole = den == 0  # on an integrator pole (w = 0): infinite gain
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(pole, np.inf + 0j, h / np.where(pole, 1.0, den))
        return out

    @property
    def ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Discrete state space (A, B, C, D) of the whole operator, in the coordinates of ``state``.

        x[n+1] = A x[n] + B u[n], y[n] = C x[n] + D u[n]; A (k,k), B (k,1), C (1,k), D (1,1).
        The arrays are cached and read-only (copy before editing); the FIR part is a shift
        register of past inputs.
        """
        if self._ss is None:
            parts: list[tuple] = []
            if self._n_fir:
                n = self._n_fir
                if n > DENSE_FIR_LIMIT:
                    raise ValueError(f"memory={n + 1} is out of range: a dense state space is formed only "
                                     f"for memory <= {DENSE_FIR_LIMIT + 1}")
                A = np.eye(n, k=-1)
                B = np.zeros((n, 1))
                B[0, 0] = 1.0
                parts.append((A, B, self._fir[1:].reshape(1, n).copy(), np.array([[self._fir[0]]])))
            parts += [_section_ss(sec, o) for sec, o in zip(self._sos, self._orders)]
            sys = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1))
            for p in parts:
                sys = series(sys, p)
            A, B, C, D = sys
            self._ss = (A, B, C * self.gain, D * self.gain)
            for m in self._ss:
                m.setflags(write=False)
        return self._ss  # type: ignore[return-value]

    def _roots(self, which: str) -> np.ndarray:
        out: list[np.ndarray] = []
        if self._fir is not None:
            if self._n_fir > DENSE_FIR_LIMIT:
                raise ValueError(f"memory={self._n_fir + 1} is out of range: poles/zeros are computed only "
                                 f"for memory <= {DENSE_FIR_LIMIT + 1}")
            out.append(np.zeros(self._n_fir) if which == "p" else np.roots(self._fir))
        for sec, o in zip(self._sos, self._orders):
            if o:
                out.append(np.roots(sec[3:3 + o + 1] if which == "p" else sec[:o + 1]))
        return np.concatenate(out) if out else np.zeros(0)

    @property
    def poles(self) -> np.ndarray:
        """Poles in the z-plane (integrator poles are exactly 1.0)."""
        return self._roots("p")

    @property
    def zeros(self) -> np.ndarray:
        """Finite zeros in the z-plane."""
        return self._roots("z")

    @property
    def state_dim(self) -> int:
        """Dimension of ``state`` (= order of the realization)."""
        return self._n_fir + self._n_sec

    def __reduce__(self):
        return (_rebuild, (dict(r=self.r, ts_s=self.ts_s, method=self.method, order=self.order,
                                integer_order=self.integer_order, sos=np.array(self._sos), gain=self.gain,
                                fir=None if self._fir is None else np.array(self._fir),
                                options=self.options), self.state))

    def __repr__(self) -> str:
        return (f"FractionalFilter(r={self.r:g}, ts_s={self.ts_s:g}, method={self.method!r}, "
                f"order={self.order}, integer_order={self.integer_order}, state_dim={self.state_dim})")


def _rebuild(kwargs: dict, state: np.ndarray) -> FractionalFilter:
    f = FractionalFilter(**kwargs)
    f.state = state
    return f
