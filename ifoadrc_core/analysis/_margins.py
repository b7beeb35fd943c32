"""Gain/phase margins of a loop gain given as a frequency-response function, and the fair PD.

Words as in python-control: ``margin(sys) -> (gm, pm, wcg, wcp)`` is here :func:`margin`,
returning :class:`Margins` with ``gain_margin`` (gm), ``phase_margin_deg`` (pm),
``omega_pc_rad_s`` (wcg, the phase crossover where gm is read) and ``omega_c_rad_s`` (wcp,
the gain crossover where pm is read).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq

FRD = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop gain ``L(jw)`` (negative feedback, ``1 + L = 0``).

    gain_margin: ``1/|L|`` at the phase crossover with the smallest margin (inf if none);
    phase_margin_deg: ``180 + arg L`` at the gain crossover with the smallest margin;
    omega_pc_rad_s, omega_c_rad_s: those crossover frequencies (nan if none);
    gain_crossovers_rad_s, phase_margins_deg: every gain crossover found and its margin;
    phase_crossovers_rad_s, gain_margins: every phase crossover and its ``1/|L|`` (a stable loop
    tolerates loop-gain factors in (gain_margin_lower, gain_margin_upper) when it is
    stable at factor 1 and the crossovers are simple).
    """

    gain_margin: float
    phase_margin_deg: float
    omega_pc_rad_s: float
    omega_c_rad_s: float
    gain_crossovers_rad_s: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    phase_crossovers_rad_s: tuple[float, ...] = ()
    gain_margins: tuple[float, ...] = ()

    @property
    def gain_margin_upper(self) -> float:
        """Smallest gain margin > 1 (the factor the loop gain may grow by; inf if none)."""
        up = [g for g in self.gain_margins if g > 1.0]
        return min(up) if up else math.inf

    @property
    def gain_margin_lower(self) -> float:
        """Largest gain margin < 1 (the factor the loop gain may shrink to; 0 if none)."""
        lo = [g for g in self.gain_margins if g < 1.0]
        return max(lo) if lo else 0.0

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(gm, pm, wcg, wcp)`` in python-control's order.

        Returns
        -------
        (gm, pm, wcg, wcp) : tuple of float
        """
        return self.gain_margin, self.phase_margin_deg, self.omega_pc_rad_s, self.omega_c_rad_s


def _wrap_deg(x: float) -> float:
    """Into [-180, 180)."""
    return (x + 180.0) % 360.0 - 180.0


def margin(loop_gain: FRD, w_min_rad_s: float = 1e-2, w_max_rad_s: float = 1e5,
           points: int = 4000) -> Margins:
    """Margins of ``loop_gain(w) -> L(jw)`` searched on ``[w_min, w_max]`` (log grid, refined by
    Brent's method to ~1e-12 relative). The phase is unwrapped along the grid from ``w_min``.

    Parameters
    ----------
    loop_gain : callable
        ``L(w) -> complex ndarray``, the loop gain at ``jw``.
    w_min_rad_s : float
        Lower end of the search (rad/s).
    w_max_rad_s : float
        Upper end of the search (rad/s).
    points : int
        Points of the logarithmic search grid.

    Returns
    -------
    Margins
        Gain margins, phase margin (deg) and the crossover frequencies (rad/s).
    """
    if not (0 < w_min_rad_s < w_max_rad_s):
        raise ValueError(f"w_min_rad_s={w_min_rad_s!r}, w_max_rad_s={w_max_rad_s!r}: need 0 < w_min < w_max")
    w = np.geomspace(w_min_rad_s, w_max_rad_s, points)
    L = np.asarray(loop_gain(w), dtype=complex)
    logmag = np.log(np.abs(L))
    phase = np.unwrap(np.angle(L))

    def mag_at(x: float) -> float:
        return float(np.log(np.abs(loop_gain(np.array([x]))[0])))

    def phase_at(x: float, near: float) -> float:
        p = float(np.angle(loop_gain(np.array([x]))[0]))
        return p + 2 * np.pi * round((near - p) / (2 * np.pi))

    crossings, pms = [], []
    for i in np.nonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:]))[0]:
        wc = brentq(mag_at, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-14)
        ph = phase_at(wc, 0.5 * (phase[i] + phase[i + 1]))
        crossings.append(float(wc))
        pms.append(_wrap_deg(180.0 + math.degrees(ph)))
    if crossings:
        j = int(np.argmin(np.abs(pms)))
        pm, wcp = pms[j], crossings[j]
    else:
        pm, wcp = math.inf, math.nan
    # phase crossovers: unwrapped phase through -180 deg + k 360
    gms, wpcs = [], []
    shifted = (phase + np.pi) / (2 * np.pi)  # integer when arg L = -180 deg (mod 360)
    k = np.floor(shifted)
    for i in np.nonzero(k[:-1] != k[1:])[0]:
        level = max(k[i], k[i + 1]) * 2 * np.pi - np.pi

        def ph_err(x: float, level=level, near=0.5 * (phase[i] + phase[i + 1])) -> float:
            return phase_at(x, near) - level

        try:
            wpc = brentq(ph_err, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-14)
        except ValueError:
            continue
        gms.append(1.0 / float(np.abs(loop_gain(np.array([wpc]))[0])))
        wpcs.append(float(wpc))
    if gms:
        j = int(np.argmin(np.abs(np.log(gms))))
        gm, wcg = gms[j], wpcs[j]
    else:
        gm, wcg = math.inf, math.nan
    return Margins(gm, pm, wcg, wcp, tuple(crossings), tuple(pms), tuple(wpcs), tuple(gms))


@dataclass(frozen=True)
class FairPD:
    """``C_pd(s) = K_ip (1 + K_id s)`` placing the IO loop's gain crossover at ``omega_c_rad_s``
    with phase margin ``phase_margin_deg`` (Section V, 'fair comparison')."""

    kip: float
    kid_s: float
    omega_c_rad_s: float
    phase_margin_deg: float

    @property
    def kd(self) -> float:
        """The derivative gain ``K_ip K_id`` of ``u0 = kp e + kd e'``."""
        return self.kip * self.kid_s


def fair_pd(f_p: FRD, f_d: FRD, omega_c_rad_s: float, phase_margin_deg: float) -> FairPD:
    """Solve ``K_ip F_p(jw_c) + K_ip K_id F_d(jw_c) = -exp(j phi_m)`` for real ``K_ip, K_id``.

    ``F_p`` is the loop gain per unit proportional gain (``P_io Z_1/Y``) and ``F_d`` per unit
    derivative gain (``s P_io Z_1/Y`` for a derivative of z_1, ``Z_2/U_0`` for the observer's
    derivative), so ``|L(jw_c)| = 1`` and ``180 + arg L(jw_c) = phi_m``: two real equations in two
    real unknowns. Raises ValueError when the solution is not a PD with ``K_ip > 0``.

    Parameters
    ----------
    f_p : callable
        Loop gain per unit proportional gain, ``F_p(w)``.
    f_d : callable
        Loop gain per unit derivative gain, ``F_d(w)``.
    omega_c_rad_s : float
        Gain crossover (rad/s).
    phase_margin_deg : float
        Phase margin (deg).

    Returns
    -------
    FairPD
    """
    w = np.array([omega_c_rad_s], dtype=float)
    fp, fd = complex(f_p(w)[0]), complex(f_d(w)[0])
    target = -np.exp(1j * math.radians(phase_margin_deg))
    mat = np.array([[fp.real, fd.real], [fp.imag, fd.imag]])
    kp, kd = np.linalg.solve(mat, [target.real, target.imag])
    if not kp > 0:
        raise ValueError(f"no PD with K_ip > 0 gives omega_c={omega_c_rad_s} rad/s, pm={phase_margin_deg} deg: K_ip={kp:g}")
    return FairPD(float(kp), float(kd / kp), float(omega_c_rad_s), float(phase_margin_deg))
