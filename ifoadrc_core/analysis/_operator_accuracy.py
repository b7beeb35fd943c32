"""Accuracy of the observer's discrete ``s^r`` operators at the loop they serve.

Every FO/IFO-ESO realizes its fractional operators (``eq_10`` rows ``1/s^gamma``, and for IFO
``s^gamma``, ``s^chi`` of ``eq:ABC``) by ``fractional.discretize``; their error against
``(j w)^r`` matters where the loop crosses over. :func:`operator_accuracy` evaluates, for every
operator exactly as ``observers.eso_operators`` builds it (the product of its factors'
``FractionalFilter`` responses at ``z = exp(j w ts)``, the transfer function of the observer's block):

* the magnitude error ``20 log10 |H / (j w)^r|`` (dB) and phase error ``angle(H / (j w)^r)``
  (deg) at the gain crossover ``omega_c``;
* the largest ``|error|`` of each over ``[omega_c/10, pi/(2 ts)]`` and where it occurs;
* the DC gain ``|H(1)|`` (ideal: inf for ``r < 0``, 0 for ``r > 0``; a finite fit of
  ``1/s^gamma`` has a finite one, the ``integral`` realization a pole at z = 1).

``omega_c`` is the gain crossover of the nominal continuous loop (exact operators) broken at u0
(the paper's ``G_ifo = C_p Z_1/U_0``), :func:`crossover_rad_s` of :func:`nominal_loop`.
An error at ``omega_c`` above :data:`CROSSOVER_TOLERANCE_DB` or :data:`CROSSOVER_TOLERANCE_DEG`
marks a discretization that does not realize the designed loop (see ``docs/design.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..controllers import ADRCConfig
from ..fractional import DEFAULT_MEMORY
from ..observers import ESOConfig, eso_operators
from ..plants import LTIPlantParams
from ._design import loop_margins
from ._loop import ADRCLoop

__all__ = ["CROSSOVER_TOLERANCE_DB", "CROSSOVER_TOLERANCE_DEG", "POINTS_PER_DECADE", "OperatorAccuracy",
           "LoopOperatorAccuracy", "log_grid", "operator_error", "nominal_loop", "crossover_rad_s", "operator_accuracy",
           "loop_operator_accuracy"]

#: Largest |magnitude error| (dB) of an operator at omega_c that counts as realizing the design.
CROSSOVER_TOLERANCE_DB = 1.0
#: Largest |phase error| (deg) of an operator at omega_c that counts as realizing the design.
CROSSOVER_TOLERANCE_DEG = 5.0
#: Default density of the log grid of the band search (points per decade).
POINTS_PER_DECADE = 200


def log_grid(lo_rad_s: float, hi_rad_s: float, points_per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """Log-spaced frequencies from ``lo`` to ``hi`` (both included), ``points_per_decade`` per decade.

    Parameters
    ----------
    lo_rad_s, hi_rad_s : float
        Band edges (rad/s), ``0 < lo < hi``.
    points_per_decade : int
        Grid density.

    Returns
    -------
    ndarray
    """
    if not (0.0 < lo_rad_s < hi_rad_s and math.isfinite(hi_rad_s)):
        raise ValueError(f"band=({lo_rad_s!r}, {hi_rad_s!r}) is out of range: need 0 < lo < hi < inf rad/s")
    n = max(2, int(math.ceil(points_per_decade * math.log10(hi_rad_s / lo_rad_s))) + 1)
    return np.logspace(math.log10(lo_rad_s), math.log10(hi_rad_s), n)


def operator_error(h: np.ndarray, w_rad_s: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Signed error of a response ``h`` of ``s^r`` against ``(j w)^r``.

    Parameters
    ----------
    h : ndarray, complex
        The approximation's response on ``w_rad_s``.
    w_rad_s : ndarray
        Frequencies (rad/s), > 0.
    r : float
        Order of ``s^r``.

    Returns
    -------
    mag_db, phase_deg : ndarray
        ``20 log10 |h / (j w)^r|`` and ``angle(h / (j w)^r)`` in (-180, 180] deg.
    """
    w = np.asarray(w_rad_s, dtype=float)
    e = np.asarray(h, dtype=complex) / (w ** r * np.exp(0.5j * math.pi * r))
    return 20.0 * np.log10(np.abs(e)), np.degrees(np.angle(e))


