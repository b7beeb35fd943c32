"""dq current loop of the PMSM servo (the block G_i(s) of `figure_21`(a)), 16 kHz.

Continuous-time law per axis (x = d, q), with decoupling feed-forward:

    u_d = k_pd (i_d* - i_d) + (k_id/s)(i_d* - i_d) - ω_e L_q i_q
    u_q = k_pq (i_q* - i_q) + (k_iq/s)(i_q* - i_q) + ω_e (L_d i_d + ψ_f)

Tuning (internal-model / pole-zero cancellation): k_px = α L_x, k_ix = α R_s, so that with exact
decoupling i_x/i_x* = α/(s + α): G_i(s) ≈ 1 well below the bandwidth α (default 5000 rad/s,
about 8x the observer bandwidth ω_o = 700 rad/s and 100x the speed-loop crossover).

Discrete form (period ts, forward-Euler integrator, output/update split as in motulator):

    e = i* - i;  u = k_p e + x + u_ff;  u_lim = sat(u);
    x <- x + ts k_i e   unless u_lim != u and e (u - u_lim) > 0

Anti-windup by conditional integration: an axis whose voltage is limited stops integrating the
error that pushes it further into the limit, so its integrator keeps the voltage it needed
before the limit and the loop recovers at once when the limit releases. Voltage limit: the
circle |u_dq| <= U_dc/√3 with d-axis priority (u_d is kept, u_q takes what is left). Current
limit: |i_dq*| <= I_max with d-axis priority (i_d* = 0 by default).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.optimize import brentq

from .._jit import jit
from ..plants import PMSMParams

__all__ = ["CurrentLoopConfig", "CurrentController", "current_loop_response", "current_loop_bandwidth", "dq_pi",
           "dq_pi_kernel"]


def _pos(name: str, value: object, what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name}={value!r} is out of range: {what} must be a finite number > 0")


@dataclass(frozen=True)
class CurrentLoopConfig:
    """Current-loop configuration (nominal motor model used for tuning and decoupling).

    Parameters
    ----------
    rs_ohm, ld_H, lq_H, psi_f_Wb, pole_pairs : nominal motor model (see ``PMSMParams``).
    voltage_limit_V : largest |u_dq| (V), normally U_dc/√3.
    current_limit_A : largest |i_dq*| (A).
    ts_s : period (s), default 62.5 µs.
    bandwidth_rad_s : α of the tuning rule, 0 < α·ts < 1.
    decoupling : add the feed-forward -ω_e L_q i_q, ω_e (L_d i_d + ψ_f).
    kp_d_V_per_A, ki_d_V_per_A_s, kp_q_V_per_A, ki_q_V_per_A_s : explicit gains (override α).
    """

    rs_ohm: float
    ld_H: float
    lq_H: float
    psi_f_Wb: float
    pole_pairs: int
    voltage_limit_V: float
    current_limit_A: float
    ts_s: float = 62.5e-6
    bandwidth_rad_s: float = 5000.0
    decoupling: bool = True
    kp_d_V_per_A: float | None = None
    ki_d_V_per_A_s: float | None = None
    kp_q_V_per_A: float | None = None
    ki_q_V_per_A_s: float | None = None

    def __post_init__(self) -> None:
        _pos("rs_ohm", self.rs_ohm, "the nominal resistance R_s (ohm)")
        _pos("ld_H", self.ld_H, "the nominal L_d (H)")
        _pos("lq_H", self.lq_H, "the nominal L_q (H)")
        _pos("psi_f_Wb", self.psi_f_Wb, "the nominal flux linkage (Wb)")
        if isinstance(self.pole_pairs, bool) or not isinstance(self.pole_pairs, int) or self.pole_pairs < 1:
            raise ValueError(f"pole_pairs={self.pole_pairs!r} is out of range: it must be an integer >= 1")
        _pos("voltage_limit_V", self.voltage_limit_V, "the voltage limit (V)")
        _pos("current_limit_A", self.current_limit_A, "the current limit (A)")
        _pos("ts_s", self.ts_s, "the current-loop period (s)")
        _pos("bandwidth_rad_s", self.bandwidth_rad_s, "the current-loop bandwidth (rad/s)")
        if self.bandwidth_rad_s * self.ts_s >= 1.0:
            raise ValueError(f"bandwidth_rad_s={self.bandwidth_rad_s!r} is out of range: the discrete PI needs "
                             f"0 < bandwidth_rad_s < 1/ts_s = {1.0 / self.ts_s:g} rad/s")
        for name in ("kp_d_V_per_A", "ki_d_V_per_A_s", "kp_q_V_per_A", "ki_q_V_per_A_s"):
            value = getattr(self, name)
            if value is not None:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                        or value < 0:
                    raise ValueError(f"{name}={value!r} is out of range: a current-loop gain must be a finite number >= 0")

    @classmethod
    def from_motor(cls, motor: PMSMParams, **options: object) -> "CurrentLoopConfig":
        """Tune for ``motor`` (nominal values; limits U_dc/√3 and ``motor.current_limit_A``).

        Parameters
        ----------
        motor : PMSMParams
            Nominal motor.
        **options
            Further ``CurrentLoopConfig`` fields (``ts_s``, ``bandwidth_rad_s``, ...).

        Returns
        -------
        CurrentLoopConfig
        """
        base = dict(rs_ohm=motor.rs_ohm, ld_H=motor.ld_H, lq_H=motor.lq_H, psi_f_Wb=motor.psi_f_Wb,
                    pole_pairs=motor.pole_pairs, voltage_limit_V=motor.voltage_limit_V,
                    current_limit_A=motor.current_limit_A)
        base.update(options)
        return cls(**base)  # type: ignore[arg-type]

    @property
    def gains(self) -> tuple[float, float, float, float]:
        """(k_pd, k_id, k_pq, k_iq) in V/A and V/(A·s)."""
        a = self.bandwidth_rad_s
        kpd = self.kp_d_V_per_A if self.kp_d_V_per_A is not None else a * self.ld_H
        kid = self.ki_d_V_per_A_s if self.ki_d_V_per_A_s is not None else a * self.rs_ohm
        kpq = self.kp_q_V_per_A if self.kp_q_V_per_A is not None else a * self.lq_H
        kiq = self.ki_q_V_per_A_s if self.ki_q_V_per_A_s is not None else a * self.rs_ohm
        return kpd, kid, kpq, kiq


class CurrentController:
    """Sample-by-sample dq PI current controller (see the module docstring for the law)."""

    def __init__(self, config: CurrentLoopConfig) -> None:
        self.config = config
        self._build()
        self.reset()

    def _build(self) -> None:
        c = self.config
        kpd, kid, kpq, kiq = c.gains
        ff = (c.lq_H, c.ld_H, c.psi_f_Wb) if c.decoupling else (0.0, 0.0, 0.0)
        self._c = (kpd, kid * c.ts_s, kpq, kiq * c.ts_s) + ff + (c.voltage_limit_V ** 2,)
        self._umax = c.voltage_limit_V
        self._imax = c.current_limit_A

    def reset(self) -> None:
        """Zero integrators."""
        self._xd = 0.0
        self._xq = 0.0
        self.u_d_V = 0.0
        self.u_q_V = 0.0
        self.saturated = False

    def reconfigure(self, **changes: object) -> None:
        """Change ``CurrentLoopConfig`` fields; the integrators are kept (bumpless for the
        integral part; a proportional-gain change changes u by Δk_p·e)."""
        names = {f.name for f in fields(CurrentLoopConfig)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"unknown current-loop parameter(s) {unknown}: allowed are {sorted(names)}")
        self.config = replace(self.config, **changes)  # type: ignore[arg-type]
        self._build()

    def step(self, i_d_ref: float, i_q_ref: float, i_d: float, i_q: float, omega_e: float) -> tuple[float, float]:
        """One period of the dq PI with decoupling and voltage limit.

        Parameters
        ----------
        i_d_ref, i_q_ref : float
            Current references (A).
        i_d, i_q : float
            Measured dq currents (A).
        omega_e : float
            Electrical speed ω_e (rad/s).

        Returns
        -------
        (u_d, u_q) : tuple of float
            The limited dq voltage (V).
        """
        ud, uq, self._xd, self._xq, self.saturated = dq_pi(self._c, self._imax, self._umax, self._xd, self._xq,
                                                            i_d_ref, i_q_ref, i_d, i_q, omega_e)
        self.u_d_V = ud
        self.u_q_V = uq
        return ud, uq


def dq_pi(c: tuple[float, ...], imax: float, umax: float, xd: float, xq: float, i_d_ref: float, i_q_ref: float,
          i_d: float, i_q: float, omega_e: float) -> tuple[float, float, float, float, bool]:
    """One period of the dq PI (module docstring): current limit, PI with decoupling, voltage
    limit with d-axis priority, conditional integration.

    A plain function: :class:`CurrentController` calls it in the interpreter, ``dq_pi_kernel`` is
    the same source compiled for the compiled closed loop (same operations, same bits).

    Parameters
    ----------
    c : tuple of float
        (k_pd, k_id ts, k_pq, k_iq ts, L_q, L_d, ψ_f, U_max²) (feed-forward terms 0 without decoupling).
    imax, umax : float
        Current limit (A) and voltage limit (V).
    xd, xq : float
        Integrator states (V).
    i_d_ref, i_q_ref, i_d, i_q, omega_e : float
        References and measured currents (A), electrical speed (rad/s).

    Returns
    -------
    tuple
        (u_d, u_q, x_d, x_q, saturated): the limited voltage (V), the new integrators and
        whether the voltage limit acted.
    """
    if i_d_ref or i_q_ref > imax or i_q_ref < -imax:
        i_d_ref = imax if i_d_ref > imax else (-imax if i_d_ref < -imax else i_d_ref)
        iq_max = math.sqrt(imax * imax - i_d_ref * i_d_ref)
        i_q_ref = iq_max if i_q_ref > iq_max else (-iq_max if i_q_ref < -iq_max else i_q_ref)
    kpd, kid, kpq, kiq, lq, ld, psi, umax2 = c
    ed = i_d_ref - i_d
    eq = i_q_ref - i_q
    ud = kpd * ed + xd - omega_e * lq * i_q
    uq = kpq * eq + xq + omega_e * (ld * i_d + psi)
    if ud * ud + uq * uq <= umax2:  # inside the voltage circle: plain PI update
        return ud, uq, xd + kid * ed, xq + kiq * eq, False
    udl = umax if ud > umax else (-umax if ud < -umax else ud)
    uq_max = math.sqrt(max(umax * umax - udl * udl, 0.0))
    uql = uq_max if uq > uq_max else (-uq_max if uq < -uq_max else uq)
    if udl == ud or ed * (ud - udl) < 0.0:
        xd += kid * ed
    if uql == uq or eq * (uq - uql) < 0.0:
        xq += kiq * eq
    return udl, uql, xd, xq, True


#: :func:`dq_pi` compiled (numba) for the compiled closed loop
dq_pi_kernel = jit(dq_pi)


def current_loop_response(
    config: CurrentLoopConfig,
    w_rad_s: np.ndarray | float,
    plant: PMSMParams | None = None,
    *,
    axis: str = "q",
    computation_delay: bool = False,
) -> np.ndarray:
    """Closed-loop response i_x/i_x* of the *discrete* loop at z = exp(jw ts).

        T(z) = C(z) G(z) z^-d / (1 + C(z) G(z) z^-d),  C(z) = k_p + k_i ts/(z - 1),
        G(z) = (1 - a)/R / (z - a),  a = exp(-R ts/L)       (ZOH-exact R-L axis, decoupled)

    ``plant`` gives the true R, L (default: the nominal values of ``config``); d = 1 with the
    one-sample computation delay. Exact decoupling is assumed (the locked rotor is exact).

    Parameters
    ----------
    config : CurrentLoopConfig
        The PI (gains, ts).
    w_rad_s : float or ndarray
        Frequencies (rad/s).
    plant : PMSMParams, optional
        True R, L.
    axis : {"d", "q"}
        The axis.
    computation_delay : bool
        One-sample delay (d = 1).

    Returns
    -------
    ndarray, complex
        T at ``w_rad_s``.
    """
    if axis not in ("d", "q"):
        raise ValueError(f"axis={axis!r} is not allowed: choose 'd' or 'q'")
    kpd, kid, kpq, kiq = config.gains
    kp, ki = (kpd, kid) if axis == "d" else (kpq, kiq)
    src = plant if plant is not None else config
    r = src.rs_ohm
    ll = src.ld_H if axis == "d" else src.lq_H
    ts = config.ts_s
    a = math.exp(-r * ts / ll)
    z = np.exp(1j * np.atleast_1d(np.asarray(w_rad_s, dtype=float)) * ts)
    c = kp + ki * ts / (z - 1.0)
    g = (1.0 - a) / r / (z - a)
    loop = c * g * (1.0 / z if computation_delay else 1.0)
    return loop / (1.0 + loop)


def current_loop_bandwidth(config: CurrentLoopConfig, plant: PMSMParams | None = None, *,
                           axis: str = "q", computation_delay: bool = False) -> float:
    """-3 dB bandwidth of :func:`current_loop_response` (first crossing of 1/√2).

    Parameters
    ----------
    config, plant, axis, computation_delay
        As in :func:`current_loop_response`.

    Returns
    -------
    float
        Bandwidth (rad/s).
    """
    def f(w: float) -> float:
        g = current_loop_response(config, w, plant, axis=axis, computation_delay=computation_delay)[0]
        return abs(g) - 2 ** -0.5

    grid = np.geomspace(1.0, math.pi / config.ts_s, 2000)
    vals = np.abs(current_loop_response(config, grid, plant, axis=axis, computation_delay=computation_delay)) - 2 ** -0.5
    idx = np.nonzero(vals < 0)[0]
    if idx.size == 0:
        return float(math.pi / config.ts_s)
    i = int(idx[0])
    if i == 0:
        return float(grid[0])
    return float(brentq(f, grid[i - 1], grid[i]))
