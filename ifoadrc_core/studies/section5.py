"""Section V of the paper: IO-, FO- and IFO-ADRC on ``G = b/(s (s + a_o))``.

``ifoadrc study section5 --out DIR`` writes to DIR: ``results.json``, ``table_1.md``/``.csv``
(paper configuration: IRID order 7), ``table_1_<method>.md``/``.csv`` for every discretization
(``_integral``: the ESO realization with integral action), ``table_1_continuous`` (the exact
fractional loop by Laplace inversion),
``overshoot_fluctuation.md``/``.csv``, ``summary.md`` and the figures ``figure_4_1.png``
(Bode of P_ifo, P_fo vs 1/s^1.5), ``figure_5_4.png`` (MSE), ``figure_5_2/5_3/5_5.png`` (MSE
sweeps of a_o, w_o, gamma), ``figure_1.png`` (open-loop Bode of IO- and IFO-ADRC),
``figure_4_2.png`` and ``figure_5_1/6_1/7_1.png`` (step responses).

Paper configuration: a_o = 26.08, b0 = b = 383.635, w_o = 700 rad/s, gamma = 0.75, 8000 Hz,
IRID order 7, K_fp = 356, C_pd = 1559.83 (1 + 0.0199 s), unit step, K in {0.8, 1.0, 1.2} on
K_fp and K_ip. Nothing is tuned: where the numbers disagree with the paper, the report says so.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..metrics import FLUCTUATION_COLUMNS, STEP_COLUMNS, Column, overshoot_fluctuation, render_csv, render_markdown
from ..validation import OptionParser, path_option
from . import _section5_figures as fig
from ._claims import claims_markdown
from ._common import LABEL, json_ready, progress_printer
from ._section5_config import ALGORITHMS, PAPER, SWEEPS, Section5Config, controller_config, plant_params
from ._section5_parts import (claims, continuous_part, frequency_part, mse_part, plant_gain_tolerance,
                              simulate_step, time_part)

__all__ = ["Section5Config", "run", "main", "simulate_step", "controller_config", "plant_params", "PAPER",
           "SWEEPS", "ALGORITHMS"]

_progress = progress_printer("section5")

# ---------------------------------------------------------------------------------------------
# output


TABLE_COLUMNS = tuple(c for c in STEP_COLUMNS)
DETAIL_COLUMNS = TABLE_COLUMNS + (Column("final_value", "y(t_end)", ".5f"),
                                  Column("dc_steady_state_error", "SS error t->inf", ".3g"),
                                  Column("u_peak", "max|u|", ".4g"),
                                  Column("discrete_spectral_radius", "spectral radius", ".7f"))


def _label_rows(rows):
    return [dict(r, algorithm=LABEL[r["algorithm"]]) for r in rows]


def write_tables(outdir: Path, res: dict[str, Any], details: dict[str, list]) -> str:
    """Write the Markdown/CSV tables of ``table_1`` and the overshoot fluctuation.

    Parameters
    ----------
    outdir : Path
    res : dict[str, Any]
        The study's results.
    details : dict[str, list]
        Detailed rows per discretization key.

    Returns
    -------
    str
        The Markdown printed to stdout.
    """
    text = []
    paper_key = "irid"
    for key, rows in details.items():
        tag = key.replace("/", "_")
        name = "table_1" if key == paper_key else f"table_1_{tag}"
        md = render_markdown(_label_rows(rows), DETAIL_COLUMNS)
        (outdir / f"{name}.md").write_text(md)
        (outdir / f"{name}.csv").write_text(render_csv(rows, DETAIL_COLUMNS))
        text.append(f"### {name} ({key}{', the paper configuration' if key == paper_key else ''})\n\n{md}")
    if "table_continuous" in res:
        md = render_markdown(_label_rows(res["table_continuous"]), TABLE_COLUMNS)
        (outdir / "table_1_continuous.md").write_text(md)
        (outdir / "table_1_continuous.csv").write_text(render_csv(res["table_continuous"], TABLE_COLUMNS))
        text.append(f"### table_1_continuous (exact fractional loop, Laplace inversion)\n\n{md}")
    fl_rows = []
    allfl = dict(res["overshoot_fluctuation_by_discretization"])
    allfl.update({f"{k}/integral": v for k, v in res["overshoot_fluctuation_integral_realization"].items()})
    if "overshoot_fluctuation_continuous" in res:
        allfl["continuous"] = res["overshoot_fluctuation_continuous"]
    for key, fl in allfl.items():
        fl_rows += [{"algorithm": LABEL[a], "run": key, "overshoot_fluctuation": v} for a, v in fl.items()]
    cols = (FLUCTUATION_COLUMNS[0], Column("run", "Run", ""), FLUCTUATION_COLUMNS[1])
    md = render_markdown(fl_rows, cols)
    (outdir / "overshoot_fluctuation.md").write_text(md)
    (outdir / "overshoot_fluctuation.csv").write_text(render_csv(fl_rows, cols))
    text.append(f"### Overshoot fluctuation (max M_K - min M_K)/reference\n\n{md}")
    return "\n".join(text)


def summary_markdown(cfg: Section5Config, res: dict[str, Any]) -> str:
    """``summary.md``: margins, plant-gain tolerance, fair PD, claims and steady states."""
    m, pd = res["margins"], res["fair_pd"]
    lines = ["## Section V study", "",
             "| Loop (broken at u0) | w_c (rad/s) | phase margin (deg) | paper |", "|:---|---:|---:|:---|"]
    for alg, paper in (("ifo", "42 / 39.9"), ("io", "42 / 39.9 (same as IFO by design)"), ("fo", "-")):
        lines.append(f"| {LABEL[alg]} | {m[alg]['omega_c_rad_s']:.4f} | {m[alg]['phase_margin_deg']:.4f} | {paper} |")
    for method, mm in res["margins_discretized_operators"].items():
        for alg in ("ifo", "fo"):
            lines.append(f"| {LABEL[alg]}, s^r by {method} {cfg.order}, ZOH plant | {mm[alg]['omega_c_rad_s']:.4f} | "
                         f"{mm[alg]['phase_margin_deg']:.4f} | |")
    io_f = res["fair_pd_details"]["io_margins_with_fair_pd"]
    lines.append(f"| IO-ADRC with the exact fair PD | {io_f['omega_c_rad_s']:.4f} | {io_f['phase_margin_deg']:.4f} | |")
    lines += ["", "| Loop gain at the plant input | w_c (rad/s) | phase margin (deg) | stable for b/b0 in |",
              "|:---|---:|---:|:---|"]

    def rng(r):
        return f"({r[0]:.4g}, {'inf' if r[1] is None else f'{r[1]:.4g}'})"

    for alg, v in res["plant_gain_tolerance"].items():
        lines.append(f"| {LABEL[alg]}, continuous | {v['omega_c_rad_s']:.2f} | {v['phase_margin_deg']:.2f} | "
                     f"{rng(v['b_over_b0_range'])} |")
    for key, impl in res["implemented_controllers"].items():
        for alg, v in impl.items():
            mu = v["margins_at_u"]
            lines.append(f"| {LABEL[alg]}, implemented ({key}), ZOH | {mu['omega_c_rad_s']:.2f} | "
                         f"{mu['phase_margin_deg']:.2f} | {rng(v['plant_gain_range_b_over_b0'])} |")
    d = res["fair_pd_details"]
    lines += ["", "| Fair PD C_pd = K_ip (1 + K_id s) | K_ip | K_id (s) |", "|:---|---:|---:|",
              f"| paper | {PAPER['kip']} | {PAPER['kid_s']} |",
              f"| exact (matches IFO's exact w_c, pm) | {pd['kip']:.4f} | {pd['kid']:.6f} |",
              f"| for the paper's rounded 42 rad/s, 39.9 deg | {d['fair_pd_for_paper_rounded_targets']['kip']:.4f} | "
              f"{d['fair_pd_for_paper_rounded_targets']['kid']:.6f} |",
              f"| derivative from z2 (textbook ESO) | {d['fair_pd_derivative_from_z2']['kip']:.4f} | "
              f"{d['fair_pd_derivative_from_z2']['kid']:.6f} |", "",
              claims_markdown(res["claims"]).rstrip("\n")]
    lines += ["", "| Steady state (t -> inf, exact DC of the loop) | " + " | ".join(LABEL[a] for a in ALGORITHMS) + " |",
              "|:---|" + "---:|" * 3]
    for key, st in res["steady_state"].items():
        cells = []
        for a in ALGORITHMS:
            v = st.get(a)
            cells.append("-" if v is None else f"y/r = {v['reference_gain']:.6f}, integral action: "
                                               f"{'yes' if v['integral_action'] else 'no'}")
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run(cfg: Section5Config, outdir: Path | None, figures: bool = True) -> dict[str, Any]:
    """The whole study.

    Parameters
    ----------
    cfg : Section5Config
    outdir : Path or None
        Output directory (tables, figures, results.json); None writes nothing.
    figures : bool
        Write the PNG figures.

    Returns
    -------
    dict[str, Any]
        results.json's content.
    """
    t0 = time.time()
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
    _progress("margins, fair PD, stability")
    res = frequency_part(cfg)
    res["plant_gain_tolerance"] = plant_gain_tolerance(cfg)
    _progress("MSE curves")
    res["mse"] = mse_part(cfg, outdir if figures else None)
    td, runs = time_part(cfg)
    if cfg.continuous:
        _progress("continuous step responses (Laplace inversion)")
        cont_rows, cont_runs = continuous_part(cfg)
        runs.update(cont_runs)
    paper_key = cfg.method if cfg.method in td["tables"] else next(iter(td["tables"]))
    res["table"] = td["tables"][paper_key]
    res["tables_by_discretization"] = {k: v for k, v in td["tables"].items() if "/" not in k}
    res["tables_integral_realization"] = {k.split("/")[0]: v for k, v in td["tables"].items() if "/" in k}
    res["table_details"] = td["details"]
    fl = {key: {a: overshoot_fluctuation([r["peak"] * cfg.reference for r in rows if r["algorithm"] == a],
                                         cfg.reference) for a in ALGORITHMS}
          for key, rows in td["tables"].items()}
    res["overshoot_fluctuation"] = fl[paper_key]
    res["overshoot_fluctuation_by_discretization"] = {k: v for k, v in fl.items() if "/" not in k}
    res["overshoot_fluctuation_integral_realization"] = {k.split("/")[0]: v for k, v in fl.items() if "/" in k}
    if cfg.continuous:
        res["table_continuous"] = cont_rows
        res["overshoot_fluctuation_continuous"] = {
            a: overshoot_fluctuation([r["peak"] * cfg.reference for r in cont_rows if r["algorithm"] == a],
                                     cfg.reference) for a in ALGORITHMS}
    res["steady_state"] = td["steady_state"]
    res["implemented_controllers"] = td["implemented"]
    res["claims"] = claims(res)
    res["config"] = asdict(cfg)
    res["paper"] = PAPER
    res["sweeps"] = {k: {"parameter": p, "values": list(v), "fixed": f} for k, (p, v, f) in SWEEPS.items()}
    if outdir is not None:
        if figures:
            _progress("figures")
            fig.bode_figures(cfg, outdir, res["fair_pd"], res["margins"])
            fig.step_figures(cfg, outdir, runs)
        tables_md = write_tables(outdir, res, td["details"])
        summary = summary_markdown(cfg, res)
        (outdir / "summary.md").write_text(summary + "\n" + tables_md)
        (outdir / "results.json").write_text(json.dumps(json_ready(res, nonfinite_as_none=False), indent=1))
        print(summary)
        print(tables_md)
    _progress(f"done in {time.time() - t0:.1f} s")
    return res


def main(argv: list[str] | None = None) -> int:
    """``ifoadrc study section5 --out DIR [options]``; returns the exit code."""
    ap = OptionParser(prog="ifoadrc study section5", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=path_option("--out", "dir"), help="output directory")
    ap.add_argument("--t-end", type=float, default=Section5Config.t_end_s, help="simulated time per run, s")
    ap.add_argument("--methods", default=",".join(Section5Config.methods),
                    help="discretizations of s^r to run (first = paper configuration)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--no-integral", action="store_true", help="skip the integral-action realization runs")
    ap.add_argument("--no-continuous", action="store_true",
                    help="skip the exact continuous step responses (Laplace inversion)")
    a = ap.parse_args(argv)
    methods = tuple(m.strip() for m in a.methods.split(",") if m.strip())
    if not methods:
        ap.error("--methods is empty: give at least one of irid, oustaloup, gl")
    cfg = Section5Config(t_end_s=a.t_end, methods=methods, method=methods[0],
                         realizations=("faithful",) if a.no_integral else ("faithful", "integral"),
                         continuous=not a.no_continuous)
    run(cfg, a.out, figures=not a.no_figures)
    return 0
