"""The compiled per-sample kernel of :class:`ADRCController` (numba, one packed state array).

A sample of the composed controller (``x`` the state, ``e = [r, y, u, dr]``, the matrices of
``_Realization``: the IO/FO/IFO-ESO of ``eq_10`` / ``eq_56_`` / ``eq:IO-ESO2`` and the law
``eq_8_`` with ``u0`` of ``eq_12`` / ``eq_13``):

    u_cmd = c x + d_r r + d_y y + d_dr dr           (closed-loop command, no dependence on u)
    u     = clip(u_cmd + fade, lo, hi);  fade <- fade * decay      (bumpless switch, limits)
    x    <- A x + B e                               (the applied u goes to the observer)

:func:`adrc_sample` does exactly these three lines as scalar loops over fixed arrays (portable
to C as written). Everything a sample reads or writes lives in one float64 array ``buf`` (see
:func:`layout`), so a call from Python passes one array and two numbers (numba's argument
conversion is the main cost of a call from Python). Sums run left to right in the order of the
pure-Python reference (``_reference``): for small K (the IO-ADRC) both give the same bits.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .._jit import entry, jit, python

__all__ = ["CompiledKernel", "KernelCommon", "adrc_sample", "observer_outputs", "outputs_function", "layout",
           "HEADER"]

#: Header of ``buf``: fade, decay, u_min, u_max, K, n_dr, history capacity, history length, history position.
HEADER = 9
_FADE, _DECAY, _LO, _HI, _K, _NDR, _CAP, _HLEN, _HPOS = range(HEADER)
_NO_DR = np.zeros(0)


@jit
def layout(buf):
    """Offsets in ``buf`` after the header: state x (K), record [x_k, u, r, y, dr] (K + 3 + n_dr),
    A^T (K*K; A[i, j] at oA + j K + i), B^T (K*(3 + n_dr), columns [r, y, u, dr]),
    c (K), d (2 + n_dr: [r, y, dr]), history ring (capacity x [r, y, u])."""
    K = int(buf[_K])
    nd = int(buf[_NDR])
    ox = HEADER
    orec = ox + K
    oA = orec + K + 3 + nd
    oB = oA + K * K
    oc = oB + K * (3 + nd)
    od = oc + K
    oh = od + 2 + nd
    return K, nd, ox, orec, oA, oB, oc, od, oh


@jit
def adrc_sample(buf, acc, r, y, dr, has_dr, u_applied, has_applied):
    """One sample (module docstring): command, limits, record, state update; returns the applied u.
    ``acc``: scratch of K values (the new state, accumulated)."""
    K, nd, ox, orec, oA, oB, oc, od, oh = layout(buf)
    x, A, B, c, d = buf[ox:ox + K], buf[oA:oB], buf[oB:oc], buf[oc:od], buf[od:oh]
    # u_cmd = c x + d_r r + d_y y + d_dr dr
    u = 0.0
    for i in range(K):
        u += c[i] * x[i]
    u += d[0] * r
    u += d[1] * y
    if has_dr:
        for j in range(nd):
            u += d[2 + j] * dr[j]
    # bumpless fade and limits
    f = buf[_FADE]
    if f != 0.0:
        u += f
        f *= buf[_DECAY]
        buf[_FADE] = f if (f > 1e-300 or f < -1e-300) else 0.0
    if u > buf[_HI]:
        u = buf[_HI]
    elif u < buf[_LO]:
        u = buf[_LO]
    if has_applied:
        u = u_applied
    # record of this sample [x_k, u, r, y, dr]
    for i in range(K):
        buf[orec + i] = x[i]
    buf[orec + K] = u
    buf[orec + K + 1] = r
    buf[orec + K + 2] = y
    for j in range(nd):
        buf[orec + K + 3 + j] = dr[j] if has_dr else 0.0
    # x <- A x + B [r, y, u, dr]: A and B are stored by columns (A[i, j] = A[j K + i]) so that the
    # inner loop is contiguous (vectorizable) while each row is still summed left to right:
    # A[i, 0] x_0 + ... + A[i, K-1] x_{K-1} + B[i, 0] r + B[i, 1] y + B[i, 2] u (+ B[i, 3 + j] dr_j)
    for i in range(K):
        acc[i] = 0.0
    for j in range(K):
        xj = x[j]
        for i in range(K):
            acc[i] += A[j * K + i] * xj
    ne = 3 + nd if has_dr else 3
    for j in range(ne):
        e = r if j == 0 else (y if j == 1 else (u if j == 2 else dr[j - 3]))
        for i in range(K):
            acc[i] += B[j * K + i] * e
    for i in range(K):
        x[i] = acc[i]
    # warm-start history ring of (r, y, u)
    cap = int(buf[_CAP])
    if cap > 0:
        p = int(buf[_HPOS])
        buf[oh + 3 * p] = r
        buf[oh + 3 * p + 1] = y
        buf[oh + 3 * p + 2] = u
        buf[_HPOS] = (p + 1) % cap
        if buf[_HLEN] < cap:
            buf[_HLEN] += 1.0
    return u


@jit
def adrc_step(buf, r, y):
    """The common sample: no reference derivatives, the computed u applied."""
    return adrc_sample(buf, np.empty(int(buf[_K])), r, y, buf[:0], False, 0.0, False)


@jit
def adrc_step_general(buf, r, y, dr, u_applied, has_applied):
    """A sample with reference derivatives and/or an externally applied u."""
    return adrc_sample(buf, np.empty(int(buf[_K])), r, y, dr, True, u_applied, has_applied)


@jit
def observer_outputs(est, rec, out):
    """``out = est @ rec``, each row summed left to right: the signals ``[z_1..z_{n+1}, q_hat, u0]``
    of the last sample from the record ``[x_k, u, r, y, dr]`` (``ADRCController.estimates``)."""
    for i in range(est.shape[0]):
        s = 0.0
        for j in range(est.shape[1]):
            s += est[i, j] * rec[j]
        out[i] = s


_STEP_SIG = "float64(float64[::1], float64, float64)"
_OUTPUTS_SIG = "void(float64[:, ::1], float64[::1], float64[::1])"
_GENERAL_SIG = "float64(float64[::1], float64, float64, float64[::1], float64, boolean)"
_step = None
_general = None
_outputs = None


def step_function():
    """The compiled ``adrc_step(buf, r, y) -> u`` (compiled or loaded from the cache once per process)."""
    global _step
    if _step is None:
        _step = entry(adrc_step, _STEP_SIG)
    return _step


def outputs_function():
    """The compiled :func:`observer_outputs` (one signature, loaded once per process)."""
    global _outputs
    if _outputs is None:
        _outputs = entry(observer_outputs, _OUTPUTS_SIG)
    return _outputs


def _general_function():
    global _general
    if _general is None:
        _general = entry(adrc_step_general, _GENERAL_SIG)
    return _general


class KernelCommon:
    """What every kernel (compiled and the ``_reference`` ones) computes the same way in Python:
    the command for a given state (bumpless switch, output/update split) and the ``dr`` check."""

    c: np.ndarray
    d: np.ndarray
    n_dr: int

    def command(self, x: np.ndarray, r: float, y: float, drv: np.ndarray) -> float:
        """``c x + d [r, y, dr]`` (the command before fade and limits) for a given state."""
        d = self.d
        return float(self.c @ x) + float(d[0]) * r + float(d[1]) * y + float(d[2:] @ drv)

    def check_dr(self, dr) -> np.ndarray:
        drv = np.zeros(self.n_dr) if dr is None else np.array(dr, dtype=float).ravel()
        if drv.size != self.n_dr:
            raise ValueError(f"dr of length {drv.size} is out of range: this controller takes {self.n_dr} values "
                             f"(r^(1)..r^(p), r^(top))")
        return drv


class CompiledKernel(KernelCommon):
    """Kernel for ``x <- A x + B [r, y, u, dr]``, ``u = clip(c x + d [r, y, dr] + fade)`` on one ``buf``.

    ``buf`` (see :func:`layout`) holds the parameters, the state, the record of the last sample,
    the matrices and the warm-start history; ``p`` is a view of its first four entries
    ``[fade, decay, lo, hi]``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, c: np.ndarray, d: np.ndarray, decay: float, lo: float,
                 hi: float, hist_cap: int, hist: Sequence[tuple[float, float, float]] = ()) -> None:
        K = A.shape[0]
        nd = B.shape[1] - 3
        self.K, self.n_dr, self.hist_cap = K, nd, int(hist_cap)
        self.c, self.d = np.asarray(c, dtype=float), np.asarray(d, dtype=float)
        n = HEADER + K + (K + 3 + nd) + K * K + K * (3 + nd) + K + (2 + nd) + 3 * self.hist_cap
        buf = np.zeros(n)
        buf[:HEADER] = (0.0, decay, lo, hi, K, nd, self.hist_cap, 0, 0)
        _, _, self._ox, self._orec, oA, oB, oc, od, self._oh = python(layout)(buf)
        buf[oA:oB] = np.asarray(A, dtype=float).T.ravel()
        buf[oB:oc] = np.asarray(B, dtype=float).T.ravel()
        buf[oc:od] = self.c
        buf[od:self._oh] = self.d
        self.buf = buf
        self.p = buf[:4]
        self._x = buf[self._ox:self._ox + K]
        self._rec = buf[self._orec:self._orec + K + 3 + nd]
        self._pristine = buf.copy()
        self.step_fn = step_function()
        for e in list(hist)[-self.hist_cap:] if self.hist_cap else ():
            self._push(*e)

    def _push(self, r: float, y: float, u: float) -> None:
        b, cap = self.buf, self.hist_cap
        p = int(b[_HPOS])
        b[self._oh + 3 * p:self._oh + 3 * p + 3] = (r, y, u)
        b[_HPOS] = (p + 1) % cap
        b[_HLEN] = min(b[_HLEN] + 1, cap)

    def step(self, r: float, y: float, dr=None) -> float:
        """One sample (``dr`` the reference derivatives, zeros if None)."""
        if dr is None:
            return self.step_fn(self.buf, r, y)
        return self.general(r, y, dr)

    def general(self, r: float, y: float, dr, u_applied: float | None = None) -> float:
        """A sample with derivatives ``dr`` and/or an externally applied u (the output/update split)."""
        drv = self.check_dr(dr)
        return _general_function()(self.buf, r, y, drv, 0.0 if u_applied is None else float(u_applied),
                                   u_applied is not None)

    def history(self) -> list[tuple[float, float, float]]:
        """The recorded (r, y, u) of the last samples, oldest first."""
        b, cap = self.buf, self.hist_cap
        n, p = int(b[_HLEN]), int(b[_HPOS])
        ring = b[self._oh:self._oh + 3 * cap].reshape(cap, 3) if cap else np.zeros((0, 3))
        idx = [(p - n + i) % cap for i in range(n)]
        return [tuple(v) for v in ring[idx].tolist()]

    def clear_history(self) -> None:
        self.buf[_HLEN] = self.buf[_HPOS] = 0.0

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def set_state(self, x: np.ndarray) -> None:
        self._x[:] = x

    def reset(self) -> None:
        """State, record, fade and history to zero (matrices and limits kept)."""
        self.buf[:] = self._pristine

    def snapshot(self) -> dict:
        """Everything that evolves per sample (for copies and pickling)."""
        return {"buf": self.buf.copy()}

    def restore(self, snap: dict) -> None:
        self.buf[:] = snap["buf"]

    def last(self) -> tuple[np.ndarray, float, float, float, np.ndarray]:
        """(x_k, u_k, r_k, y_k, dr_k) of the last sample."""
        K, v = self.K, self._rec
        return v[:K].copy(), float(v[K]), float(v[K + 1]), float(v[K + 2]), v[K + 3:].copy()

    def record(self) -> np.ndarray:
        """``[x_k, u_k, r_k, y_k, dr_k]`` of the last sample (the live view: read, do not keep)."""
        return self._rec
