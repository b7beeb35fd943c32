"""Vectorized batch of PMSM servo scenarios: one numpy operation per model line for all S runs.

The same tick sequence and the same equations as the per-tick objects (``PMSM`` fast path:
ETD2RK + sensors; ``CurrentController``; ``SpeedServo`` with the speed loop every N-th tick;
the speed loop by ``controllers.BatchADRC``, which equals ``ADRCController`` to rounding), with
arrays of shape (S,) instead of floats. References and loads are sampled on the tick grid
before the run. Eligible scenarios (:func:`vectorizable`): same tick, divider and duration, an
``ADRCConfig`` speed loop, no parameter changes, no current noise, no Coulomb friction, the
default integrator, a voltage-driven plant, no estimate logging. The traces equal
``run_scenario`` to rounding (tested); the cost per scenario falls with S.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..controllers import ADRCConfig, BatchADRC
from ..plants import RPM_PER_RAD_S, etd2_advance
from ..validation import check_rated_speed
from ._engine import Trace
from ._profiles import as_profile
from ._scenario import Scenario

__all__ = ["vectorizable", "run_batch_vectorized"]


def vectorizable(scenarios: Sequence[Scenario]) -> str | None:
    """Whether :func:`run_batch_vectorized` can run the scenarios (see the module docstring).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The runs.

    Returns
    -------
    str or None
        ``None`` if they can, else the reason why not.
    """
    if not scenarios:
        return "no scenarios"
    s0 = scenarios[0]
    for sc in scenarios:
        sv = sc.servo
        if sv.ts_s != s0.servo.ts_s or sv.divider != s0.servo.divider:
            return "the scenarios have different tick periods or loop-rate ratios"
        if int(round(sc.duration_s / sv.ts_s)) != int(round(s0.duration_s / s0.servo.ts_s)):
            return "the scenarios have different durations"
        if not isinstance(sv.speed_loop, ADRCConfig) or sc.speed_controller_factory is not None:
            return "a scenario has no ADRCConfig speed loop"
        if sc.changes:
            return "a scenario changes parameters during the run"
        if sc.log_estimates:
            return "a scenario logs observer estimates (BatchADRC has none)"
        if sv.ideal_current_loop:
            return "a scenario uses the ideal current loop"
        if sc.log_every != 1:
            return "a scenario decimates its trace"
        if sc.computation_delay != s0.computation_delay:
            return "the scenarios differ in the computation delay"
    return None


def run_batch_vectorized(scenarios: Sequence[Scenario]) -> list[Trace]:
    """Run eligible scenarios (see :func:`vectorizable`) together as numpy arrays.

    Parameters
    ----------
    scenarios : sequence of Scenario
        Eligible runs.

    Returns
    -------
    list of Trace
        One trace per scenario, equal to ``run_scenario`` to rounding.

    Raises
    ------
    ValueError
        Naming the reason when the scenarios are not eligible.
    """
    scenarios = list(scenarios)
    why = vectorizable(scenarios)
    if why is not None:
        raise ValueError(f"scenarios are not vectorizable: {why}")
    plants = [sc.build_plant() for sc in scenarios]
    for p in plants:
        if not p._fast or p.sensors.current_noise_std_A > 0.0:
            raise ValueError("scenarios are not vectorizable: a plant needs Coulomb friction, RK4, substeps, "
                             "a locked rotor or current noise")
    S = len(scenarios)
    s0 = scenarios[0]
    ts = s0.servo.ts_s
    n = int(round(s0.duration_s / ts))
    div = s0.servo.divider
    col = lambda vals: np.array(vals, dtype=float)  # noqa: E731
    # ---- inputs on the tick grid (the same float arguments as the per-tick objects use)
    t_grid = [k * ts for k in range(n)]
    refs = np.empty((n, S))
    loads = np.empty((n, S))
    for j, (sc, p) in enumerate(zip(scenarios, plants)):
        ref = as_profile(sc.speed_ref_rpm)
        refs[:, j] = [ref(t) for t in t_grid]
        loads[:, j] = [p.load_torque_at((k + 0.5) * ts) for k in range(n)]
        rated = sc.servo.rated_speed_rpm
        if not sc.servo.allow_over_rated_speed and np.max(np.abs(refs[:, j])) > rated:
            check_rated_speed("speed_ref_rpm", float(refs[np.argmax(np.abs(refs[:, j])), j]), rated, False)
    # ---- plant constants and state
    tab = np.array([(p._coef[1], p._coef[3], p._coef[6]) + p._fast_tab + p._etd[0] for p in plants]).T  # (27, S)
    cdq, cqd, krel, inv_ld, inv_lq, inv_j = tab[:6]
    etd = tuple(tab[6:])  # the ETD2 tables of the free rotor, one array per entry
    coef = (None, cdq, None, cqd, None, None, krel)  # the entries etd2_advance reads
    ulim = col([p._ulim for p in plants])
    ulim2 = col([p._ulim2 for p in plants])
    kt = col([p._kt for p in plants])
    krel_t = col([p._krel for p in plants])
    counts = col([p._counts for p in plants])
    rpc = col([p._rad_per_count if p._counts else 1.0 for p in plants])
    quant = counts > 0
    raw_gain = col([p._raw_gain for p in plants])
    fa = col([p._filt_a for p in plants])
    fb = col([p._filt_b for p in plants])
    i_d, i_q, w, th = (col([getattr(p, a) for p in plants]) for a in ("_id", "_iq", "_w", "_th"))
    thq_prev = col([p._thq_prev for p in plants])
    speed_raw = col([p._speed_raw for p in plants])
    speed_f = col([p._speed_f for p in plants])
    ud_app = np.zeros(S)
    uq_app = np.zeros(S)
    delay = s0.computation_delay
    pend_d = np.zeros(S)
    pend_q = np.zeros(S)
    # ---- servo constants and state
    cls = [sc.servo.current_loop for sc in scenarios]
    gains = np.array([c.gains for c in cls]).T
    kpd, kid, kpq, kiq = gains[0], gains[1] * ts, gains[2], gains[3] * ts
    dec = col([1.0 if c.decoupling else 0.0 for c in cls])
    lq_c, ld_c, psi_c = col([c.lq_H for c in cls]) * dec, col([c.ld_H for c in cls]) * dec, \
        col([c.psi_f_Wb for c in cls]) * dec
    umax = col([c.voltage_limit_V for c in cls])
    imax = col([c.current_limit_A for c in cls])
    id_ref = np.clip(col([sc.servo.i_d_ref_A for sc in scenarios]), -imax, imax)
    iq_max = np.sqrt(imax * imax - id_ref * id_ref)
    k1 = col([sc.servo.scaling.k1 for sc in scenarios])
    iq_scale = col([sc.servo.iq_scale_A for sc in scenarios])
    we_per_rpm = col([c.pole_pairs / RPM_PER_RAD_S for c in cls])
    adrc = BatchADRC([sc.servo.speed_loop for sc in scenarios])
    xd = np.zeros(S)
    xq = np.zeros(S)
    iq_ref = np.zeros(S)
    r_pu = np.zeros(S)
    y_pu = np.zeros(S)
    u_sp = np.zeros(S)
    names = ("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A", "cmd_u_d_V", "cmd_u_q_V",
             "speed_true_rpm", "i_d_true_A", "i_q_true_A", "u_d_V", "u_q_V", "torque_N_m", "load_N_m",
             "i_q_ref_A", "speed_ref_pu", "speed_fb_pu", "speed_u")
    log = {name: np.empty((n, S)) for name in names}
    L = [log[name] for name in names]
    floor, sqrt, where, clip = np.floor, np.sqrt, np.where, np.clip
    for k in range(n):
        # measure (angle, speed, currents) and the plant's truth at t_k
        L[0][k] = thq_prev
        L[1][k] = speed_f
        L[2][k] = speed_raw
        L[3][k] = i_d
        L[4][k] = i_q
        L[7][k] = w * RPM_PER_RAD_S
        L[8][k] = i_d
        L[9][k] = i_q
        L[10][k] = ud_app
        L[11][k] = uq_app
        L[12][k] = kt * i_q + krel_t * i_d * i_q
        L[13][k] = loads[k]
        # servo: speed loop every div-th tick, current loop every tick
        if k % div == 0:
            r_pu = k1 * refs[k]
            y_pu = k1 * speed_f
            u_sp = adrc.step(r_pu, y_pu)
            iq_ref = u_sp * iq_scale
        L[14][k] = iq_ref
        L[15][k] = r_pu
        L[16][k] = y_pu
        L[17][k] = u_sp
        iqr = clip(iq_ref, -iq_max, iq_max)
        we = we_per_rpm * speed_raw
        ed = id_ref - i_d
        eq = iqr - i_q
        ud = kpd * ed + xd - we * lq_c * i_q
        uq = kpq * eq + xq + we * (ld_c * i_d + psi_c)
        udl = clip(ud, -umax, umax)
        uql_max = sqrt(np.maximum(umax * umax - udl * udl, 0.0))
        uql = clip(uq, -uql_max, uql_max)
        xd = xd + where((udl == ud) | (ed * (ud - udl) < 0.0), kid * ed, 0.0)
        xq = xq + where((uql == uq) | (eq * (uq - uql) < 0.0), kiq * eq, 0.0)
        L[5][k] = udl
        L[6][k] = uql
        # plant step (inverter limit, ETD2RK, sensors)
        if delay:
            udl, pend_d = pend_d, udl
            uql, pend_q = pend_q, uql
        m2 = udl * udl + uql * uql
        g = where(m2 > ulim2, ulim / sqrt(where(m2 > 0.0, m2, 1.0)), 1.0)
        ud_app = udl * g
        uq_app = uql * g
        i_d, i_q, w, th = etd2_advance(etd, coef, (i_d, i_q, w, th), ud_app * inv_ld, uq_app * inv_lq,
                                       loads[k] * inv_j, 1.0, 1)
        thq = where(quant, floor(th / rpc) * rpc, th)
        speed_raw = (thq - thq_prev) * raw_gain
        thq_prev = thq
        speed_f = fa * speed_f + fb * speed_raw
    t_s = np.array(t_grid)
    out = []
    for j, sc in enumerate(scenarios):
        data = {"reference": refs[:, j].copy()}
        data.update({name: log[name][:, j].copy() for name in names})
        for e in ("z1", "f_hat", "q_hat", "u0"):
            data[e] = np.full(n, math.nan)
        out.append(Trace(t_s.copy(), data, {"ts_s": ts, "ticks": n, "log_every": 1, "name": sc.name,
                                            "vectorized": True}))
    return out

