"""The former pure-Python kernels of :class:`ADRCController`: test oracle and benchmark baseline only.

Not on the runtime path: :class:`ADRCController` steps with the compiled kernel of ``_kernels``;
these classes are imported only for ``ADRCController(cfg, engine="python" | "numpy")``, which the
equality tests (``test/core/test_kernels.py``) and ``bench/bench_controllers.py`` (the "Python
engine" baseline column) use. They compute what the generated code that was the engine before
the compiled kernels computed, in the same order, so the equality tests compare against what ran
before.

A sample (``x`` the state, ``e = [r, y, u, dr]``):

    u_cmd = c x + d_r r + d_y y + d_dr dr           (closed-loop command, no dependence on u)
    u     = clip(u_cmd + fade, lo, hi);  fade <- fade * decay
    x    <- A x + B e                               (the applied u goes to the observer)

Two implementations with the same behaviour, chosen by state dimension K (measured in
``bench/bench_controllers.py``):

* ``numpy`` (K > PYTHON_MAX_STATES): the update is *deferred* by one sample so that one fused
  ``np.dot`` does everything: the buffer ``v = [x_{k-1}; u_{k-1}; r_{k-1}; y_{k-1}; dr_{k-1}]`` and
  ``M = [[A, b_u, b_r, b_y, B_dr]; [c A, c b_u, c b_r, c b_y, c B_dr]]`` give ``M v = [x_k; c x_k]``,
  written in place into the other of two buffers (no allocation per sample).
* ``python`` (small K, the IO-ADRC): plain float loops over the nonzero matrix entries.
"""
from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np

from ._kernels import KernelCommon

__all__ = ["make_reference_kernel", "PYTHON_MAX_STATES"]

#: Largest state dimension stepped by the pure-Python loops (numpy above; see the benchmark).
PYTHON_MAX_STATES = 8


class _Base(KernelCommon):
    """Shared parts: parameters ``p = [fade, decay, lo, hi]`` and the (r, y, u) history."""

    def __init__(self, A, B, c, d, decay: float, lo: float, hi: float, hist: deque | None) -> None:
        self.A, self.B, self.c, self.d = A, B, c, d  # B columns [r, y, u, dr...]; d: [r, y, dr...]
        self.K = A.shape[0]
        self.n_dr = B.shape[1] - 3
        self.p = [0.0, float(decay), float(lo), float(hi)]
        self.hist = hist
        self.hist_cap = 0 if hist is None else (hist.maxlen or 0)

    def history(self) -> list[tuple[float, float, float]]:
        """The recorded (r, y, u) of the last samples, oldest first."""
        return [] if self.hist is None else list(self.hist)

    def clear_history(self) -> None:
        if self.hist is not None:
            self.hist.clear()

    def _limit(self, u: float) -> float:
        p = self.p
        if p[0]:
            u += p[0]
            p[0] *= p[1]
            if -1e-300 < p[0] < 1e-300:
                p[0] = 0.0
        return min(max(u, p[2]), p[3])


