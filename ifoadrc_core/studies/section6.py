"""Section VI of the paper in simulation: the PMSM speed servo with IO-, FO- and IFO-ADRC.

``ifoadrc study section6 --out DIR [--amplitude RPM] [--quick]`` writes to DIR:
``results.json``; ``table_2.md``/``.csv`` (the paper's configuration), ``table_2_integral`` and
``table_2_accurate`` (the other discretizations, below), ``table_2_continuous`` (the design: the
exactly fractional loops by Laplace inversion); ``overshoot_fluctuation.md``, ``claims.md``,
``load_rejection.md``, ``robustness.md``, ``robustness_compact.md`` (servo runs and the continuous
loop), ``saturation.md``, ``summary.md``; figures ``figure_11.png`` (IO-ADRC, K), ``figure_12.png``
(FO-ADRC), ``figure_14.png`` (IFO-ADRC), ``figure_23.png`` (the three at K = 1), each with the
continuous truth dashed, ``plant_fit.png``, ``load_rejection.png``, ``saturation.png``.

Discretizations of the FO/IFO-ESO (``DISCRETIZATIONS``; IO-ADRC has no fractional operator and
runs once): ``paper`` = ``presets.PAPER_SECTION6_OBSERVER`` (IRID order 5, Chen's 200-sample
window, the observer as printed: the paper's configuration), ``integral`` = the same IRID-5 with
the integral-action realization of ``1/s^gamma``, ``accurate`` = ``presets.ACCURATE_OBSERVER``
(Oustaloup order 7 on [1e-2, 1e4] rad/s, integral realization).

results.json (step tables: rows ``algorithm, gain_scale, discretization, realization`` and the
``step_metrics`` of n_f per unit of the step):

* ``table``, ``overshoot_fluctuation``: ``paper`` (the ``table_2`` reproduction);
* ``tables_by_discretization``, ``overshoot_fluctuation_by_discretization``: ``{paper, integral,
  accurate}`` -> table / ``{io, fo, ifo}``;
* ``table_continuous``, ``overshoot_fluctuation_continuous``: the continuous truth
  (``_continuous.section6_loop``: ``eq_45``, ideal current loop, paper b0), same record;
* ``robustness`` (servo rows with ``discrete_spectral_radius`` of the linear loop),
  ``robustness_continuous`` (``_section6_claims.continuous_robustness``);
* ``claims``: list of ``{claim, run, holds, numbers}``, run in {continuous, accurate, paper,
  integral} (``_section6_claims.claims``).

Every run starts from rest with a reset controller: step 0 -> amplitude (default 1000 r/min),
PMSM + dq PI current loop (16 kHz) + speed-loop ADRC (8 kHz) on the default motor
(``ifoadrc_core.plants``), gain scale K in {0.6, 1.0, 1.4} on K_fp and K_ip. Metrics are
computed on the speed feedback n_f (the loop's output in `eq_45`), normalized by the amplitude,
with ``ifoadrc_core.metrics``. Nothing is tuned: the parameters are the paper's.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import analysis as A
from ..controllers import ADRCController, CurrentLoopConfig, current_loop_bandwidth, current_loop_response
from ..metrics import FLUCTUATION_COLUMNS, STEP_COLUMNS, Column, overshoot_fluctuation, render_csv, \
    render_markdown, step_metrics, step_row
from ..plants import MOTOR_60ST_M00630C, MOTOR_SOURCES, speed_loop_b0, speed_loop_plant
from ..presets import ACCURATE_OBSERVER, PAPER_SCALING, PAPER_SECTION6_OBSERVER, PAPER_SPEED_LOOP_PLANT, SECTION6
from ..presets import section6_scenario as _section6_scenario

#: The paper's discretization of s^gamma in Section VI (IRID order 5); the study's runs pass their
#: own realization (faithful as printed, integral as the variant).
_PAPER_DISCRETIZATION = {k: v for k, v in PAPER_SECTION6_OBSERVER.items() if k != "realization"}


def section6_scenario(*args: Any, **kw: Any):
    """``presets.section6_scenario`` with the paper's IRID-5 observer unless the call names
    another: the table_1/table_2 reproductions keep the paper's configuration (the presets
    default to the accurate one)."""
    return _section6_scenario(*args, **{**_PAPER_DISCRETIZATION, "realization": "faithful", **kw})
from ..simulation import Step, identify_speed_loop_plant, run_batch
from . import _section6_figures as fig
from ..validation import ALGORITHMS, OptionParser, path_option
from ._claims import claims_markdown
from ._common import LABEL, json_ready, progress_printer
from ._continuous import continuous_rows, section6_loop
from ._section6_claims import claims, continuous_robustness

TS = 1.0 / SECTION6["current_loop_rate_hz"]
_progress = progress_printer("section6")

#: Discretizations of the FO/IFO-ESO the study runs (observer options of ``section6_scenario``;
#: see the module docstring). ``paper`` is the paper's configuration.
DISCRETIZATIONS: dict[str, dict[str, Any]] = {
    "paper": dict(PAPER_SECTION6_OBSERVER),
    "integral": {**PAPER_SECTION6_OBSERVER, "realization": "integral"},
    "accurate": dict(ACCURATE_OBSERVER),
}
#: One line per discretization for the tables and summary.
DISCRETIZATION_LABELS = {"paper": "the paper's configuration: IRID order 5 (window 200), observer as printed",
                         "integral": "IRID order 5 (window 200) with the integral realization of 1/s^gamma",
                         "accurate": "Oustaloup order 7 on [1e-2, 1e4] rad/s, integral realization",
                         "continuous": "the design: exactly fractional loop, ideal current loop, Laplace inversion"}


def _variants(discretization: str, with_io: bool = True) -> list[tuple[str, str]]:
    """(algorithm, discretization) pairs: IO has no fractional operator (left out when not with_io)."""
    return ([("io", discretization)] if with_io else []) + [(a, discretization) for a in ("fo", "ifo")]


def _scenario(alg: str, k: float, disc: str, **options: Any) -> Any:
    """``section6_scenario`` with the observer options of ``disc`` passed explicitly."""
    return section6_scenario(alg, k, **DISCRETIZATIONS[disc], **options)


def _metrics_row(alg: str, k: float, trace: Any, amplitude: float, disc: str) -> dict[str, Any]:
    y = trace.speed_rpm / amplitude
    m = step_metrics(trace.t_s, y, 1.0)
    mt = step_metrics(trace.t_s, trace.speed_true_rpm / amplitude, 1.0)
    realization = "-" if alg == "io" else DISCRETIZATIONS[disc]["realization"]
    return step_row(alg, k, m, discretization=disc, realization=realization, peak_rpm=m.peak * amplitude,
                    steady_state_error_rpm=m.steady_state_error * amplitude,
                    overshoot_true_speed_pct=mt.overshoot_pct,
                    max_iq_ref_A=float(np.max(np.abs(trace.i_q_ref_A))),
                    current_limited_fraction=float(np.mean(np.abs(trace.i_q_ref_A)
                                                           >= 0.999 * MOTOR_60ST_M00630C.current_limit_A)))


def step_tables(amplitude: float, duration: float, scales: tuple[float, ...], discretizations: tuple[str, ...],
                processes: int) -> tuple[dict[str, list[dict[str, Any]]], dict[str, dict[str, float]], dict[str, Any]]:
    """The step responses of ``table_2``: every algorithm at every gain scale, per discretization
    (IO-ADRC, which has no fractional operator, runs once and appears in every table).

    Parameters
    ----------
    amplitude : float
        Speed step 0 -> amplitude, r/min.
    duration : float
        Simulated time of each run, s.
    scales : tuple of float
        Gain scales K on K_fp and K_ip.
    discretizations : tuple of str
        Keys of ``DISCRETIZATIONS``.
    processes : int
        Worker processes of the batch.

    Returns
    -------
    tables : dict[str, list of dict]
        Discretization -> table rows (metrics of n_f per unit of the step).
    fluctuation : dict[str, dict[str, float]]
        Discretization -> overshoot fluctuation per algorithm.
    traces : dict[str, dict[tuple[str, float], Trace]]
        Discretization -> ``(alg, K) -> trace``.
    """
    pairs = [(a, d, k) for i, d in enumerate(discretizations) for a, _ in _variants(d, i == 0) for k in scales]
    scs = [_scenario(a, k, d, step_rpm=amplitude, duration_s=duration) for a, d, k in pairs]
    runs = dict(zip(pairs, run_batch(scs, processes=processes)))
    tables, fls, traces = {}, {}, {}
    for d in discretizations:
        trs = {(a, k): runs[(a, d if a != "io" else discretizations[0], k)] for a in ALGORITHMS for k in scales}
        rows = [_metrics_row(a, k, tr, amplitude, d) for (a, k), tr in trs.items()]
        tables[d], traces[d] = rows, trs
        fls[d] = {a: overshoot_fluctuation([r["peak"] for r in rows if r["algorithm"] == a], 1.0) for a in ALGORITHMS}
    return tables, fls, traces


def load_rejection(amplitude: float, discretizations: tuple[str, ...], load_N_m: float, t_load: float,
                   duration: float, processes: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Load-torque step during the speed step, K = 1: dip, 1 % recovery time, final shift.

    Parameters
    ----------
    amplitude : float
        Speed step 0 -> amplitude, r/min.
    discretizations : tuple of str
        Keys of ``DISCRETIZATIONS`` (IO runs with the first).
    load_N_m : float
        Load-torque step, N m.
    t_load : float
        Time of the load step, s.
    duration : float
        Simulated time of each run, s.
    processes : int
        Worker processes of the batch.

    Returns
    -------
    rows : list of dict
        ``load_rejection`` rows.
    traces : dict[tuple[str, str], Trace]
        ``(alg, discretization) -> trace``.
    """
    pairs = [p for i, d in enumerate(discretizations) for p in _variants(d, i == 0)]
    scs = [_scenario(a, 1.0, d, step_rpm=amplitude, duration_s=duration, load_torque_N_m=Step(t_load, 0.0, load_N_m))
           for a, d in pairs]
    traces = run_batch(scs, processes=processes)
    rows = []
    for (a, r), tr in zip(pairs, traces):
        t, n = tr.t_s, tr.speed_rpm
        before = (t >= t_load - 0.05) & (t < t_load)
        n_pre = float(np.mean(n[before]))
        after = t >= t_load
        dip = n_pre - float(np.min(n[after]))
        err = np.abs(n[after] - n_pre)
        out = np.nonzero(err > 0.01 * amplitude)[0]
        rec = 0.0 if out.size == 0 else (None if out[-1] == err.size - 1 else float(t[after][out[-1] + 1] - t_load))
        rows.append({"algorithm": a, "discretization": r, "load_N_m": load_N_m, "speed_before_rpm": n_pre,
                     "dip_rpm": dip, "recovery_time_s": rec,
                     "final_shift_rpm": float(np.mean(n[-int(0.02 / TS):]) - n_pre),
                     "peak_iq_ref_A": float(np.max(tr.i_q_ref_A[after]))})
    return rows, dict(zip(pairs, traces))


