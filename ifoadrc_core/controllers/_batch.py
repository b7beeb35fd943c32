"""``BatchADRC``: many ADRC controllers stepped together, vectorized over scenarios.

Each scenario is the controller of :class:`~ifoadrc_core.controllers.ADRCController` (same laws,
same realization, same limits), so a batch run equals the per-scenario loop to rounding.

Scenarios whose observers share their filters (FO/IFO with the same m, n, gamma, method, order,
realization; gains, b0, kp, kd and limits may differ) run in the *structured* form of
``observers._network``: the filter bank is shared and put in modal (diagonal) coordinates where
its poles are distinct, and only the small wiring matrices differ per scenario,

    w = Cm X,  u = clip(px . w + pe . e),  v = K_s [w; e; u],  X <- lambda * X + v[block of each state]

(cost O(S K) per sample instead of O(S K^2); all updates in place). Other scenarios (IO, whose
ZOH observer depends on the gains) run as stacked dense state spaces.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ._adrc import _Realization
from ._adrc_config import ADRCConfig

__all__ = ["BatchADRC"]

#: Largest eigenvector condition number for which a block is diagonalized in the batch form.
MODAL_COND_MAX = 1e7


def _modal(A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lam, T)`` with ``A = T diag(lam) T^-1`` if A has distinct, well-conditioned eigenvectors."""
    k = A.shape[0]
    if k == 0:
        return np.zeros(0), np.zeros((0, 0))
    lam, T = np.linalg.eig(A)
    if np.all(np.abs(lam.imag) == 0.0):
        lam, T = lam.real, T.real
    gaps = np.abs(lam[:, None] - lam[None, :])
    np.fill_diagonal(gaps, np.inf)
    scale = max(1.0, float(np.max(np.abs(lam))))
    if k > 1 and np.min(gaps) < 1e-9 * scale:
        return None
    cond = np.linalg.cond(T)
    if not np.isfinite(cond) or cond > MODAL_COND_MAX:
        return None
    return lam, T


