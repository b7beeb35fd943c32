"""IO-, FO- and IFO-ESO as one discrete state space (the realization is documented in ``__init__``).

Continuous laws (``e = y - z_1``, ``rho = gamma`` for FO/IFO, 1 for IO):

    z_i^(rho)     = z_{i+1} + beta_i e                       i = 1 .. n-1
    z_n^(rho)     = z_{n+1} + b0 u + [IFO] q_hat + beta_n e
    z_{n+1}^(rho) = beta_{n+1} e
    q_hat = z_n^(gamma) - z_n^(chi),  chi = m - (n-1) gamma        (IFO only, ``eq:ABC``)

``eq:IO-ESO2`` (IO), ``eq_56`` (FO), ``eq_10`` (IFO).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

from ..fractional import FractionalFilter, discretize
from ._config import ESOConfig
from ..statespace import SS, series, ss_freqresp
from ._network import LinearNetwork

__all__ = ["DiscreteESO", "make_observer", "add_eso", "fractional_ss", "integer_ss", "continuous_freqresp",
           "eso_operators", "ESOOperator"]


@functools.lru_cache(maxsize=256)
def _filter_cached(r: float, ts_s: float, method: str, order: int | None,
                   options: tuple[tuple[str, Any], ...]) -> FractionalFilter:
    """The discretization of ``s^r`` (shared: read its coefficients, do not step it)."""
    return discretize(r, ts_s, method, None if method == "gl" else order, **dict(options))


@functools.lru_cache(maxsize=256)
def _discretize_cached(r: float, ts_s: float, method: str, order: int | None,
                       options: tuple[tuple[str, Any], ...]) -> tuple[SS, int]:
    f = _filter_cached(r, ts_s, method, order, options)
    A, B, C, D = f.ss
    for m in (A, B, C, D):
        m.setflags(write=False)
    return (A, B, C, D), f.integer_order


def _integer_key(cfg: ESOConfig, k: float) -> tuple:
    """Cache key of the integer operator ``s^k`` (the configured integer rule, IRID's integer path)."""
    opts = tuple((key, v) for key, v in cfg.fractional_options if key == "integer_rule")
    return (float(k), cfg.ts_s, "irid", 7, opts)


def _fractional_key(cfg: ESOConfig, r: float) -> tuple:
    """Cache key of the configured discretization of ``s^r``."""
    return (float(r), cfg.ts_s, cfg.method, cfg.order, cfg.fractional_options)


def fractional_ss(cfg: ESOConfig, r: float) -> SS:
    """Realization of the configured discretization of ``s^r``.

    Parameters
    ----------
    cfg : ESOConfig
        Method, order, options and sampling period of the discretization.
    r : float
        Order of ``s^r``.

    Returns
    -------
    SS
        ``(A, B, C, D)`` (a copy; the discretizations are cached).
    """
    ss, _ = _discretize_cached(*_fractional_key(cfg, r))
    return tuple(m.copy() for m in ss)  # type: ignore[return-value]


def integer_ss(cfg: ESOConfig, k: int) -> SS:
    """Realization of the integer operator ``s^k`` by the configured integer rule.

    Parameters
    ----------
    cfg : ESOConfig
        ``fractional_options["integer_rule"]`` (default ``"bdf2"``) and the sampling period.
    k : int
        Integer order (negative: integrators, poles at z = 1).

    Returns
    -------
    SS
    """
    ss, _ = _discretize_cached(*_integer_key(cfg, k))
    return tuple(m.copy() for m in ss)  # type: ignore[return-value]


def _parts(cfg: ESOConfig, name: str) -> tuple[tuple[float, bool], ...]:
    """Factors ``(r, integer)`` of the FO/IFO-ESO operator ``name`` in series order.

    ``I_gamma`` = ``1/s^gamma``: direct (``faithful``) or ``s^(1-gamma) (1/s)`` (``integral``, pole at
    z = 1); ``D_gamma`` = ``s^gamma`` (same method, same integer rule: the exact inverse of ``I_gamma`` for
    IRID and Oustaloup); ``D_chi`` =
    ``s^(chi-k) s^k``, ``k = floor(chi)`` (the integer part a separate block in :func:`add_eso`).
    """
    g = cfg.rho
    if name == "D_chi":
        chi, k = cfg.chi, _chi_integer_part(cfg)
        return ((float(k), True),) if chi == k else ((chi - k, False),) + (((float(k), True),) if k else ())
    sign = -1.0 if name == "I_gamma" else 1.0
    if cfg.realization == "integral":
        return ((sign * (g - 1.0), False), (sign, True))
    return ((sign * g, False),)


def _parts_ss(cfg: ESOConfig, parts: tuple[tuple[float, bool], ...]) -> SS:
    """The series realization of :func:`_parts` (cached discretizations)."""
    blocks = [integer_ss(cfg, int(r)) if integer else fractional_ss(cfg, r) for r, integer in parts]
    out = blocks[0]
    for b in blocks[1:]:
        out = series(out, b)
    return out


def _integrator(cfg: ESOConfig) -> SS:
    """``1/s^gamma`` of the observer rows (:func:`_parts` ``I_gamma``)."""
    return _parts_ss(cfg, _parts(cfg, "I_gamma"))


def _differentiator(cfg: ESOConfig) -> SS:
    """``s^gamma``: the exact inverse of :func:`_integrator` (:func:`_parts` ``D_gamma``)."""
    return _parts_ss(cfg, _parts(cfg, "D_gamma"))


def _zoh_io(cfg: ESOConfig) -> SS:
    """Exact ZOH discretization of the linear ESO, inputs [u, y] held over a sample; outputs
    z_1..z_{m+1} (no feedthrough: z[k] depends on u and y up to k-1)."""
    m = cfg.m
    k = m + 1
    beta = np.array(cfg.betas)
    Ac = np.eye(k, k=1)
    Ac[:, 0] -= beta
    Bc = np.zeros((k, 2))
    Bc[m - 1, 0] = cfg.b0
    Bc[:, 1] = beta
    big = np.zeros((k + 2, k + 2))
    big[:k, :k] = Ac * cfg.ts_s
    big[:k, k:] = Bc * cfg.ts_s
    e = expm(big)
    return e[:k, :k], e[:k, k:], np.eye(k), np.zeros((k, 2))


def _chi_integer_part(cfg: ESOConfig) -> int:
    """Integer part k of ``s^chi = s^k s^(chi - k)`` as the observer splits it (``floor(chi)``)."""
    chi = cfg.chi
    return math.floor(chi) if chi != math.floor(chi) else int(chi)


@dataclass(frozen=True)
class ESOOperator:
    """One discrete ``s^r`` of an FO/IFO-ESO (:func:`eso_operators`).

    Parameters
    ----------
    name : str
        ``I_gamma``, ``D_gamma`` or ``D_chi``.
    r : float
        Order of the ``s^r`` it approximates.
    cfg : ESOConfig
        The observer.
    parts : tuple of (float, bool)
        Its factors ``(r_i, integer)`` in series order.
    """

    name: str
    r: float
    cfg: ESOConfig
    parts: tuple[tuple[float, bool], ...]

    def filters(self) -> tuple[FractionalFilter, ...]:
        """The factors as fresh ``FractionalFilter`` objects (the transfer functions the observer realizes).

        Returns
        -------
        tuple of FractionalFilter
        """
        c = self.cfg
        rule = tuple((k, v) for k, v in c.fractional_options if k == "integer_rule")
        return tuple(discretize(r, c.ts_s, "irid", 7, **dict(rule)) if integer else
                     discretize(r, c.ts_s, c.method, None if c.method == "gl" else c.order, **c.options)
                     for r, integer in self.parts)

    def freqresp(self, w_rad_s: np.ndarray) -> np.ndarray:
        """``H(exp(j w ts))``, the product of the factors' responses (inf on a pole at z = 1).

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        ndarray, complex
        """
        h = np.ones(np.shape(w_rad_s), dtype=complex)
        with np.errstate(invalid="ignore"):  # inf (pole at z = 1) times a real factor: inf + nan j, |h| = inf
            for f in self.filters():
                h = h * f.freqresp(w_rad_s)
        return h

    def ss(self) -> SS:
        """The state-space block the observer uses (:func:`add_eso`; ``D_chi`` as one series block).

        Returns
        -------
        SS
        """
        return _parts_ss(self.cfg, self.parts)


def eso_operators(cfg: ESOConfig) -> tuple[ESOOperator, ...]:
    """The discrete ``s^r`` operators of the observer, as :func:`add_eso` builds them.

    FO-ESO (``eq_56``): ``I_gamma`` (``1/s^gamma`` of every row); IFO-ESO (``eq_10``, ``eq:ABC``):
    also ``D_gamma`` (``s^gamma``) and ``D_chi`` (``s^chi``, ``chi = m - (n - 1) gamma``); IO-ESO:
    none (integer operators only).

    Parameters
    ----------
    cfg : ESOConfig
        The observer.

    Returns
    -------
    tuple of ESOOperator
    """
    if cfg.kind == "io":
        return ()
    orders = {"I_gamma": -cfg.rho, "D_gamma": cfg.rho, "D_chi": cfg.chi}
    names = ("I_gamma", "D_gamma", "D_chi") if cfg.kind == "ifo" else ("I_gamma",)
    return tuple(ESOOperator(n, float(orders[n]), cfg, _parts(cfg, n)) for n in names)


def add_eso(net: LinearNetwork, cfg: ESOConfig, u: str = "u", y: str = "y") -> dict[str, Any]:
    """Add the observer of ``cfg`` to ``net`` (inputs ``u``, ``y`` must be signals of ``net``).

    Parameters
    ----------
    net : LinearNetwork
        The block diagram (it receives rows ``row1..row{n+1}`` and, for IFO, the ``s_gamma`` and
        ``s_chi`` blocks).
    cfg : ESOConfig
        The observer.
    u, y : str
        Names of the input and measurement signals in ``net``.

    Returns
    -------
    dict
        ``{"z": [names of z_1..z_{n+1}], "q": "q" (IFO: q_hat = q_gamma - q_chi) or None}``.
    """
    n = cfg.n
    z = [f"z{i}" for i in range(1, n + 2)]
    if cfg.kind == "io":
        net.add("eso", _zoh_io(cfg), [{u: 1.0}, {y: 1.0}], z)
        return {"z": z, "q": None}
    beta = cfg.betas
    integ = _integrator(cfg)
    e = {y: 1.0, z[0]: -1.0}
    for i in range(1, n + 2):
        expr: dict[str, float] = {}
        if i <= n:
            expr[z[i]] = 1.0
        for sig, c in e.items():
            expr[sig] = expr.get(sig, 0.0) + beta[i - 1] * c
        if i == n:
            expr[u] = expr.get(u, 0.0) + cfg.b0
            if cfg.kind == "ifo":
                expr["q_gamma"] = 1.0
                expr["q_chi"] = -1.0
        net.add(f"row{i}", integ, [expr], [z[i - 1]])
    q = None
    if cfg.kind == "ifo":
        chi = cfg.chi
        net.add("s_gamma", _differentiator(cfg), [{z[n - 1]: 1.0}], ["q_gamma"])
        k = _chi_integer_part(cfg)
        if chi == k:
            net.add("s_chi", integer_ss(cfg, k), [{z[n - 1]: 1.0}], ["q_chi"])
        else:
            # the integer part (a double pole at z = 0 for BDF2) is kept a separate block so that the
            # fractional block stays diagonalizable for the batch form
            net.add("s_chi_frac", fractional_ss(cfg, chi - k), [{z[n - 1]: 1.0}], ["zn_chi_frac"])
            if k:
                net.add("s_chi_int", integer_ss(cfg, k), [{"zn_chi_frac": 1.0}], ["q_chi"])
            else:  # pragma: no cover - chi > gamma > 0 and chi < 1 gives k = 0
                net.add("s_chi_id", (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1)),
                        [{"zn_chi_frac": 1.0}], ["q_chi"])
        q = "q"
    return {"z": z, "q": q}


