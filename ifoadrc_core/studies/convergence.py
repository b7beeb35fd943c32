"""Convergence of the fractional discretizations to the continuous design (Sections V and VI).

``ifoadrc study convergence --out DIR [--sections V,VI,VI-ideal] [--processes P] [--quick]
[--no-figures]`` runs every discretization of the FO/IFO-ESO's ``s^r`` on the grid below and
writes its distance from the continuous-time truth (the exactly fractional loops by Laplace
inversion, ``_continuous``) to DIR: ``results.json``; ``distances.md``/``.csv`` (one row per
section, discretization, realization, order N and algorithm); the pivots over N (``.md`` and
``.csv``) ``overshoot_by_order``, ``max_overshoot_by_order``, ``settling_by_order``,
``sse_by_order``, ``fluctuation_by_order``, ``integral_action_by_order``; ``floor`` (IO-ADRC,
which has no fractional operator); ``truth``; ``summary.md`` and ``convergence.png``
(|overshoot distance| vs N, one panel per section and algorithm). The full grid is 1287 runs,
about 3 min with ``--processes 2`` on an idle 2-core machine.

Grid: ``irid`` with Chen's 200-sample window and the windows 800 and 3200; ``oustaloup`` on the
bands [1e-2, 1e4] and [1e-3, 2e4] rad/s (prewarped at the band's geometric mean); orders
3..12; realizations ``faithful`` and ``integral`` (``ESOConfig``); FO- and IFO-ADRC; every
gain scale K of the section. Every observer option is passed explicitly (``integer_rule`` bdf2,
``window``, ``band``, ``prewarp_rad_s``), so the library's defaults do not move the study.
Grünwald-Letnikov is not run: its M-tap FIR makes a realization of >= 1000 states per operator,
so the composed loop is neither cheap to simulate nor to check for stability.

* Section V: the loop ``eq_53_`` (``Section5Config``: K in {0.8, 1, 1.2}, 1 s record, 8 kHz) as
  the linear discrete loop ``ADRCController.linear_realization()`` + ZOH plant (equal to the
  engine's ``simulate_step``, no limits in Section V); truth ``Section5Config.loop``.
* Section VI: the PMSM servo (dq PI current loop 16 kHz, ADRC 8 kHz, current limit), 0 -> 1000
  r/min, 0.6 s record, metrics on n_f per unit of the step as ``study section6`` computes them;
  truth ``_continuous.section6_loop`` (``eq_45``, ideal current loop), K in {0.6, 1, 1.4}.
* VI-ideal: the same servo with imposed currents (``ideal_current_loop``), Oustaloup
  [1e-2, 1e4] integral only, against the same truth: what the PI current loop costs.

Distances (discrete - truth, same record, ``metrics.step_metrics``): overshoot (pp) at K = 1 and
the largest |distance| over K; 2 % settling time at K = 1 (only when both settle; a run that
never settles is counted in ``never``, not averaged); overshoot fluctuation (``table_2``'s
max M_K - min M_K); ``steady_state_error`` (mean of the last 2 % of the record). A configuration
whose ESO cannot be built (``discretize`` / ``ESOConfig`` raising) has status ``invalid``, one
whose discrete closed loop has a spectral radius >= 1 has status ``unstable``; neither is
simulated nor averaged. The spectral radius and the DC checks (``integral_action``: the
disturbance-to-output DC gain < 1e-12; ``1 - y/r``) are those of the linear discrete loop of the
controller's ``linear_realization()`` with the ZOH plant of the section's truth (for the servo:
``eq_45`` at 8 kHz, i.e. the ideal current loop). The floor is IO-ADRC's distance in the same section (sampling, and on
the servo the PI current loop and the limits); "converged from N" is the smallest N from which
every larger order of the grid is stable with max_K |overshoot distance| <= floor + 0.5 pp.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .. import analysis as A
from ..controllers import ADRCController
from ..metrics import Column, overshoot_fluctuation, render_csv, render_markdown
from ..plants import MOTOR_60ST_M00630C
from ..presets import SECTION6, section6_adrc_config, section6_scenario
from ..simulation import run_scenario
from ..statespace import feedback_compose
from ..validation import OptionParser, check_choice, check_positive, number_option, path_option
from ._common import LABEL, json_ready, progress_printer, pyplot
from ._continuous import section6_loop, step_row
from ._section5_config import Section5Config, controller_config

__all__ = ["Discretization", "ConvergenceConfig", "Case", "DISCRETIZATIONS", "QUICK", "cases", "run_case",
           "truth_rows", "distance_rows", "floor_rows", "converged_from", "run_cases", "run", "main"]

_progress = progress_printer("convergence")
#: "VI-ideal": the Section VI servo with imposed currents (no PI current loop), against the same truth.
SECTIONS = ("V", "VI", "VI-ideal")
#: |distance| allowed above the IO floor for "converged" (pp of overshoot).
FLOOR_MARGIN_PP = 0.5


@dataclass(frozen=True)
class Discretization:
    """One discretization family of ``s^r``: method, its options (explicit), a short label."""

    method: str
    options: tuple[tuple[str, Any], ...]
    label: str


def irid(window: int) -> Discretization:
    """IRID with a ``window``-sample impulse response (Chen's is 200), BDF2 integer part."""
    return Discretization("irid", (("integer_rule", "bdf2"), ("window", int(window))), f"irid w{window}")


def oustaloup(lo_rad_s: float, hi_rad_s: float) -> Discretization:
    """Oustaloup on [lo, hi] rad/s, Tustin prewarped at sqrt(lo hi), BDF2 integer part."""
    return Discretization("oustaloup", (("band", (float(lo_rad_s), float(hi_rad_s))), ("integer_rule", "bdf2"),
                                        ("prewarp_rad_s", math.sqrt(lo_rad_s * hi_rad_s))),
                          f"oustaloup [{lo_rad_s:g}, {hi_rad_s:g}]")


DISCRETIZATIONS = (irid(200), irid(800), irid(3200), oustaloup(1e-2, 1e4), oustaloup(1e-3, 2e4))


@dataclass(frozen=True)
class ConvergenceConfig:
    """The grid of the study (defaults: the full grid of the module docstring).

    Parameters
    ----------
    sections : tuple of {"V", "VI", "VI-ideal"}
        Which loops to run (``VI-ideal``: the servo with imposed currents, what the PI current
        loop costs).
    discretizations : tuple of Discretization
        Families of ``s^r`` (Sections V and VI).
    ideal_discretizations, ideal_realizations : tuple
        Families and realizations of ``VI-ideal`` (default: Oustaloup [1e-2, 1e4], integral).
    orders : tuple of int
        Orders N of every family.
    realizations : tuple of {"faithful", "integral"}
        ESO realizations of ``1/s^gamma``.
    algorithms : tuple of {"fo", "ifo"}
        Fractional algorithms (IO-ADRC, the floor, always runs).
    gain_scales_v, gain_scales_vi : tuple of float
        K of Section V (the paper's 0.8, 1, 1.2) and Section VI (0.6, 1, 1.4).
    amplitude_rpm : float
        Section VI speed step 0 -> amplitude (r/min).
    duration_vi_s : float
        Section VI record (s); the truth uses the same record.
    """

    sections: tuple[str, ...] = SECTIONS
    discretizations: tuple[Discretization, ...] = DISCRETIZATIONS
    ideal_discretizations: tuple[Discretization, ...] = (oustaloup(1e-2, 1e4),)
    ideal_realizations: tuple[str, ...] = ("integral",)
    orders: tuple[int, ...] = tuple(range(3, 13))
    realizations: tuple[str, ...] = ("faithful", "integral")
    algorithms: tuple[str, ...] = ("fo", "ifo")
    gain_scales_v: tuple[float, ...] = Section5Config.gain_scales
    gain_scales_vi: tuple[float, ...] = (0.6, 1.0, 1.4)
    amplitude_rpm: float = 1000.0
    duration_vi_s: float = 0.6

    def __post_init__(self) -> None:
        for s in self.sections:
            check_choice("sections", s, SECTIONS)
        for a in self.algorithms:
            check_choice("algorithms", a, ("fo", "ifo"))
        for r in self.realizations + self.ideal_realizations:
            check_choice("realizations", r, ("faithful", "integral"))
        if not self.orders or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in self.orders):
            raise ValueError(f"orders={self.orders!r} is out of range: give integers >= 1")
        for name in ("gain_scales_v", "gain_scales_vi"):
            ks = getattr(self, name)
            if not ks or not all(isinstance(k, (int, float)) and math.isfinite(k) and k > 0 for k in ks):
                raise ValueError(f"{name}={ks!r} is out of range: give finite gain scales K > 0")
        check_positive("duration_vi_s", self.duration_vi_s, "the Section VI record", unit=" s")
        check_positive("amplitude_rpm", self.amplitude_rpm, "the speed step", unit=" r/min")  # rated: the servo

    def gain_scales(self, section: str) -> tuple[float, ...]:
        """K of ``section``."""
        return self.gain_scales_v if section == "V" else self.gain_scales_vi

    def grid(self, section: str) -> tuple[tuple[Discretization, ...], tuple[str, ...]]:
        """(families, realizations) of ``section``."""
        if section == "VI-ideal":
            return self.ideal_discretizations, self.ideal_realizations
        return self.discretizations, self.realizations