class _Structured:
    """Scenarios sharing a bank of SISO filters (see the module docstring); arrays are laid out
    (rows, scenarios) so that every per-sample operation runs along contiguous memory."""

    def __init__(self, reals: list[_Realization]) -> None:
        so = reals[0].open
        self.S = S = len(reals)
        blocks = so.blocks
        K = so.Ab.shape[0]
        nw, nv = so.Cb.shape[0], so.Bb.shape[1]
        if nw != len(blocks) or nv != len(blocks) or any(b[0].shape[0] == 0 for b in blocks):
            raise ValueError("the structured batch form needs SISO blocks with states")
        # modal coordinates per block (dense fallback for non-diagonalizable blocks); a modal state
        # is scaled by its input gain so that its input enters with gain 1 (one gather-add per sample)
        lam = np.zeros(K, dtype=complex)
        c = np.zeros(K, dtype=complex)  # output gain of each state (to its block's output)
        idx = np.full(K, nv, dtype=np.intp)  # block input feeding each modal state (nv: none)
        self.dense: list[tuple[slice, np.ndarray, np.ndarray, int]] = []
        ix = 0
        for j, ss in enumerate(blocks):
            A, B, C, _ = ss
            k = A.shape[0]
            sl = slice(ix, ix + k)
            md = _modal(A)
            if md is None:
                c[sl] = C[0]
                self.dense.append((sl, np.ascontiguousarray(A), B[:, :1].copy(), j))
            else:
                lam_j, T = md
                bj = np.linalg.solve(T, B[:, 0])
                cj = C[0] @ T
                ok = bj != 0.0
                lam[sl] = lam_j
                c[sl] = np.where(ok, cj * bj, cj)
                idx[sl] = np.where(ok, j, nv)
            ix += k
        cplx = bool(np.any(lam.imag != 0.0) or np.any(c.imag != 0.0))
        dt = complex if cplx else float
        conv = (lambda a: a) if cplx else (lambda a: a.real.copy())
        self.dtype = dt
        self.lam = conv(lam)[:, None]
        # contiguous runs of modal states fed by the same block input: (slice, input row)
        self.runs: list[tuple[slice, int]] = []
        i = 0
        while i < K:
            k = i
            while k < K and idx[k] == idx[i]:
                k += 1
            if idx[i] < nv:
                self.runs.append((slice(i, k), int(idx[i])))
            i = k
        Cm = np.zeros((nw, K), dtype=complex)
        Cm[np.array([j for j, ss in enumerate(blocks) for _ in range(ss[0].shape[0])]), np.arange(K)] = c
        self.Cm = np.ascontiguousarray(conv(Cm))
        self.K, self.nw, self.nv = K, nw, nv
        ne = so.N.shape[1]  # [r, y, u, dr...]
        self.ne = ne
        KK = np.empty((nv, nw + ne, S))
        P = np.zeros((nw + ne, S))
        for s, real in enumerate(reals):
            if not all(np.array_equal(a1, a2) for x, y in zip(real.open.blocks, blocks) for a1, a2 in zip(x, y)):
                raise ValueError("scenarios of a structured group must share their filters")
            kx, ke, _, _ = real.open.gains()
            KK[:, :nw, s], KK[:, nw:, s] = kx, ke
            _, _, px, pe = real.closed.gains()
            P[:nw, s] = px[0, :nw]  # the closed diagram's extra static block has no state
            P[nw:nw + 2, s] = pe[0, :2]  # r, y
            P[nw + 3:, s] = pe[0, 2:]  # dr (the u row stays 0)
        self.KK = KK
        self.P = P
        self.X = np.zeros((K, S), dtype=dt)
        self.Z = np.zeros((nw + ne, S))  # [w; r; y; u; dr]
        self._w = np.zeros((nw, S), dtype=dt)
        self._v = np.zeros((nv, S), dtype=dt)  # block inputs

    def reset(self) -> None:
        self.X[:] = 0.0
        self.Z[:] = 0.0

    def command(self, r: np.ndarray, y: np.ndarray, dr: np.ndarray | None) -> np.ndarray:
        """Unlimited command (S,); fills the wiring vector Z."""
        Z, nw = self.Z, self.nw
        Z[nw] = r
        Z[nw + 1] = y
        if dr is not None:
            Z[nw + 3:] = dr.T
        if self.dtype is complex:
            np.dot(self.Cm, self.X, out=self._w)
            Z[:nw] = self._w.real
        else:
            np.dot(self.Cm, self.X, out=Z[:nw])
        return np.einsum("js,js->s", self.P, Z)

    def update(self, u: np.ndarray) -> None:
        """Advance with the applied u (S,) (in place: no allocation of (K, S) arrays per sample)."""
        Z, X, v = self.Z, self.X, self._v
        Z[self.nw + 2] = u
        np.einsum("ijs,js->is", self.KK, Z, out=v)
        dense = [(sl, A @ X[sl] + Bj * v[j]) for sl, A, Bj, j in self.dense]
        np.multiply(X, self.lam, out=X)
        for sl, j in self.runs:
            np.add(X[sl], v[j], out=X[sl])
        for sl, xn in dense:
            X[sl] = xn


class _Dense:
    """Scenarios as stacked dense state spaces (any configuration, cost O(S K^2)), layout (rows, S)."""

    def __init__(self, reals: list[_Realization]) -> None:
        self.A = np.ascontiguousarray(np.stack([r.A for r in reals], axis=-1))
        self.B = np.ascontiguousarray(np.stack([r.B for r in reals], axis=-1))
        self.c = np.ascontiguousarray(np.stack([r.c_u for r in reals], axis=-1))
        d = np.stack([r.d_u for r in reals], axis=-1)  # [r, y, dr...]
        self.d = np.ascontiguousarray(np.vstack([d[:2], np.zeros((1, d.shape[1])), d[2:]]))
        self.X = np.zeros((reals[0].K, len(reals)))
        self.E = np.zeros((self.B.shape[1], len(reals)))  # [r; y; u; dr]

    def reset(self) -> None:
        self.X[:] = 0.0
        self.E[:] = 0.0

    def command(self, r: np.ndarray, y: np.ndarray, dr: np.ndarray | None) -> np.ndarray:
        E = self.E
        E[0] = r
        E[1] = y
        if dr is not None:
            E[3:] = dr.T
        return np.einsum("ks,ks->s", self.c, self.X) + np.einsum("js,js->s", self.d, E)

    def update(self, u: np.ndarray) -> None:
        self.E[2] = u
        X = np.einsum("ijs,js->is", self.A, self.X)
        X += np.einsum("ijs,js->is", self.B, self.E)
        self.X = X