@dataclass(frozen=True)
class OperatorAccuracy:
    """Error of one discrete ``s^r`` of an observer (see the module docstring).

    Parameters
    ----------
    name : str
        ``I_gamma``, ``D_gamma`` or ``D_chi`` (``observers.eso_operators``).
    r : float
        Order of ``s^r``.
    mag_error_db, phase_error_deg : float
        Signed errors at omega_c.
    worst_mag_error_db, worst_mag_omega_rad_s : float
        Largest |magnitude error| over the band and its frequency.
    worst_phase_error_deg, worst_phase_omega_rad_s : float
        Largest |phase error| over the band and its frequency.
    dc_gain : float
        ``|H(z = 1)|`` (inf: a pole at z = 1).
    """

    name: str
    r: float
    mag_error_db: float
    phase_error_deg: float
    worst_mag_error_db: float
    worst_mag_omega_rad_s: float
    worst_phase_error_deg: float
    worst_phase_omega_rad_s: float
    dc_gain: float

    def exceeds(self, mag_db: float = CROSSOVER_TOLERANCE_DB, phase_deg: float = CROSSOVER_TOLERANCE_DEG) -> bool:
        """Whether the error at omega_c exceeds ``mag_db`` (dB) or ``phase_deg`` (deg).

        Parameters
        ----------
        mag_db, phase_deg : float
            Tolerances.

        Returns
        -------
        bool
        """
        return abs(self.mag_error_db) > mag_db or abs(self.phase_error_deg) > phase_deg

    @property
    def label(self) -> str:
        """``"I_gamma = s^-0.75"``."""
        return f"{self.name} = s^{self.r:g}"


