"""Composition of a linear block diagram of discrete state-space blocks into one state space.

Every block j is a discrete LTI system ``x_j[k+1] = A_j x_j + B_j v_j``, ``w_j = C_j x_j + D_j v_j``
(MIMO allowed). Block inputs are linear combinations of block outputs and external inputs,
``v = M w + N e``; the outputs of interest are ``o = P w + Q e``. With the block-diagonal
``Ab, Bb, Cb, Db`` the algebraic loops through the feedthroughs are solved once, exactly:

    w = G (Cb x + Db N e),      G = (I - Db M)^-1
    x[k+1] = (Ab + Bb M G Cb) x + Bb (M G Db N + N) e
    o      = P G Cb x + (P G Db N + Q) e

so a sample of the whole diagram is one state-space update. ``structured`` keeps the factors
apart (shared blocks, per-configuration gains ``M, N, P, Q``) for the vectorized batch form.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..statespace import SS, as_ss

__all__ = ["Block", "LinearNetwork", "Structured"]

Expr = Mapping[str, float]

#: Largest condition number of (I - Db M) accepted (a worse one is a near-degenerate algebraic loop).
ALGEBRAIC_LOOP_COND_MAX = 1e8


@dataclass(frozen=True)
class Block:
    """One block: realization, the names of its output signals, and its input expressions."""

    name: str
    ss: SS
    outputs: tuple[str, ...]
    inputs: tuple[dict[str, float], ...]


@dataclass(frozen=True)
class Structured:
    """Factors of a composed network (see the module docstring).

    ``Ab, Bb, Cb, Db`` depend only on the blocks; ``M, N, P, Q`` on the gains of the diagram.
    ``blocks`` holds the per-block realizations in state order.
    """

    Ab: np.ndarray
    Bb: np.ndarray
    Cb: np.ndarray
    Db: np.ndarray
    M: np.ndarray
    N: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    blocks: tuple[SS, ...]
    block_names: tuple[str, ...]

    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The wiring gains with the algebraic loops solved.

        Returns
        -------
        (Kx, Ke, Px, Pe) : tuple of ndarray
            ``v = Kx (Cb x) + Ke e`` (block inputs), ``o = Px (Cb x) + Pe e`` (outputs).
        """
        G = _loop_inverse(self.Db, self.M)
        Kx = self.M @ G
        Ke = Kx @ self.Db @ self.N + self.N
        Px = self.P @ G
        Pe = Px @ self.Db @ self.N + self.Q
        return Kx, Ke, Px, Pe

    def output_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The block outputs of a sample with the algebraic loops solved.

        Returns
        -------
        (G, H) : tuple of ndarray
            ``w = G (Cb x) + H e``: ``G = (I - Db M)^-1``, ``H = G Db N`` (``Cb x``: the blocks'
            outputs for zero inputs).
        """
        G = _loop_inverse(self.Db, self.M)
        return G, G @ self.Db @ self.N

    def compose(self) -> SS:
        """The single state space of the network.

        Returns
        -------
        tuple of ndarray
            ``(A, B, C, D)``: inputs the network's external inputs, outputs the chosen outputs.
        """
        Kx, Ke, Px, Pe = self.gains()
        return self.Ab + self.Bb @ Kx @ self.Cb, self.Bb @ Ke, Px @ self.Cb, Pe


def _loop_inverse(Db: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``(I - Db M)^-1`` after row/column equilibration (entries span 1e-6 .. 1e9: gains omega_o^i
    times filter feedthroughs); refuses a near-singular (ill-posed) algebraic loop."""
    L = np.eye(Db.shape[0]) - Db @ M
    if not L.size:
        return L
    r = np.ones(L.shape[0])
    c = np.ones(L.shape[0])
    S = L.copy()
    for _ in range(8):
        ri = 1.0 / np.sqrt(np.max(np.abs(S), axis=1))
        S *= ri[:, None]
        ci = 1.0 / np.sqrt(np.max(np.abs(S), axis=0))
        S *= ci[None, :]
        r *= ri
        c *= ci
    cond = np.linalg.cond(S)
    if not np.isfinite(cond) or cond > ALGEBRAIC_LOOP_COND_MAX:
        raise ValueError(f"algebraic loop cond={cond:.3g} is out of range: the feedthrough loop of the block "
                         f"diagram must be well posed (equilibrated cond(I - D M) <= {ALGEBRAIC_LOOP_COND_MAX:g})")
    return c[:, None] * np.linalg.inv(S) * r[None, :]