def _structure_key(cfg: ADRCConfig) -> tuple:
    e = cfg.eso
    if e.kind == "io":
        return ("dense", e.kind, e.m, cfg.derivative)
    return ("structured", e.kind, e.m, e.n, e.gamma, e.method, e.order, e.fractional_options, e.realization,
            e.ts_s)


class BatchADRC:
    """S ADRC controllers (any mix of IO/FO/IFO, gains, b0, limits) stepped together.

    ``step(r, y, dr=None) -> u`` with arrays of shape (S,) (``dr``: (S, p+1), only if all
    scenarios take the same number of reference derivatives). Same sample convention and limits
    as :class:`ADRCController` (the observer is fed the limited u); no reconfiguration.
    """

    def __init__(self, configs: Sequence[ADRCConfig], engine: str = "auto") -> None:
        configs = list(configs)
        if not configs:
            raise ValueError("configs=[] is out of range: give at least one ADRCConfig")
        if any(c.ts_s != configs[0].ts_s for c in configs):
            raise ValueError("configs is out of range: all scenarios of a batch need the same ts_s")
        if engine not in ("auto", "dense"):
            raise ValueError(f"engine={engine!r} is out of range: choose 'auto' or 'dense'")
        self.configs = configs
        self.S = len(configs)
        reals = [_Realization(c) for c in configs]
        groups: dict[tuple, list[int]] = {}
        for i, c in enumerate(configs):
            key = _structure_key(c) if engine == "auto" else ("dense", reals[i].K, reals[i].B.shape[1])
            if key[0] == "dense":
                key = key + (reals[i].K, reals[i].B.shape[1])
            groups.setdefault(key, []).append(i)
        self._groups = []
        for key, idx in groups.items():
            rs = [reals[i] for i in idx]
            eng = _Structured(rs) if key[0] == "structured" else _Dense(rs)
            sel = slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[-1] + 1)) else np.array(idx)
            self._groups.append((sel, eng, rs[0].n_dr))
        self.n_dr = {g[2] for g in self._groups}
        self._lo = np.array([c.u_min for c in configs])
        self._hi = np.array([c.u_max for c in configs])
        self._u = np.zeros(self.S)
        self._single = len(self._groups) == 1 and isinstance(self._groups[0][0], slice) \
            and self._groups[0][0] == slice(0, self.S)

    def reset(self) -> None:
        """All controllers at rest."""
        for _, eng, _ in self._groups:
            eng.reset()
        self._u[:] = 0.0

    @property
    def u(self) -> np.ndarray:
        """Commands of the last sample (copy)."""
        return self._u.copy()

    def step(self, r: np.ndarray, y: np.ndarray, dr: np.ndarray | None = None) -> np.ndarray:
        """One sample of every configuration.

        Parameters
        ----------
        r : ndarray, shape (S,) or scalar
            References.
        y : ndarray, shape (S,)
            Measurements.
        dr : ndarray, optional
            Reference derivatives, one row per derivative input.

        Returns
        -------
        ndarray, shape (S,)
            The applied (limited) u.
        """
        S = self.S
        r = np.broadcast_to(np.asarray(r, dtype=float), (S,))
        y = np.asarray(y, dtype=float)
        if y.shape != (S,):
            raise ValueError(f"y of shape {y.shape} is out of range: expected ({S},)")
        if dr is not None:
            if len(self.n_dr) != 1:
                raise ValueError("dr is out of range: the scenarios take different numbers of reference derivatives")
            dr = np.asarray(dr, dtype=float).reshape(S, -1)
            if dr.shape[1] != next(iter(self.n_dr)):
                raise ValueError(f"dr with {dr.shape[1]} columns is out of range: expected {next(iter(self.n_dr))}")
        u = self._u
        if self._single:
            eng = self._groups[0][1]
            uc = eng.command(r, y, dr)
            np.clip(uc, self._lo, self._hi, out=u)
            eng.update(u)
            return u.copy()
        for sel, eng, _ in self._groups:
            uc = eng.command(r[sel], y[sel], None if dr is None else dr[sel])
            ug = np.minimum(np.maximum(uc, self._lo[sel]), self._hi[sel])
            eng.update(ug)
            u[sel] = ug
        return u.copy()
