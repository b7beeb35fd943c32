"""The compiled closed loop of the in-process engine: PMSM + dq PI current loop + ADRC speed loop.

:func:`simulate` runs this loop (numba, :func:`pmsm_servo_loop`) whenever the pair is the PMSM
servo stack it covers (``PMSM`` on its common path: ETD2RK, one substep, free rotor, no Coulomb
friction, no current noise; ``SpeedServo`` with voltage output and a compiled ``ADRCController``),
else the Python loop of ``_engine``. Tick k does what ``_engine`` documents, with the same
functions compiled from the same sources (``plants._pmsm_integration``: ``limit_voltage``,
``etd2_advance``, ``sense``; ``controllers._current_loop.dq_pi``; ``controllers._kernels.adrc_sample``)
in the same order, so the traces equal the Python loop's bit for bit (the ROS nodes, which step the
Python objects, too), the logged observer signals (``z1``, ``f_hat``, ``q_hat``, ``u0``:
``controllers._kernels.observer_outputs``, as ``ADRCController.signals``) included.

The reference and the load torque are evaluated for all ticks before the loop
(:func:`profile_values`: the library's profiles vectorized with the same arithmetic, any other
callable called per tick). Scheduled changes: the loop runs between change ticks; at a change the
state goes back into the Python objects, the change is applied there (``reconfigure`` /
``schedule``), and the ticks until the controller has taken it (its pending reconfiguration and
the ADRC's bumpless switch) run in Python; then the compiled loop resumes from the objects.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Callable

import numpy as np

from .._jit import jit_nogil
from ..controllers import ADRCController, SpeedServo
from ..controllers._current_loop import dq_pi_kernel
from ..controllers._kernels import adrc_sample, observer_outputs
from ..plants import PMSM, PMSMMeasurement, VoltageCommand
from ..plants._pmsm_integration import etd2_kernel, limit_voltage_kernel, sense_kernel
from ._profiles import Constant, Piecewise, Ramp, Step, Sum

__all__ = ["profile_values", "pmsm_servo_loop", "run_compiled", "covers", "eligible", "COLUMNS"]

RPM_PER_RAD_S = 30.0 / math.pi

# plant state array ``ps``
(_ID, _IQ, _W, _TH, _THQ, _UD, _UQ, _RAW, _SPF, _IDM, _IQM, _PUD, _PUQ) = range(13)
# plant constants ``pc``
(_INV_LD, _INV_LQ, _INV_J, _ULIM, _ULIM2, _RPC, _RAW_GAIN, _FA, _FB, _KT, _KREL, _DELAY) = range(12)
# servo state ``ss``: tick, i_q*, the row (i_q*, r, y, u, z1, f_hat, q_hat, u0), PI integrators, PI output
(_K, _IQREF, _ROW, _XD, _XQ, _CUD, _CUQ, _SAT) = (0, 1, 2, 10, 11, 12, 13, 14)
# servo constants ``sc``
(_DIV, _K1, _IQS, _IDREF, _WE, _IMAX, _UMAX, _LOGEST) = range(8)

#: number of trace columns the loop writes: reference, measurement (5), command (2), plant row (7),
#: servo row (8)
NCOL = 23


@jit_nogil
def pmsm_servo_loop(ps, pc, tab, coef, ss, sc, clc, abuf, acc, est, refs, loads, k_first, n, log_every, out):
    """Ticks ``k_first .. n-1`` of the closed loop (``_engine``'s order: measure, log the plant row,
    servo step, log the servo row, plant step); ``refs[k]`` the reference of tick k, ``loads[k]``
    the load torque of the period after it. The kept ticks go to ``out[:, k // log_every]``
    (one row of ``out`` per column of :data:`COLUMNS`)."""
    no_dr = abuf[:0]
    sig = np.empty(est.shape[0])
    for k in range(k_first, n):
        r_rpm = refs[k]
        # measurement of this tick (the sensors of the last step)
        spf, raw, idm, iqm = ps[_SPF], ps[_RAW], ps[_IDM], ps[_IQM]
        keep = k % log_every == 0
        i_log = k // log_every
        if keep:
            i_d, i_q = ps[_ID], ps[_IQ]
            out[0, i_log] = r_rpm
            out[1, i_log] = ps[_THQ]
            out[2, i_log] = spf
            out[3, i_log] = raw
            out[4, i_log] = idm
            out[5, i_log] = iqm
            out[8, i_log] = ps[_W] * RPM_PER_RAD_S
            out[9, i_log] = i_d
            out[10, i_log] = i_q
            out[11, i_log] = ps[_UD]
            out[12, i_log] = ps[_UQ]
            out[13, i_log] = pc[_KT] * i_q + pc[_KREL] * i_d * i_q
            out[14, i_log] = loads[k]
        # speed loop every N-th tick (SpeedServo.step)
        ks = int(ss[_K])
        if ks % int(sc[_DIV]) == 0:
            k1 = sc[_K1]
            r = k1 * r_rpm
            y = k1 * spf
            u = adrc_sample(abuf, acc, r, y, no_dr, False, 0.0, False)
            iq_ref = u * sc[_IQS]
            ss[_IQREF] = iq_ref
            ss[_ROW] = iq_ref
            ss[_ROW + 1] = r
            ss[_ROW + 2] = y
            ss[_ROW + 3] = u
            if sc[_LOGEST] != 0.0:  # ADRCController.signals: rows z1, f_hat, q_hat, u0 of est @ record
                K = int(abuf[4])
                observer_outputs(est, abuf[9 + K:9 + K + est.shape[1]], sig)
                m = est.shape[0]
                ss[_ROW + 4] = sig[0]
                ss[_ROW + 5] = sig[m - 3]
                ss[_ROW + 6] = sig[m - 2]
                ss[_ROW + 7] = sig[m - 1]
        ss[_K] = ks + 1
        # current loop (CurrentController.step)
        ud, uq, xd, xq, sat = dq_pi_kernel(clc, sc[_IMAX], sc[_UMAX], ss[_XD], ss[_XQ], sc[_IDREF], ss[_IQREF],
                                           idm, iqm, sc[_WE] * raw)
        ss[_XD] = xd
        ss[_XQ] = xq
        ss[_CUD] = ud
        ss[_CUQ] = uq
        ss[_SAT] = 1.0 if sat else 0.0
        if keep:
            for j in range(8):
                out[15 + j, i_log] = ss[_ROW + j]
            out[6, i_log] = ud
            out[7, i_log] = uq
        # plant step (PMSM.step, its common path)
        if pc[_DELAY] != 0.0:
            ud, ps[_PUD] = ps[_PUD], ud
            uq, ps[_PUQ] = ps[_PUQ], uq
        ud, uq = limit_voltage_kernel(ud, uq, pc[_ULIM], pc[_ULIM2])
        ps[_UD] = ud
        ps[_UQ] = uq
        tl = loads[k] * pc[_INV_J]
        i_d, i_q, w, th = etd2_kernel(tab, coef, (ps[_ID], ps[_IQ], ps[_W], ps[_TH]), ud * pc[_INV_LD],
                                      uq * pc[_INV_LQ], tl, 1.0, 1)
        ps[_ID] = i_d
        ps[_IQ] = i_q
        ps[_W] = w
        ps[_TH] = th
        thq, raw, spf = sense_kernel(th, ps[_THQ], pc[_RPC], pc[_RAW_GAIN], pc[_FA], pc[_FB], ps[_SPF])
        ps[_THQ] = thq
        ps[_RAW] = raw
        ps[_SPF] = spf
        ps[_IDM] = i_d
        ps[_IQM] = i_q


# ---------------------------------------------------------------------------------------------
# profiles


def profile_values(profile: Callable[[float], float], t_s: np.ndarray) -> np.ndarray:
    """``profile(t)`` for every entry of ``t_s``: the library's profiles vectorized with the
    arithmetic of their ``__call__`` (same values), any other callable called per entry.

    Parameters
    ----------
    profile : callable
        A profile (``Constant``, ``Step``, ``Ramp``, ``Piecewise``, ``Sum``) or any ``f(t_s)``.
    t_s : ndarray
        Times (s).

    Returns
    -------
    ndarray
        The values (float64).
    """
    cls = type(profile)
    if cls is Constant:
        return np.full(t_s.shape, float(profile.value))
    if cls is Step:
        return np.where(t_s >= profile.t0_s, float(profile.final), float(profile.initial))
    if cls is Ramp:
        p = profile
        mid = p.initial + (p.final - p.initial) * (t_s - p.t0_s) / (p.t1_s - p.t0_s)
        return np.where(t_s <= p.t0_s, float(p.initial), np.where(t_s >= p.t1_s, float(p.final), mid))
    if cls is Piecewise:
        idx = np.searchsorted(np.asarray(profile.times_s, dtype=float), t_s, side="right")
        table = np.array((profile.initial,) + tuple(profile.values), dtype=float)
        return table[idx]
    if cls is Sum:
        total = np.zeros(t_s.shape)
        for part in profile.parts:
            total = total + profile_values(part, t_s)
        return total
    return np.fromiter(map(profile, t_s.tolist()), dtype=float, count=t_s.size)


# ---------------------------------------------------------------------------------------------
# the Python side: eligibility, packing, the ticks that run in Python, the trace


def _columns() -> tuple[str, ...]:
    meas = tuple(f.name for f in fields(PMSMMeasurement) if f.name != "t_s")
    cmd = tuple("cmd_" + f.name for f in fields(VoltageCommand))
    return ("reference",) + meas + cmd + PMSM.LOG_FIELDS + SpeedServo.LOG_FIELDS


#: the trace columns, in the order of the Python engine
COLUMNS = _columns()
assert len(COLUMNS) == NCOL


def _plant_ok(plant: Any) -> bool:
    return (type(plant) is PMSM and plant._fast and plant._noise == 0.0
            and (not plant.computation_delay or type(plant._pending) is VoltageCommand))


def _servo_kind_ok(servo: Any) -> bool:
    """A SpeedServo with voltage output and a compiled ADRC."""
    if type(servo) is not SpeedServo or servo._ideal:
        return False
    sp = servo.speed_controller
    return type(sp) is ADRCController and sp._fast is not None


def _servo_ok(servo: Any) -> bool:
    """:func:`_servo_kind_ok` with no change pending."""
    return _servo_kind_ok(servo) and not servo._pending and servo.speed_controller._pending is None


def covers(plant: Any, controller: Any) -> bool:
    """Whether ``simulate`` hands the run to :func:`run_compiled` (the pair's kind; changes
    pending now run their first ticks in Python there).

    Parameters
    ----------
    plant, controller : objects handed to ``simulate``.

    Returns
    -------
    bool
    """
    return _plant_ok(plant) and _servo_kind_ok(controller)


def eligible(plant: Any, controller: Any) -> bool:
    """Whether :func:`run_compiled` covers this plant/controller pair (see the module docstring).

    Parameters
    ----------
    plant, controller : objects handed to ``simulate``.

    Returns
    -------
    bool
    """
    return _plant_ok(plant) and _servo_ok(controller)


class _Packed:
    """The objects' state and constants as the arrays of :func:`pmsm_servo_loop` (and back)."""

    def __init__(self, plant: Any, servo: Any) -> None:
        p, s = plant, servo
        pend = p._pending if p.computation_delay else None
        self.ps = np.array([p._id, p._iq, p._w, p._th, p._thq_prev, p._ud, p._uq, p._speed_raw, p._speed_f,
                            p._id_m, p._iq_m, pend.u_d_V if pend else 0.0, pend.u_q_V if pend else 0.0])
        self.pc = np.array([p._inv_ld, p._inv_lq, p._coef[8], p._ulim, p._ulim2, p._rad_per_count, p._raw_gain,
                            p._filt_a, p._filt_b, p._kt, p._krel, 1.0 if p.computation_delay else 0.0])
        self.tab, self.coef = p._etd[0], p._coef
        cc = s.current_controller
        self.ss = np.array((float(s._k), s._iq_ref) + tuple(s._row) + (cc._xd, cc._xq, cc.u_d_V, cc.u_q_V,
                                                                        1.0 if cc.saturated else 0.0))
        self.sc = np.array([float(s._div), s._k1, s._iq_scale, s._id_ref, s._we_per_rpm, cc._imax, cc._umax,
                            1.0 if s.log_estimates else 0.0])
        self.clc = cc._c
        sp = s.speed_controller
        self.abuf = sp._buf
        self.acc = np.empty(sp._K)
        self.est = sp._real.est

    def write_back(self, plant: Any, servo: Any, ticks: int) -> None:
        v = self.ps.tolist()
        p = plant
        (p._id, p._iq, p._w, p._th, p._thq_prev, p._ud, p._uq, p._speed_raw, p._speed_f,
         p._id_m, p._iq_m) = v[:11]
        if p.computation_delay:
            p._pending = VoltageCommand(v[_PUD], v[_PUQ])
        p._k += ticks
        st = self.ss.tolist()
        servo._k = int(st[_K])
        servo._iq_ref = st[_IQREF]
        servo._row = tuple(st[_ROW:_ROW + 8])
        if servo.log_estimates:
            servo._est = tuple(st[_ROW + 4:_ROW + 8])
        cc = servo.current_controller
        cc._xd, cc._xq, cc.u_d_V, cc.u_q_V = st[_XD], st[_XQ], st[_CUD], st[_CUQ]
        cc.saturated = st[_SAT] != 0.0


def _python_tick(plant: Any, servo: Any, k: int, r: float, keep: bool, out: np.ndarray, log_every: int) -> None:
    """Tick k with the Python objects (``_engine``'s per-tick order), its values into ``out`` if kept."""
    m = plant.measure()
    if keep:
        prow = plant.log_row()
        c = servo.step(m, r)
        out[:, k // log_every] = ((r, m.angle_rad, m.speed_rpm, m.speed_raw_rpm, m.i_d_A, m.i_q_A, c.u_d_V, c.u_q_V)
                               + tuple(prow) + tuple(servo.log_row()))
    else:
        c = servo.step(m, r)
    plant.step(c)


def run_compiled(plant: Any, servo: Any, ref: Callable[[float], float], n: int, k0: int,
                 sched: dict[int, list], apply: Callable[[int], None], log_every: int) -> dict[str, np.ndarray]:
    """The ``n`` ticks of ``_engine.simulate`` for an :func:`eligible` pair; returns the columns.

    Parameters
    ----------
    plant, servo : the PMSM and the SpeedServo (left in the state after the run, as the Python loop leaves them).
    ref : reference profile (r/min).
    n, k0 : number of ticks and the plant's tick at the start.
    sched, apply : change ticks (relative to the start) and the engine's function that applies them.
    log_every : keep every n-th tick.

    Returns
    -------
    dict
        Column name -> array (:data:`COLUMNS`).
    """
    ts = float(plant.ts_s)
    kk = k0 + np.arange(n, dtype=np.int64)
    refs = profile_values(ref, kk * ts)
    loads = np.zeros(n)
    lo, hi = servo._ref_min, servo._ref_max
    over = (refs > hi) | (refs < lo)
    out = np.empty((NCOL, (n + log_every - 1) // log_every))  # every kept tick writes every column
    change_ticks = sorted(sched)
    k = 0
    while k < n:
        if k in sched:
            apply(k)
        stop = next((c for c in change_ticks if c > k), n)
        # run in Python while something is pending or the pair is not covered (e.g. after a change)
        while k < stop and not (eligible(plant, servo) and not over[k:stop].any()):
            _python_tick(plant, servo, k, float(refs[k]), k % log_every == 0, out, log_every)
            k += 1
        if k < stop:
            # the load of the period after tick k (the plant's profile now): PMSM.step evaluates
            # it at (k_plant + 0.5) ts
            if plant._load_fn is not None:
                kp = plant._k + np.arange(stop - k, dtype=np.int64)
                loads[k:stop] = profile_values(plant._load_fn, (kp + 0.5) * ts)
            else:
                loads[k:stop] = plant._load_const
            pk = _Packed(plant, servo)
            pmsm_servo_loop(pk.ps, pk.pc, pk.tab, pk.coef, pk.ss, pk.sc, pk.clc, pk.abuf, pk.acc, pk.est, refs,
                            loads, k, stop, log_every, out)
            pk.write_back(plant, servo, stop - k)
            k = stop
    return dict(zip(COLUMNS, out))
