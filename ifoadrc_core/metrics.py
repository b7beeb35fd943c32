"""Step-response metrics and the tables of the paper (``table_1``, ``table_2``).

For a step of the reference from ``y0`` to ``reference`` at ``t_step_s`` (amplitude
``A = reference - y0``, either sign), with ``e(t) = reference - y(t)``:

* overshoot % = ``100 max(0, (peak - reference)/A)``, peak = the extreme of y in the step's
  direction (``M_K`` of Section V);
* settling time (2 % and 5 % bands) = time from the step after which ``|e| <= band |A|`` for
  the rest of the record; ``None`` if the last sample is outside the band (never settles);
* rise time = time from 10 % to 90 % of A (first crossings, linear interpolation);
  ``None`` if 90 % is never reached;
* steady-state error = ``reference - mean(y over the last tail_fraction of the record)``;
* IAE = ``int |e| dt``, ITAE = ``int (t - t_step) |e| dt`` (trapezoid, from the step on);
* overshoot fluctuation = ``(max_K M_K - min_K M_K) / reference`` over gain scales K.

The tables render any list of row dicts with column specs, as Markdown or CSV.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Sequence

import numpy as np


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response (times in s from the step; peak in units of y).

    overshoot_pct, settling_time_s (2 % band, None if never), settling_time_5pct_s,
    rise_time_s (10-90 %, None if never), peak (``M_K``), peak_time_s, final_value,
    steady_state_error, iae, itae.
    """

    overshoot_pct: float
    settling_time_s: float | None
    settling_time_5pct_s: float | None
    rise_time_s: float | None
    peak: float
    peak_time_s: float
    final_value: float
    steady_state_error: float
    iae: float
    itae: float

    def as_dict(self) -> dict[str, Any]:
        """The metrics as a plain dict (field name -> value)."""
        return asdict(self)


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float | None:
    """First time x (increasing in the step direction) reaches ``level``, interpolated."""
    idx = np.nonzero(x >= level)[0]
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    x0, x1 = x[i - 1], x[i]
    return float(t[i - 1] + (level - x0) / (x1 - x0) * (t[i] - t[i - 1]))


def settling_time(t: np.ndarray, y: np.ndarray, reference: float, band: float, amplitude: float,
                  t_step_s: float = 0.0) -> float | None:
    """Time from ``t_step_s`` after which ``|reference - y| <= band |amplitude|`` to the end of
    the record (the exit time is interpolated between samples); None if the last sample is out.

    Parameters
    ----------
    t : ndarray
        Times (s).
    y : ndarray
        Response.
    reference : float
        Final value aimed at.
    band : float
        Relative band (0.02 for 2 %).
    amplitude : float
        Step amplitude the band refers to.
    t_step_s : float
        Step time (s).

    Returns
    -------
    float or None
        Settling time (s) after the step.
    """
    if not band > 0:
        raise ValueError(f"band={band!r} is out of range: the settling band must be > 0")
    err = np.abs(reference - y)
    tol = band * abs(amplitude)
    outside = np.nonzero(err > tol)[0]
    if outside.size == 0:
        return 0.0
    i = int(outside[-1])
    if i == len(y) - 1:
        return None
    # interpolate the last exit from the band between samples i (outside) and i+1 (inside)
    e0, e1 = err[i], err[i + 1]
    frac = (e0 - tol) / (e0 - e1) if e0 != e1 else 1.0
    return float(t[i] + frac * (t[i + 1] - t[i]) - t_step_s)


