"""Per-configuration part of ``ifoadrc accuracy``: the observer's ``s^r`` at the Section VI loop.

For each algorithm and gain scale K the Section VI speed-loop ADRC (``presets.section6_adrc_config``
with the chosen discretization) is checked against the nominal speed-loop plant ``eq_45`` (ideal
current loop, the paper's b0) by ``analysis.loop_operator_accuracy``: each fractional operator's
error at the crossover omega_c of the nominal continuous loop, its worst error over
[omega_c/10, pi/(2 ts)] and its DC gain.
"""
from __future__ import annotations

import math
from typing import Any

from .. import analysis as A
from ..fractional import DEFAULT_MEMORY
from ..plants import MOTOR_60ST_M00630C, speed_loop_plant
from ..presets import OBSERVER_PRESETS, PAPER_SCALING, section6_adrc_config

__all__ = ["section6_nominal_plant", "observer_options", "loop_reports", "render_loop"]


def section6_nominal_plant() -> tuple[float, tuple[float, float]]:
    """``(b, (a_0, a_1))`` of the nominal speed-loop plant ``eq_45`` (i_q in A, ideal current loop).

    Returns
    -------
    tuple
    """
    num, den = speed_loop_plant(MOTOR_60ST_M00630C, PAPER_SCALING)
    return float(num[0]), (float(den[2]), float(den[1]))


def observer_options(preset: str | None = None, *, method: str | None = None, order: int | None = None,
                     realization: str | None = None, window: int | None = None,
                     band_rad_s: tuple[float, float] | None = None) -> dict[str, Any]:
    """Discretization keywords of ``section6_adrc_config``: a preset, explicit values winning.

    A ``method`` other than the preset's drops the preset's method options (its band or window).
    Without a preset and an explicit value, ``section6_adrc_config``'s default is used.

    Parameters
    ----------
    preset : {"accurate", "paper"}, optional
        ``presets.OBSERVER_PRESETS``.
    method, order, realization : optional
        ``ESOConfig`` fields.
    window : int, optional
        IRID window (samples); only with method ``irid``.
    band_rad_s : (float, float), optional
        Oustaloup band (rad/s); only with method ``oustaloup``.

    Returns
    -------
    dict
        ``method``, ``order``, ``realization``, ``fractional_options`` as far as they are set.
    """
    kw: dict[str, Any] = dict(OBSERVER_PRESETS[preset]) if preset is not None else {}
    if method is not None and method != kw.get("method", method):
        kw["fractional_options"] = ()
    for key, value in (("method", method), ("order", order), ("realization", realization)):
        if value is not None:
            kw[key] = value
    if order is not None and kw.get("method") == "gl":
        raise ValueError(f"order={order!r} is not allowed: method 'gl' has no IIR order (its memory is "
                         f"{DEFAULT_MEMORY} samples)")
    opts = dict(kw.get("fractional_options", ()))
    for key, value, needs in (("window", window, "irid"), ("band", band_rad_s, "oustaloup")):
        if value is None:
            continue
        if kw.get("method", "irid") != needs:
            raise ValueError(f"{key}={value!r} is not allowed: it is an option of method {needs!r}, the method is "
                             f"{kw.get('method', 'the default')!r}")
        opts[key] = tuple(value) if key == "band" else value
    if opts or "fractional_options" in kw:
        kw["fractional_options"] = tuple(sorted(opts.items()))
    return kw


def loop_reports(algorithms: tuple[str, ...], gain_scales: tuple[float, ...], observer: dict[str, Any],
                 fs_hz: float = 8000.0, points_per_decade: int = A.POINTS_PER_DECADE) -> list[dict[str, Any]]:
    """``analysis.loop_operator_accuracy`` of every (algorithm, K) of the Section VI speed loop.

    Parameters
    ----------
    algorithms : tuple of str
        ``io``, ``fo``, ``ifo``.
    gain_scales : tuple of float
        K values.
    observer : dict
        :func:`observer_options`.
    fs_hz : float
        Speed-loop rate (Hz).
    points_per_decade : int
        Density of the band search.

    Returns
    -------
    list of dict
        ``{"algorithm", "gain_scale", "result": LoopOperatorAccuracy}``.
    """
    b, a = section6_nominal_plant()
    out = []
    for alg in algorithms:
        for k in gain_scales:
            cfg = section6_adrc_config(alg, k, speed_loop_rate_hz=fs_hz, **({} if alg == "io" else observer))
            out.append({"algorithm": alg, "gain_scale": k,
                        "result": A.loop_operator_accuracy(cfg, b, a, points_per_decade=points_per_decade)})
    return out


def _dc(op: A.OperatorAccuracy) -> str:
    """DC gain and its ideal; inf and 0 are exact (the integer parts' pole/zero at z = 1)."""
    got = {math.inf: "inf (pole z=1)", 0.0: "0 (zero z=1)"}.get(op.dc_gain, f"{op.dc_gain:.4g}")
    return f"{got} (ideal {'inf' if op.r < 0 else '0'})"


def render_loop(reports: list[dict[str, Any]], fs_hz: float = 8000.0) -> str:
    """The Markdown report of :func:`loop_reports`.

    Parameters
    ----------
    reports : list of dict
        :func:`loop_reports`.
    fs_hz : float
        Speed-loop rate (Hz), for the heading.

    Returns
    -------
    str
    """
    hi = math.pi * fs_hz / 2.0
    discs = sorted({r["result"].discretization for r in reports if r["algorithm"] != "io"})
    lines = [
        f"Operator accuracy at the loop: Section VI speed loop (eq_45, ideal current loop, b0 of the nominal motor) "
        f"at {fs_hz:g} Hz; s^r of the ESO by {'; '.join(discs) or 'none (io)'}. omega_c = gain crossover of the "
        f"nominal continuous loop (exact operators) broken at u0; worst error over [omega_c/10, pi/(2 ts)] = "
        f"[omega_c/10, {hi:.6g}] rad/s; a set whose error at omega_c exceeds {A.CROSSOVER_TOLERANCE_DB:g} dB or "
        f"{A.CROSSOVER_TOLERANCE_DEG:g} deg does not realize the designed loop.",
        "",
        "| algorithm | K | omega_c (rad/s) | operator | at omega_c: dB / deg | worst: dB (at rad/s) / deg (at rad/s) "
        "| DC gain | at omega_c |",
        "|:---|---:|---:|:---|---:|---:|:---|:---|",
    ]
    for rep in reports:
        res = rep["result"]
        head = f"| {rep['algorithm']} | {rep['gain_scale']:g} | {res.omega_c_rad_s:.2f}"
        if not res.operators:
            lines.append(f"{head} | none (integer operators only) | - | - | - | ok |")
        for op in res.operators:
            lines.append(
                f"{head} | {op.label} | {op.mag_error_db:+.3f} / {op.phase_error_deg:+.2f} | "
                f"{op.worst_mag_error_db:.2f} ({op.worst_mag_omega_rad_s:.4g}) / {op.worst_phase_error_deg:.1f} "
                f"({op.worst_phase_omega_rad_s:.4g}) | {_dc(op)} | "
                f"{'EXCEEDS' if op.exceeds() else 'ok'} |")
    return "\n".join(lines) + "\n"
