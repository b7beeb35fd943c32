"""Discrete-time approximations of the fractional operator s^r.

    s^r = s^k * s^(r - k),   k = trunc(r),   0 <= |r - k| < 1,

the fractional part s^(r-k) by one of three methods and the integer part s^k by a second-order
rule (``_integer``: BDF2 by default; integrators keep exact poles at z = 1):

* ``"irid"``: Chen's impulse-response-invariant discretization + Prony fit of order N (the
  method the paper uses for s^gamma, 8000 Hz, N = 7 in Section V, N = 5 on the motor),
  options ``window`` (samples, default 200) and ``h0`` (default (7 ts/8)^|r - k|);
* ``"oustaloup"``: Oustaloup's recursive filter, N pole/zero pairs on ``band`` = (w_b, w_h)
  rad/s (default (0.01, 0.8 pi/ts); the observers' default is the fixed band (0.01, 1e4) rad/s,
  ``observers.ESO_OUSTALOUP_BAND_RAD_S``), Tustin prewarped at ``prewarp_rad_s`` (default
  sqrt(w_b w_h)), in second-order sections;
* ``"gl"``: Grünwald–Letnikov FIR with ``memory`` M samples (10..100000, default 1000).

In the paper these are the observer's fractional integrators s^-gamma of ``eq_10`` (z^(gamma) =
Az + ...) and the operator s^(m - n gamma + gamma) of ``eq:ABC`` (s^1.25 for m = n = 2,
gamma = 0.75, the example of Section V), hence r in {-0.75, 0.75, 0.25, 1.25} in the accuracy table.

Every result is a :class:`FractionalFilter` (``step``, ``reset``, ``filter``, ``freqresp``,
``ss``, ``poles``, ``zeros``, ``state``). At 8 kHz IRID N = 7 is accurate to 1 dB / 5 deg over
about 50-2000 rad/s, Oustaloup N = 7 to 0.5 dB / 3 deg over 1-1000 rad/s (``ifoadrc accuracy``).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..validation import check_choice, check_int, check_positive
from ._checks import check_band, check_r, check_ts
from ._filter import FractionalFilter
from ._gl import gl_weights
from ._integer import INTEGER_RULES, integer_sections
from ._irid import irid_fraction, prony, sampled_impulse_response
from ._oustaloup import oustaloup_analog, oustaloup_fraction

__all__ = ["discretize", "FractionalFilter", "METHODS", "INTEGER_RULES", "ORDER_RANGE", "default_oustaloup_band",
           "sampled_impulse_response", "prony", "gl_weights", "oustaloup_analog"]

METHODS = ("irid", "oustaloup", "gl")
ORDER_RANGE = (2, 12)
MEMORY_RANGE = (10, 100_000)
WINDOW_MAX = 100_000
DEFAULT_MEMORY = 1000
OPTIONS = {
    "irid": ("window", "h0", "integer_rule"),
    "oustaloup": ("band", "prewarp_rad_s", "integer_rule"),
    "gl": ("memory", "integer_rule"),
}


def default_oustaloup_band(ts_s: float) -> tuple[float, float]:
    """Default Oustaloup band (w_b, w_h) = (0.01, 0.8 pi/ts) rad/s.

    With N = 7 at 8 kHz the error is within 0.5 dB / 3 deg over 1-1000 rad/s (``ifoadrc accuracy``):
    the band edges lie two decades below 1 rad/s and about 1.3 decades above 1000 rad/s.

    Parameters
    ----------
    ts_s : float
        Sampling period (s).

    Returns
    -------
    tuple of float
        ``(w_b, w_h)`` in rad/s.
    """
    return 0.01, 0.8 * math.pi / ts_s


def discretize(r: float, ts_s: float, method: str = "irid", order: int | None = None,
               **options: Any) -> FractionalFilter:
    """Discrete approximation of s^r (r real, nonzero) sampled with period ``ts_s`` (s).

    ``order`` is the IIR order N (2..12, default 7) of ``irid``/``oustaloup``; ``gl`` takes
    ``memory`` instead. Options: see the module docstring; ``integer_rule`` in
    ``INTEGER_RULES`` (default ``"bdf2"``). Raises ``ValueError`` (one line: argument, value,
    allowed range) for bad arguments, an unstable fractional part (a pole with |z| >= 1) or an
    IRID differentiator whose fit is not minimum phase.

    Parameters
    ----------
    r : float
        Order of s^r (real, nonzero).
    ts_s : float
        Sampling period (s).
    method : {"irid", "oustaloup", "gl"}
        Discretization of the fractional part.
    order : int, optional
        IIR order N of ``irid``/``oustaloup`` (2..12, default 7); not for ``gl``.
    **options
        ``window``, ``h0`` (irid), ``band``, ``prewarp_rad_s`` (oustaloup), ``memory`` (gl),
        ``integer_rule`` (all).

    Returns
    -------
    FractionalFilter
    """
    r = check_r(r)
    ts_s = check_ts(ts_s)
    method = check_choice("method", method, METHODS)
    unknown = sorted(set(options) - set(OPTIONS[method]))
    if unknown:
        raise ValueError(f"{unknown[0]}={options[unknown[0]]!r} is out of range: method {method!r} takes the "
                         f"options {', '.join(OPTIONS[method])}")
    k = int(math.trunc(r))
    rf = r - k
    rule = check_choice("integer_rule", options.get("integer_rule", "bdf2"), INTEGER_RULES)
    if k > 0 and rule == "tustin":
        raise ValueError(f"integer_rule='tustin' is out of range for r={r:g}: a Tustin differentiator has a pole "
                         f"at z = -1; choose 'bdf2' or 'backward'")
    resolved: dict[str, Any] = {"integer_rule": rule}
    fir = None
    if method == "gl":
        if order is not None:
            raise ValueError(f"order={order!r} is out of range: method 'gl' has no IIR order; "
                             f"give memory (an integer in {MEMORY_RANGE[0]}..{MEMORY_RANGE[1]})")
        memory = check_int("memory", options.get("memory", DEFAULT_MEMORY), *MEMORY_RANGE,
                           "the Grünwald–Letnikov memory (samples) must be an integer in "
                           f"{MEMORY_RANGE[0]}..{MEMORY_RANGE[1]}", integral_float=True)
        resolved["memory"] = memory
        order = memory
        frac_sos = np.zeros((0, 6))
        if rf != 0.0:
            fir = gl_weights(rf, memory) * ts_s ** (-rf)
    else:
        order = check_int("order", 7 if order is None else order, *ORDER_RANGE,
                          f"the IIR order must be an integer in {ORDER_RANGE[0]}..{ORDER_RANGE[1]}", integral_float=True)
        if method == "irid":
            a = abs(rf)
            window = check_int("window", options.get("window", 200), 2 * order + 2, WINDOW_MAX,
                               f"the IRID window (samples, >= 2*order+2 for order={order}) must be an integer in "
                               f"{2 * order + 2}..{WINDOW_MAX}", integral_float=True)
            h0_default = (7.0 * ts_s / 8.0) ** a if rf != 0.0 else 1.0
            h0 = check_positive("h0", options.get("h0", h0_default), "the IRID h[0]")
            resolved.update(window=window, h0=h0)
            frac_sos = irid_fraction(rf, ts_s, order, window, h0)[0] if rf != 0.0 else np.zeros((0, 6))
        else:
            nyquist = math.pi / ts_s
            band = check_band("band", options.get("band", default_oustaloup_band(ts_s)))
            w0 = check_positive("prewarp_rad_s", options.get("prewarp_rad_s", math.sqrt(band[0] * band[1])),
                                "the Tustin prewarp frequency", upper=nyquist, unit=" rad/s (Nyquist)")
            resolved.update(band=band, prewarp_rad_s=w0)
            frac_sos = oustaloup_fraction(rf, ts_s, order, band, w0)[0] if rf != 0.0 else np.zeros((0, 6))
    if frac_sos.shape[0]:
        poles = np.concatenate([np.roots(sec[3:]) for sec in frac_sos])
        if np.any(np.abs(poles) >= 1.0):
            raise ValueError(f"r={r:g} is out of range for method {method!r} with order={order}, "
                             f"{', '.join(f'{k_}={v!r}' for k_, v in resolved.items())}, ts_s={ts_s:g}: the fractional "
                             f"part has a pole with |z| = {np.abs(poles).max():.17g} >= 1 (rounding); all poles must be |z| < 1")
    int_sos, gain = integer_sections(k, ts_s, rule)
    sos = np.vstack([frac_sos, int_sos]) if int_sos.shape[0] else frac_sos
    return FractionalFilter(r=r, ts_s=ts_s, method=method, order=order, integer_order=k, sos=sos,
                            gain=gain, fir=fir, options=resolved)
