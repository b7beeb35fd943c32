"""Compiled closed-loop batch of the Section V loop (``eq_53_`` plant, IO/FO/IFO-ADRC): all scenarios
in numba loops (GIL released), one share of the scenarios per core.

Per scenario s and sample k (the sample convention of ``LTIPlant`` and ``ADRCController``)::

    y_k = x_0                                   (measurement)
    u_k = controller_s(r_k, y_k)                (command, limits, ESO update)
    x  <- Phi x + Gamma (b u_k + d_k)           (plants/_lti: exact ZOH, lti_advance's order)

Two controller kernels:

* ``kernel="structured"`` (default): ``controllers._structured.structured_sample``, the block
  diagram of the paper (one SOS cascade per operator, the ESO equations), O(K) per sample. Scenarios
  of the same structure and operators ``s^r`` (``group_key``; gains, b0, limits and plants may
  differ) run in chunks of up to :data:`LANES` side by side, every line a loop over the chunk (SIMD),
  the filter coefficients read once per chunk; equal to ``ADRCController`` to rounding (the bound:
  ``test/core/test_kernels.py``).
* ``kernel="dense"``: ``controllers._kernels.adrc_sample`` on each scenario's own composed
  realization, O(K^2): S single runs of ``ADRCController`` and ``LTIPlant``, bit for bit.
"""
from __future__ import annotations

from typing import Sequence

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .._jit import entry, jit_nogil
from ..controllers import ADRCConfig, ADRCController
from ..controllers._adrc import realization_of
from ..controllers._kernels import adrc_sample
from ..controllers._structured import group_key, pack_structured, structured_sample
from ..plants import LTIPlant, LTIPlantParams
from ..plants._lti import lti_advance

__all__ = ["run_lti_batch", "LANES"]

#: Most scenarios stepped side by side by the structured kernel (a multiple of the 8 doubles of an
#: AVX-512 register). Every line of a sample is one loop over the lanes, so its fixed cost (loop set-up,
#: the run-time alias checks of the vectorized loop) is shared by the lanes; a 128-lane IFO-ADRC chunk
#: (360 KB) stays in the L2 cache.
LANES = 128



@jit_nogil
def _lti_loop(cbufs, pbufs, b, r, d, Y, U, s0, s1):
    """Dense kernel: scenarios s0 <= s < s1 (one thread's share) over all N samples."""
    N = Y.shape[1]
    for s in range(s0, s1):
        cb = cbufs[s].copy()  # private copies: no reference counts shared between threads
        pb = pbufs[s].copy()
        ox = 1 + int(pb[0]) * (int(pb[0]) + 1)
        acc = np.empty(cbufs.shape[1])
        no_dr = cb[:0]
        for k in range(N):
            y = pb[ox]
            u = adrc_sample(cb, acc, r[k], y, no_dr, False, 0.0, False)
            Y[s, k] = y
            U[s, k] = u
            lti_advance(pb, b[s] * u + d[s, k])
        cbufs[s] = cb
        pbufs[s] = pb


@jit_nogil
def _lti_lanes(Cs, Ps, src, n_live, r, d, Y, U, c0, c1):
    """Structured kernel: chunks c0 <= c < c1 of ``Cs`` (controllers, column per scenario), ``Ps``
    (plants ``[m, Phi, Gamma, x, scratch, b]`` column-wise); lane l of chunk c is scenario
    ``src[c, l]`` (lanes >= ``n_live[c]`` repeat a scenario and are not written back)."""
    N = Y.shape[1]
    L = Cs.shape[2]
    for ch in range(c0, c1):
        C = Cs[ch].copy()  # private copies: no reference counts shared between threads
        P = Ps[ch].copy()
        m = int(P[0, 0])
        og = 1 + m * m
        ox = og + m
        on = ox + m
        ob = on + m
        y, u, t = np.empty(L), np.empty(L), np.empty(L)
        no_dr = np.empty(0)
        live = n_live[ch]
        for k in range(N):
            for lane in range(L):
                y[lane] = P[ox, lane]
            structured_sample(C, r[k], y, no_dr, False, u)
            for lane in range(live):
                Y[src[ch, lane], k] = y[lane]
                U[src[ch, lane], k] = u[lane]
            # x <- Phi x + Gamma (b u + d), each row summed left to right (lti_advance's order)
            for lane in range(L):
                t[lane] = P[ob, lane] * u[lane] + d[src[ch, lane], k]
            for i in range(m):
                for lane in range(L):
                    P[on + i, lane] = P[1 + i * m, lane] * P[ox, lane]
                for j in range(1, m):
                    for lane in range(L):
                        P[on + i, lane] += P[1 + i * m + j, lane] * P[ox + j, lane]
                for lane in range(L):
                    P[on + i, lane] += P[og + i, lane] * t[lane]
            for i in range(m):
                for lane in range(L):
                    P[ox + i, lane] = P[on + i, lane]
        Cs[ch] = C
        Ps[ch] = P


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    out = np.zeros((len(rows), max(r.size for r in rows)))
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def run_lti_batch(controllers: Sequence[ADRCConfig], plants: Sequence[LTIPlantParams], n_samples: int,
                  reference: float | np.ndarray = 1.0, disturbance: float | np.ndarray = 0.0,
                  kernel: str = "structured", threads: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """S Section V closed loops from rest, compiled and in parallel.

    Parameters
    ----------
    controllers, plants : one ``ADRCConfig`` and one input-side ``LTIPlantParams`` per scenario.
    n_samples : samples N per run.
    reference : r_k, a number or shape (N,).
    disturbance : d_k (the plant's input-side d, units of y / s^m), a number, shape (N,) or (S, N).
    kernel : ``"structured"`` (the block diagram, O(K) per sample, equal to rounding) or ``"dense"``
        (the composed realization, O(K^2), bit for bit S runs of ``ADRCController``); module docstring.
    threads : Python threads sharing the work (default: one per CPU).

    Returns
    -------
    (y, u) : ndarray, shape (S, N)
        Measurement and applied command of every sample.
    """
    controllers, plants = list(controllers), list(plants)
    S = len(controllers)
    if S == 0 or len(plants) != S:
        raise ValueError(f"plants of length {len(plants)} is out of range: give one plant per controller ({S}), S >= 1")
    if any(p.disturbance_side != "input" for p in plants):
        raise ValueError("disturbance_side is out of range: the compiled batch models input disturbances only")
    if kernel not in ("structured", "dense"):
        raise ValueError(f"kernel={kernel!r} is out of range: choose 'structured' or 'dense'")
    N = int(n_samples)
    if N < 1:
        raise ValueError(f"n_samples={n_samples!r} is out of range: it must be an integer >= 1")
    r = np.broadcast_to(np.asarray(reference, dtype=float), (N,)).copy()
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(disturbance, dtype=float), (S, N)))
    Y, U = np.zeros((S, N)), np.zeros((S, N))
    if kernel == "dense":
        cbufs = _stack([ADRCController(c)._kernel.buf for c in controllers])
        pbufs = _stack([LTIPlant(p)._buf for p in plants])
        run_loop(cbufs, pbufs, np.array([p.b for p in plants]), r, d, Y, U, threads)
    else:
        run_lanes(pack_lanes(controllers, plants, threads=threads), r, d, Y, U, threads)
    return Y, U


