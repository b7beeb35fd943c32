"""``ifoadrc accuracy``: accuracy table of the s^r discretizations.

For every method/order and r it reports the largest |magnitude error| (dB) and |phase error|
(deg) of the discrete response H(e^{j w ts}) against (j w)^r over fixed bands, on a log-spaced
grid with ``points_per_decade`` points per decade (default 200, both band edges included), and
checks the targets: IRID N = 7 within 1 dB / 5 deg over 50-2000 rad/s, Oustaloup N = 7 within
0.5 dB / 3 deg over 1-1000 rad/s (worst case over the r values of the table).

With ``--algorithm``/``--preset``/a discretization option it reports instead, per configuration
of the Section VI speed loop, each observer operator's error at the loop's crossover
(``analysis.loop_operator_accuracy``, ``_loop_accuracy``); ``--json`` prints either as JSON.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from ifoadrc_core.analysis import log_grid, operator_error
from ifoadrc_core.fractional import METHODS, ORDER_RANGE, FractionalFilter, default_oustaloup_band, discretize
from ifoadrc_core.observers import REALIZATIONS
from ifoadrc_core.presets import OBSERVER_PRESETS
from ifoadrc_core.validation import ALGORITHMS, OptionParser, number_option, path_option

from ._loop_accuracy import loop_reports, observer_options, render_loop

__all__ = ["Target", "TARGETS", "R_VALUES", "BANDS", "VARIANTS", "band_errors", "accuracy_table",
           "target_results", "render", "main"]

FS_HZ = 8000.0
R_VALUES = (-0.75, 0.75, 0.25, 1.25)
BANDS = ((1.0, 30.0), (30.0, 1000.0), (1000.0, 10000.0))
#: (label, method, discretize keyword arguments)
VARIANTS = (
    ("irid N=5", "irid", {"order": 5}),
    ("irid N=7", "irid", {"order": 7}),
    ("oustaloup N=5", "oustaloup", {"order": 5}),
    ("oustaloup N=7", "oustaloup", {"order": 7}),
    ("gl M=200", "gl", {"memory": 200}),
    ("gl M=1000", "gl", {"memory": 1000}),
)


@dataclass(frozen=True)
class Target:
    """Accuracy target: variant ``label`` within ``mag_db`` and ``phase_deg`` over [lo, hi] rad/s.

    Parameters
    ----------
    label : str
        Variant label (``"irid N=7"``).
    method : str
        Discretization method of ``fractional.discretize``.
    kwargs : tuple of (str, int)
        Its keyword arguments (``(("order", 7),)``).
    lo_rad_s, hi_rad_s : float
        Band, rad/s.
    mag_db, phase_deg : float
        Largest allowed |magnitude error| (dB) and |phase error| (deg).
    """

    label: str
    method: str
    kwargs: tuple[tuple[str, int], ...]
    lo_rad_s: float
    hi_rad_s: float
    mag_db: float
    phase_deg: float


TARGETS = (
    Target("irid N=7", "irid", (("order", 7),), 50.0, 2000.0, 1.0, 5.0),
    Target("oustaloup N=7", "oustaloup", (("order", 7),), 1.0, 1000.0, 0.5, 3.0),
)


def band_errors(f: FractionalFilter, lo_rad_s: float, hi_rad_s: float,
                points_per_decade: int = 200) -> tuple[float, float]:
    """Largest errors of a discretized s^r against ``(j w)^r`` over a band.

    Parameters
    ----------
    f : FractionalFilter
        The discrete operator ``H(e^{j w ts})``.
    lo_rad_s, hi_rad_s : float
        Band edges, rad/s (both on the grid).
    points_per_decade : int
        Density of the log-spaced grid.

    Returns
    -------
    mag_db : float
        Largest ``|20 log10 |H / (jw)^r||``, dB.
    phase_deg : float
        Largest ``|angle(H / (jw)^r)|``, deg.
    """
    w = log_grid(lo_rad_s, hi_rad_s, points_per_decade)
    mag, ph = operator_error(f.freqresp(w), w, f.r)
    return float(np.max(np.abs(mag))), float(np.max(np.abs(ph)))


def accuracy_table(ts_s: float = 1.0 / FS_HZ, points_per_decade: int = 200) -> list[dict]:
    """Errors of every variant in ``VARIANTS`` for every r in ``R_VALUES``.

    Parameters
    ----------
    ts_s : float
        Sampling period, s.
    points_per_decade : int
        Grid density of :func:`band_errors`.

    Returns
    -------
    list of dict
        ``{"label", "r", "errors": [(dB, deg) per band of BANDS]}``.
    """
    rows = []
    for label, method, kw in VARIANTS:
        for r in R_VALUES:
            f = discretize(r, ts_s, method, **kw)
            rows.append({"label": label, "r": r,
                         "errors": [band_errors(f, lo, hi, points_per_decade) for lo, hi in BANDS]})
    return rows


def target_results(ts_s: float = 1.0 / FS_HZ, points_per_decade: int = 200) -> list[dict]:
    """Worst case over ``R_VALUES`` of each target in ``TARGETS``.

    Parameters
    ----------
    ts_s : float
        Sampling period, s.
    points_per_decade : int
        Grid density of :func:`band_errors`.

    Returns
    -------
    list of dict
        ``{"target", "mag_db", "phase_deg", "met"}``.
    """
    out = []
    for t in TARGETS:
        errs = [(band_errors(discretize(r, ts_s, t.method, **dict(t.kwargs)), t.lo_rad_s, t.hi_rad_s,
                             points_per_decade), r) for r in R_VALUES]
        mag = max(e[0][0] for e in errs)
        ph = max(e[0][1] for e in errs)
        out.append({"target": t, "mag_db": mag, "phase_deg": ph,
                    "met": mag <= t.mag_db and ph <= t.phase_deg})
    return out


def render(ts_s: float = 1.0 / FS_HZ, points_per_decade: int = 200) -> str:
    """The Markdown table and the target check lines printed by ``ifoadrc accuracy``.

    Parameters
    ----------
    ts_s : float
        Sampling period, s.
    points_per_decade : int
        Grid density of :func:`band_errors`.

    Returns
    -------
    str
    """
    fs = 1.0 / ts_s
    wb, wh = default_oustaloup_band(ts_s)
    head = "| method | r | " + " | ".join(f"{lo:g}-{hi:g} rad/s: dB / deg" for lo, hi in BANDS) + " |"
    lines = [
        f"Accuracy of the s^r discretizations against (jw)^r at {fs:g} Hz (ts = {ts_s:.6g} s): largest "
        f"|magnitude error| in dB / largest |phase error| in degrees per band, log grid of "
        f"{points_per_decade} points per decade. Defaults: irid window 200 samples, h(0) = (7 ts/8)^|r-k|; "
        f"oustaloup band [{wb:g}, {wh:.6g}] rad/s, Tustin prewarped at sqrt(w_b w_h); |r| > 1 as "
        f"s^k s^(r-k) with the integer part by BDF2.",
        "",
        head,
        "|" + "---|" * (2 + len(BANDS)),
    ]
    for row in accuracy_table(ts_s, points_per_decade):
        cells = " | ".join(f"{m:.2f} / {p:.2f}" for m, p in row["errors"])
        lines.append(f"| {row['label']} | {row['r']:g} | {cells} |")
    lines.append("")
    for res in target_results(ts_s, points_per_decade):
        t = res["target"]
        verdict = "MET" if res["met"] else "NOT MET"
        lines.append(f"- Target {t.label}: within {t.mag_db:g} dB / {t.phase_deg:g} deg over "
                     f"{t.lo_rad_s:g}-{t.hi_rad_s:g} rad/s for r in {{{', '.join(f'{r:g}' for r in R_VALUES)}}}: "
                     f"measured {res['mag_db']:.3f} dB / {res['phase_deg']:.3f} deg -> {verdict}")
    return "\n".join(lines) + "\n"


#: Options that select the per-configuration report.
_LOOP_OPTIONS = ("algorithm", "gain_scale", "preset", "method", "order", "realization", "window", "band")


def _table_json(ts_s: float, points_per_decade: int) -> dict:
    return {"fs_hz": 1.0 / ts_s, "bands_rad_s": [list(b) for b in BANDS],
            "rows": [{"label": r["label"], "r": r["r"], "errors": [list(e) for e in r["errors"]]}
                     for r in accuracy_table(ts_s, points_per_decade)],
            "targets": [{"target": res["target"].label, "mag_db": res["mag_db"], "phase_deg": res["phase_deg"],
                         "met": res["met"]} for res in target_results(ts_s, points_per_decade)]}


def main(argv: list[str] | None = None) -> int:
    """``ifoadrc accuracy [--out FILE] [--fs-hz HZ] [--points-per-decade N] [--json]`` and the
    per-configuration report (``--algorithm``, ``--preset``, ...; see ``--help``); returns the exit code."""
    parser = OptionParser(prog="ifoadrc accuracy", description=__doc__.splitlines()[0])
    parser.add_argument("--out", metavar="FILE", type=path_option("--out", "file"),
                        help="also write the output to FILE")
    parser.add_argument("--fs-hz", type=float, default=FS_HZ,
                        help="sampling frequency (default 8000; with a configuration: the speed-loop rate)")
    parser.add_argument("--points-per-decade", type=int, default=200,
                        help="log-grid density of the error search (default 200)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    loop = parser.add_argument_group(
        "per-configuration report (any of these options selects it): the observer's s^r at the Section VI "
        "speed loop's crossover")
    loop.add_argument("--algorithm", nargs="+", choices=ALGORITHMS, metavar="ALG",
                      help="io | fo | ifo, one or more (default: fo ifo)")
    loop.add_argument("--gain-scale", nargs="+", metavar="K",
                      type=number_option("--gain-scale", "a number in 0.01..100", lambda v: 0.01 <= v <= 100.0),
                      help="gain scale K of Section VI, one or more (default 1)")
    loop.add_argument("--preset", choices=tuple(OBSERVER_PRESETS),
                      help="observer discretization preset (presets.OBSERVER_PRESETS); the options below win")
    loop.add_argument("--method", choices=METHODS, help="discretization of s^r")
    loop.add_argument("--order", metavar="N", type=number_option(
        "--order", f"an integer in {ORDER_RANGE[0]}..{ORDER_RANGE[1]}",
        lambda v: ORDER_RANGE[0] <= v <= ORDER_RANGE[1], integer=True), help="order of the s^r discretization")
    loop.add_argument("--realization", choices=REALIZATIONS, help="realization of 1/s^gamma")
    loop.add_argument("--window", metavar="SAMPLES", type=number_option(
        "--window", "an integer >= 2 (IRID window, samples)", lambda v: v >= 2, integer=True),
                      help="IRID window (method irid)")
    loop.add_argument("--band", nargs=2, metavar=("LO", "HI"), type=number_option(
        "--band", "a number > 0 rad/s", lambda v: v > 0), help="Oustaloup band, rad/s (method oustaloup)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.fs_hz) and args.fs_hz > 0):
        parser.error(f"--fs-hz={args.fs_hz!r} is out of range: the sampling frequency must be > 0 Hz")
    if not 2 <= args.points_per_decade <= 100_000:
        parser.error(f"--points-per-decade={args.points_per_decade} is out of range: an integer in 2..100000")
    ts = 1.0 / args.fs_hz
    if any(getattr(args, k) is not None for k in _LOOP_OPTIONS):
        try:
            observer = observer_options(args.preset, method=args.method, order=args.order,
                                        realization=args.realization, window=args.window,
                                        band_rad_s=None if args.band is None else tuple(args.band))
            reports = loop_reports(tuple(args.algorithm or ("fo", "ifo")), tuple(args.gain_scale or (1.0,)),
                                   observer, args.fs_hz, args.points_per_decade)
        except ValueError as exc:
            parser.error(str(exc))
        text = (json.dumps([{"algorithm": r["algorithm"], "gain_scale": r["gain_scale"], **r["result"].as_dict()}
                            for r in reports], indent=2) + "\n") if args.json else render_loop(reports, args.fs_hz)
    else:
        text = json.dumps(_table_json(ts, args.points_per_decade), indent=2) + "\n" if args.json else render(
            ts, args.points_per_decade)
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0
