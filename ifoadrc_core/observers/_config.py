"""``ESOConfig``: the validated configuration of an IO-, FO- or IFO-ESO.

The paper's admissible orders (Section II, before ``eq_8``): with ``nbar = n gamma``,

    m - 1 < n gamma < m            (rule "m-1 < n*gamma < m")
    n gamma < n < n gamma / (m - n gamma)   i.e.  gamma < 1  and  m - n gamma < gamma
                                   (rule "n < n*gamma/(m - n*gamma)"; IFO only)

so that ``n gamma < m < (n + 1) gamma`` and the row-n order of the IFO-ESO,
``chi = m - (n - 1) gamma`` (``eq_31_``), lies in ``(gamma, 2 gamma)``. For m = n = 2 the two
rules give gamma in (2/3, 1). The FO-ESO (``eq_56``, Chen et al. 2021) needs the first rule
only. Bandwidth gains (Theorem ``th_IFO-ESO``): ``beta_i = C(n+1, i) omega_o^i``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..fractional import METHODS as FRACTIONAL_METHODS
from ..fractional import ORDER_RANGE
from ..validation import ALGORITHMS, check_choice, check_int, check_real

__all__ = ["ESOConfig", "KINDS", "REALIZATIONS", "binomial_gains", "ESO_OUSTALOUP_BAND_RAD_S"]

#: Observer kinds: the algorithms (``ifoadrc_core.validation.ALGORITHMS``).
KINDS = ALGORITHMS
#: "faithful": every s^(+-gamma), s^chi is the fractional module's direct approximation (finite DC
#: gain of 1/s^gamma, as in the paper). "integral": 1/s^gamma = (1/s) * s^(1-gamma) with an exact
#: integer integrator (pole at z = 1), so the ESO keeps integral action.
REALIZATIONS = ("faithful", "integral")
#: Oustaloup band (w_b, w_h) of the ESO's s^r when ``fractional_options`` is not given: fixed in
#: rad/s (not ts-relative like ``fractional.default_oustaloup_band``) so that the observer of a
#: loop that crosses over near 42 rad/s is the same at every sampling rate. With order 7 and
#: ``realization="integral"`` it realizes the Section VI design (docs/library.md, "Defaults").
ESO_OUSTALOUP_BAND_RAD_S = (0.01, 1.0e4)


def binomial_gains(n: int, omega_o_rad_s: float) -> tuple[float, ...]:
    """Bandwidth gains ``beta_i = C(n+1, i) omega_o^i`` (all observer poles at -omega_o).

    Parameters
    ----------
    n : int
        Observer order (n + 1 states).
    omega_o_rad_s : float
        Observer bandwidth (rad/s).

    Returns
    -------
    tuple of float
        ``(beta_1, ..., beta_{n+1})``.
    """
    return tuple(math.comb(n + 1, i) * float(omega_o_rad_s) ** i for i in range(1, n + 2))


@dataclass(frozen=True)
class ESOConfig:
    """Configuration of a discrete extended state observer (validated on construction).

    Parameters
    ----------
    kind : ``"io"`` (linear ESO, ``eq:IO-ESO2``), ``"fo"`` (FO-ESO, ``eq_56``) or ``"ifo"``
        (IFO-ESO, ``eq_10``/``eq:ABC``).
    b0 : nominal high-frequency gain of the plant (``eq_8``), units of y / (u s^m); nonzero.
    ts_s : sampling period, s.
    omega_o_rad_s : observer bandwidth (rad/s, > 0); gains ``beta_i = C(n+1, i) omega_o^i``.
    gains : explicit ``(beta_1, ..., beta_{n+1})`` instead of ``omega_o_rad_s`` (give one of the two).
    gamma : fractional order in (0, 1) (FO/IFO; IO is order 1 and takes None or 1).
    plant_order : m, the order of the plant ``eq_6``.
    observer_order : n (``n + 1`` observer states); default m; IO requires n = m.
    method, order, fractional_options : the discretization of every ``s^r``
        (``ifoadrc_core.fractional.discretize(r, ts_s, method, order, **fractional_options)``;
        ``order`` is ignored for ``"gl"``, whose memory is an option). Defaults: Oustaloup of order 7;
        ``fractional_options=None`` means ``(("band", ESO_OUSTALOUP_BAND_RAD_S),)`` for
        ``"oustaloup"`` and no option (the method's own defaults) otherwise; give ``()`` for
        ``discretize``'s own Oustaloup band (0.01, 0.8 pi/ts).
    realization : ``"faithful"`` or ``"integral"`` (see ``REALIZATIONS``; FO/IFO only; default
        ``"integral"``, which keeps integral action).

    The defaults (Oustaloup 7 on [1e-2, 1e4] rad/s, integral) are ``presets.ACCURATE_OBSERVER``:
    the discretization that realizes the continuous-time design; the paper's IRID settings are
    ``presets.PAPER_SECTION5_OBSERVER`` / ``PAPER_SECTION6_OBSERVER``.
    """

    kind: str
    b0: float
    ts_s: float
    omega_o_rad_s: float | None = None
    gains: tuple[float, ...] | None = None
    gamma: float | None = None
    plant_order: int = 2
    observer_order: int | None = None
    method: str = "oustaloup"
    order: int | None = 7
    fractional_options: tuple[tuple[str, Any], ...] | None = None
    realization: str = "integral"

    def __post_init__(self) -> None:
        s = object.__setattr__
        if self.kind not in KINDS:
            raise ValueError(f"kind={self.kind!r} is out of range: choose one of {', '.join(KINDS)}")
        s(self, "b0", check_real("b0", self.b0, "the nominal gain b0 must be a finite nonzero number",
                                 lambda v: v != 0))
        s(self, "ts_s", check_real("ts_s", self.ts_s, "the sampling period must be a finite number > 0 s",
                                   lambda v: v > 0))
        m = check_int("plant_order", self.plant_order, 1, None, "the plant order m must be an integer >= 1")
        s(self, "plant_order", m)
        n = m if self.observer_order is None else check_int(
            "observer_order", self.observer_order, 1, None, "the observer order n must be an integer >= 1")
        s(self, "observer_order", n)
        if self.kind == "io":
            if self.gamma not in (None, 1, 1.0):
                raise ValueError(f"gamma={self.gamma!r} is out of range: the IO-ESO is of order 1 (give None)")
            if n != m:
                raise ValueError(f"observer_order={n} is out of range: the IO-ESO has n = m = {m}")
            s(self, "gamma", None)
        else:
            g = check_real("gamma", self.gamma, "the fractional order gamma must lie in the open interval (0, 1)",
                      lambda v: 0.0 < v < 1.0)
            s(self, "gamma", g)
            if not (m - 1 < n * g < m):
                raise ValueError(f"gamma={g!r} is out of range: rule m-1 < n*gamma < m is broken "
                                 f"(m={m}, n={n}, n*gamma={n * g:.6g})")
            if self.kind == "ifo" and not (m - n * g < g):
                lo = m / (n + 1)
                raise ValueError(f"gamma={g!r} is out of range: rule n < n*gamma/(m - n*gamma) is broken "
                                 f"(m={m}, n={n}: gamma must exceed m/(n+1) = {lo:.6g})")
        if (self.omega_o_rad_s is None) == (self.gains is None):
            raise ValueError(f"omega_o_rad_s={self.omega_o_rad_s!r}, gains={self.gains!r} are not allowed: "
                             f"give exactly one of the bandwidth omega_o_rad_s > 0 and the gains")
        if self.omega_o_rad_s is not None:
            s(self, "omega_o_rad_s", check_real("omega_o_rad_s", self.omega_o_rad_s,
                                           "the observer bandwidth must be a finite number > 0 rad/s",
                                           lambda v: v > 0))
        else:
            g_ = tuple(self.gains)  # type: ignore[arg-type]
            if len(g_) != n + 1:
                raise ValueError(f"gains={self.gains!r} is out of range: the observer needs n+1 = {n + 1} gains")
            s(self, "gains", tuple(check_real(f"gains[{i}]", v, "observer gains must be finite numbers",
                                         lambda v: True) for i, v in enumerate(g_)))
        check_choice("method", self.method, FRACTIONAL_METHODS)
        if self.method != "gl":
            s(self, "order", check_int("order", self.order, ORDER_RANGE[0], ORDER_RANGE[1],
                                       f"the IIR order must be an integer in {ORDER_RANGE[0]}..{ORDER_RANGE[1]}"))
        opts = self.fractional_options
        if opts is None:
            opts = (("band", ESO_OUSTALOUP_BAND_RAD_S),) if self.method == "oustaloup" else ()
        if isinstance(opts, dict):
            opts = tuple(sorted(opts.items()))
        s(self, "fractional_options", tuple((str(k), v) for k, v in opts))
        if self.realization not in REALIZATIONS:
            raise ValueError(f"realization={self.realization!r} is out of range: choose one of "
                             f"{', '.join(REALIZATIONS)}")

    # ------------------------------------------------------------------ derived quantities
    @property
    def m(self) -> int:
        """Plant order m."""
        return self.plant_order

    @property
    def n(self) -> int:
        """Observer order n (n + 1 states)."""
        return int(self.observer_order)  # type: ignore[arg-type]

    @property
    def rho(self) -> float:
        """Order of the observer rows: gamma (FO/IFO) or 1 (IO)."""
        return 1.0 if self.kind == "io" else float(self.gamma)  # type: ignore[arg-type]

    @property
    def chi(self) -> float:
        """Effective order of row n of the IFO-ESO, ``chi = m - (n - 1) gamma`` (``eq_31_``)."""
        return self.m - (self.n - 1) * self.rho

    @property
    def nu(self) -> float:
        """``nu = m - n gamma`` (``eq_32_``)."""
        return self.m - self.n * self.rho

    @property
    def model_order(self) -> float:
        """Order of the ideal compensated plant 1/s^order: n gamma (FO/IFO) or m (IO)."""
        return self.n * self.rho

    @property
    def betas(self) -> tuple[float, ...]:
        """Observer gains ``(beta_1, ..., beta_{n+1})``."""
        if self.gains is not None:
            return tuple(self.gains)
        return binomial_gains(self.n, float(self.omega_o_rad_s))  # type: ignore[arg-type]

    @property
    def options(self) -> dict[str, Any]:
        """``fractional_options`` as a dict."""
        return dict(self.fractional_options)
