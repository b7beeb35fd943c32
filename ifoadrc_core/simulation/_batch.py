"""Batch runs over many PMSM servo scenarios.

Each scenario is an independent nonlinear simulation with its own time-varying inputs and
controller: a batch is a plain loop over scenarios (optionally spread over worker processes), or
one vectorized run (``run_batch_vectorized``).
"""
from __future__ import annotations

import multiprocessing as mp
from typing import Sequence

from ._engine import Trace
from ._scenario import Scenario, run_scenario
from ._vectorized import run_batch_vectorized

__all__ = ["run_batch"]


def _run_indexed(args: tuple[int, Scenario]) -> tuple[int, Trace]:
    i, sc = args
    return i, run_scenario(sc)


def run_batch(scenarios: Sequence[Scenario], *, processes: int = 1, vectorize: bool = False) -> list[Trace]:
    """Run many scenarios, results in the input order.

    ``processes > 1`` spreads them over worker processes (identical to single runs: every run is
    deterministic). ``vectorize=True`` runs them together as numpy arrays
    (``run_batch_vectorized``: equal to single runs to rounding; the scenarios must be eligible,
    see ``vectorizable``, else ``ValueError`` names the reason).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The runs.
    processes : int
        Worker processes (>= 1).
    vectorize : bool
        Run them together with ``run_batch_vectorized``.

    Returns
    -------
    list of Trace
        One trace per scenario, in the input order.
    """
    scenarios = list(scenarios)
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
        raise ValueError(f"processes={processes!r} is out of range: it must be an integer >= 1")
    if vectorize:
        return run_batch_vectorized(scenarios)
    if processes == 1 or len(scenarios) < 2:
        return [run_scenario(sc) for sc in scenarios]
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    with ctx.Pool(min(processes, len(scenarios))) as pool:
        out = dict(pool.imap_unordered(_run_indexed, list(enumerate(scenarios))))
    return [out[i] for i in range(len(scenarios))]
