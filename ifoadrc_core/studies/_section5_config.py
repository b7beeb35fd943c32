"""Configuration and constants of the Section V study (``ifoadrc study section5``)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .. import analysis as A
from ..controllers import ADRCConfig, pd_gains
from ..observers import ESOConfig
from ..plants import LTIPlantParams
from ..presets import SECTION5_DESIGN
from ..validation import ALGORITHMS
from ._common import finite
#: Numbers printed in the paper (Section V).
PAPER = SECTION5_DESIGN
#: Swept values of the MSE figures (the paper's are in the images only).
SWEEPS = {
    "figure_5_2": ("a_o", (5.0, 10.0, 26.08, 50.0, 100.0), {"omega_o": 2000.0, "gamma": 0.75}),
    "figure_5_3": ("omega_o", (300.0, 700.0, 1000.0, 2000.0, 5000.0), {"a_o": 10.0, "gamma": 0.75}),
    "figure_5_5": ("gamma", (0.7, 0.75, 0.8, 0.9, 0.95), {"a_o": 10.0, "omega_o": 2000.0}),
}


@dataclass(frozen=True)
class Section5Config:
    """The study's parameters (defaults: the paper's Section V).

    Parameters
    ----------
    a_o, b : float
        Plant ``G = b / (s (s + a_o))``: a_o in 1/s, b in 1/s^2 per unit of u.
    b0 : float
        The controllers' estimate of b.
    omega_o_rad_s : float
        Observer bandwidth w_o, rad/s.
    gamma : float
        Fractional order of the FO/IFO-ESO.
    fs_hz : float
        Sampling rate, Hz.
    method, order : str, int
        Discretization of s^r of the paper's configuration (IRID, order 7).
    kfp : float
        FO/IFO proportional gain K_fp.
    kip, kid_s : float
        IO fair PD ``C_pd = K_ip (1 + K_id s)``; K_id in s.
    gain_scales : tuple of float
        Gain scales K applied to K_fp and K_ip.
    reference : float
        Step amplitude.
    t_end_s : float
        Simulated time per run, s.
    methods, realizations : tuple of str
        Discretizations and ESO realizations of the time-domain runs.
    continuous : bool
        Also compute the exact continuous step responses (Laplace inversion).
    """

    a_o: float = 26.08
    b: float = 383.635
    b0: float = 383.635
    omega_o_rad_s: float = 700.0
    gamma: float = 0.75
    fs_hz: float = 8000.0
    method: str = "irid"
    order: int = 7
    kfp: float = 356.0
    kip: float = PAPER["kip"]
    kid_s: float = PAPER["kid_s"]
    gain_scales: tuple[float, ...] = (0.8, 1.0, 1.2)
    reference: float = 1.0
    t_end_s: float = 1.0
    methods: tuple[str, ...] = ("irid", "oustaloup")
    realizations: tuple[str, ...] = ("faithful", "integral")
    continuous: bool = True

    @property
    def ts_s(self) -> float:
        """Sampling period, s."""
        return 1.0 / self.fs_hz

    def loop(self, alg: str, gain_scale: float = 1.0, *, kip: float | None = None,
             kid_s: float | None = None) -> A.ADRCLoop:
        """The continuous loop of ``alg`` with K applied to K_fp / K_ip.

        Parameters
        ----------
        alg : str
            ``"io"``, ``"fo"`` or ``"ifo"``.
        gain_scale : float
            K.
        kip, kid_s : float or None
            IO only: PD gains instead of the configured ones (K_id in s).

        Returns
        -------
        analysis.ADRCLoop
        """
        if alg == "io":
            kp = gain_scale * (self.kip if kip is None else kip)
            kd = kp * (self.kid_s if kid_s is None else kid_s)
            return A.ADRCLoop("io", (0.0, self.a_o), self.b, self.b0, self.omega_o_rad_s, kp=kp, kd=(kd,))
        return A.ADRCLoop(alg, (0.0, self.a_o), self.b, self.b0, self.omega_o_rad_s, self.gamma,
                          kp=gain_scale * self.kfp)


def _margins_dict(m: A.Margins) -> dict[str, Any]:
    return {"omega_c_rad_s": finite(m.omega_c_rad_s), "phase_margin_deg": finite(m.phase_margin_deg),
            "gain_margin": finite(m.gain_margin), "omega_pc_rad_s": finite(m.omega_pc_rad_s)}


# ---------------------------------------------------------------------------------------------
# time domain: the implemented controllers (ifoadrc_core.controllers) on the ZOH plant


def controller_config(cfg: Section5Config, alg: str, gain_scale: float, method: str, realization: str):
    """The implemented controller of ``alg`` with K applied to K_fp / K_ip.

    Parameters
    ----------
    cfg : Section5Config
    alg : str
        ``"io"``, ``"fo"`` or ``"ifo"``.
    gain_scale : float
        K.
    method : str
        Discretization of s^r (FO/IFO).
    realization : str
        ESO realization of FO/IFO (``"faithful"`` or ``"integral"``); IO is always faithful.

    Returns
    -------
    controllers.ADRCConfig
    """
    eso = ESOConfig(kind=alg, b0=cfg.b0, ts_s=cfg.ts_s, omega_o_rad_s=cfg.omega_o_rad_s,
                    gamma=None if alg == "io" else cfg.gamma, plant_order=2, method=method, order=cfg.order,
                    fractional_options=(), realization="faithful" if alg == "io" else realization)
    if alg == "io":
        kp, kd = pd_gains(gain_scale * cfg.kip, cfg.kid_s)
    else:
        kp, kd = gain_scale * cfg.kfp, ()
    return ADRCConfig(eso=eso, kp=kp, kd=kd)


def plant_params(cfg: Section5Config):
    """The ZOH-discretized plant ``b / (s (s + a_o))`` at the study's rate (``LTIPlantParams``)."""
    return LTIPlantParams(a=(0.0, cfg.a_o), b=cfg.b, ts_s=cfg.ts_s)