ROBUST_VARIANTS = (("nominal", {}), ("J x 0.5", {"j_kg_m2": 0.5}), ("J x 2", {"j_kg_m2": 2.0}),
                   ("R_s x 0.7", {"rs_ohm": 0.7}), ("R_s x 1.3", {"rs_ohm": 1.3}),
                   ("L_q x 0.7", {"lq_H": 0.7}), ("L_q x 1.3", {"lq_H": 1.3}))


def robustness(amplitude: float, duration: float, discretizations: tuple[str, ...], processes: int,
               variants: tuple = ROBUST_VARIANTS) -> list[dict[str, Any]]:
    """Step responses with the true motor varied and the controller nominal, K = 1, with the
    spectral radius of the linear discrete loop (controller ``linear_realization`` + ZOH of the
    true ``eq_45`` at the speed-loop rate; ideal current loop, so R_s and L_q do not enter it).

    Parameters
    ----------
    amplitude : float
        Speed step 0 -> amplitude, r/min.
    duration : float
        Simulated time of each run, s.
    discretizations : tuple of str
        Keys of ``DISCRETIZATIONS`` (IO runs with the first).
    processes : int
        Worker processes of the batch.
    variants : tuple of (str, dict)
        (name, ``PMSMParams.scaled`` factors) of each plant variant.

    Returns
    -------
    list of dict
        ``robustness`` rows.
    """
    pairs = [(a, d, name, f) for i, d in enumerate(discretizations) for a, _ in _variants(d, i == 0)
             for name, f in variants]
    scs = [_scenario(a, 1.0, d, step_rpm=amplitude, duration_s=duration, plant_motor=MOTOR_60ST_M00630C.scaled(**f))
           for a, d, _, f in pairs]
    traces = run_batch(scs, processes=processes)
    rows = []
    for (a, d, name, f), tr, sc in zip(pairs, traces, scs):
        num, den = speed_loop_plant(MOTOR_60ST_M00630C.scaled(**f), PAPER_SCALING)
        adrc = sc.servo.speed_loop
        stab = A.discrete_loop_stability(ADRCController(adrc).linear_realization(),
                                         A.plant_ss_zoh(float(num[0]), (float(den[2]), float(den[1])), adrc.ts_s))
        row = _metrics_row(a, 1.0, tr, amplitude, d)
        row.update(plant=name, discrete_spectral_radius=stab.spectral_radius, stable=bool(stab.stable))
        rows.append(row)
    return rows