def step_metrics(t_s: np.ndarray, y: np.ndarray, reference: float = 1.0, y0: float = 0.0,
                 t_step_s: float = 0.0, tail_fraction: float = 0.02) -> StepMetrics:
    """Metrics of the response ``y(t_s)`` to a step ``y0 -> reference`` at ``t_step_s``.

    Samples before ``t_step_s`` are ignored. tail_fraction: share of the record (after the step)
    averaged for the final value (at least one sample).

    Parameters
    ----------
    t_s : ndarray
        Times (s).
    y : ndarray
        Response.
    reference : float
        Step target.
    y0 : float
        Value before the step.
    t_step_s : float
        Step time (s).
    tail_fraction : float
        Share of the record averaged for the final value.

    Returns
    -------
    StepMetrics
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2:
        raise ValueError(f"t_s and y have shapes {t.shape}, {y.shape}: need equal 1-D arrays of >= 2 samples")
    if not np.all(np.diff(t) > 0):
        raise ValueError("t_s is not strictly increasing")
    amplitude = reference - y0
    if amplitude == 0.0:
        raise ValueError(f"reference={reference!r} equals y0={y0!r}: the step amplitude must be nonzero")
    if not (0.0 < tail_fraction <= 1.0):
        raise ValueError(f"tail_fraction={tail_fraction!r} is out of range: need 0 < tail_fraction <= 1")
    keep = t >= t_step_s
    t, y = t[keep], y[keep]
    if t.size < 2:
        raise ValueError(f"t_step_s={t_step_s!r} leaves fewer than 2 samples")
    sign = 1.0 if amplitude > 0 else -1.0
    x = sign * (y - y0)  # progress in the step direction, 0 -> |A|
    A = abs(amplitude)
    ipk = int(np.argmax(x))
    peak = float(y[ipk])
    overshoot = max(0.0, 100.0 * (x[ipk] - A) / A)
    t10 = _first_crossing(t, x, 0.1 * A)
    t90 = _first_crossing(t, x, 0.9 * A)
    rise = None if (t10 is None or t90 is None) else t90 - t10
    ntail = max(1, int(round(tail_fraction * t.size)))
    final = float(np.mean(y[-ntail:]))
    err = np.abs(reference - y)
    iae = float(np.trapezoid(err, t))
    itae = float(np.trapezoid((t - t_step_s) * err, t))
    return StepMetrics(
        overshoot_pct=float(overshoot),
        settling_time_s=settling_time(t, y, reference, 0.02, amplitude, t_step_s),
        settling_time_5pct_s=settling_time(t, y, reference, 0.05, amplitude, t_step_s),
        rise_time_s=rise, peak=peak, peak_time_s=float(t[ipk] - t_step_s), final_value=final,
        steady_state_error=float(reference - final), iae=iae, itae=itae)


def overshoot_fluctuation(peaks: Iterable[float], reference: float) -> float:
    """``(max M_K - min M_K) / reference`` (Section V) over the peaks M_K of the gain scales.

    Parameters
    ----------
    peaks : iterable of float
        Peaks M_K.
    reference : float
        Step target.

    Returns
    -------
    float
    """
    p = [float(x) for x in peaks]
    if not p:
        raise ValueError("peaks is empty: need the peak M_K of at least one gain scale")
    if reference == 0.0:
        raise ValueError("reference=0 is out of range: the fluctuation is relative to a nonzero reference")
    return (max(p) - min(p)) / reference


# ----------------------------------------------------------------------------------------------
# tables


@dataclass(frozen=True)
class Column:
    """One table column: row key, header, format spec for numbers (``None`` renders as ``missing``)."""

    key: str
    header: str
    fmt: str = ".4g"
    missing: str = "never"


STEP_COLUMNS: tuple[Column, ...] = (
    Column("algorithm", "Algorithm", ""),
    Column("gain_scale", "K", ".2f"),
    Column("overshoot_pct", "Overshoot (%)", ".2f"),
    Column("settling_time_s", "Settling 2% (s)", ".4f"),
    Column("settling_time_5pct_s", "Settling 5% (s)", ".4f"),
    Column("rise_time_s", "Rise 10-90% (s)", ".4f"),
    Column("peak", "Peak M_K", ".4f"),
    Column("steady_state_error", "SS error", ".3g"),
)
"""The columns of the paper's ``table_1`` (simulation) and ``table_2`` (experiment)."""

FLUCTUATION_COLUMNS: tuple[Column, ...] = (
    Column("algorithm", "Algorithm", ""),
    Column("overshoot_fluctuation", "Overshoot fluctuation", ".4f"),
)


def step_row(algorithm: str, gain_scale: float, m: StepMetrics, **extra: Any) -> dict[str, Any]:
    """A table row ``{algorithm, gain_scale, <StepMetrics fields>, **extra}``.

    Parameters
    ----------
    algorithm : str
        ``io``, ``fo`` or ``ifo``.
    gain_scale : float
        K.
    m : StepMetrics
    **extra
        Further columns.

    Returns
    -------
    dict
    """
    return {"algorithm": algorithm, "gain_scale": float(gain_scale), **m.as_dict(), **extra}


def _cell(value: Any, col: Column) -> str:
    if value is None:
        return col.missing
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, (int, float)) and not isinstance(value, bool) and col.fmt:
        return format(value, col.fmt)
    return str(value)


def render_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[Column] = STEP_COLUMNS) -> str:
    """A GitHub Markdown table of ``rows`` (numbers right-aligned).

    Parameters
    ----------
    rows : sequence of dict
        Table rows.
    columns : sequence of Column
        Keys, headers and formats.

    Returns
    -------
    str
    """
    head = "| " + " | ".join(c.header for c in columns) + " |"
    align = "|" + "|".join(":---" if not c.fmt else "---:" for c in columns) + "|"
    body = ["| " + " | ".join(_cell(r.get(c.key), c) for c in columns) + " |" for r in rows]
    return "\n".join([head, align, *body]) + "\n"


def render_csv(rows: Sequence[dict[str, Any]], columns: Sequence[Column] = STEP_COLUMNS) -> str:
    """CSV with the row keys as header; full precision, empty cells for None.

    Parameters
    ----------
    rows : sequence of dict
        Table rows.
    columns : sequence of Column
        Keys and headers.

    Returns
    -------
    str
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c.key for c in columns])
    for r in rows:
        w.writerow(["" if r.get(c.key) is None else (repr(r[c.key]) if isinstance(r.get(c.key), float) else r[c.key])
                    for c in columns])
    return buf.getvalue()
