"""Margins of an :class:`ADRCLoop` and the fair PD design of IO-ADRC (Section V)."""
from __future__ import annotations

import math

from ._loop import ADRCLoop, open_loop
from ._margins import FairPD, Margins, fair_pd, margin


def loop_margins(loop: ADRCLoop, *, at: str = "u0", operator=None, plant_ts_s: float | None = None,
                 w_min_rad_s: float = 1e-2, w_max_rad_s: float | None = None) -> Margins:
    """Gain/phase margins of ``loop`` broken at ``at`` (``"u0"``: the paper's ``G_ifo``, ``G_io``;
    ``"u"``: the plant input). ``operator``/``plant_ts_s`` as in :func:`open_loop`; the search
    stops below Nyquist when the plant is discrete (default ``w_max`` 1e5 rad/s continuous).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    at : {"u0", "u"}
        Where the loop is broken.
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_ts_s : float, optional
        Use the ZOH plant with this sample time (s).
    w_min_rad_s : float
        Lower end of the search (rad/s).
    w_max_rad_s : float, optional
        Upper end of the search (rad/s).

    Returns
    -------
    Margins
    """
    if w_max_rad_s is None:
        w_max_rad_s = 1e5 if plant_ts_s is None and operator is None else 0.999 * math.pi / (
            plant_ts_s if plant_ts_s is not None else operator.ts_s)
    return margin(lambda w: open_loop(loop, w, at=at, operator=operator, plant_ts_s=plant_ts_s),
                  w_min_rad_s, w_max_rad_s)


def fair_pd_for(io_loop: ADRCLoop, omega_c_rad_s: float, phase_margin_deg: float, *, operator=None,
                plant_ts_s: float | None = None) -> FairPD:
    """``C_pd = K_ip (1 + K_id s)`` giving ``io_loop`` (its kp/kd are ignored) the gain crossover
    ``omega_c`` and phase margin ``phase_margin_deg`` at u0 (``G_io = C_pd P_io Z_1/Y``).

    The derivative acts on z_1 (``io_loop.derivative = "z1"``, the paper's ``C_pd(s) Z_1``) or on
    the observer's ``z_2`` (``"observer"``).

    Parameters
    ----------
    io_loop : ADRCLoop
        The IO-ADRC loop (its kp/kd are ignored).
    omega_c_rad_s : float
        Gain crossover (rad/s).
    phase_margin_deg : float
        Phase margin (deg).
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_ts_s : float, optional
        Use the ZOH plant with this sample time (s).

    Returns
    -------
    FairPD
        K_ip, K_id and the margins reached.
    """
    if io_loop.kind != "io":
        raise ValueError(f"kind={io_loop.kind!r} is not allowed: the fair PD is designed for IO-ADRC")
    p_only = io_loop.with_gains(kp=1.0, kd=())
    d_only = io_loop.with_gains(kp=0.0, kd=(1.0,))
    kw = dict(at="u0", operator=operator, plant_ts_s=plant_ts_s)
    return fair_pd(lambda w: open_loop(p_only, w, **kw), lambda w: open_loop(d_only, w, **kw),
                   omega_c_rad_s, phase_margin_deg)