def truth_section(section: str) -> str:
    """The section whose continuous truth ``section`` is compared with (VI-ideal: VI's)."""
    return "VI" if section == "VI-ideal" else section


#: The reduced grid of ``--quick`` (tests): two families, two orders, one realization, K = 1 only.
QUICK = ConvergenceConfig(discretizations=(irid(200), oustaloup(1e-2, 1e4)), orders=(4, 8),
                          realizations=("integral",), gain_scales_v=(1.0,), gain_scales_vi=(1.0,),
                          duration_vi_s=0.3)


@dataclass(frozen=True)
class Case:
    """One run: the truth (``truth=True``), IO-ADRC (``discretization=None``) or a FO/IFO-ADRC."""

    section: str
    algorithm: str
    gain_scale: float
    discretization: Discretization | None = None
    order: int | None = None
    realization: str | None = None
    truth: bool = False

    @property
    def family(self) -> str:
        """Label of the discretization (``"-"`` for IO / the truth)."""
        return "-" if self.discretization is None else self.discretization.label


def cases(cfg: ConvergenceConfig) -> list[Case]:
    """Every run of the grid: the truths first (the longest), then IO, then FO/IFO.

    Parameters
    ----------
    cfg : ConvergenceConfig

    Returns
    -------
    list of Case
    """
    truths = tuple(dict.fromkeys(truth_section(s) for s in cfg.sections))
    out = [Case(s, a, k, truth=True) for s in truths for a in ("io",) + cfg.algorithms for k in cfg.gain_scales(s)]
    out += [Case(s, "io", k) for s in cfg.sections for k in cfg.gain_scales(s)]
    out += [Case(s, a, k, d, n, r) for s in cfg.sections for d in cfg.grid(s)[0] for r in cfg.grid(s)[1]
            for n in cfg.orders for a in cfg.algorithms for k in cfg.gain_scales(s)]
    return out


