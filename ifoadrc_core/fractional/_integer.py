"""Integer-order factor s^k of the split s^r = s^k * s^(r-k) (k = trunc(r)).

Rules (``integer_rule`` option), each written for one factor s^(+-1):

* ``"bdf2"`` (default): second-order backward differentiation,
  s ~ (3 - 4 z^-1 + z^-2) / (2 ts) = (1 - z^-1)(3 - z^-1) / (2 ts); the integrator is its exact
  inverse 1/s ~ (2 ts / 3) / ((1 - z^-1)(1 - z^-1 / 3)). Error of the differentiator at
  theta = w ts: |D/(j w)| ~ 1 + theta^2 / 3, i.e. 0.18 dB and < 0.5 deg at 2000 rad/s, 8 kHz.
* ``"tustin"`` (integrators only): 1/s ~ (ts/2)(1 + z^-1)/(1 - z^-1), exact -90 deg, magnitude
  error -theta^2/12. As a differentiator it would put a pole on the unit circle at z = -1 and is
  refused.
* ``"backward"``: first-order backward difference s ~ (1 - z^-1)/ts (and its inverse). Its phase
  error w ts / 2 per factor (3.6 deg at 1000 rad/s, 8 kHz) misses the targets at r = 1.25; kept
  for comparison.

Integrator poles are stored as separate first-order sections [1, -1, 0], so they are exactly
z = 1 in floating point (integral action, infinite DC gain); differentiator zeros at z = 1 are
exact too (integer coefficients, the 1/ts factors go to the overall gain).
"""
from __future__ import annotations

import numpy as np

__all__ = ["INTEGER_RULES", "integer_sections"]

INTEGER_RULES = ("bdf2", "tustin", "backward")


def integer_sections(k: int, ts_s: float, rule: str) -> tuple[np.ndarray, float]:
    """The integer operator s^k by a second-order rule.

    Parameters
    ----------
    k : int
        Order (0, positive or negative).
    ts_s : float
        Sampling period (s).
    rule : str
        One of ``INTEGER_RULES``.

    Returns
    -------
    (sos, gain) : (ndarray, shape (n, 6), float)
    """
    if k == 0:
        return np.zeros((0, 6)), 1.0
    secs: list[list[float]] = []
    gain = 1.0
    for _ in range(abs(k)):
        if k > 0:
            if rule == "bdf2":
                secs.append([3.0, -4.0, 1.0, 1.0, 0.0, 0.0])
                gain /= 2.0 * ts_s
            elif rule == "backward":
                secs.append([1.0, -1.0, 0.0, 1.0, 0.0, 0.0])
                gain /= ts_s
            else:  # pragma: no cover - refused by discretize
                raise ValueError(f"integer_rule={rule!r} is out of range: a differentiator (r >= 1) "
                                 f"needs 'bdf2' or 'backward' ('tustin' puts a pole at z = -1)")
        else:
            if rule == "bdf2":
                secs.append([1.0, 0.0, 0.0, 1.0, -1.0, 0.0])
                secs.append([1.0, 0.0, 0.0, 1.0, -1.0 / 3.0, 0.0])
                gain *= 2.0 * ts_s / 3.0
            elif rule == "tustin":
                secs.append([1.0, 1.0, 0.0, 1.0, -1.0, 0.0])
                gain *= ts_s / 2.0
            else:
                secs.append([1.0, 0.0, 0.0, 1.0, -1.0, 0.0])
                gain *= ts_s
    return np.array(secs, dtype=float), gain