#: Large-step cases: the default limits (the voltage limit binds near 3000 r/min), a current limit
#: of 4.5 A (binds during the acceleration; holding 3000 r/min needs 4.0 A) and a 280 V bus
#: (|u| <= 161.7 V; holding 3000 r/min needs 155.7 V).
SATURATION_CASES = (("default limits", {}), ("current limit 4.5 A", {"current_limit_A": 4.5}),
                    ("U_dc 280 V", {"u_dc_V": 280.0}))


def saturation(amplitude: float, duration: float, discretizations: tuple[str, ...], processes: int
               ) -> tuple[list, dict]:
    """Large steps under the limits of ``SATURATION_CASES``, K = 1.

    Parameters
    ----------
    amplitude : float
        Speed step 0 -> amplitude, r/min.
    duration : float
        Simulated time of each run, s.
    discretizations : tuple of str
        Keys of ``DISCRETIZATIONS`` (IO runs with the first).
    processes : int
        Worker processes of the batch.

    Returns
    -------
    rows : list of dict
        ``saturation`` rows (with the shares of time at the current and voltage limits).
    traces : dict[tuple[str, str], Trace]
        ``(alg, case) -> trace``.
    """
    pairs = [(a, d, name, ch) for i, d in enumerate(discretizations) for a, _ in _variants(d, i == 0)
             for name, ch in SATURATION_CASES]
    scs = []
    for a, d, _, ch in pairs:
        motor = replace(MOTOR_60ST_M00630C, **ch)
        scs.append(_scenario(a, 1.0, d, step_rpm=amplitude, duration_s=duration, plant_motor=motor, motor=motor))
    traces = run_batch(scs, processes=processes)
    rows = []
    for (a, r, name, ch), tr in zip(pairs, traces):
        motor = replace(MOTOR_60ST_M00630C, **ch)
        row = _metrics_row(a, 1.0, tr, amplitude, r)
        u = np.hypot(tr.u_d_V, tr.u_q_V)
        row.update(case=name, voltage_limited_fraction=float(np.mean(u >= 0.999 * motor.voltage_limit_V)),
                   current_limited_fraction=float(np.mean(np.abs(tr.i_q_ref_A) >= 0.999 * motor.current_limit_A)),
                   max_voltage_V=float(np.nanmax(u)))
        rows.append(row)
    return rows, {(a, d, name): tr for (a, d, name, _), tr in zip(pairs, traces)}