class _NumpyKernel(_Base):
    def __init__(self, *args) -> None:
        super().__init__(*args)
        K, A, B, c = self.K, self.A, self.B, self.c
        bx = np.hstack([B[:, 2:3], B[:, 0:2], B[:, 3:]])  # [u, r, y, dr]
        top = np.hstack([A, bx])
        self.M = np.ascontiguousarray(np.vstack([top, c @ top]))
        n = self.M.shape[1]
        b0, b1 = np.zeros(n), np.zeros(n)
        self.bufs = (b0, b1)
        ring = ((b0, b1[:K + 1], b1), (b1, b0[:K + 1], b0))
        self.i = [0]
        self.direct: np.ndarray | None = np.zeros(K)  # the next sample starts from this state
        self.dr_dirty = False
        M, p, i_ = self.M, self.p, self.i
        d_r, d_y = float(self.d[0]), float(self.d[1])
        dot = np.dot
        hist = self.hist
        general = self.general

        def step(r: float, y: float, dr=None) -> float:
            i = i_[0]
            if dr is not None or self.direct is not None or self.dr_dirty:
                return general(r, y, dr)
            cur, out, nxt = ring[i]
            dot(M, cur, out)
            u = out.item(K) + d_r * r + d_y * y
            f = p[0]
            if f:
                u += f
                f *= p[1]
                p[0] = f if (f > 1e-300 or f < -1e-300) else 0.0
            if u > p[3]:
                u = p[3]
            elif u < p[2]:
                u = p[2]
            nxt[K] = u
            nxt[K + 1] = r
            nxt[K + 2] = y
            i_[0] = 1 - i
            if hist is not None:
                hist.append((r, y, u))
            return u

        self.step: Callable[..., float] = step

    def general(self, r: float, y: float, dr, u_applied: float | None = None) -> float:
        K, i = self.K, self.i[0]
        cur, nxt = self.bufs[i], self.bufs[1 - i]
        if self.direct is not None:
            x, self.direct = self.direct, None
        else:
            x = self.M[:K] @ cur
        drv = self.check_dr(dr)
        u = self._limit(self.command(x, r, y, drv))
        if u_applied is not None:
            u = float(u_applied)
        nxt[:K] = x
        nxt[K:K + 3] = (u, r, y)
        nxt[K + 3:] = drv
        used = bool(np.any(drv != 0.0))
        if not used:
            cur[K + 3:] = 0.0
        self.dr_dirty = used
        self.i[0] = 1 - i
        if self.hist is not None:
            self.hist.append((r, y, u))
        return u

    @property
    def state(self) -> np.ndarray:
        if self.direct is not None:
            return self.direct.copy()
        return self.M[:self.K] @ self.bufs[self.i[0]]

    def set_state(self, x: np.ndarray) -> None:
        self.direct = np.array(x, dtype=float)

    def reset(self) -> None:
        for b in self.bufs:
            b[:] = 0.0
        self.i[0] = 0
        self.direct = np.zeros(self.K)
        self.dr_dirty = False
        self.p[0] = 0.0

    def snapshot(self) -> dict:
        """Everything that evolves per sample (for copies and pickling)."""
        return {"bufs": [b.copy() for b in self.bufs], "i": self.i[0], "p0": self.p[0], "dr_dirty": self.dr_dirty,
                "direct": None if self.direct is None else self.direct.copy(),
                "hist": None if self.hist is None else list(self.hist)}

    def restore(self, snap: dict) -> None:
        for b, v in zip(self.bufs, snap["bufs"]):
            b[:] = v
        self.i[0], self.p[0], self.dr_dirty = snap["i"], snap["p0"], snap["dr_dirty"]
        self.direct = None if snap["direct"] is None else snap["direct"].copy()
        if self.hist is not None and snap["hist"] is not None:
            self.hist.clear()
            self.hist.extend(snap["hist"])

    def last(self) -> tuple[np.ndarray, float, float, float, np.ndarray]:
        """(x_k, u_k, r_k, y_k, dr_k) of the last sample."""
        K = self.K
        b = self.bufs[self.i[0]]
        return b[:K].copy(), float(b[K]), float(b[K + 1]), float(b[K + 2]), b[K + 3:].copy()

    def record(self) -> np.ndarray:
        """``[x_k, u_k, r_k, y_k, dr_k]`` of the last sample (the live buffer: read, do not keep)."""
        return self.bufs[self.i[0]]


