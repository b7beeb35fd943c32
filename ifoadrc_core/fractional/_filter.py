"""The stateful discrete filter every discretization of s^r returns.

A :class:`FractionalFilter` is the cascade

    H(z) = gain * F(z) * prod_i (b0_i + b1_i z^-1 + b2_i z^-2) / (1 + a1_i z^-1 + a2_i z^-2)

of an optional FIR part F(z) = sum_j w_j z^-j (Grünwald–Letnikov) and second-order sections in
transposed direct form II (the fractional part of IRID/Oustaloup first, then the integer part).
Sections whose z^-2 (and z^-1) coefficients are all zero are first-order (zeroth-order) and carry
one (no) state, so the state dimension equals the order of H.

State coordinates (``state``, get/set) are those of the realization ``ss``:
``[x[n-1], ..., x[n-M+1]]`` (FIR past inputs, newest first) followed by the transposed-direct-form
states ``s1[, s2]`` of each section. ``step`` (the compiled :func:`cascade_step`, one sample) and
``filter`` (scipy.signal.sosfilt with explicit ``zi``) continue the same state.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy import signal

from .._jit import entry, jit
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


@jit
def cascade_step(buf, x):
    """One sample y[n] = H(z) x[n] through the packed filter ``buf`` (layout: ``FractionalFilter._build_step``).

    FIR part (GL): the ring of the last M inputs, y = sum_j w_j x[n-j]. Then each section in
    transposed direct form II, the operation order of ``scipy.signal.sosfilt``:

        y = b0 x + s1;   s1 = b1 x - a1 y + s2;   s2 = b2 x - a2 y;   x = y

    (first-order sections carry s1 only, zeroth-order ones none), and the gain last.
    """
    n_sec = int(buf[0])
    m = int(buf[1])
    oc = _HEADER
    os_ = oc + 6 * n_sec
    n_state = int(buf[3])
    ot = os_ + n_state
    if m > 0:
        oring = ot + m
        i = int(buf[2]) - 1
        if i < 0:
            i = m - 1
        buf[oring + i] = x
        buf[oring + i + m] = x
        buf[2] = i
        acc = 0.0
        for j in range(m):
            acc += buf[ot + j] * buf[oring + i + j]
        x = acc
    k = os_ + (m - 1 if m > 0 else 0)
    for q in range(n_sec):
        c = oc + 6 * q
        b0, b1, b2, a1, a2, order = buf[c], buf[c + 1], buf[c + 2], buf[c + 3], buf[c + 4], buf[c + 5]
        if order == 0.0:
            x = b0 * x
            continue
        y = b0 * x + buf[k]
        if order == 2.0:
            buf[k] = b1 * x - a1 * y + buf[k + 1]
            buf[k + 1] = b2 * x - a2 * y
            k += 2
        else:
            buf[k] = b1 * x - a1 * y
            k += 1
        x = y
    return buf[4] * x


@jit
def cascade_step_lanes(C, o, x, free):
    """:func:`cascade_step` of L filters packed column-wise in ``C[o:, l]`` (each column a
    :func:`cascade_step` buffer) that share their coefficients (read from column 0; states and FIR
    rings per column), inputs ``x[l]``: the same operations per filter, in the same order. ``x`` is
    overwritten with the outputs; ``free[l]`` receives the next sample's output for a zero input (the
    free response of the updated states, ``F`` of the next sample: linearity gives its output
    ``F + D x``, ``D = gain w_0 prod b0``), accumulated along the same loops:

        FIR:      F = sum_{j >= 1} w_j x[n+1-j]
        sections: F = b0 F + s1'   (s1' the updated state; zeroth-order: F = b0 F)
        gain:     F = gain F
    """
    L = x.shape[0]
    n_sec = int(C[o, 0])
    m = int(C[o + 1, 0])
    oc = o + _HEADER
    os_ = oc + 6 * n_sec
    ot = os_ + int(C[o + 3, 0])
    for lane in range(L):
        free[lane] = 0.0
    if m > 0:
        oring = ot + m
        i = int(C[o + 2, 0]) - 1
        if i < 0:
            i = m - 1
        for lane in range(L):
            C[oring + i, lane] = x[lane]
            C[oring + i + m, lane] = x[lane]
            C[o + 2, lane] = i
            x[lane] = 0.0
        for j in range(m - 1):  # x[n-j] is x[(n+1)-(j+1)] of the next sample
            w, w_next = C[ot + j, 0], C[ot + j + 1, 0]
            for lane in range(L):
                xr = C[oring + i + j, lane]
                x[lane] += w * xr
                free[lane] += w_next * xr
        w = C[ot + m - 1, 0]
        for lane in range(L):
            x[lane] += w * C[oring + i + m - 1, lane]
    k = os_ + (m - 1 if m > 0 else 0)
    for q in range(n_sec):
        c = oc + 6 * q
        b0, b1, b2, a1, a2, order = C[c, 0], C[c + 1, 0], C[c + 2, 0], C[c + 3, 0], C[c + 4, 0], C[c + 5, 0]
        if order == 0.0:
            for lane in range(L):
                x[lane] = b0 * x[lane]
                free[lane] = b0 * free[lane]
            continue
        if order == 2.0:
            for lane in range(L):
                xl = x[lane]
                yl = b0 * xl + C[k, lane]
                s1 = b1 * xl - a1 * yl + C[k + 1, lane]
                C[k, lane] = s1
                C[k + 1, lane] = b2 * xl - a2 * yl
                x[lane] = yl
                free[lane] = b0 * free[lane] + s1
            k += 2
        else:
            for lane in range(L):
                xl = x[lane]
                yl = b0 * xl + C[k, lane]
                s1 = b1 * xl - a1 * yl
                C[k, lane] = s1
                x[lane] = yl
                free[lane] = b0 * free[lane] + s1
            k += 1
    g = C[o + 4, 0]
    for lane in range(L):
        x[lane] = g * x[lane]
        free[lane] = g * free[lane]


_HEADER = 5  # n_sec, M (FIR taps, 0: none), ring position, state dimension (incl. FIR), gain
_STEP_SIG = "float64(float64[::1], float64)"


def _first_step(buf: np.ndarray, x: float) -> float:
    """Compile (or load) :func:`cascade_step` on the first sample of the process, then use it."""
    global _step
    _step = entry(cascade_step, _STEP_SIG)
    return _step(buf, x)


_step = _first_step  # filters that are only composed into a controller never compile it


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
        """Pack coefficients, state and FIR ring into one array for :func:`cascade_step`."""
        n_sec = self._sos.shape[0]
        m = 0 if self._fir is None else self._fir.size
        n_state = self._n_fir + self._n_sec
        buf = np.zeros(_HEADER + 6 * n_sec + n_state + 3 * m)
        buf[:_HEADER] = (n_sec, m, 0, n_state, self.gain)
        coef = buf[_HEADER:_HEADER + 6 * n_sec].reshape(max(n_sec, 0), 6)
        if n_sec:
            coef[:, :3] = self._sos[:, :3]
            coef[:, 3:5] = self._sos[:, 4:6]
            coef[:, 5] = self._orders
        o = _HEADER + 6 * n_sec
        self._buf = buf
        self._s = buf[o:o + n_state]  # section states live at [n_fir:]
        if m:
            buf[o + n_state:o + n_state + m] = self._fir
            self._ring = buf[o + n_state + m:]

    def step(self, x: float) -> float:
        """One sample: y[n] = H(z) x[n] (compiled, O(order); FIR: O(M))."""
        return _step(self._buf, x)

    @property
    def _pos(self) -> int:
        """Index of the newest sample x[n] in the FIR ring."""
        return int(self._buf[2])

    @_pos.setter
    def _pos(self, i: int) -> None:
        self._buf[2] = i

    # ----------------------------------------------------------------- state
    @property
    def state(self) -> np.ndarray:
        """State vector in the coordinates of ``ss`` (copy)."""
        out = np.array(self._s, dtype=float)
        if self._n_fir:
            i, m = self._pos, self._fir.size
            out[: self._n_fir] = self._ring[i:i + m - 1]
        return out

    @state.setter
    def state(self, value: np.ndarray) -> None:
        v = np.asarray(value, dtype=float).ravel()
        n = self._n_fir + self._n_sec
        if v.size != n or not np.all(np.isfinite(v)):
            raise ValueError(f"state of size {v.size} is out of range: expected {n} finite values")
        self._s[:] = v
        if self._n_fir:
            m = self._fir.size
            self._pos = 0
            self._ring[:] = 0.0
            self._ring[: m - 1] = v[: self._n_fir]
            self._ring[m: 2 * m - 1] = v[: self._n_fir]

    def reset(self) -> None:
        """Zero the state (filter at rest)."""
        self._s[:] = 0.0
        if self._n_fir:
            self._ring[:] = 0.0
            self._pos = 0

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
            self._pos = 0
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
                self._s[k:k + o] = zf[j, :o]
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
