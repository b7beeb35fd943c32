"""Figures of the Section V study (PNG, matplotlib Agg). Names follow the paper's labels."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import analysis as A
from ._common import LABEL, pyplot
from ._section5_config import ALGORITHMS, Section5Config


def _db(x):
    return 20 * np.log10(np.abs(x))


def _deg(x):
    return np.degrees(np.unwrap(np.angle(x)))


def bode(path: Path, w: np.ndarray, curves: Sequence[tuple[str, np.ndarray, dict]], title: str,
         marks: Sequence[tuple[float, str]] = ()) -> None:
    """Magnitude/phase plot.

    Parameters
    ----------
    path : Path
        PNG file.
    w : numpy.ndarray
        Frequencies, rad/s (a curve may give its own as ``w`` in its kwargs).
    curves : sequence of (str, numpy.ndarray, dict)
        (label, complex response, plot kwargs).
    title : str
    marks : sequence of (float, str)
        Vertical marks (frequency in rad/s, label).
    """
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for label, h, kw in curves:
        ww = kw.pop("w", w)
        ax1.semilogx(ww, _db(h), label=label, **kw)
        ax2.semilogx(ww, _deg(h), **kw)
    for x, label in marks:
        for ax in (ax1, ax2):
            ax.axvline(x, color="0.5", lw=0.8, ls=":")
        ax1.annotate(label, (x, 0), xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax1.axhline(0, color="0.6", lw=0.6)
    ax1.set_ylabel("magnitude (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (rad/s)")
    ax1.set_title(title)
    ax1.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mse_plot(path: Path, w: np.ndarray, curves: Sequence[tuple[str, np.ndarray, dict]], title: str) -> None:
    """Model errors ``e_o(w)`` (``eq_43``) on log-log axes.

    Parameters
    ----------
    path : Path
        PNG file.
    w : numpy.ndarray
        Frequencies, rad/s.
    curves : sequence of (str, numpy.ndarray, dict)
        (label, e_o, plot kwargs).
    title : str
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for label, e, kw in curves:
        ax.loglog(w, np.maximum(e, 1e-300), label=label, **kw)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("e_o(w) = |Delta_o|^2")
    ax.set_title(title)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def steps(path: Path, curves: Sequence[tuple[str, np.ndarray, np.ndarray, dict]], title: str,
          reference: float = 1.0, t_max_s: float | None = None) -> None:
    """Step responses with the 2 % band.

    Parameters
    ----------
    path : Path
        PNG file.
    curves : sequence of (str, numpy.ndarray, numpy.ndarray, dict)
        (label, t in s, y, plot kwargs).
    title : str
    reference : float
        Final value of the step.
    t_max_s : float or None
        Right end of the time axis, s.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for label, t, y, kw in curves:
        ax.plot(t, y, label=label, **kw)
    ax.axhline(reference, color="0.4", lw=0.6)
    ax.axhspan(0.98 * reference, 1.02 * reference, color="0.9", zorder=0)
    if t_max_s:
        ax.set_xlim(0, t_max_s)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("y")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bode_figures(cfg: Section5Config, outdir: Path, fair: dict[str, float], margins: dict[str, Any]) -> None:
    """``figure_4_1`` (P_ifo ``eq_57_``, P_fo ``eq_60``, 1/s^1.5; continuous and discretized) and
    ``figure_1`` (open loops broken at u0).

    Parameters
    ----------
    cfg : Section5Config
    outdir : Path
    fair : dict[str, float]
        The exact fair PD (``kip``, ``kid``).
    margins : dict[str, Any]
        Continuous margins per algorithm (marks the IFO crossover).
    """
    w = np.geomspace(1e0, 1e5, 800)
    wd = w[w < 0.95 * math.pi / cfg.ts_s]
    order = 2 * cfg.gamma
    curves = [(f"P_ifo (eq_57_)", A.p_ifo(w, cfg.a_o, cfg.omega_o_rad_s, cfg.gamma, cfg.b, cfg.b0), {"color": "C2"}),
              (f"P_fo (eq_60)", A.p_fo(w, cfg.a_o, cfg.omega_o_rad_s, cfg.gamma, cfg.b, cfg.b0, form="general"),
               {"color": "C1"}),
              (f"1/s^{order:g}", 1.0 / ((1j * w) ** order), {"color": "k", "ls": ":"})]
    for method, ls in zip(cfg.methods, ("--", "-.")):
        op = A.DiscreteOperator(wd, cfg.ts_s, method, cfg.order)
        g = A.plant_freqresp(cfg.loop("ifo"), wd, cfg.ts_s)
        for alg, col in (("ifo", "C2"), ("fo", "C1")):
            p = A.loop_response(cfg.loop(alg), wd, operator=op, plant_frd=g).p
            curves.append((f"P_{alg}, {method} {cfg.order}, ZOH", p, {"color": col, "ls": ls, "lw": 0.9, "w": wd}))
    bode(outdir / "figure_4_1.png", w, curves, "Y/U0 with IFO-ESO and FO-ESO vs the ideal 1/s^1.5")
    ol = [("G_ifo = K_fp P_ifo Z1/Y", A.open_loop(cfg.loop("ifo"), w), {"color": "C2"}),
          (f"G_io, paper C_pd = {cfg.kip:g}(1+{cfg.kid_s:g}s)", A.open_loop(cfg.loop("io"), w), {"color": "C0"}),
          (f"G_io, exact fair C_pd = {fair['kip']:.2f}(1+{fair['kid']:.4f}s)",
           A.open_loop(cfg.loop("io", kip=fair["kip"], kid_s=fair["kid"]), w), {"color": "C0", "ls": "--"}),
          ("G_fo = K_fp P_fo Z1/Y", A.open_loop(cfg.loop("fo"), w), {"color": "C1", "lw": 0.8})]
    wc = margins["ifo"]["omega_c_rad_s"]
    bode(outdir / "figure_1.png", w, ol, "Open-loop Bode (broken at u0), continuous",
             marks=[(wc, f"w_c={wc:.2f} rad/s, pm={margins['ifo']['phase_margin_deg']:.2f} deg")])


def step_figures(cfg: Section5Config, outdir: Path, runs: dict[tuple, tuple[np.ndarray, np.ndarray]]) -> None:
    """``figure_4_2`` (the three algorithms, K = 1) and ``figure_5_1/6_1/7_1`` (gain variations);
    solid: IRID (the paper's configuration), dashed: Oustaloup, dotted: exact continuous.

    Parameters
    ----------
    cfg : Section5Config
    outdir : Path
    runs : dict[tuple, tuple[numpy.ndarray, numpy.ndarray]]
        ``(discretization key, alg, K) -> (t, y)``.
    """
    styles = {m: s for m, s in zip(cfg.methods, ("-", "--", ":"))}
    colors = {"io": "C0", "fo": "C1", "ifo": "C2"}
    tmax = min(cfg.t_end_s, 0.6)
    styles["continuous"] = (0, (1, 1))
    methods = list(cfg.methods) + ["continuous"]
    curves = [(f"{LABEL[a]} ({m})", *runs[(m, a, 1.0)], {"color": colors[a], "ls": styles[m],
                                                          "lw": 1.0 if m == "continuous" else 1.5})
              for m in methods for a in ALGORITHMS if (m, a, 1.0) in runs]
    steps(outdir / "figure_4_2.png", curves, "Unit step, K = 1 (solid IRID 7, dashed Oustaloup 7, "
              "dotted exact continuous)", cfg.reference, tmax)
    for name, alg in (("figure_5_1", "io"), ("figure_6_1", "fo"), ("figure_7_1", "ifo")):
        curves = [(f"K={K:g} ({m})", *runs[(m, alg, K)], {"color": f"C{i}", "ls": styles[m]})
                  for m in methods for i, K in enumerate(cfg.gain_scales) if (m, alg, K) in runs]
        steps(outdir / f"{name}.png", curves, f"{LABEL[alg]}, gain variations K on "
                  f"{'K_ip' if alg == 'io' else 'K_fp'}", cfg.reference, tmax)