# ---------------------------------------------------------------------------------------------
# one run


def _section5_controller(case: Case):
    cfg5 = Section5Config()
    if case.algorithm == "io":
        return controller_config(cfg5, "io", case.gain_scale, "irid", "faithful")
    d = case.discretization
    c = controller_config(replace(cfg5, order=case.order), case.algorithm, case.gain_scale, d.method,
                          case.realization)
    return replace(c, eso=replace(c.eso, fractional_options=d.options))


def _section6_controller(case: Case) -> dict[str, Any]:
    """Keywords of ``section6_scenario`` / ``section6_adrc_config`` for the observer of ``case``."""
    if case.algorithm == "io":
        return {}
    d = case.discretization
    return {"method": d.method, "order": case.order, "realization": case.realization,
            "fractional_options": d.options}


def _loop(case: Case) -> A.ADRCLoop:
    if case.section == "V":
        return Section5Config().loop(case.algorithm, case.gain_scale)
    return section6_loop(case.algorithm, case.gain_scale)


def _linear_step(lin: Any, loop: A.ADRCLoop, ts_s: float, t_end_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit step of the linear discrete loop: controller ``lin`` and the ZOH plant of ``loop``."""
    a, b, c, d = feedback_compose(lin, A.plant_with_disturbance_zoh(loop, ts_s))
    n = int(round(t_end_s / ts_s)) + 1
    cy, dy, br = c[0], float(d[0, 0]), b[:, 0]
    x = np.zeros(a.shape[0])
    y = np.empty(n)
    for k in range(n):
        y[k] = cy @ x + dy
        x = a @ x + br
    return np.arange(n) * ts_s, y


def _discrete_checks(lin: Any, loop: A.ADRCLoop, ts_s: float) -> dict[str, Any]:
    st = A.discrete_loop_stability(lin, A.plant_ss_zoh(loop.plant_b, loop.plant_a, ts_s))
    out: dict[str, Any] = {"spectral_radius": float(st.spectral_radius), "states": int(lin[0].shape[0])}
    if st.stable:
        try:
            ss = A.discrete_steady_state(lin, loop, ts_s)
            out.update(one_minus_y_over_r=ss.steady_state_error, disturbance_dc_gain=ss.disturbance_gain,
                       integral_action=bool(ss.integral_action))
        except np.linalg.LinAlgError as exc:  # near-singular DC solve (band edges at 1e-3 rad/s)
            out.update(integral_action=None, steady_state_note=f"LinAlgError: {exc}")
    return out


def run_case(case: Case, cfg: ConvergenceConfig) -> dict[str, Any]:
    """Metrics of one run (``step_row`` fields per unit of the step), its status and checks.

    Parameters
    ----------
    case : Case
    cfg : ConvergenceConfig

    Returns
    -------
    dict
        ``section, algorithm, gain_scale, family, method, order, realization, status``
        (``ok`` | ``unstable`` | ``invalid``), the ``step_row`` metrics when simulated,
        ``spectral_radius``, ``integral_action`` (discrete DC gain |d->y| < 1e-12),
        ``one_minus_y_over_r`` (DC; a few 1e-6 of rounding with bands reaching 1e-3 rad/s),
        ``wall_s``; Section VI adds ``max_iq_ref_A`` and ``current_limited_fraction``.
    """
    t0 = time.perf_counter()
    base = {"section": case.section, "algorithm": case.algorithm, "gain_scale": case.gain_scale,
            "family": "truth" if case.truth else case.family,
            "method": None if case.discretization is None else case.discretization.method,
            "order": case.order, "realization": case.realization}
    loop = _loop(case)
    t_end = Section5Config.t_end_s if case.section == "V" else cfg.duration_vi_s
    if case.truth:
        t, y = A.step_response(loop, t_end)
        return {**base, "status": "ok", **step_row(case.algorithm, case.gain_scale, t, y),
                "wall_s": time.perf_counter() - t0}
    try:
        if case.section == "V":
            ctrl = _section5_controller(case)
        else:
            ctrl = section6_adrc_config(case.algorithm, case.gain_scale, **_section6_controller(case))
        lin = ADRCController(ctrl).linear_realization()
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {**base, "status": "invalid", "error": f"{type(exc).__name__}: {str(exc)[:200]}",
                "wall_s": time.perf_counter() - t0}
    checks = _discrete_checks(lin, loop, ctrl.eso.ts_s)
    if checks["spectral_radius"] >= 1.0:
        return {**base, "status": "unstable", **checks, "wall_s": time.perf_counter() - t0}
    extra: dict[str, Any] = {}
    if case.section == "V":
        t, y = _linear_step(lin, loop, ctrl.eso.ts_s, t_end)
    else:
        sc = section6_scenario(case.algorithm, case.gain_scale, step_rpm=cfg.amplitude_rpm,
                               duration_s=cfg.duration_vi_s, ideal_current_loop=case.section == "VI-ideal",
                               **_section6_controller(case))
        tr = run_scenario(sc)
        t, y = tr.t_s, tr.speed_rpm / cfg.amplitude_rpm
        iq = np.abs(tr.i_q_ref_A)
        extra = {"max_iq_ref_A": float(np.max(iq)),
                 "current_limited_fraction": float(np.mean(iq >= 0.999 * MOTOR_60ST_M00630C.current_limit_A))}
    status = "ok" if np.all(np.isfinite(y)) else "unstable"
    return {**base, "status": status, **step_row(case.algorithm, case.gain_scale, t, y), **checks, **extra,
            "wall_s": time.perf_counter() - t0}


def _run_indexed(args: tuple[int, Case, ConvergenceConfig]) -> tuple[int, dict[str, Any]]:
    i, case, cfg = args
    return i, run_case(case, cfg)


def run_cases(case_list: list[Case], cfg: ConvergenceConfig, processes: int = 1,
              progress: Callable[[str], None] | None = None, every_s: float = 10.0) -> list[dict[str, Any]]:
    """:func:`run_case` of every case, over ``processes`` workers, with progress lines; the rows
    come back in the order of ``case_list``.

    Parameters
    ----------
    case_list : list of Case
    cfg : ConvergenceConfig
    processes : int
        Worker processes (>= 1).
    progress : callable, optional
        Receives "done/total runs, rate, ETA" lines, at most every ``every_s`` seconds and at the end.
    every_s : float
        Interval of the progress lines (s).

    Returns
    -------
    list of dict
        One row per case.
    """
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
        raise ValueError(f"processes={processes!r} is out of range: it must be an integer >= 1")
    # submitted in a fixed shuffled order, so that the rate (and the ETA) mixes cheap and long runs
    jobs = [(int(i), case_list[i], cfg) for i in np.random.default_rng(0).permutation(len(case_list))]
    out: dict[int, dict[str, Any]] = {}
    t0 = last = time.perf_counter()

    def note(done: int) -> None:
        nonlocal last
        now = time.perf_counter()
        if progress is not None and (now - last >= every_s or done == len(jobs)):
            last = now
            rate = done / max(now - t0, 1e-9)
            eta = (len(jobs) - done) / rate if rate > 0 else math.inf
            progress(f"{done}/{len(jobs)} runs, {rate:.2f} runs/s, elapsed {now - t0:.0f} s, ETA {eta:.0f} s")

    if processes == 1 or len(jobs) < 2:
        for job in jobs:
            i, row = _run_indexed(job)
            out[i] = row
            note(len(out))
    else:
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        with ctx.Pool(min(processes, len(jobs))) as pool:
            for i, row in pool.imap_unordered(_run_indexed, jobs):
                out[i] = row
                note(len(out))
    return [out[i] for i in range(len(jobs))]


# ---------------------------------------------------------------------------------------------
# distances from the truth


def truth_rows(rows: Iterable[dict[str, Any]]) -> dict[tuple[str, str, float], dict[str, Any]]:
    """``(section, algorithm, K) -> truth row`` of the rows of :func:`run_cases`."""
    return {(r["section"], r["algorithm"], r["gain_scale"]): r for r in rows if r["family"] == "truth"}


def _fluctuation(rows: list[dict[str, Any]]) -> float | None:
    return overshoot_fluctuation([r["peak"] for r in rows], 1.0) if len(rows) > 1 else None


def _distance(key: dict[str, Any], runs: list[dict[str, Any]], truth: dict) -> dict[str, Any]:
    """Distance row of one configuration over its gain scales ``runs``."""
    sec, alg = key["section"], key["algorithm"]
    statuses = [r["status"] for r in runs]
    status = "ok" if all(s == "ok" for s in statuses) else ("unstable" if "unstable" in statuses else "invalid")
    out: dict[str, Any] = {**key, "status": status, "gain_scales": [r["gain_scale"] for r in runs],
                           "spectral_radius_max": max((r.get("spectral_radius", math.nan) for r in runs),
                                                      default=None)}
    if status != "ok":
        bad = [r for r in runs if r["status"] != "ok"]
        out["note"] = ", ".join(f"K={r['gain_scale']:g}: {r.get('error') or 'rho %.6g' % r['spectral_radius']}"
                                for r in bad)
        return out
    tr = {r["gain_scale"]: truth[(truth_section(sec), alg, r["gain_scale"])] for r in runs}
    d_os = {r["gain_scale"]: r["overshoot_pct"] - tr[r["gain_scale"]]["overshoot_pct"] for r in runs}
    d_sse = {r["gain_scale"]: r["steady_state_error"] - tr[r["gain_scale"]]["steady_state_error"] for r in runs}
    k1 = next((r for r in runs if r["gain_scale"] == 1.0), None)
    ts, ts_t = (None, None) if k1 is None else (k1["settling_time_s"], tr[1.0]["settling_time_s"])
    fl, fl_t = _fluctuation(runs), _fluctuation(list(tr.values()))
    ia = [r.get("integral_action") for r in runs]
    out.update(overshoot_pct=None if k1 is None else k1["overshoot_pct"],
               d_overshoot_pp=None if k1 is None else d_os[1.0],
               max_abs_d_overshoot_pp=max(abs(v) for v in d_os.values()),
               settling_time_s=ts, d_settling_s=None if ts is None or ts_t is None else ts - ts_t,
               never=sum(r["settling_time_s"] is None for r in runs),
               never_truth=sum(t["settling_time_s"] is None for t in tr.values()),
               fluctuation=fl, d_fluctuation=None if fl is None else fl - fl_t,
               steady_state_error=None if k1 is None else k1["steady_state_error"],
               d_sse=None if k1 is None else d_sse[1.0], max_abs_d_sse=max(abs(v) for v in d_sse.values()),
               integral_action=None if None in ia else all(ia),
               max_abs_one_minus_y_over_r=max((abs(r.get("one_minus_y_over_r", math.nan)) for r in runs),
                                              default=None),
               max_iq_ref_A=max((r.get("max_iq_ref_A", math.nan) for r in runs), default=None))
    return out


def _group(rows: Iterable[dict[str, Any]], keys: tuple[str, ...]) -> dict[tuple, list[dict[str, Any]]]:
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    return groups


_KEYS = ("section", "family", "method", "realization", "order", "algorithm")


def distance_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One distance row per (section, family, realization, order, algorithm) of the FO/IFO runs.

    Parameters
    ----------
    rows : list of dict
        :func:`run_cases` rows (truths included).

    Returns
    -------
    list of dict
        ``status``, ``d_overshoot_pp`` (K = 1), ``max_abs_d_overshoot_pp``, ``d_settling_s``
        (K = 1, both settle), ``never`` (count over K), ``d_fluctuation``, ``d_sse`` (K = 1),
        ``max_abs_d_sse``, ``integral_action`` (every K), ...
    """
    truth = truth_rows(rows)
    runs = [r for r in rows if r["family"] not in ("truth", "-")]
    return [_distance(dict(zip(_KEYS, k)), g, truth) for k, g in _group(runs, _KEYS).items()]


def floor_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """IO-ADRC's distance from its truth per section: the floor of sampling (and current loop)."""
    truth = truth_rows(rows)
    io = [r for r in rows if r["family"] == "-"]
    return [_distance(dict(zip(_KEYS, k)), g, truth) for k, g in _group(io, _KEYS).items()]


def converged_from(dist: list[dict[str, Any]], bound_pp: float, quantity: str = "max_abs_d_overshoot_pp"
                   ) -> int | None:
    """Smallest order N from which every order of ``dist`` (one configuration) is stable with
    ``|quantity| <= bound_pp``; None when even the largest order misses it.

    Parameters
    ----------
    dist : list of dict
        Distance rows of one (section, family, realization, algorithm), any order of N.
    bound_pp : float
        The bound (e.g. floor + 0.5 pp).
    quantity : str
        Distance column.

    Returns
    -------
    int or None
    """
    n_ok = None
    for r in sorted(dist, key=lambda r: r["order"], reverse=True):
        if r["status"] != "ok" or abs(r[quantity]) > bound_pp:
            break
        n_ok = r["order"]
    return n_ok


# ---------------------------------------------------------------------------------------------
# tables, figure, summary

DIST_COLUMNS = (Column("section", "Section", ""), Column("family", "Discretization", ""),
                Column("realization", "Realization", ""), Column("order", "N", "d"),
                Column("algorithm", "Algorithm", ""), Column("status", "Status", ""),
                Column("d_overshoot_pp", "d overshoot K=1 (pp)", "+.2f"),
                Column("max_abs_d_overshoot_pp", "max abs d overshoot (pp)", ".2f"),
                Column("d_settling_s", "d settling 2% K=1 (s)", "+.4f"), Column("never", "never settles (runs)", "d"),
                Column("d_fluctuation", "d fluctuation", "+.4f"), Column("d_sse", "d SS error K=1", "+.5f"),
                Column("max_abs_d_sse", "max abs d SS error", ".5f"), Column("integral_action", "integral action", ""),
                Column("max_abs_one_minus_y_over_r", "max abs(1 - y/r) at DC", ".1e"),
                Column("spectral_radius_max", "max rho", ".7f"))
FLOOR_COLUMNS = (Column("section", "Section", ""), Column("algorithm", "Algorithm", ""),
                 Column("d_overshoot_pp", "d overshoot K=1 (pp)", "+.2f"),
                 Column("max_abs_d_overshoot_pp", "max abs d overshoot (pp)", ".2f"),
                 Column("d_settling_s", "d settling 2% K=1 (s)", "+.4f"), Column("never", "never settles (runs)", "d"),
                 Column("d_fluctuation", "d fluctuation", "+.4f"), Column("d_sse", "d SS error K=1", "+.6f"))
TRUTH_COLUMNS = (Column("section", "Section", ""), Column("algorithm", "Algorithm", ""),
                 Column("gain_scale", "K", ".1f"), Column("overshoot_pct", "Overshoot (%)", ".2f"),
                 Column("settling_time_s", "Settling 2% (s)", ".4f"), Column("rise_time_s", "Rise (s)", ".4f"),
                 Column("peak", "Peak", ".4f"), Column("steady_state_error", "SS error", ".3g"))
#: Tolerance of the steady_state_error distance (what the accurate defaults must meet), for the "sse within" column.
SSE_TOLERANCE = 0.003
#: Pivot tables: file stem -> (distance column, cell format, title, criterion of the last column:
#: None, "overshoot" (max_K |d overshoot| <= floor + 0.5 pp) or "sse" (max_K |d sse| <= 0.003)).
PIVOTS = {"overshoot_by_order": ("d_overshoot_pp", "+.2f", "overshoot distance at K = 1 (pp)", "overshoot"),
          "max_overshoot_by_order": ("max_abs_d_overshoot_pp", ".2f", "largest |overshoot distance| over K (pp)",
                                     "overshoot"),
          "settling_by_order": ("d_settling_s", "+.3f", "2 % settling-time distance at K = 1 (s; never: does not settle)",
                                None),
          "sse_by_order": ("d_sse", "+.4f", "steady_state_error distance at K = 1", "sse"),
          "fluctuation_by_order": ("d_fluctuation", "+.3f", "overshoot-fluctuation distance", None),
          "integral_action_by_order": ("integral_action", "", "integral action at every K (discrete DC gain "
                                       "abs(d->y) < 1e-12; ?: DC solve singular)", None)}


def _cell(r: dict[str, Any] | None, col: str, fmt: str) -> str:
    if r is None:
        return "-"
    if r["status"] != "ok":
        return r["status"]
    v = r.get(col)
    if v is None:
        return {"d_settling_s": "never", "integral_action": "?"}.get(col, "-")
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, fmt)


