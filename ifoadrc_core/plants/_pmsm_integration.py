"""Integrators of the PMSM state x = (i_d, i_q, ω_m, θ_m) over one step h (see ``_pmsm``).

Coefficients ``coef = (R/L_d, p L_q/L_d, R/L_q, p L_d/L_q, p ψ_f/L_q, 1.5 p ψ_f/J,
1.5 p (L_d - L_q)/J, B/J, 1/J)``; inputs a = u_d/L_d, c = u_q/L_q, tl = (T_L + friction)/J;
``free`` = 0 holds ω (locked or sticking rotor).

* :func:`etd_tables` / :func:`etd2_advance`: exact discretization of the linear part
  x' = A x + B u (R, back-EMF ψ_f ω_e, torque, B, θ' = ω) and the second-order exponential
  Runge-Kutta scheme of Cox & Matthews (ETD2RK) for the bilinear rest
  N = (p L_q ω i_q / L_d, -p L_d ω i_d / L_q, 1.5 p (L_d - L_q) i_d i_q / J).
* :func:`rk4_advance`: classic RK4 on the full nonlinear model.
* :func:`limit_voltage` (the inverter's circle |u_dq| <= U_dc/√3) and :func:`sense` (encoder,
  speed from the angle difference, speed filter) of one tick.

Each is a plain function that ``PMSM`` calls in the interpreter; ``*_kernel`` is the same source
compiled with numba (``_jit``) for the compiled closed loop (``simulation/_compiled_engine``), so
both paths do the same operations in the same order (same bits).
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import jit

__all__ = ["etd_tables", "etd2_advance", "rk4_advance", "expm_taylor", "limit_voltage", "sense",
           "etd2_kernel", "limit_voltage_kernel", "sense_kernel"]


def expm_taylor(m):
    """e^M by scaling and squaring with a degree-18 Taylor polynomial (scaled norm <= 0.5:
    truncation < 1e-22 relative). For the small, well-scaled matrices here it agrees with
    ``scipy.linalg.expm`` to rounding and is much cheaper to call per motor build.

    Parameters
    ----------
    m : ndarray, shape (k, k)
        The matrix.

    Returns
    -------
    ndarray, shape (k, k)
        e^M.
    """
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    a = m / (2.0 ** s)
    term = np.eye(m.shape[0])
    e = term.copy()
    for k in range(1, 19):
        term = term @ a / k
        e = e + term
    for _ in range(s):
        e = e @ e
    return e


def etd_tables(coef: tuple[float, ...], h: float, free: float) -> tuple[float, ...]:
    """Entries of Φ = e^{Ah}, Γ1 = ∫_0^h e^{As} ds and Γ2 = (1/h)∫_0^h e^{As}(h - s) ds that the
    step uses: (Φ, Γ1, Γ2) of the i_d row, then for each of Φ, Γ1, Γ2 the (i_q, ω, θ) rows
    against the (i_q, ω) columns. One 12x12 matrix exponential (:func:`expm_taylor`).

    Parameters
    ----------
    coef : tuple of float
        Model coefficients (see the module docstring).
    h : float
        Step (s).
    free : float
        1 (free rotor) or 0 (speed held).

    Returns
    -------
    tuple of float
        The table entries ``etd2_advance`` reads.
    """
    rd, _, rq, _, ce, kt, _, bj, _ = coef
    a = np.zeros((4, 4))
    a[0, 0] = -rd
    a[1, 1], a[1, 2] = -rq, -ce
    a[2, 1], a[2, 2] = kt * free, -bj * free
    a[3, 2] = 1.0
    m = np.zeros((12, 12))
    m[0:4, 0:4] = a
    m[0:4, 4:8] = np.eye(4)
    m[4:8, 8:12] = np.eye(4)
    e = expm_taylor(m * h)
    phi, g1, g2 = e[0:4, 0:4], e[0:4, 4:8], e[0:4, 8:12] / h
    out = [phi[0, 0], g1[0, 0], g2[0, 0]]
    for mat in (phi, g1, g2):
        out += [mat[1, 1], mat[1, 2], mat[2, 1], mat[2, 2], mat[3, 1], mat[3, 2]]
    return tuple(float(v) for v in out)


def etd2_advance(tab: tuple[float, ...], coef: tuple[float, ...], x: tuple[float, float, float, float],
                 a: float, c: float, tl: float, free: float, substeps: int) -> tuple[float, float, float, float]:
    """ETD2RK steps: predictor with N held, corrector with N varying linearly over the step.

    Parameters
    ----------
    tab : tuple of float
        ``etd_tables`` of the step.
    coef : tuple of float
        Model coefficients.
    x : tuple of float
        State (i_d, i_q, ω_m, θ_m).
    a : float
        u_d / L_d.
    c : float
        u_q / L_q.
    tl : float
        (T_L + friction) / J.
    free : float
        1 (free rotor) or 0 (speed held).
    substeps : int
        Steps per call.

    Returns
    -------
    tuple of float
        The new state (i_d, i_q, ω_m, θ_m).
    """
    cdq, cqd, krel = coef[1], coef[3], coef[6]
    (pdd, gdd, hdd, pqq, pqw, pwq, pww, ptq, ptw, gqq, gqw, gwq, gww, gtq, gtw,
     hqq, hqw, hwq, hww, htq, htw) = tab
    i_d, i_q, w, th = x
    for _ in range(substeps):
        n_d = cdq * w * i_q
        n_q = -cqd * w * i_d
        n_w = free * (krel * i_d * i_q - tl)
        vd = a + n_d
        vq = c + n_q
        d1 = pdd * i_d + gdd * vd
        q1 = pqq * i_q + pqw * w + gqq * vq + gqw * n_w
        w1 = pwq * i_q + pww * w + gwq * vq + gww * n_w
        t1 = th + ptq * i_q + ptw * w + gtq * vq + gtw * n_w
        dn_d = cdq * w1 * q1 - n_d
        dn_q = -cqd * w1 * d1 - n_q
        dn_w = free * krel * (d1 * q1 - i_d * i_q)
        i_d = d1 + hdd * dn_d
        i_q = q1 + hqq * dn_q + hqw * dn_w
        w = w1 + hwq * dn_q + hww * dn_w
        th = t1 + htq * dn_q + htw * dn_w
    return i_d, i_q, w, th


def rk4_advance(coef: tuple[float, ...], x: tuple[float, float, float, float], a: float, c: float, tl: float,
                free: float, h: float, substeps: int) -> tuple[float, float, float, float]:
    """Classic RK4 steps of size h on the nonlinear dq model.

    Parameters
    ----------
    coef : tuple of float
        Model coefficients.
    x : tuple of float
        State (i_d, i_q, ω_m, θ_m).
    a : float
        u_d / L_d.
    c : float
        u_q / L_q.
    tl : float
        (T_L + friction) / J.
    free : float
        1 (free rotor) or 0 (speed held).
    h : float
        Step (s).
    substeps : int
        Steps per call.

    Returns
    -------
    tuple of float
        The new state (i_d, i_q, ω_m, θ_m).
    """
    rd, cdq, rq, cqd, ce, kt, krel, bj, _ = coef
    h2, h6 = 0.5 * h, h / 6.0
    i_d, i_q, w, th = x

    def f(d: float, q: float, w: float) -> tuple[float, float, float]:
        return (a - rd * d + cdq * w * q,
                c - rq * q - cqd * w * d - ce * w,
                free * (kt * q + krel * d * q - bj * w - tl))

    for _ in range(substeps):
        k1 = f(i_d, i_q, w)
        k2 = f(i_d + h2 * k1[0], i_q + h2 * k1[1], w + h2 * k1[2])
        k3 = f(i_d + h2 * k2[0], i_q + h2 * k2[1], w + h2 * k2[2])
        k4 = f(i_d + h * k3[0], i_q + h * k3[1], w + h * k3[2])
        th += h6 * (6.0 * w + h * (k1[2] + k2[2] + k3[2]))  # θ' = ω along the RK4 stages of ω
        i_d += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        i_q += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        w += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
    return i_d, i_q, w, th


def limit_voltage(ud: float, uq: float, ulim: float, ulim2: float) -> tuple[float, float]:
    """The applied voltage: the command projected radially onto |u_dq| <= ``ulim`` (``ulim2`` = ulim²).

    Parameters
    ----------
    ud, uq : float
        Commanded dq voltage (V).
    ulim, ulim2 : float
        U_dc/√3 (V) and its square.

    Returns
    -------
    tuple of float
        The applied (u_d, u_q) (V).
    """
    m2 = ud * ud + uq * uq
    if m2 > ulim2:
        g = ulim / math.sqrt(m2)
        ud *= g
        uq *= g
    return ud, uq


def sense(th: float, thq_prev: float, rad_per_count: float, raw_gain: float, filt_a: float, filt_b: float,
          speed_f: float) -> tuple[float, float, float]:
    """Sensors at a tick: encoder angle quantized to ``rad_per_count`` (0: ideal), raw speed
    ``(θ_q - θ_q,prev) · raw_gain`` (r/min) and the filter y = a y_prev + b x (`figure_21`).

    Parameters
    ----------
    th, thq_prev : float
        True angle now and the quantized angle of the previous tick (rad).
    rad_per_count : float
        Encoder resolution (rad), 0 for an ideal encoder.
    raw_gain : float
        RPM_PER_RAD_S / ts.
    filt_a, filt_b : float
        Filter coefficients (a = exp(-ts/T_i), b = 1 - a).
    speed_f : float
        Filtered speed of the previous tick (r/min).

    Returns
    -------
    tuple of float
        (θ_q, raw speed, filtered speed).
    """
    if rad_per_count > 0.0:
        th = math.floor(th / rad_per_count) * rad_per_count
    raw = (th - thq_prev) * raw_gain
    return th, raw, filt_a * speed_f + filt_b * raw


#: the compiled forms (same sources) for the compiled closed loop
etd2_kernel = jit(etd2_advance)
limit_voltage_kernel = jit(limit_voltage)
sense_kernel = jit(sense)
