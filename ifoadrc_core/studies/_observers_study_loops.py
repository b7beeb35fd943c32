"""Loop computations of ``ifoadrc study observers``: integral action, Y/U0 against the closed
forms, robustness of stability to the plant gain b/b0, high-frequency controller gain.

Every loop is the Section V loop of :mod:`ifoadrc_core.studies.section5` (same
``Section5Config``, ``controller_config``, ``simulate_step``); the numerics are the library's:
``ADRCController.linear_realization()``, ``statespace.feedback_compose`` / ``discrete_loop_stability``
/ ``discrete_steady_state`` / ``discrete_margins`` / ``loop_margins`` / ``solve_loop`` and the
closed forms ``p_ifo`` (``eq_57_``), ``p_fo`` (``eq_60``), ``p_io``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction
from functools import lru_cache
from typing import Any, Callable

import numpy as np

from .. import analysis as A
from ..controllers import ADRCController
from ..statespace import feedback_compose, ss_freqresp
from ._common import finite
from .section5 import Section5Config, controller_config, simulate_step

METHODS = ("irid", "oustaloup")


@dataclass(frozen=True)
class ObserversStudyConfig:
    """Parameters of the study (defaults: the paper's Section V loop).

    Parameters
    ----------
    base : Section5Config
        The Section V loop (a_o, b = b0, w_o, gamma, 8 kHz, order 7, K_fp, C_pd).
    methods, realizations : tuple of str
        Discretizations of s^r and ESO realizations of the integral-action table.
    t_end_s : float
        Simulated time of the unit step whose last sample is reported, s.
    yu0_w_rad_s : tuple of float
        Frequencies of the Y/U0 table, rad/s.
    b_ratios : tuple of float
        The b/b0 of the spectral-radius table.
    limit_rtol : float
        Relative width of the bracket of each b/b0 stability limit.
    limit_scan : float
        Outward scan factor before bisection.
    limit_bounds : tuple of float
        Range of b/b0 scanned.
    hf_w_rad_s : tuple of float
        Frequencies of the |u/y| table, rad/s.
    eso_cases : tuple of (int, int, float)
        (m, n, gamma) checked against Theorem ``th_IFO-ESO``.
    counterexample : tuple of (int, int, float)
        The case swept over ``eso_sweep_omega_rad_s`` (rad/s).
    eso_sweep_omega_rad_s : tuple of float
    switch_time_s : float
        Reconfiguration instant, s.
    window_samples : int
        Number of sample-to-sample changes of u measured from it.

    Raises
    ------
    ValueError
        A value out of range (one line naming it).
    """

    base: Section5Config = field(default_factory=Section5Config)
    methods: tuple[str, ...] = ("irid", "oustaloup")
    realizations: tuple[str, ...] = ("faithful", "integral")
    t_end_s: float = 1.5
    yu0_w_rad_s: tuple[float, ...] = (1.0, 10.0, 42.0, 100.0, 150.0, 300.0, 700.0)
    b_ratios: tuple[float, ...] = (0.5, 0.8, 1.0, 1.05, 1.08, 1.1, 1.2, 1.5, 2.0)
    limit_rtol: float = 1e-6
    limit_scan: float = 1.1
    limit_bounds: tuple[float, float] = (1e-3, 1e4)
    hf_w_rad_s: tuple[float, ...] = (1000.0, 5000.0, 25000.0)
    eso_cases: tuple[tuple[int, int, float], ...] = ((2, 2, 0.75), (2, 2, 0.7), (3, 3, 0.8), (3, 3, 0.9),
                                                     (1, 2, 0.4))
    counterexample: tuple[int, int, float] = (3, 3, 0.8)
    eso_sweep_omega_rad_s: tuple[float, ...] = (1.0, 10.0, 100.0, 200.0, 300.0, 700.0, 1e4)
    switch_time_s: float = 0.03
    window_samples: int = 50

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if not self.methods or bad:
            raise ValueError(f"methods={self.methods!r} is out of range: choose from {', '.join(METHODS)} (the IIR "
                             "discretizations; Grünwald-Letnikov keeps 1000 samples per filter: thousands of loop states)")
        if not self.t_end_s > 0:
            raise ValueError(f"t_end_s={self.t_end_s!r} is out of range: the simulated time must be > 0 s")
        if not 0 < self.limit_rtol < 0.1:
            raise ValueError(f"limit_rtol={self.limit_rtol!r} is out of range: need 0 < limit_rtol < 0.1")
        if not 1 < self.limit_scan <= 2:
            raise ValueError(f"limit_scan={self.limit_scan!r} is out of range: need 1 < limit_scan <= 2")
        if not self.switch_time_s > 0 or self.window_samples < 1:
            raise ValueError(f"switch_time_s={self.switch_time_s!r}, window_samples={self.window_samples!r} are out "
                             "of range: need a switch time > 0 s and at least 1 sample")


def loop_variants(cfg: ObserversStudyConfig) -> list[tuple[str, str]]:
    """``(algorithm, method)`` pairs: IO once (its ESO has no s^r), FO and IFO per method."""
    return [("io", cfg.methods[0])] + [(alg, m) for alg in ("fo", "ifo") for m in cfg.methods]


def method_label(alg: str, method: str, order: int) -> str:
    return "ZOH" if alg == "io" else f"{method} {order}"


def _lin(base: Section5Config, alg: str, method: str, realization: str = "faithful", *,
         gain_scale: float = 1.0, feedforward: bool = False):
    ctrl = ADRCController(controller_config(base, alg, gain_scale, method, realization))
    return ctrl.linear_realization(feedforward=feedforward)


@lru_cache(maxsize=8)
def _nominal_plant(a_o: float, b0: float, ts_s: float):
    return A.plant_ss_zoh(b0, (0.0, a_o), ts_s)


def _plant(base: Section5Config, ratio: float = 1.0):
    """ZOH plant with ``b = ratio b0``: the ZOH input matrix is linear in b, so the nominal one is scaled."""
    Ap, Bp, Cp, Dp = _nominal_plant(base.a_o, base.b0, base.ts_s)
    return Ap.copy(), Bp * ratio, Cp.copy(), Dp.copy()


# ---------------------------------------------------------------------------------------------
# (1) integral action


def integral_action(cfg: ObserversStudyConfig) -> list[dict[str, Any]]:
    """DC gains of the composed discrete loops (``discrete_steady_state``), the spectral radius and
    y(t_end) of the simulated unit step (``simulate_step``) per algorithm, method and realization."""
    base, rows = cfg.base, []
    sim = replace(base, t_end_s=cfg.t_end_s)
    for alg in ("io", "fo", "ifo"):
        for method in cfg.methods[:1] if alg == "io" else cfg.methods:
            for real in ("faithful",) if alg == "io" else cfg.realizations:
                lin = _lin(base, alg, method, real)
                ss = A.discrete_steady_state(lin, base.loop(alg), base.ts_s)
                stab = A.discrete_loop_stability(lin, _plant(base, base.b / base.b0))
                _, y, _ = simulate_step(sim, alg, 1.0, method, real)
                rows.append({"algorithm": alg, "method": "ZOH" if alg == "io" else method,
                             "realization": "-" if alg == "io" else real,
                             "reference_gain": ss.reference_gain, "steady_state_error": ss.steady_state_error,
                             "disturbance_gain": ss.disturbance_gain,
                             "disturbance_gain_u": ss.disturbance_gain * base.b,
                             "integral_action": ss.integral_action, "y_end": float(y[-1] / base.reference),
                             "spectral_radius": stab.spectral_radius, "stable": stab.stable})
    return rows


# ---------------------------------------------------------------------------------------------
# (2) Y/U0 of the discrete loop against eq_57_ / eq_60


def _closed_form(base: Section5Config, alg: str, w: np.ndarray) -> np.ndarray:
    if alg == "ifo":
        return A.p_ifo(w, base.a_o, base.omega_o_rad_s, base.gamma, base.b, base.b0)
    if alg == "fo":
        return A.p_fo(w, base.a_o, base.omega_o_rad_s, base.gamma, base.b, base.b0, form="general")
    return A.p_io(w, base.a_o, base.omega_o_rad_s, base.b, base.b0, form="general")


CLOSED_FORM = {"ifo": "eq_57_", "fo": "eq_60", "io": "P_io"}


def discrete_y_over_u0(base: Section5Config, alg: str, method: str, w_rad_s: np.ndarray) -> np.ndarray:
    """``Y/U0`` of the implemented controller (kp = 0, kd = 0; u0 = its ``r^(top)`` feed-forward input,
    ``linear_realization(feedforward=True)``) around the ZOH plant, at ``exp(j w ts)``."""
    Ac, Bc, Cc, Dc = _lin(base, alg, method, gain_scale=0.0, feedforward=True)
    ctrl_u0 = (Ac, Bc[:, [-1, 1]], Cc, Dc[:, [-1, 1]])  # inputs [u0, y]: u0 takes the place of r
    cl = feedback_compose(ctrl_u0, _plant(base, base.b / base.b0))
    return ss_freqresp(cl, w_rad_s, base.ts_s)[0, 0]


def y_over_u0(cfg: ObserversStudyConfig) -> dict[str, Any]:
    """Ratio of the implemented loop's Y/U0 to the closed form, and (cross-check) the largest
    relative difference from the loop equations solved with the same discretized operators and
    the ZOH plant (``analysis.model_error`` with a ``DiscreteOperator``; FO/IFO)."""
    base, w = cfg.base, np.asarray(cfg.yu0_w_rad_s, dtype=float)
    rows = []
    for alg, method in loop_variants(cfg)[::-1]:
        p = discrete_y_over_u0(base, alg, method, w)
        r = p / _closed_form(base, alg, w)
        diff = None
        if alg != "io":
            op = A.DiscreteOperator(w, base.ts_s, method, base.order)
            p_op = A.model_error(base.loop(alg), w, operator=op, plant_ts_s=base.ts_s)[0]
            diff = float(np.max(np.abs(p / p_op - 1.0)))
        rows.append({"algorithm": alg, "method": method_label(alg, method, base.order),
                     "closed_form": CLOSED_FORM[alg], "ratio_db": [float(x) for x in 20 * np.log10(np.abs(r))],
                     "ratio_deg": [float(x) for x in np.degrees(np.angle(r))],
                     "max_rel_diff_operator_solve": diff})
    return {"w_rad_s": [float(x) for x in w], "rows": rows}


# ---------------------------------------------------------------------------------------------
# (3) robustness of stability to b/b0

FracPoly = dict[Fraction, float]


def closed_loop_characteristic_b(loop: A.ADRCLoop) -> FracPoly:
    """Characteristic function of the continuous IFO-ADRC loop for any plant gain ``b`` (``plant_b``).

    The plant enters the loop equations only through ``A(s) Y = b U`` with
    ``A(s) = s^m + sum_i a_i s^i``, so the characteristic function is affine in A and b:
    ``chi_b(s) = A(s) X(s) + (b/b0) Y(s)``. At ``b = b0`` it is ``P(s)`` of Theorem
    ``th_closed-loop`` (``eq-19``, ``analysis.closed_loop_characteristic``); evaluating P for the
    plants ``a = 0`` and ``a = e_0`` gives ``X = P[e_0] - P[0]``, ``Y = P[0] - s^m X``, hence
    ``chi_b = (b/b0) P[0] + (sum_i a_i s^i + (1 - b/b0) s^m) X``. Equals ``det M(s) A(s) / b0`` of
    the loop equations (``analysis.solve_loop_at``; tested).
    """
    zero = tuple(0.0 for _ in loop.plant_a)
    nominal = replace(loop, plant_b=loop.b0)
    p0 = A.closed_loop_characteristic(replace(nominal, plant_a=zero))
    p1 = A.closed_loop_characteristic(replace(nominal, plant_a=(1.0,) + zero[1:]))
    x = {e: p1.get(e, 0.0) - p0.get(e, 0.0) for e in set(p0) | set(p1)}
    ratio = loop.plant_b / loop.b0
    out: FracPoly = {e: ratio * c for e, c in p0.items()}
    for i, a in enumerate(tuple(loop.plant_a) + (1.0 - ratio,)):
        for e, c in x.items():
            out[e + i] = out.get(e + i, 0.0) + a * c
    return {e: c for e, c in out.items() if c != 0.0}


def continuous_stability_b(loop: A.ADRCLoop) -> A.FractionalStability:
    """Matignon's criterion (``analysis.commensurate_stability``) on :func:`closed_loop_characteristic_b`."""
    return A.commensurate_stability(closed_loop_characteristic_b(loop), criterion="IFO-ADRC loop, b != b0")


def bisect_geometric(pred: Callable[[float], bool], lo: float, hi: float, rtol: float) -> tuple[float, float]:
    """Narrow ``(lo, hi)`` with ``pred(lo) != pred(hi)`` to ``|hi/lo - 1| <= rtol`` (geometric
    midpoints; lo keeps pred(lo)'s value). Returns ``(lo, hi)``."""
    side = pred(lo)
    while abs(hi / lo - 1.0) > rtol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if pred(mid) == side else (lo, mid)
    return lo, hi


def stability_limit(stable: Callable[[float], bool], upward: bool, *, rtol: float, scan: float,
                    bound: float) -> dict[str, float | None]:
    """The b/b0 where a loop stable at b/b0 = 1 loses stability, going up (or down).

    Scans outward by the factor ``scan`` to ``bound``, then bisects the first stable/unstable
    pair to a relative width ``rtol``. Returns ``{"stable": last stable ratio, "unstable": first
    unstable ratio}`` (both None when the loop stays stable up to ``bound``)."""
    if not stable(1.0):
        raise ValueError("the loop is unstable at b/b0 = 1: no stability interval around the nominal gain")
    f = scan if upward else 1.0 / scan
    lo, hi = 1.0, f
    while stable(hi):
        lo, hi = hi, hi * f
        if (upward and lo > bound) or (not upward and lo < bound):
            return {"stable": None, "unstable": None}
    lo, hi = bisect_geometric(stable, lo, hi, rtol)
    return {"stable": lo, "unstable": hi}


def plant_gain_robustness(cfg: ObserversStudyConfig) -> dict[str, Any]:
    """Spectral radius of the implemented loops against b/b0, the b/b0 stability limits of the
    discrete loops (eigenvalues) and of the continuous IFO loop (Matignon), next to the
    margin-based ranges (``discrete_margins`` / ``loop_margins`` at the plant input)."""
    base = cfg.base
    kw = dict(rtol=cfg.limit_rtol, scan=cfg.limit_scan)
    lo_b, hi_b = cfg.limit_bounds
    rows, limits = [], []
    for alg, method in loop_variants(cfg):
        lin = _lin(base, alg, method)

        def disc(ratio: float, lin=lin) -> bool:
            return A.discrete_loop_stability(lin, _plant(base, ratio)).stable

        rho = [A.discrete_loop_stability(lin, _plant(base, r)).spectral_radius for r in cfg.b_ratios]
        rows.append({"algorithm": alg, "method": method_label(alg, method, base.order), "spectral_radius": rho})
        md = A.discrete_margins(lin, _plant(base), base.ts_s)
        limits.append({"algorithm": alg, "model": f"discrete, {method_label(alg, method, base.order)}",
                       "method": "eigenvalues (bisection)",
                       "upper": stability_limit(disc, True, bound=hi_b, **kw),
                       "lower": stability_limit(disc, False, bound=lo_b, **kw)})
        limits.append({"algorithm": alg, "model": f"discrete, {method_label(alg, method, base.order)}",
                       "method": "gain margin at u (discrete_margins)",
                       "upper": {"estimate": finite(md.gain_margin_upper)},
                       "lower": {"estimate": finite(md.gain_margin_lower)}})
    for alg in ("io", "fo", "ifo"):
        if alg == "ifo":
            loop = base.loop("ifo")

            def cont(ratio: float, loop=loop) -> bool:
                return continuous_stability_b(replace(loop, plant_b=ratio * loop.b0)).stable

            limits.append({"algorithm": alg, "model": "continuous, exact s^gamma",
                           "method": "roots in w = s^(1/q), Matignon (bisection)",
                           "upper": stability_limit(cont, True, bound=hi_b, **kw),
                           "lower": stability_limit(cont, False, bound=lo_b, **kw)})
        m = A.loop_margins(base.loop(alg), at="u")
        limits.append({"algorithm": alg, "model": "continuous" + ("" if alg == "io" else ", exact s^gamma"),
                       "method": "gain margin at u (loop_margins)",
                       "upper": {"estimate": finite(m.gain_margin_upper)},
                       "lower": {"estimate": finite(m.gain_margin_lower)}})
    return {"b_ratios": list(cfg.b_ratios), "spectral_radius": rows, "limits": limits,
            "bounds": list(cfg.limit_bounds), "rtol": cfg.limit_rtol}


# ---------------------------------------------------------------------------------------------
# (6) high-frequency gain u/y of the controllers


def high_frequency_gain(cfg: ObserversStudyConfig) -> dict[str, Any]:
    """``|U/Y|`` of each controller alone: the continuous law (``solve_loop(mode="controller")``) and
    the implemented one (``linear_realization``) at the listed frequencies and at Nyquist, and its
    same-sample feedthrough ``D_y`` (u[k] per unit of y[k])."""
    base = cfg.base
    w = np.asarray(cfg.hf_w_rad_s, dtype=float)
    nyq = math.pi / base.ts_s
    wd = np.append(w[w < nyq], nyq)
    rows = []
    for alg, method in loop_variants(cfg):
        lin = _lin(base, alg, method)
        cont = A.solve_loop(base.loop(alg), w, mode="controller").transfer("u", "y_in")
        disc = ss_freqresp(lin, wd, base.ts_s)[0, 1]
        rows.append({"algorithm": alg, "method": method_label(alg, method, base.order),
                     "continuous": [float(x) for x in np.abs(cont)], "discrete": [float(x) for x in np.abs(disc)],
                     "feedthrough_y": float(lin[3][0, 1])})
    return {"w_rad_s": [float(x) for x in w], "w_discrete_rad_s": [float(x) for x in wd],
            "nyquist_rad_s": nyq, "rows": rows}