def pivot_rows(dist: list[dict[str, Any]], floors: dict[str, float], col: str, fmt: str,
               criterion: str | None = None) -> tuple[list[dict[str, Any]], tuple[Column, ...]]:
    """Rows (section, family, realization, algorithm) x columns N of one distance column, with
    the "from N" column of ``criterion`` (``"overshoot"``: max_K |overshoot distance| <= floor +
    0.5 pp; ``"sse"``: max_K |d steady_state_error| <= 0.003; None: no such column)."""
    orders = sorted({r["order"] for r in dist})
    out = []
    for (sec, fam, real, alg), g in _group(dist, ("section", "family", "realization", "algorithm")).items():
        by_n = {r["order"]: r for r in g}
        row = {"section": sec, "family": fam, "realization": real, "algorithm": alg,
               **{f"N={k}": _cell(by_n.get(k), col, fmt) for k in orders}}
        if criterion is not None:
            n = (converged_from(g, floors[sec] + FLOOR_MARGIN_PP) if criterion == "overshoot"
                 else converged_from(g, SSE_TOLERANCE, "max_abs_d_sse"))
            row["from"] = "never" if n is None else str(n)
        out.append(row)
    last = {"overshoot": (Column("from", "within floor + 0.5 pp from N", ""),),
            "sse": (Column("from", f"within {SSE_TOLERANCE:g} from N", ""),), None: ()}[criterion]
    cols = (Column("section", "Section", ""), Column("family", "Discretization", ""),
            Column("realization", "Realization", ""), Column("algorithm", "Algorithm", ""),
            *(Column(f"N={k}", f"N={k}", "") for k in orders), *last)
    return out, cols


