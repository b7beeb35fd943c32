"""Computations of the Section V study: frequency domain, MSE, time domain, claims."""
from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from .. import analysis as A
from ..controllers import ADRCController
from ..metrics import step_metrics
from ..plants import LTIPlant
from . import _section5_figures as fig
from ._claims import fluctuation_claim, row_at, settling_claim
from ._common import finite, progress_printer
from ._continuous import continuous_rows
from ._section5_config import (ALGORITHMS, PAPER, SWEEPS, Section5Config, _margins_dict, controller_config,
                               plant_params)

_progress = progress_printer("section5")

# ---------------------------------------------------------------------------------------------
# frequency domain


def frequency_part(cfg: Section5Config) -> dict[str, Any]:
    """Exact continuous margins, the fair PD, discretized margins, stability theorems.

    Parameters
    ----------
    cfg : Section5Config

    Returns
    -------
    dict[str, Any]
        ``margins``, ``fair_pd``, ``fair_pd_details``, ``margins_discretized_operators``,
        ``stability_continuous`` of results.json.
    """
    out: dict[str, Any] = {}
    m = {alg: A.loop_margins(cfg.loop(alg)) for alg in ALGORITHMS}
    out["margins"] = {alg: _margins_dict(v) for alg, v in m.items()}
    pd = A.fair_pd_for(cfg.loop("io"), m["ifo"].omega_c_rad_s, m["ifo"].phase_margin_deg)
    out["fair_pd"] = {"kip": pd.kip, "kid": pd.kid_s}
    io_fair = A.loop_margins(cfg.loop("io", kip=pd.kip, kid_s=pd.kid_s))
    pd_paper_target = A.fair_pd_for(cfg.loop("io"), PAPER["omega_c_rad_s"], PAPER["phase_margin_deg"])
    io_obs = A.ADRCLoop("io", (0.0, cfg.a_o), cfg.b, cfg.b0, cfg.omega_o_rad_s, derivative="observer")
    pd_obs = A.fair_pd_for(io_obs, m["ifo"].omega_c_rad_s, m["ifo"].phase_margin_deg)
    out["fair_pd_details"] = {
        "io_margins_with_fair_pd": _margins_dict(io_fair),
        "fair_pd_for_paper_rounded_targets": {"kip": pd_paper_target.kip, "kid": pd_paper_target.kid_s,
                                              "omega_c_rad_s": PAPER["omega_c_rad_s"],
                                              "phase_margin_deg": PAPER["phase_margin_deg"]},
        "fair_pd_derivative_from_z2": {"kip": pd_obs.kip, "kid": pd_obs.kid_s},
    }
    # loops with discretized s^r (operator substitution) and the ZOH plant, broken at u0
    disc: dict[str, Any] = {}
    for method in cfg.methods:
        op = A.DiscreteOperator(np.array([1.0]), cfg.ts_s, method, cfg.order)
        disc[method] = {alg: _margins_dict(A.loop_margins(cfg.loop(alg), operator=op, plant_ts_s=cfg.ts_s))
                        for alg in ("fo", "ifo")}  # IO has no s^r: see implemented_controllers
    out["margins_discretized_operators"] = disc
    # stability: the paper's criteria for every gain scale (IFO), Proposition prop:stable
    stab: dict[str, Any] = {"theorem_eso": str(A.theorem_eso(cfg.loop("ifo")))}
    for K in cfg.gain_scales:
        v = A.theorem_closed_loop(cfg.loop("ifo", K))
        p = A.proposition_stable(0.0, cfg.a_o, K * cfg.kfp, cfg.omega_o_rad_s)
        dom = min(v.s_roots, key=abs) if v.s_roots.size else complex("nan")
        stab[f"K={K:g}"] = {"theorem_closed_loop": str(v), "stable": v.stable,
                            "root_margin_rad": v.root_margin_rad,
                            "dominant_pole": [dom.real, abs(dom.imag)],
                            "proposition_printed": p.stable_printed, "proposition_routh": p.stable_routh}
    out["stability_continuous"] = stab
    return out


