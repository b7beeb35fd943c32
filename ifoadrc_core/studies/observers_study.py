"""The observers/controllers study: how the implemented IO/FO/IFO-ESO and ADRC behave in the
Section V loop (``a_o = 26.08``, ``b = b0 = 383.635``, ``w_o = 700 rad/s``, ``gamma = 0.75``, 8 kHz,
order 7, ``K_fp = 356``, ``C_pd = 1559.83 (1 + 0.0199 s)``).

``ifoadrc study observers --out DIR`` writes to DIR one Markdown file per table, ``observers.md``
(all of them) and ``results.json``, and prints the tables to stdout (progress to stderr):

1. ``integral_action.md``: DC gains r->y and d->y, steady-state error, spectral radius, y(t_end)
   per algorithm x discretization x ESO realization;
2. ``y_over_u0.md``: Y/U0 of the discrete loop divided by the closed forms ``eq_57_`` / ``eq_60``;
3. ``plant_gain_spectral_radius.md``, ``plant_gain_limits.md``: robustness of stability to b/b0,
   and the b/b0 stability limits (continuous IFO: Matignon on the characteristic function with
   b != b0; discrete: eigenvalues), next to the margin-based ranges;
4. ``theorem_eso.md``, ``theorem_eso_sweep.md``: Theorem ``th_IFO-ESO`` checked exactly, the
   counterexample m = n = 3, gamma = 0.8 by omega_o;
5. ``reconfiguration.md``: bumpless ``ADRCController.reconfigure`` measured;
6. ``high_frequency_gain.md``: |u/y| of each controller at high frequency.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..validation import OptionParser, path_option
from . import _observers_study_checks as checks
from . import _observers_study_loops as loops
from ._common import LABEL, progress_printer
from ._observers_study_loops import ObserversStudyConfig, closed_loop_characteristic_b

__all__ = ["ObserversStudyConfig", "run", "main", "render_tables", "TABLES", "closed_loop_characteristic_b"]

TABLES = ("integral_action", "y_over_u0", "plant_gain_spectral_radius", "plant_gain_limits", "theorem_eso",
          "theorem_eso_sweep", "reconfiguration", "high_frequency_gain")


_progress = progress_printer("observers")


def _g(x: float | None, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _loop_name(alg: str, method: str) -> str:
    return f"{LABEL[alg]}, {method}"


# ---------------------------------------------------------------------------------------------
# tables


def _integral_table(cfg: ObserversStudyConfig, rows: list[dict[str, Any]]) -> str:
    head = ["algorithm", "s^r", "ESO realization", "DC gain r->y", "steady-state error", "DC gain d->y (d in units of u)",
            "integral action", f"y({cfg.t_end_s:g} s)", "spectral radius"]
    body = [[LABEL[r["algorithm"]], r["method"], r["realization"], f"{r['reference_gain']:.6f}",
             f"{r['steady_state_error']:.2e}", f"{r['disturbance_gain_u']:.2e}",
             "yes" if r["integral_action"] else "**no**", f"{r['y_end']:.6f}", f"{r['spectral_radius']:.6f}"]
            for r in rows]
    return _table(head, body)


def _yu0_table(res: dict[str, Any]) -> str:
    head = (["loop", "s^r", "closed form"] + [f"{w:g} rad/s" for w in res["w_rad_s"]]
            + ["max rel. difference, operator-substitution solve"])
    body = [[LABEL[r["algorithm"]], r["method"], r["closed_form"]]
            + [f"{db:+.2f} dB {deg:+.1f} deg" for db, deg in zip(r["ratio_db"], r["ratio_deg"])]
            + [_g(r["max_rel_diff_operator_solve"], ".1e")] for r in res["rows"]]
    return _table(head, body)


def _rho_table(res: dict[str, Any]) -> str:
    head = ["loop"] + [f"b/b0 = {r:g}" for r in res["b_ratios"]]
    body = [[_loop_name(r["algorithm"], r["method"])] + [f"**{x:.6f}**" if x >= 1.0 else f"{x:.6f}"
                                                          for x in r["spectral_radius"]]
            for r in res["spectral_radius"]]
    return _table(head, body)


def _limit_cell(side: dict[str, Any], upward: bool, bound: float) -> str:
    if "estimate" in side:
        x = side["estimate"]
        return (f"none (> 0)" if not upward else "none (inf)") if (x is None or x == 0.0) else f"{x:.5g}"
    if side["stable"] is None:
        return f"none {'up' if upward else 'down'} to {bound:g}"
    return f"{math.sqrt(side['stable'] * side['unstable']):.5g}"


def _limits_table(res: dict[str, Any]) -> str:
    lo_b, hi_b = res["bounds"]
    head = ["algorithm", "loop", "method", "lower b/b0 limit", "upper b/b0 limit"]
    body = [[LABEL[r["algorithm"]], r["model"], r["method"], _limit_cell(r["lower"], False, lo_b),
             _limit_cell(r["upper"], True, hi_b)] for r in res["limits"]]
    return _table(head, body)


def _verdict(stable: bool) -> str:
    return "stable" if stable else "**UNSTABLE**"


def _eso_tables(cfg: ObserversStudyConfig, res: dict[str, Any]) -> tuple[str, str]:
    meths = cfg.methods
    head = ["m", "n", "gamma", "nu = m - n gamma", "q", "min abs(arg w) (deg)", "required (deg)", "eq_32_"] + [
        f"discrete observer, {m} {cfg.base.order}: spectral radius" for m in meths]
    body = [[str(r["m"]), str(r["n"]), f"{r['gamma']:g}", f"{r['m'] - r['n'] * r['gamma']:.4g}", str(r["q"]),
             f"{r['min_arg_w_deg']:.2f}", f"{r['required_deg']:.2f}", _verdict(r["stable"])]
            + [f"{r['discrete_radius'][m]:.6f}" for m in meths] for r in res["cases"]]
    cases = _table(head, body)
    ce = res["counterexample"]
    head = ["omega_o (rad/s)", "min abs(arg w) (deg)", "required (deg)", "eq_32_"] + [
        f"discrete observer, {m} {cfg.base.order}: spectral radius" for m in meths]
    body = [[f"{r['omega_o_rad_s']:g}", f"{r['min_arg_w_deg']:.2f}", f"{r['required_deg']:.2f}",
             _verdict(r["stable"])] + [f"{r['discrete_radius'][m]:.6f}" for m in meths] for r in ce["sweep"]]
    sweep = _table(head, body)
    crit = ce["critical"]
    if crit is not None:
        side = "above" if crit["stable_below"] else "below"
        sweep += (f"\nm = {ce['m']}, n = {ce['n']}, gamma = {ce['gamma']:g}: eq_32_ is unstable {side} "
                  f"omega_o = {crit['omega_o_rad_s']:.4g} rad/s.\n")
    return cases, sweep


def _reconfig_table(res: dict[str, Any]) -> str:
    t_ms = 1e3 * res["switch_time_s"]
    head = [f"change at t = {t_ms:g} ms", checks.MODE_LABEL["bumpless"].format(w=res["warm_start_samples"]),
            checks.MODE_LABEL["no_history"], checks.MODE_LABEL["fresh"], "abs(u - u_unswitched) at the switch (bumpless)"]
    body = [[r["change"], f"{r['bumpless']:.4g}", f"{r['no_history']:.4g}", f"{r['fresh']:.4g}",
             f"{r['switch_sample_error']:.2g}"] for r in res["rows"]]
    return (_table(head, body) + f"\nmax abs(u_k - u_(k-1)) over the switching sample and the next "
            f"{res['window_samples'] - 1}; unswitched run: {res['unswitched']:.4g}.\n")


def _hf_table(res: dict[str, Any]) -> str:
    wd = res["w_discrete_rad_s"]
    head = (["controller"] + [f"continuous, {w:g} rad/s" for w in res["w_rad_s"]]
            + [f"discrete, {'Nyquist ' + format(w, '.5g') if i == len(wd) - 1 else format(w, 'g')} rad/s"
               for i, w in enumerate(wd)] + ["feedthrough y[k] -> u[k]"])
    body = [[_loop_name(r["algorithm"], r["method"])] + [f"{x:.3g}" for x in r["continuous"]]
            + [f"{x:.3g}" for x in r["discrete"]] + [f"{r['feedthrough_y']:.4g}"] for r in res["rows"]]
    return _table(head, body)


def render_tables(cfg: ObserversStudyConfig, res: dict[str, Any]) -> dict[str, str]:
    """Markdown of every table.

    Parameters
    ----------
    cfg : ObserversStudyConfig
    res : dict[str, Any]
        The study's results (results.json's content).

    Returns
    -------
    dict[str, str]
        Keyed by ``TABLES``.
    """
    eso_cases, eso_sweep = _eso_tables(cfg, res["theorem_eso"])
    return {"integral_action": _integral_table(cfg, res["integral_action"]),
            "y_over_u0": _yu0_table(res["y_over_u0"]),
            "plant_gain_spectral_radius": _rho_table(res["plant_gain"]),
            "plant_gain_limits": _limits_table(res["plant_gain"]),
            "theorem_eso": eso_cases, "theorem_eso_sweep": eso_sweep,
            "reconfiguration": _reconfig_table(res["reconfiguration"]),
            "high_frequency_gain": _hf_table(res["high_frequency_gain"])}


TITLES = {
    "integral_action": "Integral action of the discrete loops (exact DC gain of the composed loop; unit step)",
    "y_over_u0": "Y/U0 of the discrete loop divided by the closed form (b = b0; u0 = the r^(top) input, kp = 0)",
    "plant_gain_spectral_radius": "Spectral radius of the implemented loop (ZOH plant) against b/b0 (bold: unstable)",
    "plant_gain_limits": "b/b0 stability limits (the loop is stable between them)",
    "theorem_eso": "Theorem th_IFO-ESO (eq_32_ in w = s^(1/q), stable iff every abs(arg w) > 90/q deg), omega_o = {wo:g} rad/s",
    "theorem_eso_sweep": "The counterexample m = {m}, n = {n}, gamma = {g:g} by omega_o",
    "reconfiguration": "Bumpless reconfiguration of IFO-ADRC (IRID 7) during the unit step",
    "high_frequency_gain": "abs(u/y) of the controller alone",
}


def _title(cfg: ObserversStudyConfig, name: str) -> str:
    m, n, g = cfg.counterexample
    return TITLES[name].format(wo=cfg.base.omega_o_rad_s, m=m, n=n, g=g)


# ---------------------------------------------------------------------------------------------


def run(cfg: ObserversStudyConfig, outdir: Path | None) -> dict[str, Any]:
    """The whole study; prints the tables.

    Parameters
    ----------
    cfg : ObserversStudyConfig
    outdir : Path or None
        Output directory (one Markdown file per table, observers.md, results.json); None
        writes nothing.

    Returns
    -------
    dict[str, Any]
        results.json's content.
    """
    t0 = time.time()
    res: dict[str, Any] = {}
    steps = [("integral_action", "integral action (DC gains, step responses)", loops.integral_action),
             ("y_over_u0", "Y/U0 against eq_57_ / eq_60", loops.y_over_u0),
             ("plant_gain", "robustness to b/b0 (spectral radius, limits)", loops.plant_gain_robustness),
             ("theorem_eso", "Theorem th_IFO-ESO", checks.theorem_eso_check),
             ("reconfiguration", "bumpless reconfiguration", checks.reconfiguration),
             ("high_frequency_gain", "high-frequency |u/y|", loops.high_frequency_gain)]
    for key, msg, fn in steps:
        t1 = time.time()
        _progress(msg)
        res[key] = fn(cfg)
        _progress(f"  {time.time() - t1:.1f} s")
    res["config"] = asdict(cfg)
    tables = render_tables(cfg, res)
    text = "\n".join(f"### {_title(cfg, name)}\n\n{tables[name]}" for name in TABLES)
    res["runtime_s"] = time.time() - t0
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        for name in TABLES:
            (outdir / f"{name}.md").write_text(tables[name])
        (outdir / "observers.md").write_text(text)
        (outdir / "results.json").write_text(json.dumps(res, indent=1, allow_nan=False))
    print(text)
    _progress(f"done in {time.time() - t0:.1f} s")
    return res


def main(argv: list[str] | None = None) -> int:
    """``ifoadrc study observers --out DIR [options]``; returns the exit code."""
    ap = OptionParser(prog="ifoadrc study observers", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=path_option("--out", "dir"), help="output directory")
    ap.add_argument("--methods", default=",".join(ObserversStudyConfig.methods),
                    help="discretizations of s^r (irid, oustaloup); the first one is used where one is needed")
    ap.add_argument("--t-end", type=float, default=ObserversStudyConfig.t_end_s,
                    help="simulated time of the integral-action step responses, s")
    a = ap.parse_args(argv)
    methods = tuple(m.strip() for m in a.methods.split(",") if m.strip())
    try:
        cfg = ObserversStudyConfig(methods=methods, t_end_s=a.t_end)
    except ValueError as e:
        ap.error(str(e))
    run(cfg, a.out)
    return 0
