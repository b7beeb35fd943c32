"""Helpers shared by the studies and commands: algorithm labels, progress lines, JSON values,
the matplotlib entry point."""
from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable

import numpy as np

#: Display name of each algorithm, as in the paper's tables and figures.
LABEL = {"io": "IO-ADRC", "fo": "FO-ADRC", "ifo": "IFO-ADRC"}


def progress_printer(study: str) -> Callable[[str], None]:
    """A function that prints ``[<study> HH:MM:SS] <message>`` to stderr.

    Parameters
    ----------
    study : str
        Tag of the lines, e.g. ``"section5"``.

    Returns
    -------
    Callable[[str], None]
        Prints one progress line (flushed) per call.
    """
    def progress(msg: str) -> None:
        print(f"[{study} {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    return progress


def finite(x: float | None) -> float | None:
    """``float(x)``, or None when ``x`` is None, infinite or NaN (JSON has no inf/NaN).

    Parameters
    ----------
    x : float or None
        A value that may be missing or non-finite.

    Returns
    -------
    float or None
    """
    return None if (x is None or not math.isfinite(x)) else float(x)


def json_ready(x: Any, *, nonfinite_as_none: bool = True) -> Any:
    """``x`` with values JSON can hold: numpy scalars and arrays as Python numbers and lists,
    tuples as lists, complex numbers as ``[real, imag]``, mapping keys as strings.

    Parameters
    ----------
    x : Any
        Nested dicts, lists, tuples, numpy values and plain values.
    nonfinite_as_none : bool
        Write inf and NaN as None (``null``); False keeps them (``json.dumps`` then writes
        ``Infinity``/``NaN``).

    Returns
    -------
    Any
        The same structure, ready for ``json.dumps``.
    """
    if isinstance(x, dict):
        return {str(k): json_ready(v, nonfinite_as_none=nonfinite_as_none) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v, nonfinite_as_none=nonfinite_as_none) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if (math.isfinite(float(x)) or not nonfinite_as_none) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, complex):
        return json_ready([x.real, x.imag], nonfinite_as_none=nonfinite_as_none)
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist(), nonfinite_as_none=nonfinite_as_none)
    return x


def pyplot():
    """``matplotlib.pyplot`` with the non-interactive Agg backend (PNG files only).

    Returns
    -------
    module
        ``matplotlib.pyplot``.
    """
    # matplotlib is an optional heavy dependency: imported on the first figure only, so the
    # commands that write no figure (and every layer below the studies) never load it.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
