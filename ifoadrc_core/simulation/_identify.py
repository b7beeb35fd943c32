"""Identification of the speed-loop plant G(s) = N_r(s)/I_q*(s) from the simulator (`eq_45`).

The PMSM is driven by a multisine i_q*(t) = Σ_k A sin(k ω_0 t + φ_k) (Schroeder phases,
ω_0 = 2π/period), held at the speed-loop rate like the speed controller's output, either with an
ideal current loop (G_i = 1, the assumption of `eq_45`) or through the dq PI current loop. After
the transient has died out, one period of u = i_q* and y = n_r = K_1 n_f (the filtered speed
feedback) at the speed-loop samples gives the discrete response H(e^{jωT}) = Y/U at the excited
lines. The continuous model

    G(s) = b / (s² + a_1 s + a_0)

is fitted to H with the sampler's half-sample delay e^{-jωT/2} removed (the continuous `eq_45`
has no sampler) by Sanathanan-Koerner iterations (linear least squares in (b, a_1, a_0), weights
1/|D_prev(jω)|).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..controllers import CurrentController, CurrentLoopConfig
from ..controllers import check_rates
from ..plants import (MOTOR_60ST_M00630C, PMSM, RPM_PER_RAD_S, CurrentCommand, PMSMParams, SensorParams,
                      SpeedLoopScaling, VoltageCommand)

__all__ = ["PlantFit", "identify_speed_loop_plant", "fit_second_order"]


@dataclass(frozen=True)
class PlantFit:
    """Identified speed-loop plant.

    num, den : coefficient lists, highest power first (den monic).
    w_rad_s : excited frequencies; response : measured H (ZOH half-sample delay removed);
    model : fitted G(jω); fit_error : max |model/response - 1| over the lines.
    """

    num: list[float]
    den: list[float]
    w_rad_s: np.ndarray = field(repr=False)
    response: np.ndarray = field(repr=False)
    model: np.ndarray = field(repr=False)
    fit_error: float = 0.0

    def coefficient_errors(self, reference: tuple) -> dict[str, float]:
        """Relative error of each coefficient against a reference plant.

        Parameters
        ----------
        reference : (num, den)
            ``((b,), (1, a_1, a_0))``, e.g. ``presets.PAPER_SPEED_LOOP_PLANT`` (``eq_45``).

        Returns
        -------
        dict
            ``{"b": ..., "a1": ..., "a0": ...}``: fitted / reference - 1.
        """
        (b_ref,), (_, a1_ref, a0_ref) = reference
        return {"b": self.num[0] / b_ref - 1.0, "a1": self.den[1] / a1_ref - 1.0, "a0": self.den[2] / a0_ref - 1.0}


def fit_second_order(w_rad_s: np.ndarray, h: np.ndarray, iterations: int = 8) -> tuple[float, float, float]:
    """Fit ``b/(s^2 + a_1 s + a_0)`` to a frequency response (Sanathanan-Koerner iterations).

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    h : ndarray, complex
        Response h(jw) at ``w_rad_s``.
    iterations : int
        Reweighting iterations.

    Returns
    -------
    (b, a_1, a_0) : tuple of float
    """
    s = 1j * np.asarray(w_rad_s, dtype=float)
    h = np.asarray(h, dtype=complex)
    weight = np.ones_like(s.real)
    b = a1 = a0 = 0.0
    for _ in range(iterations):
        # b - h a0 - h s a1 = h s^2
        cols = np.stack([np.ones_like(h), -h * s, -h], axis=1) * weight[:, None]
        rhs = h * s * s * weight
        a_mat = np.concatenate([cols.real, cols.imag])
        y = np.concatenate([rhs.real, rhs.imag])
        (b, a1, a0), *_ = np.linalg.lstsq(a_mat, y, rcond=None)
        weight = 1.0 / np.abs(s * s + a1 * s + a0)
    return float(b), float(a1), float(a0)


def _lines(period_s: float, w_min: float, w_max: float, count: int) -> np.ndarray:
    w0 = 2.0 * math.pi / period_s
    k_lo = max(1, int(math.ceil(w_min / w0)))
    k_hi = max(k_lo, int(math.floor(w_max / w0)))
    ks = np.unique(np.round(np.geomspace(k_lo, k_hi, count)).astype(int))
    return ks


def identify_speed_loop_plant(
    motor: PMSMParams = MOTOR_60ST_M00630C,
    *,
    scaling: SpeedLoopScaling = SpeedLoopScaling(),
    ideal_current_loop: bool = True,
    current_loop: CurrentLoopConfig | None = None,
    computation_delay: bool = False,
    current_loop_rate_hz: float = 16000.0,
    speed_loop_rate_hz: float = 8000.0,
    iq_unit: str = "A",
    amplitude_A: float = 0.5,
    period_s: float = 1.0,
    settle_s: float = 0.5,
    w_band_rad_s: tuple[float, float] = (5.0, 1000.0),
    lines: int = 24,
) -> PlantFit:
    """Identify G(s) = N_r/I_q* of the simulated PMSM (see the module docstring).

    Parameters
    ----------
    motor : true motor; scaling : K_1, T_i (the speed filter); iq_unit : "A" or "pu" input.
    ideal_current_loop : impose i_q = i_q* (G_i = 1) or run the dq PI ``current_loop``
        (default ``CurrentLoopConfig.from_motor(motor)``).
    amplitude_A : peak of each multisine line (A); period_s : multisine period (lowest line
        2π/period_s); settle_s : discarded transient; w_band_rad_s, lines : excited band and
        number of log-spaced lines.
    current_loop_rate_hz, speed_loop_rate_hz : tick and speed-loop rates (Hz).
    computation_delay : one-sample inverter delay of the plant.

    Returns
    -------
    PlantFit
        Fitted num/den (highest power first), the measured and the fitted response.
    """
    div = check_rates(current_loop_rate_hz, speed_loop_rate_hz)
    ts = 1.0 / current_loop_rate_hz
    t_speed = div * ts
    plant = PMSM(motor, SensorParams(speed_filter_tc_s=scaling.speed_filter_tc_s), ts,
                 computation_delay=computation_delay)
    cc = None
    if not ideal_current_loop:
        cfg = current_loop or CurrentLoopConfig.from_motor(motor, ts_s=ts)
        cc = CurrentController(cfg)
    ks = _lines(period_s, *w_band_rad_s, lines)
    w0 = 2.0 * math.pi / period_s
    w = ks * w0
    nk = len(ks)
    phases = -math.pi * np.arange(1, nk + 1) * np.arange(nk) / nk  # Schroeder
    n_period = int(round(period_s / t_speed))
    n_settle = int(round(settle_s / t_speed))
    n_total = n_settle + n_period
    tj = np.arange(n_total) * t_speed
    u_seq = (amplitude_A * np.sin(np.outer(tj, w) + phases)).sum(axis=1)
    iq_scale = 1.0 if iq_unit == "A" else scaling.current_base_A
    u_list = (u_seq / iq_scale).tolist()
    k1 = scaling.k1
    pp_per_rpm = motor.pole_pairs / RPM_PER_RAD_S
    y = np.empty(n_total)
    for j in range(n_total):
        m = plant.measure()
        y[j] = k1 * m.speed_rpm
        iq_ref = u_list[j] * iq_scale
        for _ in range(div):
            if cc is None:
                plant.step(CurrentCommand(0.0, iq_ref))
            else:
                m = plant.measure()
                ud, uq = cc.step(0.0, iq_ref, m.i_d_A, m.i_q_A, pp_per_rpm * m.speed_raw_rpm)
                plant.step(VoltageCommand(ud, uq))
    # y[j] responds to u up to j-1: H(z) = Y/U with the sampler's delay
    seg = slice(n_settle, n_total)
    uf = np.fft.rfft(np.asarray(u_list)[seg])
    yf = np.fft.rfft(y[seg])
    hd = yf[ks] / uf[ks]
    resp = hd * np.exp(1j * w * t_speed / 2.0)
    b, a1, a0 = fit_second_order(w, resp)
    model = b / ((1j * w) ** 2 + a1 * 1j * w + a0)
    err = float(np.max(np.abs(model / resp - 1.0)))
    return PlantFit([b], [1.0, a1, a0], w, resp, model, err)