def eso_block_filters(cfg: ESOConfig) -> tuple[tuple[str, tuple[FractionalFilter, ...]], ...]:
    """The FO/IFO-ESO's blocks in the order :func:`add_eso` adds them, each as its factors.

    ``row1 .. row{n+1}`` (``I_gamma``), then for IFO ``s_gamma`` (``D_gamma``) and ``s_chi`` or
    ``s_chi_frac``, ``s_chi_int`` (``D_chi`` split into its fractional and integer parts).

    Parameters
    ----------
    cfg : ESOConfig
        An FO or IFO observer.

    Returns
    -------
    tuple of (str, tuple of FractionalFilter)
        Block name and the filters of its factors in series order (shared, cached: read only).
    """
    if cfg.kind == "io":
        raise ValueError("kind='io' is out of range: the IO-ESO has no fractional blocks")

    def filters(parts: tuple[tuple[float, bool], ...]) -> tuple[FractionalFilter, ...]:
        return tuple(_filter_cached(*(_integer_key(cfg, r) if integer else _fractional_key(cfg, r)))
                     for r, integer in parts)

    rows = filters(_parts(cfg, "I_gamma"))
    out = [(f"row{i}", rows) for i in range(1, cfg.n + 2)]
    if cfg.kind == "ifo":
        out.append(("s_gamma", filters(_parts(cfg, "D_gamma"))))
        chi, k = cfg.chi, _chi_integer_part(cfg)
        if chi == k:
            out.append(("s_chi", filters(((float(k), True),))))
        else:
            out.append(("s_chi_frac", filters(((chi - k, False),))))
            out.append(("s_chi_int", filters(((float(k), True),))) if k else ("s_chi_id", ()))
    return tuple(out)


