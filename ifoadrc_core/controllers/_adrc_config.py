"""``ADRCConfig``: the validated configuration of an IO/FO/IFO-ADRC controller (``eq_8_``, ``eq_12``,
``eq_13``) on top of an :class:`~ifoadrc_core.observers.ESOConfig`."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Mapping

import numpy as np

from ..observers import ESOConfig
from ..validation import check_int, check_real

__all__ = ["ADRCConfig", "pd_gains", "DERIVATIVES"]

DERIVATIVES = ("z1", "observer")


def pd_gains(kip: float, kid_s: float) -> tuple[float, tuple[float]]:
    """Gains of the PD ``C_pd(s) = K_ip (1 + K_id s)`` (``eq_13`` with m = 2).

    Parameters
    ----------
    kip : float
        K_ip.
    kid_s : float
        K_id (s).

    Returns
    -------
    (kp, kd) : (float, tuple of float)
        ``kp = K_ip``, ``kd = (K_ip K_id,)`` for :class:`ADRCConfig`.
    """
    return float(kip), (float(kip) * float(kid_s),)


@dataclass(frozen=True)
class ADRCConfig:
    """Configuration of an IO/FO/IFO-ADRC controller (validated on construction).

    Parameters
    ----------
    eso : the observer (:class:`ifoadrc_core.observers.ESOConfig`); its ``kind`` is the algorithm.
    kp : proportional gain of u0 (units of u0 per unit of y).
    kd : ``(kd_1, ..., kd_p)``, p = m - 1 (IO) or m - 2 (FO/IFO); empty means zeros.
    derivative : ``"z1"`` (derivatives of z1, as written in ``eq_12``/``eq_13``) or
        ``"observer"`` (IO only: z_{j+1}, Gao 2006).
    u_min, u_max : output limits (units of u); the observer is fed the limited u (anti-windup).
    bumpless_tau_s : time constant (s) with which the output difference at a reconfiguration fades out.
    warm_start_samples : samples of (r, y, u) history replayed through a reconfigured controller
        (0: start the new controller at its equilibrium for the current inputs instead).
    """

    eso: ESOConfig
    kp: float
    kd: tuple[float, ...] = ()
    derivative: str = "z1"
    u_min: float = -math.inf
    u_max: float = math.inf
    bumpless_tau_s: float = 0.01
    warm_start_samples: int = 800

    def __post_init__(self) -> None:
        s = object.__setattr__
        if not isinstance(self.eso, ESOConfig):
            raise ValueError(f"eso={self.eso!r} is out of range: eso must be an ESOConfig")
        s(self, "kp", check_real("kp", self.kp, "kp must be a finite number"))
        kd = tuple(self.kd) if isinstance(self.kd, (tuple, list, np.ndarray)) else (self.kd,)
        kd = tuple(check_real(f"kd[{i}]", v, "kd must be a finite number") for i, v in enumerate(kd))
        p = self.n_derivatives
        if len(kd) not in (0, p):
            raise ValueError(f"kd={self.kd!r} is out of range: kind={self.eso.kind!r} with m={self.eso.m} takes "
                             f"p = {p} derivative gains kd_1..kd_{p} (or none)")
        s(self, "kd", kd if kd else (0.0,) * p)
        if self.derivative not in DERIVATIVES:
            raise ValueError(f"derivative={self.derivative!r} is out of range: choose one of {', '.join(DERIVATIVES)}")
        if self.derivative == "observer" and self.eso.kind != "io":
            raise ValueError(f"derivative='observer' is out of range for kind={self.eso.kind!r}: only the IO-ESO "
                             f"estimates integer derivatives (z_(j+1) = y^(j))")
        lo = float(self.u_min) if not isinstance(self.u_min, bool) else math.nan
        hi = float(self.u_max) if not isinstance(self.u_max, bool) else math.nan
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ValueError(f"u_min={self.u_min!r}, u_max={self.u_max!r} are out of range: need u_min < u_max")
        s(self, "u_min", lo)
        s(self, "u_max", hi)
        s(self, "bumpless_tau_s", check_real("bumpless_tau_s", self.bumpless_tau_s,
                                             "the fade-out time constant must be a finite number > 0 s",
                                             lambda v: v > 0))
        s(self, "warm_start_samples", check_int("warm_start_samples", self.warm_start_samples, 0, 10_000_000,
                                                "it must be an integer in 0..10000000"))

    @property
    def kind(self) -> str:
        """Algorithm: ``"io"``, ``"fo"`` or ``"ifo"`` (the observer's kind)."""
        return self.eso.kind

    @property
    def ts_s(self) -> float:
        """Sampling period, s."""
        return self.eso.ts_s

    @property
    def n_derivatives(self) -> int:
        """p: number of derivative gains (m - 1 for IO, m - 2 for FO/IFO, at least 0)."""
        m = self.eso.m
        return max(m - 1, 0) if self.eso.kind == "io" else max(m - 2, 0)

    def replace(self, **changes: Any) -> "ADRCConfig":
        """Copy with changes; observer fields (``ESOConfig`` names, e.g. ``omega_o_rad_s``, ``kind``,
        ``gamma``, ``method``, ``order``) and controller fields may be mixed. Changing ``kind`` to
        ``"io"`` drops gamma; giving ``omega_o_rad_s`` drops explicit gains and vice versa; another
        ``method`` without ``fractional_options`` takes that method's default options.

        Parameters
        ----------
        **changes
            Field names of ``ESOConfig`` or ``ADRCConfig`` and new values.

        Returns
        -------
        ADRCConfig
            The validated copy.

        Raises
        ------
        ValueError
            For an unknown name or a value out of range.
        """
        eso_names = {f.name for f in fields(ESOConfig)}
        own = {f.name for f in fields(ADRCConfig)} - {"eso"}
        unknown = sorted(set(changes) - eso_names - own - {"eso"})
        if unknown:
            raise ValueError(f"{unknown[0]}={changes[unknown[0]]!r} is out of range: not a parameter of the ADRC "
                             f"controller (observer: {', '.join(sorted(eso_names))}; controller: "
                             f"{', '.join(sorted(own))})")
        eso = changes.get("eso", self.eso)
        eso_ch = {k: v for k, v in changes.items() if k in eso_names}
        if eso_ch:
            if "omega_o_rad_s" in eso_ch and "gains" not in eso_ch:
                eso_ch["gains"] = None
            if "gains" in eso_ch and eso_ch["gains"] is not None and "omega_o_rad_s" not in eso_ch:
                eso_ch["omega_o_rad_s"] = None
            if eso_ch.get("kind") == "io" and "gamma" not in eso_ch:
                eso_ch["gamma"] = None
            if eso_ch.get("method", eso.method) != eso.method and "fractional_options" not in eso_ch:
                eso_ch["fractional_options"] = None  # the new method's defaults (an Oustaloup band does not fit IRID)
            eso = replace(eso, **eso_ch)
        own_ch = {k: v for k, v in changes.items() if k in own}
        p_new = max(eso.m - 1, 0) if eso.kind == "io" else max(eso.m - 2, 0)
        if "kd" not in own_ch and len(self.kd) != p_new:
            own_ch["kd"] = ()  # the old derivative gains do not fit the new law: zeros
        if "derivative" not in own_ch and self.derivative == "observer" and eso.kind != "io":
            own_ch["derivative"] = "z1"
        return replace(self, eso=eso, **own_ch)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ADRCConfig":
        """Build from a flat or nested (``eso: {...}``) mapping, e.g. a YAML document.

        Parameters
        ----------
        d : mapping
            ``ESOConfig`` and ``ADRCConfig`` field names and values (lists become tuples).

        Returns
        -------
        ADRCConfig
        """
        d = dict(d)
        eso_names = {f.name for f in fields(ESOConfig)}
        eso_d = dict(d.pop("eso", {}))
        for k in list(d):
            if k in eso_names:
                eso_d[k] = d.pop(k)
        if "gains" in eso_d and eso_d["gains"] is not None:
            eso_d["gains"] = tuple(eso_d["gains"])
        if "fractional_options" in eso_d and isinstance(eso_d["fractional_options"], Mapping):
            eso_d["fractional_options"] = tuple(sorted(eso_d["fractional_options"].items()))
        if "kd" in d:
            d["kd"] = tuple(d["kd"]) if isinstance(d["kd"], (list, tuple)) else (d["kd"],)
        try:
            return cls(eso=ESOConfig(**eso_d), **d)
        except TypeError as exc:
            raise ValueError(f"{exc}: not a parameter of the ADRC controller") from None
