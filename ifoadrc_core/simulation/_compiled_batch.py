"""Compiled closed-loop batch of the Section V loop (``eq_53_`` plant, IO/FO/IFO-ADRC): all scenarios
in one numba loop (GIL released), one share of the scenarios per core.

Per scenario s and sample k (the sample convention of ``LTIPlant`` and ``ADRCController``)::

    y_k = x_0                                   (measurement)
    u_k = adrc_sample(controller_s, r_k, y_k)   (controllers/_kernels: command, limits, ESO update)
    x  <- Phi x + Gamma (b u_k + d_k)           (plants/_lti: exact ZOH)

with each scenario's own packed controller and plant arrays, so a batch equals S single runs of
``ADRCController`` and ``LTIPlant`` (the same compiled kernels, bit for bit).
"""
from __future__ import annotations

from typing import Sequence

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .._jit import entry, jit_nogil
from ..controllers import ADRCConfig, ADRCController
from ..controllers._kernels import adrc_sample
from ..plants import LTIPlant, LTIPlantParams
from ..plants._lti import lti_advance

__all__ = ["run_lti_batch"]


@jit_nogil
def _lti_loop(cbufs, pbufs, b, r, d, Y, U, s0, s1):
    """Scenarios s0 <= s < s1 (one thread's share) over all N samples."""
    N = Y.shape[1]
    for s in range(s0, s1):
        cb = cbufs[s].copy()  # private copies: no reference counts shared between threads
        pb = pbufs[s].copy()
        ox = 1 + int(pb[0]) * (int(pb[0]) + 1)
        acc = np.empty(cbufs.shape[1])
        for k in range(N):
            y = pb[ox]
            u = adrc_sample(cb, acc, r[k], y, cb[:0], False, 0.0, False)
            Y[s, k] = y
            U[s, k] = u
            lti_advance(pb, b[s] * u + d[s, k])
        cbufs[s] = cb
        pbufs[s] = pb


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    out = np.zeros((len(rows), max(r.size for r in rows)))
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def run_lti_batch(controllers: Sequence[ADRCConfig], plants: Sequence[LTIPlantParams], n_samples: int,
                  reference: float | np.ndarray = 1.0,
                  disturbance: float | np.ndarray = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """S Section V closed loops from rest, compiled and in parallel.

    Parameters
    ----------
    controllers, plants : one ``ADRCConfig`` and one input-side ``LTIPlantParams`` per scenario.
    n_samples : samples N per run.
    reference : r_k, a number or shape (N,).
    disturbance : d_k (the plant's input-side d, units of y / s^m), a number, shape (N,) or (S, N).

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
    N = int(n_samples)
    if N < 1:
        raise ValueError(f"n_samples={n_samples!r} is out of range: it must be an integer >= 1")
    cbufs = _stack([ADRCController(c)._kernel.buf for c in controllers])
    pbufs = _stack([LTIPlant(p)._buf for p in plants])
    b = np.array([p.b for p in plants])
    r = np.broadcast_to(np.asarray(reference, dtype=float), (N,)).copy()
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(disturbance, dtype=float), (S, N)))
    Y, U = np.zeros((S, N)), np.zeros((S, N))
    run_loop(cbufs, pbufs, b, r, d, Y, U)
    return Y, U


_LOOP_SIG = "void(float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], " \
            "float64[:, ::1], float64[:, ::1], int64, int64)"


def run_loop(cbufs, pbufs, b, r, d, Y, U, threads: int | None = None) -> None:
    """:func:`_lti_loop` over all scenarios, split into one contiguous share per core (threads)."""
    loop = entry(_lti_loop, _LOOP_SIG)
    S = Y.shape[0]
    n = max(1, min(threads or os.cpu_count() or 1, S))
    cuts = [S * i // n for i in range(n + 1)]
    if n == 1:
        loop(cbufs, pbufs, b, r, d, Y, U, 0, S)
        return
    with ThreadPoolExecutor(n) as pool:
        for f in [pool.submit(loop, cbufs, pbufs, b, r, d, Y, U, cuts[i], cuts[i + 1]) for i in range(n)]:
            f.result()