def lane_width(n_scenarios: int, threads: int | None = None) -> int:
    """Lanes of a group's chunks: enough chunks for every thread, at most :data:`LANES`, a multiple of 8."""
    n_threads = max(1, threads or os.cpu_count() or 1)
    return min(LANES, 8 * -(-n_scenarios // (8 * n_threads)))


def pack_lanes(controllers: Sequence[ADRCConfig], plants: Sequence[LTIPlantParams], lanes: int | None = None,
               threads: int | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The structured batch's chunks: per group of equal structure ``(Cs, Ps, src, n_live)``
    (:func:`_lti_lanes`), controllers and plants at rest; ``lanes`` per chunk (default
    :func:`lane_width` of the group for ``threads``)."""
    cols = [pack_structured(c, realization_of(c)) for c in controllers]
    pcols = [np.concatenate([LTIPlant(p)._buf, [p.b]]) for p in plants]
    groups: dict[tuple, list[int]] = {}
    for s, (c, pc) in enumerate(zip(cols, pcols)):
        groups.setdefault(group_key(c) + (pc.size,), []).append(s)
    out = []
    for idx in groups.values():
        width = lanes or lane_width(len(idx), threads)
        n_ch = -(-len(idx) // width)
        src = np.empty((n_ch, width), dtype=np.int64)
        n_live = np.empty(n_ch, dtype=np.int64)
        for ch in range(n_ch):
            part = idx[ch * width:(ch + 1) * width]
            n_live[ch] = len(part)
            src[ch] = part + [part[-1]] * (width - len(part))
        Cs = np.ascontiguousarray(np.stack([np.stack([cols[s] for s in row], axis=1) for row in src]))
        Ps = np.ascontiguousarray(np.stack([np.stack([pcols[s] for s in row], axis=1) for row in src]))
        out.append((Cs, Ps, src, n_live))
    return out


_LOOP_SIG = "void(float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], " \
            "float64[:, ::1], float64[:, ::1], int64, int64)"
_LANES_SIG = "void(float64[:, :, ::1], float64[:, :, ::1], int64[:, ::1], int64[::1], float64[::1], " \
             "float64[:, ::1], float64[:, ::1], float64[:, ::1], int64, int64)"


def _split(n_items: int, threads: int | None) -> list[tuple[int, int]]:
    n = max(1, min(threads or os.cpu_count() or 1, n_items))
    cuts = [n_items * i // n for i in range(n + 1)]
    return [(cuts[i], cuts[i + 1]) for i in range(n)]


def _run_shares(fn, args: tuple, shares: list[tuple[int, int]], threads: int | None = None) -> None:
    """``fn(*args, a, b)`` for every share, the shares taken in turn by up to ``threads`` threads."""
    n = max(1, min(threads or os.cpu_count() or 1, len(shares)))
    if n == 1:
        for a, b in shares:
            fn(*args, a, b)
        return
    with ThreadPoolExecutor(n) as pool:
        for f in [pool.submit(fn, *args, a, b) for a, b in shares]:
            f.result()


def run_loop(cbufs, pbufs, b, r, d, Y, U, threads: int | None = None) -> None:
    """:func:`_lti_loop` over all scenarios, split into one contiguous share per core (threads)."""
    _run_shares(entry(_lti_loop, _LOOP_SIG), (cbufs, pbufs, b, r, d, Y, U), _split(Y.shape[0], threads))


def run_lanes(groups, r, d, Y, U, threads: int | None = None) -> None:
    """:func:`_lti_lanes` over every group of :func:`pack_lanes`, its chunks shared by one thread per core."""
    loop = entry(_lti_lanes, _LANES_SIG)
    for Cs, Ps, src, n_live in groups:
        # one chunk per task: a thread that other processes slow down takes fewer chunks
        _run_shares(loop, (Cs, Ps, src, n_live, r, d, Y, U), [(c, c + 1) for c in range(Cs.shape[0])], threads)