class LinearNetwork:
    """A block diagram of discrete LTI blocks with linear wiring (see the module docstring).

    ``inputs``: names of the external inputs (columns of B and D, in this order). Signals are
    referred to by name: external inputs and block outputs. Expressions are dicts
    ``{signal: coefficient}``.
    """

    def __init__(self, inputs: Sequence[str]) -> None:
        self.inputs = tuple(inputs)
        self._blocks: list[Block] = []
        self._signals: dict[str, tuple[int, int]] = {}  # block output -> (block index, port)

    def add(self, name: str, ss: SS, inputs: Sequence[Expr], outputs: Sequence[str]) -> None:
        """Add a block.

        Parameters
        ----------
        name : str
            Block name.
        ss : SS
            Its discrete realization (p inputs, q outputs).
        inputs : sequence of dict
            p expressions ``{signal: coefficient}`` driving its inputs.
        outputs : sequence of str
            q names of its output signals (new, unique).

        Raises
        ------
        ValueError
            On a size mismatch or a signal defined twice.
        """
        A, B, C, D = as_ss(ss)
        if len(inputs) != B.shape[1] or len(outputs) != C.shape[0]:
            raise ValueError(f"block {name!r}: {len(inputs)} inputs / {len(outputs)} outputs do not match "
                             f"its realization ({B.shape[1]} inputs, {C.shape[0]} outputs)")
        for s in outputs:
            if s in self._signals or s in self.inputs:
                raise ValueError(f"signal {s!r} of block {name!r} is defined twice")
            self._signals[s] = (len(self._blocks), outputs.index(s))
        self._blocks.append(Block(name, (A, B, C, D), tuple(outputs), tuple(dict(e) for e in inputs)))

    @property
    def signals(self) -> tuple[str, ...]:
        """All block output names, in block order."""
        return tuple(s for b in self._blocks for s in b.outputs)

    def _row(self, expr: Expr, w_index: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
        mw = np.zeros(len(w_index))
        ne = np.zeros(len(self.inputs))
        for sig, coef in expr.items():
            if sig in w_index:
                mw[w_index[sig]] += coef
            elif sig in self.inputs:
                ne[self.inputs.index(sig)] += coef
            else:
                raise ValueError(f"signal {sig!r} is not defined in the block diagram")
        return mw, ne

    def structured(self, outputs: Sequence[Expr]) -> Structured:
        """The factors of the network (see the module docstring).

        Parameters
        ----------
        outputs : sequence of dict
            Output expressions ``{signal: coefficient}``.

        Returns
        -------
        Structured
            ``Ab, Bb, Cb, Db`` (blocks) and ``M, N, P, Q`` (wiring).
        """
        sig = self.signals
        w_index = {s: i for i, s in enumerate(sig)}
        nx = sum(b.ss[0].shape[0] for b in self._blocks)
        nv = sum(b.ss[1].shape[1] for b in self._blocks)
        nw = len(sig)
        Ab, Bb = np.zeros((nx, nx)), np.zeros((nx, nv))
        Cb, Db = np.zeros((nw, nx)), np.zeros((nw, nv))
        M, N = np.zeros((nv, nw)), np.zeros((nv, len(self.inputs)))
        ix = iv = iw = 0
        for b in self._blocks:
            A, B, C, D = b.ss
            kx, kv, kw = A.shape[0], B.shape[1], C.shape[0]
            Ab[ix:ix + kx, ix:ix + kx] = A
            Bb[ix:ix + kx, iv:iv + kv] = B
            Cb[iw:iw + kw, ix:ix + kx] = C
            Db[iw:iw + kw, iv:iv + kv] = D
            for j, expr in enumerate(b.inputs):
                M[iv + j], N[iv + j] = self._row(expr, w_index)
            ix, iv, iw = ix + kx, iv + kv, iw + kw
        P = np.zeros((len(outputs), nw))
        Q = np.zeros((len(outputs), len(self.inputs)))
        for i, expr in enumerate(outputs):
            P[i], Q[i] = self._row(expr, w_index)
        return Structured(Ab, Bb, Cb, Db, M, N, P, Q, tuple(b.ss for b in self._blocks),
                          tuple(b.name for b in self._blocks))

    def compose(self, outputs: Sequence[Expr]) -> SS:
        """One state space of the whole diagram.

        Parameters
        ----------
        outputs : sequence of dict
            Output expressions ``{signal: coefficient}``.

        Returns
        -------
        tuple of ndarray
            ``(A, B, C, D)``: inputs ``self.inputs``, the given outputs.
        """
        return self.structured(outputs).compose()