def figure(path: Path, dist: list[dict[str, Any]], floors: dict[str, float]) -> None:
    """``convergence.png``: max_K |overshoot distance| vs N, one panel per section (rows) and
    algorithm (columns); solid: integral realization, dashed: faithful; the IO floor and floor + 0.5 pp."""
    plt = pyplot()
    secs = [s for s in SECTIONS if any(r["section"] == s for r in dist)]
    algs = sorted({r["algorithm"] for r in dist})
    fig, axes = plt.subplots(len(secs), len(algs), figsize=(5.5 * len(algs), 4.0 * len(secs)), squeeze=False,
                             sharey=True)
    for ax, (sec, alg) in zip(axes.flat, [(s, a) for s in secs for a in algs]):
        g = _group([r for r in dist if r["section"] == sec and r["algorithm"] == alg], ("family", "realization"))
        families = list(dict.fromkeys(r["family"] for r in dist))
        for (fam, real), rs in sorted(g.items()):
            pts = sorted((r["order"], r["max_abs_d_overshoot_pp"]) for r in rs if r["status"] == "ok")
            if pts:
                ax.plot(*zip(*pts), "-" if real == "integral" else "--", marker="o", ms=3,
                        color=f"C{families.index(fam)}", label=f"{fam}, {real}")
        ax.axhline(floors[sec], color="k", lw=1, label="IO floor")
        ax.axhline(floors[sec] + FLOOR_MARGIN_PP, color="k", lw=1, ls=":", label="floor + 0.5 pp")
        ax.set_yscale("log")
        ax.set_xlabel("order N")
        ax.set_xticks(sorted({r["order"] for r in dist}))
        ax.set_title(f"Section {sec}: {LABEL[alg]}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=5.5, loc="upper right", ncol=2)
    for row in axes:
        row[0].set_ylabel("max over K of |overshoot - truth| (pp)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write(outdir: Path, stem: str, rows: list[dict[str, Any]], cols: tuple[Column, ...]) -> str:
    md = render_markdown(rows, cols)
    (outdir / f"{stem}.md").write_text(md)
    (outdir / f"{stem}.csv").write_text(render_csv(rows, cols))
    return md


def summary_markdown(res: dict[str, Any], pivots_md: dict[str, str], floor_md: str, truth_md: str) -> str:
    """``summary.md``: the grid, the floor, the pivots over N and which families converge."""
    cfg = res["config"]
    conv = res["converged_from"]
    lines = ["# Convergence of the fractional discretizations to the continuous design", "",
             f"Command: `ifoadrc study convergence --out DIR{' --quick' if cfg['quick'] else ''}` "
             f"({res['runs']} runs, {res['wall_time_s']:.0f} s wall).", "",
             "Distances are discrete minus continuous truth (exactly fractional loop, Laplace inversion) over the same "
             "record. Floor = IO-ADRC's distance (no fractional operator). 'within floor+0.5 from N': every order >= N "
             "of the grid is stable with max over K of |overshoot distance| <= floor + 0.5 pp.", "",
             "## Continuous truth", "", truth_md, "## Floor (IO-ADRC)", "", floor_md]
    for stem, (_, _, title, _) in PIVOTS.items():
        lines += [f"## {title[0].upper()}{title[1:]}", "", pivots_md[stem]]
    lines += ["## Converged from N on (overshoot: max over K of |distance| <= floor + 0.5 pp; "
              f"steady_state_error: max over K of |distance| <= {SSE_TOLERANCE:g})", ""]

    def from_n(n: int | None) -> str:
        return "never in the grid" if n is None else f"N >= {n}"

    for c in conv:
        lines.append(f"- Section {c['section']}, {c['family']}, {c['realization']}, {c['algorithm']}: overshoot "
                     f"{from_n(c['from_order'])} (bound {c['bound_pp']:.2f} pp), steady_state_error "
                     f"{from_n(c['sse_from_order'])}")
    return "\n".join(lines) + "\n"


def run(cfg: ConvergenceConfig, outdir: Path | None, processes: int = 1, figures: bool = True,
        quick: bool = False) -> dict[str, Any]:
    """The whole study: runs, distances, floor, tables, figure, summary (files when ``outdir``).

    Parameters
    ----------
    cfg : ConvergenceConfig
    outdir : Path or None
        Output directory; None writes nothing.
    processes : int
        Worker processes.
    figures : bool
        Write ``convergence.png``.
    quick : bool
        Recorded in results (the grid is ``cfg``).

    Returns
    -------
    dict
        results.json content.
    """
    t0 = time.perf_counter()
    cl = cases(cfg)
    _progress(f"{len(cl)} runs (sections {', '.join(cfg.sections)}; {len(cfg.discretizations)} families x "
              f"{len(cfg.orders)} orders x {len(cfg.realizations)} realizations), {processes} process(es)")
    rows = run_cases(cl, cfg, processes, _progress)
    dist = distance_rows(rows)
    floors_rows = floor_rows(rows)
    floors = {r["section"]: r["max_abs_d_overshoot_pp"] for r in floors_rows}
    conv = []
    for (sec, fam, real, alg), g in _group(dist, ("section", "family", "realization", "algorithm")).items():
        bound = floors[sec] + FLOOR_MARGIN_PP
        conv.append({"section": sec, "family": fam, "realization": real, "algorithm": alg, "bound_pp": bound,
                     "from_order": converged_from(g, bound),
                     "sse_from_order": converged_from(g, SSE_TOLERANCE, "max_abs_d_sse")})
    truths = sorted(truth_rows(rows).values(), key=lambda r: (r["section"], r["algorithm"], r["gain_scale"]))
    res: dict[str, Any] = {"config": {**json_ready(asdict(cfg)), "quick": quick, "processes": processes,
                                      "floor_margin_pp": FLOOR_MARGIN_PP, "section6": SECTION6},
                           "truth": truths, "runs_table": rows, "floor": floors_rows, "distances": dist,
                           "converged_from": conv, "runs": len(rows)}
    res["wall_time_s"] = time.perf_counter() - t0
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        pivots_md = {}
        for stem, (col, fmt, _, criterion) in PIVOTS.items():
            prow, pcols = pivot_rows(dist, floors, col, fmt, criterion)
            pivots_md[stem] = _write(outdir, stem, prow, pcols)
        _write(outdir, "distances", dist, DIST_COLUMNS)
        floor_md = _write(outdir, "floor", floors_rows, FLOOR_COLUMNS)
        truth_md = _write(outdir, "truth", truths, TRUTH_COLUMNS)
        if figures:
            _progress("figure")
            figure(outdir / "convergence.png", dist, floors)
        (outdir / "results.json").write_text(json.dumps(json_ready(res), indent=1))
        summary = summary_markdown(res, pivots_md, floor_md, truth_md)
        (outdir / "summary.md").write_text(summary)
    _progress(f"done in {res['wall_time_s']:.1f} s" + (f" -> {outdir}" if outdir is not None else ""))
    return res


def main(argv: list[str]) -> int:
    """``ifoadrc study convergence --out DIR [options]``; returns the exit code (2: bad options)."""
    ap = OptionParser(prog="ifoadrc study convergence", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=path_option("--out", "dir"), help="output directory")
    ap.add_argument("--sections", default=",".join(SECTIONS),
                    help="comma-separated loops to run: V, VI, VI-ideal (the servo with imposed currents; "
                         "default all)")
    ap.add_argument("--processes", type=number_option("--processes", "an integer >= 1", lambda v: v >= 1,
                                                      integer=True), default=1,
                    help="worker processes (default 1; 2 uses both cores of a 2-core machine)")
    ap.add_argument("--quick", action="store_true", help="reduced grid (2 families, N = 4, 8, integral, K = 1; tests)")
    ap.add_argument("--no-figures", action="store_true", help="skip convergence.png")
    args = ap.parse_args(argv)
    try:
        sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
        rule = f"choose one or more of {', '.join(SECTIONS)}, comma-separated"
        if not sections:
            raise ValueError(f"--sections={args.sections!r} is out of range: {rule}")
        for sec in sections:
            check_choice("--sections", sec, SECTIONS, rule)
        cfg = replace(QUICK if args.quick else ConvergenceConfig(), sections=sections)
    except ValueError as exc:
        print(f"ifoadrc study convergence: {exc}", file=sys.stderr)
        return 2
    res = run(cfg, args.out, args.processes, not args.no_figures, args.quick)
    print((args.out / "summary.md").read_text())
    return 0 if res["runs"] else 1