def _band_intervals(w: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    out, start = [], None
    for i, flag in enumerate(mask):
        if flag and start is None:
            start = w[i]
        if not flag and start is not None:
            out.append([float(start), float(w[i - 1])])
            start = None
    if start is not None:
        out.append([float(start), float(w[-1])])
    return out


def mse_part(cfg: Section5Config, outdir: Path | None) -> dict[str, Any]:
    """The model errors ``e_ifo``, ``e_fo`` (``eq_43``) for the paper's parameters and the sweeps.

    Parameters
    ----------
    cfg : Section5Config
    outdir : Path or None
        Where to write ``figure_5_4.png`` and the sweep figures; None for no figure.

    Returns
    -------
    dict[str, Any]
        ``mse`` of results.json.
    """
    w = np.geomspace(1e-1, 1e5, 1500)
    band = (w >= 1.0) & (w <= 1e4)

    def e(kind, a_o, omega_o, gamma):
        return A.mse(A.model_error(A.ADRCLoop(kind, (0.0, a_o), cfg.b0, cfg.b0, omega_o, gamma, kp=1.0), w)[1])

    base_i = e("ifo", cfg.a_o, cfg.omega_o_rad_s, cfg.gamma)
    base_f = e("fo", cfg.a_o, cfg.omega_o_rad_s, cfg.gamma)
    out: dict[str, Any] = {
        "band_rad_s": [1.0, 1e4],
        "base": {"share_of_band_ifo_below_fo": float(np.mean(base_i[band] < base_f[band])),
                 "intervals_ifo_below_fo_rad_s": _band_intervals(w[band], base_i[band] < base_f[band]),
                 "max_e_ifo": float(base_i[band].max()), "max_e_fo": float(base_f[band].max()),
                 "w_at_max_e_ifo_rad_s": float(w[band][np.argmax(base_i[band])])}}
    if outdir is not None:
        fig.mse_plot(outdir / "figure_5_4.png", w, [("e_ifo (IFO-ESO)", base_i, {}), ("e_fo (FO-ESO)", base_f, {})],
                     f"MSE, a_o={cfg.a_o}, gamma={cfg.gamma}, w_o={cfg.omega_o_rad_s:g}")
    for name, (par, values, fixed) in SWEEPS.items():
        curves, EI, EF = [], [], []
        for k, v in enumerate(values):
            p = dict(fixed, **{par: v})
            ei, ef = e("ifo", p["a_o"], p["omega_o"], p["gamma"]), e("fo", p["a_o"], p["omega_o"], p["gamma"])
            EI.append(ei)
            EF.append(ef)
            col = f"C{k}"
            curves += [(f"e_ifo {par}={v:g}", ei, {"color": col}), (f"e_fo {par}={v:g}", ef, {"color": col, "ls": "--"})]
        EI, EF = np.array(EI), np.array(EF)

        def spread(E):
            return float(np.mean(np.log10(E.max(0) / E.min(0))[band]))

        out[name] = {"parameter": par, "values": list(values), "fixed": fixed,
                     "mean_log10_spread_ifo": spread(EI), "mean_log10_spread_fo": spread(EF),
                     "band_max_e_ifo": [float(x) for x in EI[:, band].max(1)],
                     "band_max_e_fo": [float(x) for x in EF[:, band].max(1)]}
        if outdir is not None:
            fixed_txt = ", ".join(f"{k}={v:g}" for k, v in fixed.items())
            fig.mse_plot(outdir / f"{name}.png", w, curves, f"MSE vs {par} ({fixed_txt}); solid IFO, dashed FO")
    return out


def simulate_step(cfg: Section5Config, alg: str, gain_scale: float, method: str, realization: str
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step response of the implemented controller on the ZOH plant.

    The engine's sample order: ``y_k = plant.output; u_k = ctrl.step(r, y_k); plant.step(u_k)``.

    Parameters
    ----------
    cfg : Section5Config
    alg, method, realization : str
        As in :func:`controller_config`.
    gain_scale : float
        K.

    Returns
    -------
    t : numpy.ndarray
        Time, s.
    y, u : numpy.ndarray
        Plant output and command.
    """
    ctrl = ADRCController(controller_config(cfg, alg, gain_scale, method, realization))
    plant = LTIPlant(plant_params(cfg))
    n = int(round(cfg.t_end_s / cfg.ts_s)) + 1
    y, u = np.empty(n), np.empty(n)
    step, pstep, r = ctrl.step, plant.step, cfg.reference
    yk = plant.output
    for k in range(n):
        y[k] = yk
        uk = step(r, yk)
        u[k] = uk
        yk = pstep(uk)
    return np.arange(n) * cfg.ts_s, y, u



def time_part(cfg: Section5Config) -> tuple[dict[str, Any], dict[tuple, tuple[np.ndarray, np.ndarray]]]:
    """Step responses, metrics, steady states and discrete checks for every method and realization.

    Parameters
    ----------
    cfg : Section5Config

    Returns
    -------
    results : dict[str, Any]
        ``tables``, ``details``, ``implemented``, ``steady_state``.
    runs : dict[tuple, tuple[numpy.ndarray, numpy.ndarray]]
        ``(discretization key, alg, K) -> (t, y)`` for the figures.
    """
    runs: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    tables: dict[str, list[dict[str, Any]]] = {}
    details: dict[str, list[dict[str, Any]]] = {}
    implemented: dict[str, Any] = {}
    steady: dict[str, Any] = {"continuous": {alg: asdict(A.continuous_steady_state(cfg.loop(alg)))
                                             for alg in ALGORITHMS}}
    pz = A.plant_ss_zoh(cfg.b, (0.0, cfg.a_o), cfg.ts_s)
    io_cache: dict[float, Any] = {}
    for realization in cfg.realizations:
        for method in cfg.methods:
            key = method if realization == "faithful" else f"{method}/{realization}"
            _progress(f"time domain: {key}")
            rows, extra, impl, st = [], [], {}, {}
            for alg in ALGORITHMS:
                for K in cfg.gain_scales:
                    if alg == "io" and K in io_cache:
                        t, y, u = io_cache[K]
                    else:
                        t, y, u = simulate_step(cfg, alg, K, method, realization)
                        if alg == "io":
                            io_cache[K] = (t, y, u)
                    runs[(key, alg, K)] = (t, y)
                    m = step_metrics(t, y, reference=cfg.reference)
                    row = {"algorithm": alg, "gain_scale": K, "overshoot_pct": m.overshoot_pct,
                           "settling_time_s": m.settling_time_s, "settling_time_5pct_s": m.settling_time_5pct_s,
                           "rise_time_s": m.rise_time_s, "peak": m.peak / cfg.reference,
                           "steady_state_error": m.steady_state_error / cfg.reference}
                    rows.append(row)
                    ctrl = ADRCController(controller_config(cfg, alg, K, method, realization))
                    lin = ctrl.linear_realization()
                    stab = A.discrete_loop_stability(lin, pz)
                    ss = A.discrete_steady_state(lin, cfg.loop(alg, K), cfg.ts_s)
                    extra.append(dict(row, final_value=m.final_value, peak_time_s=m.peak_time_s, iae=m.iae,
                                      itae=m.itae, u_peak=float(np.max(np.abs(u))),
                                      dc_steady_state_error=ss.steady_state_error,
                                      discrete_spectral_radius=stab.spectral_radius, discrete_stable=stab.stable))
                    if K == 1.0:
                        md = A.discrete_margins(lin, pz, cfg.ts_s)
                        impl[alg] = {"states": int(lin[0].shape[0]), "stable": stab.stable,
                                     "spectral_radius": stab.spectral_radius,
                                     "margins_at_u": _margins_dict(md),
                                     "plant_gain_range_b_over_b0": [md.gain_margin_lower, finite(md.gain_margin_upper)]}
                        st[alg] = asdict(ss)
            tables[key] = rows
            details[key] = extra
            implemented[key] = impl
            steady[key] = st
    return {"tables": tables, "details": details, "implemented": implemented, "steady_state": steady}, runs


def continuous_part(cfg: Section5Config) -> tuple[list[dict[str, Any]], dict[tuple, tuple[np.ndarray, np.ndarray]]]:
    """Step responses of the continuous (exactly fractional) loops by Laplace inversion.

    Parameters
    ----------
    cfg : Section5Config

    Returns
    -------
    rows : list of dict
        ``table_continuous`` rows.
    runs : dict[tuple, tuple[numpy.ndarray, numpy.ndarray]]
        ``("continuous", alg, K) -> (t, y)``.
    """
    loops = {(alg, K): cfg.loop(alg, K) for alg in ALGORITHMS for K in cfg.gain_scales}
    rows, traces = continuous_rows(loops, cfg.t_end_s, cfg.reference)
    return rows, {("continuous", alg, K): tr for (alg, K), tr in traces.items()}


def plant_gain_tolerance(cfg: Section5Config) -> dict[str, Any]:
    """Continuous loop gain at the plant input: the factors b/b0 the loop tolerates.

    Parameters
    ----------
    cfg : Section5Config

    Returns
    -------
    dict[str, Any]
        Per algorithm: crossover (rad/s), phase margin (deg), gain margins, b/b0 range.
    """
    out = {}
    for alg in ALGORITHMS:
        m = A.loop_margins(cfg.loop(alg), at="u")
        out[alg] = {"omega_c_rad_s": finite(m.omega_c_rad_s), "phase_margin_deg": finite(m.phase_margin_deg),
                    "gain_margins": [float(g) for g in m.gain_margins],
                    "b_over_b0_range": [m.gain_margin_lower, finite(m.gain_margin_upper)]}
    return out


# ---------------------------------------------------------------------------------------------
# claims of the paper, checked with the numbers


def claims(res: dict[str, Any]) -> list[dict[str, Any]]:
    """Each claim of Sections IV-V with the numbers that decide it (paper configuration first).

    Parameters
    ----------
    res : dict[str, Any]
        The study's results so far (margins, fair PD, tables, MSE, plant-gain tolerance).

    Returns
    -------
    list of dict
        ``{"claim", "run" (when per run), "holds", "numbers"}``.
    """
    out = []
    m, pd = res["margins"], res["fair_pd"]
    out.append({"claim": "IFO-ADRC: w_c = 42 rad/s, phase margin 39.9 deg",
                "holds": bool(round(m["ifo"]["omega_c_rad_s"]) == 42 and round(m["ifo"]["phase_margin_deg"], 1) == 39.9),
                "numbers": f"exact w_c = {m['ifo']['omega_c_rad_s']:.4f} rad/s, pm = {m['ifo']['phase_margin_deg']:.4f} deg"})
    out.append({"claim": "fair PD C_pd = 1559.83 (1 + 0.0199 s)",
                "holds": bool(round(pd["kip"], 2) == 1559.83 and round(pd["kid"], 4) == 0.0199),
                "numbers": f"exact K_ip = {pd['kip']:.4f}, K_id = {pd['kid']:.6f} s"})
    runs = dict(res["tables_by_discretization"])
    runs.update({f"{k}/integral": v for k, v in res.get("tables_integral_realization", {}).items()})
    flucts = dict(res["overshoot_fluctuation_by_discretization"])
    flucts.update({f"{k}/integral": v for k, v in res.get("overshoot_fluctuation_integral_realization", {}).items()})
    if "table_continuous" in res:
        runs["continuous"] = res["table_continuous"]
        flucts["continuous"] = res["overshoot_fluctuation_continuous"]
    for key, rows in runs.items():
        io, fo, ifo = (row_at(rows, a, 1.0) for a in ALGORITHMS)
        out.append({"claim": "IFO-ADRC has a smaller overshoot than FO-ADRC", "run": key,
                    "holds": ifo["overshoot_pct"] < fo["overshoot_pct"],
                    "numbers": f"IFO {ifo['overshoot_pct']:.2f} %, FO {fo['overshoot_pct']:.2f} %"})
        out.append({"claim": "overshoots of IFO- and IO-ADRC are similar and smaller than FO-ADRC's", "run": key,
                    "holds": bool(max(io["overshoot_pct"], ifo["overshoot_pct"]) < fo["overshoot_pct"]
                                  and abs(io["overshoot_pct"] - ifo["overshoot_pct"]) < 0.25 * fo["overshoot_pct"]),
                    "numbers": f"IO {io['overshoot_pct']:.2f} %, IFO {ifo['overshoot_pct']:.2f} %, "
                               f"FO {fo['overshoot_pct']:.2f} %"})
        settle = settling_claim(rows, key)
        del settle["gain_scale"]
        out += [settle, fluctuation_claim(flucts[key], key)]
    mse = res["mse"]
    out.append({"claim": "P_ifo approximates 1/s^1.5 better than P_fo (Fig. 4-5)",
                "holds": bool(mse["base"]["share_of_band_ifo_below_fo"] > 0.5),
                "numbers": f"e_ifo < e_fo on {100 * mse['base']['share_of_band_ifo_below_fo']:.1f} % of 1..1e4 rad/s "
                           f"(log scale); intervals {mse['base']['intervals_ifo_below_fo_rad_s']}; "
                           f"max e_ifo {mse['base']['max_e_ifo']:.3f} at {mse['base']['w_at_max_e_ifo_rad_s']:.0f} rad/s, "
                           f"max e_fo {mse['base']['max_e_fo']:.3f}"})
    for name in SWEEPS:
        s = mse[name]
        out.append({"claim": f"e_ifo is less prone than e_fo to variations of {s['parameter']} ({name})",
                    "holds": bool(s["mean_log10_spread_ifo"] < s["mean_log10_spread_fo"]),
                    "numbers": f"mean spread of log10 e over the swept values on 1..1e4 rad/s: IFO "
                               f"{s['mean_log10_spread_ifo']:.3f} decades, FO {s['mean_log10_spread_fo']:.3f}; band max "
                               f"e_ifo {['%.3g' % x for x in s['band_max_e_ifo']]}, e_fo {['%.3g' % x for x in s['band_max_e_fo']]}"})
    tol = res["plant_gain_tolerance"]
    out.append({"claim": "IFO-ADRC is more robust against parameter variations (introduction); "
                         "tested here: plant gain b != b0",
                "holds": bool((tol["ifo"]["b_over_b0_range"][1] or math.inf) >=
                              max(tol["io"]["b_over_b0_range"][1] or math.inf, tol["fo"]["b_over_b0_range"][1] or math.inf)),
                "numbers": "; ".join(f"{a.upper()} stable for b/b0 in ({v['b_over_b0_range'][0]:.3g}, "
                                     f"{'inf' if v['b_over_b0_range'][1] is None else '%.4g' % v['b_over_b0_range'][1]})"
                                     for a, v in tol.items())})
    return out


