"""Section VI: the continuous truth of the robustness runs and the paper's claims checked on
every run (the exactly fractional loop and each discretization of the FO/IFO-ESO).

Stability of a continuous loop with a varied plant: IFO-ADRC by Matignon's criterion on its
characteristic function for any plant (``continuous_stability_b``, built on
``analysis.commensurate_stability`` and Theorem ``th_closed-loop``'s ``eq-19``); IO- and
FO-ADRC, for which no commensurate characteristic function is implemented, by the argument
principle on the loop determinant (:func:`rhp_zero_count`). An unstable loop is never inverted.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .. import analysis as A
from ..plants import MOTOR_60ST_M00630C, speed_loop_b0, speed_loop_plant
from ..presets import PAPER_SCALING
from ..validation import ALGORITHMS
from ._claims import fluctuation_claim, row_at, settling_claim
from ._continuous import section6_loop, step_row
from ._observers_study_loops import continuous_stability_b

__all__ = ["rhp_zero_count", "continuous_stability", "continuous_robustness", "claims", "CLAIM_RUNS"]

#: Runs the claims are evaluated on, in this order (absent runs are skipped).
CLAIM_RUNS = ("continuous", "accurate", "paper", "integral")


def rhp_zero_count(loop: A.ADRCLoop, w_min_rad_s: float = 1e-4, w_max_rad_s: float = 1e9,
                   points: int = 4001) -> float:
    """Zeros in Re s > 0 of the continuous loop's characteristic function, by the argument principle.

    ``f(s) = det M(s) A(s)`` (``M``: the loop equations of ``analysis.solve_loop_at``, ``A``: the
    plant's denominator) has no poles in the open right half plane for a stable plant, and
    behaves like ``c s^D0`` near 0 and ``c s^Dinf`` at infinity (fractional D on the principal
    sheet; the contour, the imaginary axis indented at 0 and closed by a large half circle,
    never crosses the cut). With ``Delta`` the unwrapped phase change of ``f(jw)`` for w from
    w_min to w_max: ``Z = (Dinf - D0)/2 - Delta/pi``; D0 and Dinf are the log-log slopes at the
    grid's ends.

    Parameters
    ----------
    loop : analysis.ADRCLoop
        A loop with a stable plant.
    w_min_rad_s, w_max_rad_s : float
        Ends of the frequency grid (rad/s): well below and above every root's modulus.
    points : int
        Points of the logarithmic grid (ValueError when the phase jumps by more than 1 rad
        between two points: the count would be unreliable).

    Returns
    -------
    float
        Z; an integer up to rounding of the slope estimates (round it).
    """
    w = np.geomspace(w_min_rad_s, w_max_rad_s, points)
    s = 1j * w
    den = s ** loop.m + sum(a * s ** i for i, a in enumerate(loop.plant_a))
    f = A.solve_loop_at(loop, s, refine=0).m_det * den
    phase = np.unwrap(np.angle(f))
    if np.max(np.abs(np.diff(phase))) > 1.0:
        raise ValueError(f"points={points!r} is too few: the phase of the characteristic function jumps by more "
                         f"than 1 rad between grid points on [{w_min_rad_s:g}, {w_max_rad_s:g}] rad/s")
    logm, logw = np.log(np.abs(f)), np.log(w)
    d0 = (logm[10] - logm[0]) / (logw[10] - logw[0])
    dinf = (logm[-1] - logm[-11]) / (logw[-1] - logw[-11])
    return float((dinf - d0) / 2.0 - (phase[-1] - phase[0]) / math.pi)


def continuous_stability(loop: A.ADRCLoop) -> tuple[bool, str]:
    """Is the continuous loop stable? (verdict, criterion used; see the module docstring)."""
    if loop.kind == "ifo":
        return bool(continuous_stability_b(loop).stable), "Matignon (eq-19 for b != b0)"
    return round(rhp_zero_count(loop)) == 0, "argument principle"


def continuous_robustness(variants: Sequence[tuple[str, dict[str, float]]], t_end_s: float,
                          nominal: dict[str, dict[str, Any]] | None = None, terms: int = 2 ** 15
                          ) -> list[dict[str, Any]]:
    """The robustness table of the continuous loops (``section6_loop`` with the true motor
    varied, controller nominal, K = 1, ideal current loop): stability, then the step metrics of
    the stable loops by Laplace inversion over the same record as the servo runs.

    Parameters
    ----------
    variants : sequence of (str, dict)
        (name, ``PMSMParams.scaled`` factors) of each plant variant.
    t_end_s : float
        Record length (s).
    nominal : dict, optional
        ``algorithm -> table_continuous row at K = 1``, reused for every variant whose speed-loop
        plant (``eq_45``) equals the nominal one (R_s, L_q do not enter it).
    terms : int
        Terms of the Laplace inversion (``analysis.step_response``).

    Returns
    -------
    list of dict
        ``plant, algorithm, b_over_b0, stable, stability_criterion`` and the step metrics (None
        when unstable).
    """
    ref = speed_loop_plant(MOTOR_60ST_M00630C, PAPER_SCALING)
    b0 = speed_loop_b0(MOTOR_60ST_M00630C, PAPER_SCALING)
    rows, cache = [], {}
    for name, factors in variants:
        motor = MOTOR_60ST_M00630C.scaled(**factors)
        num, den = speed_loop_plant(motor, PAPER_SCALING)
        key = (tuple(num), tuple(den))
        for alg in ALGORITHMS:
            if (alg, key) not in cache:
                loop = section6_loop(alg, 1.0, plant_motor=motor)
                stable, criterion = continuous_stability(loop)
                if not stable:
                    metrics = dict.fromkeys(("overshoot_pct", "settling_time_s", "settling_time_5pct_s",
                                             "rise_time_s", "peak", "steady_state_error"))
                elif nominal is not None and key == (tuple(ref[0]), tuple(ref[1])):
                    metrics = {k: v for k, v in nominal[alg].items() if k not in ("algorithm", "gain_scale")}
                else:
                    t, y = A.step_response(loop, t_end_s, terms)
                    metrics = {k: v for k, v in step_row(alg, 1.0, t, y).items()
                               if k not in ("algorithm", "gain_scale")}
                cache[(alg, key)] = {"stable": stable, "stability_criterion": criterion, **metrics}
            rows.append({"plant": name, "algorithm": alg, "discretization": "continuous",
                         "b_over_b0": float(num[0]) / b0, **cache[(alg, key)]})
    return rows


def robustness_claim(rows: Sequence[dict[str, Any]], run: str) -> dict[str, Any]:
    """"IFO-ADRC is the most robust to plant-parameter variations": on the robustness table of one
    run, IFO stays stable on every plant variant and its largest overshoot change from the
    nominal plant is strictly the smallest (an unstable variant counts as an infinite change).

    Parameters
    ----------
    rows : sequence of dict
        ``plant, algorithm, stable, overshoot_pct`` rows of one run (the nominal plant named
        ``nominal``).
    run : str
        Name of the run.

    Returns
    -------
    dict
        ``{"claim", "run", "holds", "numbers"}``.
    """
    worst, parts = {}, []
    for alg in ALGORITHMS:
        mine = [r for r in rows if r["algorithm"] == alg]
        nominal = next(r for r in mine if r["plant"] == "nominal")["overshoot_pct"]
        unstable = [r["plant"] for r in mine if not r["stable"]]
        changes = [(abs(r["overshoot_pct"] - nominal), r["plant"]) for r in mine if r["stable"]]
        d, at = max(changes)
        worst[alg] = math.inf if unstable else d
        parts.append(f"{alg.upper()} " + (f"unstable with {', '.join(unstable)}, " if unstable else "")
                     + f"max overshoot change {d:.2f} pp ({at}{', stable ones' if unstable else ''})")
    holds = math.isfinite(worst["ifo"]) and worst["ifo"] < min(worst["io"], worst["fo"])
    return {"claim": "IFO-ADRC is the most robust to plant-parameter variations (robustness table, K = 1)",
            "run": run, "holds": bool(holds), "numbers": "; ".join(parts)}


def claims(tables: dict[str, list[dict[str, Any]]], fluctuations: dict[str, dict[str, float]],
           robustness: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The paper's Section VI claims with the numbers that decide them, per run of ``CLAIM_RUNS``.

    (a) IFO-ADRC has a smaller overshoot than FO- and IO-ADRC, at each K; (b) IFO-ADRC settles
    fastest (2 % band, a "never" loses), at each K; (c) IFO-ADRC has the smallest overshoot
    fluctuation (``table_2``); (d) IFO-ADRC is the most robust to plant-parameter variations
    (:func:`robustness_claim`).

    Parameters
    ----------
    tables : dict
        Run -> step table (every algorithm at every K).
    fluctuations : dict
        Run -> overshoot fluctuation per algorithm.
    robustness : dict
        Run -> robustness rows (``plant, algorithm, stable, overshoot_pct``).

    Returns
    -------
    list of dict
        ``{"claim", "run", "holds", "numbers"}`` (``gain_scale`` for (a) and (b)).
    """
    out = []
    for run in (r for r in CLAIM_RUNS if r in tables):
        rows = tables[run]
        for k in sorted({r["gain_scale"] for r in rows}):
            os_ = {a: row_at(rows, a, k)["overshoot_pct"] for a in ALGORITHMS}
            out.append({"claim": f"IFO-ADRC has a smaller overshoot than FO- and IO-ADRC (K = {k:g})", "run": run,
                        "gain_scale": k, "holds": bool(os_["ifo"] < min(os_["io"], os_["fo"])),
                        "numbers": ", ".join(f"{a.upper()} {v:.2f} %" for a, v in os_.items())})
        for k in sorted({r["gain_scale"] for r in rows}):
            out.append(settling_claim(rows, run, k, f"IFO-ADRC settles (2 %) fastest (K = {k:g})"))
        out.append(fluctuation_claim(fluctuations[run], run, "IFO-ADRC has the smallest overshoot fluctuation "
                                                              "over K (table_2)"))
        if run in robustness:
            out.append(robustness_claim(robustness[run], run))
    return out