class _PythonKernel(_Base):
    """Plain float loops over the nonzero terms of ``c``, ``d``, ``A`` and ``B`` (summed left to
    right as the compiled kernel sums them: same bits for the IO-ADRC)."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        K, A, B, c, d = self.K, self.A, self.B, self.c, self.d
        self._u_terms = [(i, float(c[i])) for i in range(K) if c[i] != 0.0]
        self._d_r, self._d_y = float(d[0]), float(d[1])
        # row i of x <- A x + B [r, y, u]: (state index, coefficient) and (0 r | 1 y | 2 u, coefficient)
        self._rows = [([(j, float(A[i, j])) for j in range(K) if A[i, j] != 0.0],
                       [(j, float(B[i, j])) for j in range(3) if B[i, j] != 0.0]) for i in range(K)]
        self.s = [0.0] * K
        self.lastv = [0.0] * (K + 3 + self.n_dr)

    def step(self, r: float, y: float, dr=None) -> float:
        """One sample (module docstring): command, fade, limits, state update; the applied u."""
        if dr is not None:
            return self.general(r, y, dr)
        x, p = self.s, self.p
        u = 0.0
        for i, ci in self._u_terms:
            u += ci * x[i]
        u += self._d_r * r
        u += self._d_y * y
        f = p[0]
        if f:
            u += f
            f *= p[1]
            p[0] = f if (f > 1e-300 or f < -1e-300) else 0.0
        if u > p[3]:
            u = p[3]
        elif u < p[2]:
            u = p[2]
        e = (r, y, u)
        new = []
        for a_terms, b_terms in self._rows:
            acc = 0.0
            for j, a in a_terms:
                acc += a * x[j]
            for j, b in b_terms:
                acc += b * e[j]
            new.append(acc)
        K = self.K
        self.lastv[:K] = x
        self.lastv[K:K + 3] = (u, r, y)
        for j in range(K + 3, len(self.lastv)):
            self.lastv[j] = 0.0
        x[:] = new
        if self.hist is not None:
            self.hist.append((r, y, u))
        return u

    def general(self, r: float, y: float, dr, u_applied: float | None = None) -> float:
        drv = self.check_dr(dr)
        x = np.array(self.s)
        u = self._limit(self.command(x, r, y, drv))
        if u_applied is not None:
            u = float(u_applied)
        e = np.concatenate([[r, y, u], drv])
        self.s[:] = (self.A @ x + self.B @ e).tolist()
        self.lastv[:] = x.tolist() + [u, r, y] + drv.tolist()
        if self.hist is not None:
            self.hist.append((r, y, u))
        return u

    @property
    def state(self) -> np.ndarray:
        return np.array(self.s)

    def set_state(self, x: np.ndarray) -> None:
        self.s[:] = np.asarray(x, dtype=float).tolist()

    def reset(self) -> None:
        self.s[:] = [0.0] * self.K
        self.lastv[:] = [0.0] * (self.K + 3 + self.n_dr)
        self.p[0] = 0.0

    def snapshot(self) -> dict:
        return {"s": list(self.s), "last": list(self.lastv), "p0": self.p[0],
                "hist": None if self.hist is None else list(self.hist)}

    def restore(self, snap: dict) -> None:
        self.s[:] = snap["s"]
        self.lastv[:] = snap["last"]
        self.p[0] = snap["p0"]
        if self.hist is not None and snap["hist"] is not None:
            self.hist.clear()
            self.hist.extend(snap["hist"])

    def last(self) -> tuple[np.ndarray, float, float, float, np.ndarray]:
        v, K = self.lastv, self.K
        return np.array(v[:K]), v[K], v[K + 1], v[K + 2], np.array(v[K + 3:])

    def record(self) -> list[float]:
        """``[x_k, u_k, r_k, y_k, dr_k]`` of the last sample (the live list: read, do not keep)."""
        return self.lastv


def make_reference_kernel(A: np.ndarray, B: np.ndarray, c: np.ndarray, d: np.ndarray, decay: float, lo: float,
                          hi: float, hist: deque | None, engine: str = "auto") -> _NumpyKernel | _PythonKernel:
    """Kernel for ``x <- A x + B [r, y, u, dr]``, ``u = clip(c x + d [r, y, dr] + fade)``."""
    if engine == "auto":
        engine = "python" if A.shape[0] <= PYTHON_MAX_STATES else "numpy"
    if engine == "python":
        return _PythonKernel(A, B, c, d, decay, lo, hi, hist)
    if engine == "numpy":
        return _NumpyKernel(A, B, c, d, decay, lo, hi, hist)
    raise ValueError(f"engine={engine!r} is out of range: choose 'compiled', 'numpy' or 'python'")