def plant_fit(quick: bool) -> tuple[dict[str, Any], Any, Any]:
    """The speed-loop plant ``N_r / I_q*`` identified from the simulator, against ``eq_45``.

    Parameters
    ----------
    quick : bool
        Short identification (tests).

    Returns
    -------
    results : dict[str, Any]
        ``speed_loop_plant_fit`` of results.json.
    fit, fit_with_current_loop : PlantFit
        With the ideal and with the PI current loop.
    """
    kw = dict(period_s=0.5, settle_s=0.3, lines=16) if quick else {}
    f = identify_speed_loop_plant(**kw)
    f_cl = identify_speed_loop_plant(ideal_current_loop=False, **kw)
    num, den = speed_loop_plant()
    return ({"num": f.num, "den": f.den, "coefficient_errors": f.coefficient_errors(PAPER_SPEED_LOOP_PLANT), "fit_error": f.fit_error,
             "paper": {"num": list(PAPER_SPEED_LOOP_PLANT[0]), "den": list(PAPER_SPEED_LOOP_PLANT[1])},
             "model": {"num": num, "den": den},
             "with_pi_current_loop": {"num": f_cl.num, "den": f_cl.den, "fit_error": f_cl.fit_error,
                                       "coefficient_errors": f_cl.coefficient_errors(PAPER_SPEED_LOOP_PLANT)}}, f, f_cl)


