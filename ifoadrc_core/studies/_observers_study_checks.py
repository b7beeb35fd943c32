"""Checks of ``ifoadrc study observers``: Theorem ``th_IFO-ESO`` (counterexample) and the bumpless
reconfiguration of ``ADRCController``.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import analysis as A
from ..controllers import ADRCController, pd_gains
from ..observers import ESOConfig, make_observer
from ..plants import LTIPlant
from ..statespace import discrete_stability
from ._observers_study_loops import ObserversStudyConfig, bisect_geometric
from .section5 import controller_config, plant_params


def eso_loop(m: int, n: int, gamma: float, omega_o_rad_s: float) -> A.ADRCLoop:
    """An IFO-ESO of plant order m and observer order n with bandwidth gains (the plant's a and b
    do not enter ``eq_32_``)."""
    return A.ADRCLoop("ifo", (0.0,) * m, 1.0, 1.0, omega_o_rad_s, gamma, n=n)


def eso_verdict(m: int, n: int, gamma: float, omega_o_rad_s: float) -> dict[str, Any]:
    """Theorem ``th_IFO-ESO`` checked exactly (``analysis.theorem_eso``): ``min |arg w|`` of the
    roots of ``eq_32_`` in ``w = s^(1/q)`` against the required ``pi/(2q)``, in degrees."""
    v = A.theorem_eso(eso_loop(m, n, gamma, omega_o_rad_s))
    need = 90.0 / v.q
    return {"omega_o_rad_s": float(omega_o_rad_s), "q": v.q, "degree": v.degree,
            "min_arg_w_deg": math.degrees(v.root_margin_rad) + need, "required_deg": need, "stable": v.stable}


def discrete_observer_radius(cfg: ObserversStudyConfig, m: int, n: int, gamma: float, omega_o_rad_s: float,
                             method: str) -> float:
    """Spectral radius of the implemented observer alone (u an input; ``make_observer(...).ss``)."""
    obs = make_observer(ESOConfig(kind="ifo", b0=1.0, ts_s=cfg.base.ts_s, omega_o_rad_s=omega_o_rad_s, gamma=gamma,
                                  plant_order=m, observer_order=n, method=method, order=cfg.base.order))
    return discrete_stability(obs.ss[0]).spectral_radius


def theorem_eso_check(cfg: ObserversStudyConfig) -> dict[str, Any]:
    """The cases at the Section V bandwidth, the counterexample swept over omega_o, and the omega_o
    at which it loses stability (geometric bisection between the grid points around the change)."""
    wo = cfg.base.omega_o_rad_s
    cases = []
    for m, n, g in cfg.eso_cases:
        row = {"m": m, "n": n, "gamma": g, **eso_verdict(m, n, g, wo)}
        row["discrete_radius"] = {meth: discrete_observer_radius(cfg, m, n, g, wo, meth) for meth in cfg.methods}
        cases.append(row)
    m, n, g = cfg.counterexample
    sweep = []
    for w in cfg.eso_sweep_omega_rad_s:
        row = eso_verdict(m, n, g, w)
        row["discrete_radius"] = {meth: discrete_observer_radius(cfg, m, n, g, w, meth) for meth in cfg.methods}
        sweep.append(row)
    critical = None
    for a, b in zip(sweep, sweep[1:]):
        if a["stable"] != b["stable"]:
            lo, hi = bisect_geometric(lambda w: eso_verdict(m, n, g, w)["stable"], a["omega_o_rad_s"],
                                      b["omega_o_rad_s"], cfg.limit_rtol)
            critical = {"omega_o_rad_s": math.sqrt(lo * hi), "bracket": [lo, hi],
                        "stable_below": bool(a["stable"])}
            break
    return {"omega_o_rad_s": wo, "cases": cases,
            "counterexample": {"m": m, "n": n, "gamma": g, "nu": m - n * g, "sweep": sweep, "critical": critical}}


# ---------------------------------------------------------------------------------------------
# (5) bumpless reconfiguration

MODES = ("bumpless", "no_history", "fresh")
MODE_LABEL = {"bumpless": "bumpless (warm start {w} samples)", "no_history": "bumpless, warm_start_samples=0",
              "fresh": "fresh controller"}


def reconfiguration_changes(cfg: ObserversStudyConfig) -> list[tuple[str, dict[str, Any]]]:
    """The changes applied to the Section V IFO-ADRC (the IO change carries IO's C_pd)."""
    b = cfg.base
    kp_io, kd_io = pd_gains(b.kip, b.kid_s)
    return [(f"kind ifo -> io (kp = K_ip, kd = K_ip K_id)", dict(kind="io", kp=kp_io, kd=kd_io)),
            ("kind ifo -> fo", dict(kind="fo")),
            (f"omega_o {b.omega_o_rad_s:g} -> 900 rad/s", dict(omega_o_rad_s=900.0)),
            (f"gamma {b.gamma:g} -> 0.8", dict(gamma=0.8)),
            ("method irid -> oustaloup", dict(method="oustaloup")),
            (f"order {b.order} -> 5", dict(order=5)),
            (f"kp {b.kfp:g} -> 400", dict(kp=400.0)),
            ("realization faithful -> integral", dict(realization="integral"))]


def _switch_run(cfg: ObserversStudyConfig, changes: dict[str, Any] | None, mode: str) -> np.ndarray:
    """u of the Section V IFO unit step (IRID, faithful) with ``changes`` applied at the switch."""
    base = controller_config(cfg.base, "ifo", 1.0, "irid", "faithful")
    ctrl = ADRCController(base.replace(warm_start_samples=0) if mode == "no_history" else base)
    plant = LTIPlant(plant_params(cfg.base))
    ks = int(round(cfg.switch_time_s / cfg.base.ts_s))
    u = np.empty(ks + cfg.window_samples + 1)
    for k in range(u.size):
        if k == ks and changes:
            if mode == "fresh":
                ctrl = ADRCController(ctrl.config.replace(**changes))
            else:
                ctrl.reconfigure(**changes)
        u[k] = ctrl.step(cfg.base.reference, plant.output)
        plant.step(u[k])
    return u


def reconfiguration(cfg: ObserversStudyConfig) -> dict[str, Any]:
    """max |u_k - u_(k-1)| over the switching sample and the following ones (``window_samples``
    changes), per change and mode, and |u - u_unswitched| at the switching sample."""
    ks = int(round(cfg.switch_time_s / cfg.base.ts_s))
    sl = slice(ks - 1, ks + cfg.window_samples)

    def jump(u: np.ndarray) -> float:
        return float(np.max(np.abs(np.diff(u[sl]))))

    ref = _switch_run(cfg, None, "bumpless")
    rows = []
    for name, ch in reconfiguration_changes(cfg):
        row: dict[str, Any] = {"change": name, "changes": {k: list(v) if isinstance(v, tuple) else v
                                                           for k, v in ch.items()}}
        for mode in MODES:
            u = _switch_run(cfg, ch, mode)
            row[mode] = jump(u)
            if mode == "bumpless":
                row["switch_sample_error"] = float(abs(u[ks] - ref[ks]))
        rows.append(row)
    warm = controller_config(cfg.base, "ifo", 1.0, "irid", "faithful").warm_start_samples
    return {"switch_time_s": ks * cfg.base.ts_s, "switch_sample": ks, "window_samples": cfg.window_samples,
            "warm_start_samples": warm, "unswitched": jump(ref), "rows": rows}
