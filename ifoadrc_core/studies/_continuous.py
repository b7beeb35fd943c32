"""Continuous-time truth of the Section V and VI loops: the exactly fractional closed loops
(``analysis.ADRCLoop``) stepped by Laplace inversion (``analysis.step_response``), with the
metrics rows every table of the studies uses."""
from __future__ import annotations

from typing import Any

import numpy as np

from .. import analysis as A
from ..metrics import step_metrics
from ..plants import MOTOR_60ST_M00630C, PMSMParams, speed_loop_b0, speed_loop_plant
from ..presets import PAPER_SCALING, SECTION6

__all__ = ["step_row", "section6_loop", "continuous_rows"]


def step_row(algorithm: str, gain_scale: float, t_s: np.ndarray, y: np.ndarray, reference: float = 1.0,
             **step_options: Any) -> dict[str, Any]:
    """One table row of a step response: the ``step_metrics`` of ``y`` per unit of the step.

    Parameters
    ----------
    algorithm : {"io", "fo", "ifo"}
    gain_scale : float
        K.
    t_s, y : ndarray
        Times (s) and response.
    reference : float
        Step height (``y`` in the same unit).
    **step_options
        Further keywords of ``metrics.step_metrics`` (``t_step_s``, ``y0``).

    Returns
    -------
    dict
        ``algorithm, gain_scale, overshoot_pct, settling_time_s, settling_time_5pct_s, rise_time_s,
        peak, steady_state_error`` (peak and steady-state error per unit of the step).
    """
    m = step_metrics(t_s, y, reference=reference, **step_options)
    return {"algorithm": algorithm, "gain_scale": gain_scale, "overshoot_pct": m.overshoot_pct,
            "settling_time_s": m.settling_time_s, "settling_time_5pct_s": m.settling_time_5pct_s,
            "rise_time_s": m.rise_time_s, "peak": m.peak / reference,
            "steady_state_error": m.steady_state_error / reference}


def section6_loop(algorithm: str, gain_scale: float = 1.0, *, motor: PMSMParams = MOTOR_60ST_M00630C,
                  plant_motor: PMSMParams | None = None, omega_o_rad_s: float = SECTION6["omega_o_rad_s"],
                  gamma: float = SECTION6["gamma"]) -> A.ADRCLoop:
    """The continuous Section VI speed loop: ``eq_45`` with the ideal current loop, b0 of the
    nominal ``motor``, the exactly fractional FO/IFO-ESO (P law ``eq:CP``, K_fp = 750 K) or the
    IO-ESO with the fair PD ``eq_13`` (C_pd = 2314.69 K (1 + 0.0185 s)).

    Parameters
    ----------
    algorithm : {"io", "fo", "ifo"}
    gain_scale : float
        K.
    motor : PMSMParams
        Nominal motor (b0).
    plant_motor : PMSMParams, optional
        True motor of the plant (robustness); default ``motor``.
    omega_o_rad_s, gamma : float
        Observer bandwidth (rad/s) and fractional order.

    Returns
    -------
    analysis.ADRCLoop
    """
    num, den = speed_loop_plant(plant_motor or motor, PAPER_SCALING)
    a = (float(den[2]), float(den[1]))
    b0 = speed_loop_b0(motor, PAPER_SCALING)
    if algorithm == "io":
        kip = gain_scale * SECTION6["kip"]
        return A.ADRCLoop("io", a, float(num[0]), b0, omega_o_rad_s, kp=kip, kd=(kip * SECTION6["kid_s"],))
    return A.ADRCLoop(algorithm, a, float(num[0]), b0, omega_o_rad_s, gamma, kp=gain_scale * SECTION6["kfp"])


def continuous_rows(loops: dict[tuple[str, float], A.ADRCLoop], t_end_s: float, reference: float = 1.0,
                    terms: int = 2 ** 15) -> tuple[list[dict[str, Any]], dict[tuple[str, float], tuple[np.ndarray, np.ndarray]]]:
    """``table_continuous`` rows and traces of the loops ``{(algorithm, K): loop}``.

    Parameters
    ----------
    loops : dict
        ``(algorithm, K) -> ADRCLoop``.
    t_end_s : float
        Record length (s); the same record as the discrete runs, so ``steady_state_error`` (the
        mean of its last 2 %) compares like with like.
    reference : float
        Step height (the traces are scaled to it).
    terms : int
        Terms of the Laplace inversion (``analysis.step_response``; 2^15 gives 16385 samples).

    Returns
    -------
    rows : list of dict
        :func:`step_row` of each loop.
    traces : dict
        ``(algorithm, K) -> (t_s, y)``.
    """
    rows, traces = [], {}
    for (alg, k), loop in loops.items():
        t, y = A.step_response(loop, t_end_s, terms)
        y = y * reference
        traces[(alg, k)] = (t, y)
        rows.append(step_row(alg, k, t, y, reference))
    return rows, traces