def current_loop_part() -> dict[str, Any]:
    """The PI current loop of the default motor: gains, bandwidth (rad/s), gain and phase errors
    at 42 and 700 rad/s, without and with the computation delay."""
    cfg = CurrentLoopConfig.from_motor(MOTOR_60ST_M00630C)
    out: dict[str, Any] = {"kp_V_per_A": cfg.gains[2], "ki_V_per_A_s": cfg.gains[3],
                           "design_bandwidth_rad_s": cfg.bandwidth_rad_s}
    for delay in (False, True):
        g = current_loop_response(cfg, [42.0, 700.0], computation_delay=delay)
        out["with_delay" if delay else "no_delay"] = {
            "bandwidth_rad_s": current_loop_bandwidth(cfg, computation_delay=delay),
            "gain_error_42": float(abs(g[0]) - 1), "phase_deg_42": float(np.degrees(np.angle(g[0]))),
            "gain_error_700": float(abs(g[1]) - 1), "phase_deg_700": float(np.degrees(np.angle(g[1])))}
    return out


EXTRA_COLUMNS = STEP_COLUMNS + (Column("overshoot_true_speed_pct", "Overshoot true n (%)", ".2f"),
                                Column("max_iq_ref_A", "max i_q* (A)", ".2f"))
OBSERVER = Column("discretization", "Observer", "")
LOAD_COLUMNS = (Column("algorithm", "Algorithm", ""), OBSERVER,
                Column("load_N_m", "T_L (N m)", ".2f"), Column("speed_before_rpm", "n before (r/min)", ".1f"),
                Column("dip_rpm", "Dip (r/min)", ".1f"), Column("recovery_time_s", "Recovery 1% (s)", ".4f"),
                Column("final_shift_rpm", "Final shift (r/min)", ".2f"),
                Column("peak_iq_ref_A", "peak i_q* (A)", ".2f"))
ROBUST_COLUMNS = (Column("plant", "Plant", ""), Column("algorithm", "Algorithm", ""), OBSERVER) + STEP_COLUMNS[2:] + (
    Column("discrete_spectral_radius", "spectral radius (linear)", ".6f"),)
ROBUST_CONTINUOUS_COLUMNS = (Column("plant", "Plant", ""), Column("algorithm", "Algorithm", ""),
                             Column("b_over_b0", "b/b0", ".3f"), Column("stable", "stable", ""),
                             Column("stability_criterion", "criterion", "")) + tuple(
    c if c.key.startswith("settling") else replace(c, missing="-") for c in STEP_COLUMNS[2:])  # unstable: no metrics
SAT_COLUMNS = (Column("case", "Case", ""), Column("algorithm", "Algorithm", ""), OBSERVER,
               Column("overshoot_pct", "Overshoot (%)", ".2f"), Column("settling_time_s", "Settling 2% (s)", ".4f"),
               Column("rise_time_s", "Rise (s)", ".4f"), Column("steady_state_error", "SS error", ".3g"),
               Column("current_limited_fraction", "i limited (frac)", ".3f"),
               Column("voltage_limited_fraction", "u limited (frac)", ".3f"),
               Column("max_voltage_V", "max |u| (V)", ".1f"))