def integer_filter(cfg: ESOConfig, k: int) -> FractionalFilter:
    """The filter of :func:`integer_ss` (shared, cached: read its coefficients only)."""
    return _filter_cached(*_integer_key(cfg, k))


def _q_expr(names: dict[str, Any]) -> dict[str, float]:
    return {"q_gamma": 1.0, "q_chi": -1.0} if names["q"] else {}


def continuous_freqresp(cfg: ESOConfig, w_rad_s: np.ndarray) -> np.ndarray:
    """Continuous-time response of the observer law at ``s = j w``, solved per frequency.

    Parameters
    ----------
    cfg : ESOConfig
        The observer (its discretization settings are not used).
    w_rad_s : ndarray
        Frequencies (rad/s), > 0.

    Returns
    -------
    ndarray, complex, shape (n+2, 2, N)
        ``[Z_1..Z_{n+1}, Q_hat] / [U, Y]`` (Q_hat = 0 for IO/FO), frequency last
        (the ``statespace.ss_freqresp`` convention).
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    n, rho = cfg.n, cfg.rho
    sr = (1j * w) ** rho if cfg.kind == "io" else w ** rho * np.exp(0.5j * np.pi * rho)
    beta = cfg.betas
    k = n + 2  # unknowns z_1..z_{n+1}, q
    M = np.zeros((w.size, k, k), dtype=complex)
    R = np.zeros((w.size, k, 2), dtype=complex)
    for i in range(n + 1):
        M[:, i, i] += sr
        if i < n:
            M[:, i, i + 1] -= 1.0
        M[:, i, 0] += beta[i]
        R[:, i, 1] = beta[i]
    R[:, n - 1, 0] = cfg.b0
    M[:, n + 1, n + 1] = 1.0
    if cfg.kind == "ifo":
        M[:, n - 1, n + 1] -= 1.0
        chi = cfg.chi
        schi = w ** chi * np.exp(0.5j * np.pi * chi)
        M[:, n + 1, n - 1] = -(sr - schi)
    sol = np.linalg.solve(M, R)
    return np.moveaxis(sol, 0, -1)


class DiscreteESO:
    """A discrete IO/FO/IFO-ESO: one state space ``x[k+1] = A x + B [u; y]``, ``[z; q_hat] = C x + D [u; y]``.

    ``estimate(u, y)`` gives the estimates of the current sample (FO/IFO: the fractional
    integrators pass part of their current input, so they depend on u[k]; IO (ZOH): D = 0),
    ``update(u, y)`` advances one sample; ``step`` does both. Give the *applied* u (after limits).
    """

    def __init__(self, cfg: ESOConfig) -> None:
        self.config = cfg
        net = LinearNetwork(("u", "y"))
        names = add_eso(net, cfg)
        outs = [{s: 1.0} for s in names["z"]] + [_q_expr(names)]
        self.ss = net.compose(outs)
        self._A, self._B, self._C, self._D = self.ss
        self.x = np.zeros(self._A.shape[0])

    @property
    def state_dim(self) -> int:
        """Number of states of the composed realization."""
        return self._A.shape[0]

    def reset(self) -> None:
        """Observer at rest (all filter states zero)."""
        self.x[:] = 0.0

    def estimate(self, u: float, y: float) -> np.ndarray:
        """Estimates of the current sample.

        Parameters
        ----------
        u : float
            Applied input u[k].
        y : float
            Measurement y[k].

        Returns
        -------
        ndarray, shape (n+2,)
            ``[z_1, ..., z_{n+1}, q_hat]``.
        """
        return self._C @ self.x + self._D[:, 0] * u + self._D[:, 1] * y

    def update(self, u: float, y: float) -> None:
        """Advance one sample.

        Parameters
        ----------
        u : float
            Applied input u[k].
        y : float
            Measurement y[k].
        """
        self.x = self._A @ self.x + self._B[:, 0] * u + self._B[:, 1] * y

    def step(self, u: float, y: float) -> np.ndarray:
        """``estimate(u, y)`` then ``update(u, y)``.

        Parameters
        ----------
        u, y : float
            Applied input and measurement of this sample.

        Returns
        -------
        ndarray, shape (n+2,)
            The estimate of this sample.
        """
        out = self.estimate(u, y)
        self.update(u, y)
        return out

    def freqresp(self, w_rad_s: np.ndarray) -> np.ndarray:
        """Discrete response at ``z = exp(j w ts)``.

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        ndarray, complex, shape (n+2, 2, N)
            ``[z; q_hat] / [u; y]``.
        """
        return ss_freqresp(self.ss, w_rad_s, self.config.ts_s)

    def continuous_freqresp(self, w_rad_s: np.ndarray) -> np.ndarray:
        """The continuous-time law's response (see :func:`continuous_freqresp`).

        Parameters
        ----------
        w_rad_s : ndarray
            Frequencies (rad/s).

        Returns
        -------
        ndarray, complex, shape (n+2, 2, N)
        """
        return continuous_freqresp(self.config, w_rad_s)

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A (z-plane)."""
        return np.linalg.eigvals(self._A)


def make_observer(cfg: ESOConfig) -> DiscreteESO:
    """Build the discrete observer of ``cfg``.

    Parameters
    ----------
    cfg : ESOConfig

    Returns
    -------
    DiscreteESO
    """
    return DiscreteESO(cfg)