@dataclass(frozen=True)
class LoopOperatorAccuracy:
    """The operators of one observer against the loop's crossover.

    Parameters
    ----------
    kind : str
        ``io``, ``fo`` or ``ifo``.
    discretization : str
        The observer's discretization (``"irid N=5 window=200, faithful"``; ``"none"`` for IO).
    ts_s : float
        Sampling period of the observer (s).
    omega_c_rad_s : float
        Gain crossover of the nominal continuous loop (rad/s).
    band_rad_s : tuple of float
        ``(omega_c/10, pi/(2 ts))``, the band of the worst errors.
    operators : tuple of OperatorAccuracy
        One per fractional operator (empty for IO).
    """

    kind: str
    discretization: str
    ts_s: float
    omega_c_rad_s: float
    band_rad_s: tuple[float, float]
    operators: tuple[OperatorAccuracy, ...]

    def flagged(self, mag_db: float = CROSSOVER_TOLERANCE_DB,
                phase_deg: float = CROSSOVER_TOLERANCE_DEG) -> tuple[OperatorAccuracy, ...]:
        """The operators whose error at omega_c exceeds the tolerances.

        Parameters
        ----------
        mag_db, phase_deg : float
            Tolerances (dB, deg).

        Returns
        -------
        tuple of OperatorAccuracy
        """
        return tuple(op for op in self.operators if op.exceeds(mag_db, phase_deg))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (inf as the string ``"inf"``).

        Returns
        -------
        dict
        """
        def num(x: float) -> float | str:
            return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")

        return {"kind": self.kind, "discretization": self.discretization, "ts_s": self.ts_s,
                "omega_c_rad_s": self.omega_c_rad_s, "band_rad_s": list(self.band_rad_s),
                "tolerance_db": CROSSOVER_TOLERANCE_DB, "tolerance_deg": CROSSOVER_TOLERANCE_DEG,
                "exceeds": [op.name for op in self.flagged()],
                "operators": [{k: num(v) if isinstance(v, float) else v for k, v in vars(op).items()}
                              for op in self.operators]}


def nominal_loop(config: ADRCConfig, plant_b: float, plant_a: Sequence[float]) -> ADRCLoop:
    """The continuous loop of ``config`` (exact operators) around ``b/(s^m + a_{m-1} s^{m-1} + ... + a_0)``.

    Parameters
    ----------
    config : ADRCConfig
        Observer (kind, b0, bandwidth or gains, gamma, n) and the auxiliary law (kp, kd).
    plant_b : float
        Plant gain b.
    plant_a : sequence of float
        ``(a_0, ..., a_{m-1})``; m = ``len(plant_a)`` must be the observer's plant order.

    Returns
    -------
    ADRCLoop
    """
    m = config.eso.m
    a = tuple(plant_a)
    if len(a) != m:
        raise ValueError(f"plant_a={list(a)!r} is out of range: the observer's plant order m = {m} needs "
                         f"{m} coefficients (a_0, ..., a_{m - 1})")
    return ADRCLoop.from_config(config, LTIPlantParams(a=a, b=plant_b, ts_s=config.eso.ts_s))


def crossover_rad_s(loop: ADRCLoop) -> float:
    """Gain crossover of ``loop`` broken at u0 (``analysis.loop_margins``: the one with the smallest
    phase margin when there are several).

    Parameters
    ----------
    loop : ADRCLoop
        A continuous loop.

    Returns
    -------
    float
        omega_c (rad/s); ``ValueError`` when the loop gain does not cross 1 in 1e-2..1e5 rad/s.
    """
    wc = loop_margins(loop).omega_c_rad_s
    if not math.isfinite(wc):
        raise ValueError(f"kp={loop.kp!r} is out of range for the accuracy check: the nominal loop gain does not "
                         f"cross 0 dB between 1e-2 and 1e5 rad/s")
    return float(wc)


def _discretization(eso: ESOConfig) -> str:
    if eso.kind == "io":
        return "none"
    what = f"memory={eso.options.get('memory', DEFAULT_MEMORY)}" if eso.method == "gl" else f"N={eso.order}"
    opts = ", ".join(f"{k}={v!r}" for k, v in eso.fractional_options if k != "memory")
    return f"{eso.method} {what}" + (f" ({opts})" if opts else "") + f", {eso.realization}"


def operator_accuracy(eso: ESOConfig, omega_c_rad_s: float, *,
                      points_per_decade: int = POINTS_PER_DECADE) -> LoopOperatorAccuracy:
    """Errors of every fractional operator of ``eso`` at ``omega_c`` and over ``[omega_c/10, pi/(2 ts)]``.

    Parameters
    ----------
    eso : ESOConfig
        The observer (its discretization: method, order, options, realization).
    omega_c_rad_s : float
        Gain crossover of the loop it serves (rad/s), below ``pi/(2 ts)``.
    points_per_decade : int
        Density of the band's log grid.

    Returns
    -------
    LoopOperatorAccuracy
    """
    wc = float(omega_c_rad_s)
    hi = math.pi / (2.0 * eso.ts_s)
    if not (math.isfinite(wc) and 0.0 < wc < hi):
        raise ValueError(f"omega_c_rad_s={omega_c_rad_s!r} is out of range: the crossover must lie in "
                         f"(0, pi/(2 ts)) = (0, {hi:.6g}) rad/s")
    w = np.concatenate([[wc], log_grid(wc / 10.0, hi, points_per_decade)])
    ops = []
    for op in eso_operators(eso):
        h = op.freqresp(np.concatenate([[0.0], w]))  # z = 1 first: exact poles/zeros of the integer parts
        mag, ph = operator_error(h[1:], w, op.r)
        im, ip = 1 + int(np.argmax(np.abs(mag[1:]))), 1 + int(np.argmax(np.abs(ph[1:])))
        ops.append(OperatorAccuracy(op.name, op.r, float(mag[0]), float(ph[0]), float(abs(mag[im])), float(w[im]),
                                    float(abs(ph[ip])), float(w[ip]), float(np.abs(h[0]))))
    return LoopOperatorAccuracy(eso.kind, _discretization(eso), eso.ts_s, wc, (wc / 10.0, hi), tuple(ops))


def loop_operator_accuracy(config: ADRCConfig, plant_b: float, plant_a: Sequence[float], *,
                           points_per_decade: int = POINTS_PER_DECADE) -> LoopOperatorAccuracy:
    """:func:`operator_accuracy` of ``config``'s observer at the crossover of its :func:`nominal_loop`.

    Parameters
    ----------
    config : ADRCConfig
        The controller (the configured gains, i.e. the gain scale K included).
    plant_b, plant_a
        The nominal plant (see :func:`nominal_loop`).
    points_per_decade : int
        Density of the band's log grid.

    Returns
    -------
    LoopOperatorAccuracy
    """
    wc = crossover_rad_s(nominal_loop(config, plant_b, plant_a))
    return operator_accuracy(config.eso, wc, points_per_decade=points_per_decade)