def compact_robustness(rows: list[dict[str, Any]]) -> str:
    """``robustness_compact.md``: one row per plant variant, one column per controller.

    Parameters
    ----------
    rows : list of dict
        :func:`robustness` rows and ``continuous_robustness`` rows (``discretization``
        ``continuous``; ``stable`` False -> "unstable").

    Returns
    -------
    str
        Markdown; cells "overshoot / 2 % settling / steady-state error (per unit)".
    """
    variants = list(dict.fromkeys((r["algorithm"], r["discretization"]) for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    head = "| Plant | " + " | ".join(f"{LABEL[a]} ({o})" for a, o in variants) + " |"
    lines = [head, "|:---|" + "---:|" * len(variants)]
    for p in plants:
        cells = []
        for a, o in variants:
            x = next(r for r in rows if r["plant"] == p and r["algorithm"] == a and r["discretization"] == o)
            ts = x["settling_time_s"]
            if not x.get("stable", True) and x["overshoot_pct"] is None:
                cells.append("unstable")
                continue
            cells.append(f"{x['overshoot_pct']:.1f} % / {'never' if ts is None else f'{ts:.3f} s'} / "
                         f"{x['steady_state_error']:.3f}" + ("" if x.get("stable", True) else " (unstable)"))
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _write_table(outdir: Path, stem: str, rows: list, cols: tuple) -> str:
    md = render_markdown(rows, cols)
    (outdir / f"{stem}.md").write_text(md)
    (outdir / f"{stem}.csv").write_text(render_csv(rows, cols))
    return md


def main(argv: list[str]) -> int:
    """``ifoadrc study section6 --out DIR [options]``; returns the exit code (2: bad options)."""
    ap = OptionParser(prog="ifoadrc study section6", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=path_option("--out", "dir"), help="output directory")
    ap.add_argument("--amplitude", type=float, default=1000.0, help="speed step 0 -> AMPLITUDE r/min (default 1000)")
    ap.add_argument("--duration", type=float, default=0.6, help="simulated time of each step run, s")
    ap.add_argument("--gain-scales", default="0.6,1.0,1.4", help="comma-separated K values")
    ap.add_argument("--saturation-amplitude", type=float, default=3000.0, help="large step for the saturation runs")
    ap.add_argument("--load", type=float, default=0.3, help="load-torque step (N m) for the rejection runs")
    ap.add_argument("--processes", type=int, default=1, help="worker processes for the batches")
    ap.add_argument("--quick", action="store_true", help="reduced study (short runs, fewer variants; tests)")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    try:
        return _run(args)
    except ValueError as exc:  # bad options: one line naming the value and the allowed range
        print(f"ifoadrc study section6: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    t_start = time.perf_counter()
    outdir: Path = args.out
    outdir.mkdir(parents=True, exist_ok=True)
    try:
        scales = tuple(float(x) for x in args.gain_scales.split(","))
    except ValueError:
        raise ValueError(f"gain_scales={args.gain_scales!r} is not allowed: give comma-separated numbers, "
                         f"e.g. 0.6,1.0,1.4") from None
    dur = 0.25 if args.quick else args.duration
    amp = args.amplitude
    rated = MOTOR_60ST_M00630C.rated_speed_rpm
    if abs(amp) > rated or abs(args.saturation_amplitude) > rated:
        raise ValueError(f"amplitude={max(abs(amp), abs(args.saturation_amplitude))!r} is out of range: the steps "
                         f"must stay within the rated speed |n| <= {rated:g} r/min")
    discs = tuple(DISCRETIZATIONS)
    results: dict[str, Any] = {"config": {**SECTION6, "amplitude_rpm": amp, "duration_s": dur, "gain_scales": scales,
                                          "iq_unit": "A", "b0": speed_loop_b0(), "quick": args.quick,
                                          "scaling": asdict(PAPER_SCALING), "discretizations": DISCRETIZATIONS},
                               "motor": {"values": asdict(MOTOR_60ST_M00630C), "sources": MOTOR_SOURCES}}
    _progress("identifying the speed-loop plant from the simulator")
    fitd, f, f_cl = plant_fit(args.quick)
    results["speed_loop_plant_fit"] = fitd
    results["current_loop"] = current_loop_part()
    _progress(f"fit: num {fitd['num'][0]:.2f}, den {fitd['den'][1]:.3f} {fitd['den'][2]:.2f}; step runs "
              f"({len(scales)} gain scales, 3 algorithms, discretizations {', '.join(discs)})")
    tables, fls, traces_by = step_tables(amp, dur, scales, discs, args.processes)
    results["table"] = tables["paper"]
    results["overshoot_fluctuation"] = fls["paper"]
    results["tables_by_discretization"] = tables
    results["overshoot_fluctuation_by_discretization"] = fls
    _progress(f"continuous truth: {3 * len(scales)} exactly fractional loops by Laplace inversion")
    terms = 2 ** 13 if args.quick else 2 ** 15  # quick: 4097 samples over the 0.25 s record
    cont, cont_traces = continuous_rows({(a, k): section6_loop(a, k) for a in ALGORITHMS for k in scales}, dur, amp,
                                        terms)
    cont = [dict(r, discretization="continuous") for r in cont]
    results["table_continuous"] = cont
    results["overshoot_fluctuation_continuous"] = {
        a: overshoot_fluctuation([r["peak"] for r in cont if r["algorithm"] == a], 1.0) for a in ALGORITHMS}
    _progress("load-torque step rejection")
    lr_dur = 0.45 if args.quick else 0.8
    t_load = 0.25 if args.quick else 0.4
    load_rows, load_traces = load_rejection(amp, discs, args.load, t_load, lr_dur, args.processes)
    results["load_rejection"] = load_rows
    _progress("robustness runs (J, R_s, L_q variations), servo and continuous loop")
    variants = ROBUST_VARIANTS[:3] if args.quick else ROBUST_VARIANTS
    rob = robustness(amp, dur, discs, args.processes, variants)
    results["robustness"] = rob
    nominal = {r["algorithm"]: r for r in cont if r["gain_scale"] == 1.0} if 1.0 in scales else None
    rob_c = continuous_robustness(variants, dur, nominal, terms)
    results["robustness_continuous"] = rob_c
    if 1.0 in scales:
        rob_by = {d: [r for r in rob if r["discretization"] == d or (r["algorithm"] == "io" and d != "continuous")]
                  for d in discs}
        rob_by["continuous"] = rob_c
        results["claims"] = claims({**tables, "continuous": cont},
                                   {**fls, "continuous": results["overshoot_fluctuation_continuous"]}, rob_by)
    _progress(f"saturation runs (0 -> {args.saturation_amplitude:g} r/min)")
    sat_rows, sat_traces = saturation(args.saturation_amplitude, dur, discs, args.processes)
    results["saturation"] = sat_rows
    # tables
    md = {d: _write_table(outdir, "table_2" if d == "paper" else f"table_2_{d}", tables[d], EXTRA_COLUMNS)
          for d in discs}
    md["continuous"] = _write_table(outdir, "table_2_continuous", cont, STEP_COLUMNS)
    fl_all = {**fls, "continuous": results["overshoot_fluctuation_continuous"]}
    fl_rows = [{"algorithm": a, "overshoot_fluctuation": fls["paper"][a]} for a in ALGORITHMS]
    md["fluctuation"] = _write_table(outdir, "overshoot_fluctuation", fl_rows, FLUCTUATION_COLUMNS)
    md["fluctuation_all"] = _fluctuation_table(fl_all)
    (outdir / "overshoot_fluctuation_by_discretization.md").write_text(md["fluctuation_all"])
    md["load"] = _write_table(outdir, "load_rejection", load_rows, LOAD_COLUMNS)
    _write_table(outdir, "robustness", rob, ROBUST_COLUMNS)
    _write_table(outdir, "robustness_continuous", rob_c, ROBUST_CONTINUOUS_COLUMNS)
    md["robustness"] = compact_robustness(rob_c + rob)
    (outdir / "robustness_compact.md").write_text(md["robustness"])
    md["saturation"] = _write_table(outdir, "saturation", sat_rows, SAT_COLUMNS)
    if "claims" in results:
        md["claims"] = claims_markdown(results["claims"])
        (outdir / "claims.md").write_text(md["claims"])
    if not args.no_figures:
        _progress("figures")
        _figures(outdir, amp, scales, traces_by, cont_traces, load_traces, sat_traces, args.saturation_amplitude,
                 f, f_cl)
    results["wall_time_s"] = time.perf_counter() - t_start
    (outdir / "results.json").write_text(json.dumps(json_ready(results), indent=1))
    summary = _summary(results, md)
    (outdir / "summary.md").write_text(summary)
    print(summary)
    _progress(f"done in {results['wall_time_s']:.1f} s -> {outdir}")
    return 0


def _fluctuation_table(fl: dict[str, dict[str, float]]) -> str:
    """``overshoot_fluctuation_by_discretization.md``: one row per run, one column per algorithm."""
    lines = ["| Run | " + " | ".join(LABEL[a] for a in ALGORITHMS) + " |", "|:---|" + "---:|" * len(ALGORITHMS)]
    for run in ("continuous", *DISCRETIZATIONS):
        if run in fl:
            lines.append(f"| {run} | " + " | ".join(f"{fl[run][a]:.4f}" for a in ALGORITHMS) + " |")
    return "\n".join(lines) + "\n"


def _figures(outdir: Path, amp: float, scales: tuple, traces_by: dict, cont_traces: dict, load_traces: dict,
             sat_traces: dict, sat_amp: float, f: Any, f_cl: Any) -> None:
    names = {"io": "figure_11", "fo": "figure_12", "ifo": "figure_14"}
    for a, stem in names.items():
        trs = [(k, traces_by["paper"][(a, k)]) for k in scales]
        fig.step_family(outdir / f"{stem}.png", [(f"K = {k:g}", tr.t_s, tr.speed_rpm) for k, tr in trs], amp,
                        f"{LABEL[a]}: gain variations, paper's observer (dashed: continuous design)",
                        [(f"K = {k:g}", tr.t_s, tr.i_q_ref_A) for k, tr in trs],
                        dashed=[(f"K = {k:g}, continuous", *cont_traces[(a, k)]) for k in scales])
    if 1.0 in scales:
        curves = [(LABEL[a], traces_by["paper"][(a, 1.0)].t_s, traces_by["paper"][(a, 1.0)].speed_rpm)
                  for a in ALGORITHMS]
        curves += [(f"{LABEL[a]} ({d})", traces_by[d][(a, 1.0)].t_s, traces_by[d][(a, 1.0)].speed_rpm)
                   for d in DISCRETIZATIONS if d != "paper" for a in ("fo", "ifo")]
        fig.step_family(outdir / "figure_23.png", curves, amp, "Step responses of the three control methods, K = 1 "
                        "(dashed: continuous design)",
                        dashed=[(f"{LABEL[a]}, continuous", *cont_traces[(a, 1.0)]) for a in ALGORITHMS])
    w = f.w_rad_s
    num, den = PAPER_SPEED_LOOP_PLANT
    paper = num[0] / ((1j * w) ** 2 + den[1] * 1j * w + den[2])
    fig.fit_bode(outdir / "plant_fit.png", w, f.response, f.model, paper, f_cl.response)
    curves = [(f"{LABEL[a]} ({d})", tr.t_s, tr.speed_rpm) for (a, d), tr in load_traces.items()]
    fig.step_family(outdir / "load_rejection.png", curves, amp, "Load-torque step rejection (K = 1)")
    paper_sat = {(a, case): tr for (a, d, case), tr in sat_traces.items() if d == "paper" or a == "io"}
    curves = [(f"{LABEL[a]}, {case}", tr.t_s, tr.speed_rpm) for (a, case), tr in paper_sat.items()]
    cur = [(f"{LABEL[a]}, {case}", tr.t_s, tr.i_q_ref_A) for (a, case), tr in paper_sat.items()]
    fig.step_family(outdir / "saturation.png", curves, sat_amp, f"Large step 0 -> {sat_amp:g} r/min (paper's observer)",
                    cur)


def _summary(res: dict, md: dict[str, str]) -> str:
    fit = res["speed_loop_plant_fit"]
    e = fit["coefficient_errors"]
    cl = res["current_loop"]["no_delay"]
    lines = [
        "# Section VI (simulation): PMSM speed servo with IO/FO/IFO-ADRC", "",
        f"b0 = {res['config']['b0']:.2f} (i_q* in A); omega_o = 700 rad/s, gamma = 0.75, "
        f"K_fp = 750, C_pd = 2314.69(1 + 0.0185 s); step 0 -> {res['config']['amplitude_rpm']:g} r/min.",
        "Discretizations of the FO/IFO-ESO: " + "; ".join(f"{k} = {v}" for k, v in DISCRETIZATION_LABELS.items()) + ".",
        "", "## Speed-loop plant identified from the simulator (ideal current loop)", "",
        f"G(s) = {fit['num'][0]:.2f} / (s^2 + {fit['den'][1]:.3f} s + {fit['den'][2]:.2f}); paper eq_45: "
        f"2380.9 / (s^2 + 138.1 s + 3819.7); errors b {100 * e['b']:+.3f} %, a1 {100 * e['a1']:+.3f} %, "
        f"a0 {100 * e['a0']:+.3f} %.",
        f"With the PI current loop in place the best second-order fit is {fit['with_pi_current_loop']['num'][0]:.1f} / "
        f"(s^2 + {fit['with_pi_current_loop']['den'][1]:.2f} s + {fit['with_pi_current_loop']['den'][2]:.1f}) "
        f"(largest mismatch {100 * fit['with_pi_current_loop']['fit_error']:.1f} % over 6-1000 rad/s).", "",
        "## Current loop", "",
        f"Bandwidth {cl['bandwidth_rad_s']:.0f} rad/s; G_i(j42): {100 * cl['gain_error_42']:+.4f} %, "
        f"{cl['phase_deg_42']:+.2f} deg; G_i(j700): {100 * cl['gain_error_700']:+.3f} %, "
        f"{cl['phase_deg_700']:+.2f} deg.",
        "", "## table_2 (paper configuration: observers as printed, IRID order 5)", "", md["paper"],
        "Overshoot fluctuation:", "", md["fluctuation"],
        "## The design: continuous truth (exactly fractional loops, ideal current loop)", "", md["continuous"],
        "## FO/IFO with IRID-5 and the integral-action observer realization", "", md["integral"],
        "## FO/IFO with the accurate operator (Oustaloup 7, integral realization)", "", md["accurate"],
        "## Overshoot fluctuation per run", "", md["fluctuation_all"],
        "## Load-torque step rejection", "", md["load"],
        "## Robustness (true plant varied, controller nominal; overshoot / 2 % settling / SS error)", "",
        md["robustness"], "## Saturation (large step)", "", md["saturation"]]
    if "claims" in md:
        lines += ["## The paper's claims, per run", "", md["claims"]]
    return "\n".join(lines) + "\n"
