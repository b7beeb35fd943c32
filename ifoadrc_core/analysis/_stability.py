"""Stability of IFO-ESO and IFO-ADRC: the paper's criteria and the exact discrete-time check.

Fractional characteristic functions whose exponents are rational are *commensurate*: with
``w = s^(1/q)`` (q the least common denominator) they become polynomials in w, and the system
is BIBO stable iff every root satisfies ``|arg w| > pi/(2 q)`` (Matignon; the paper's
Theorems ``th_IFO-ESO`` and ``th_closed-loop`` with ``q = q1 q2``). The polynomial degree grows
with q, so gamma must be a simple rational and the degree is capped (``MAX_DEGREE``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ._loop import ADRCLoop
from ..statespace import SS, DiscreteStability, discrete_stability, feedback_compose

MAX_DEGREE = 400
MAX_DENOMINATOR = 100

FracPoly = dict[Fraction, float]


def as_rational(x: float, name: str = "gamma", max_denominator: int = MAX_DENOMINATOR) -> Fraction:
    """``x`` as a fraction p/q with q <= max_denominator, or ValueError.

    Parameters
    ----------
    x : float
        The value.
    name : str
        Its name in the error.
    max_denominator : int
        Largest denominator q.

    Returns
    -------
    Fraction
    """
    f = Fraction(x).limit_denominator(max_denominator)
    if abs(float(f) - x) > 1e-12 * max(1.0, abs(x)):
        raise ValueError(f"{name}={x!r} is not a simple rational: need p/q with q <= {max_denominator}")
    return f


def _add(poly: FracPoly, e: Fraction, c: float) -> None:
    if c != 0.0:
        poly[e] = poly.get(e, 0.0) + c


def _mul(p: FracPoly, q: FracPoly) -> FracPoly:
    out: FracPoly = {}
    for e1, c1 in p.items():
        for e2, c2 in q.items():
            _add(out, e1 + e2, c1 * c2)
    return out


def _sum(*polys: FracPoly) -> FracPoly:
    out: FracPoly = {}
    for p in polys:
        for e, c in p.items():
            _add(out, e, c)
    return out


def evaluate(poly: FracPoly, s: np.ndarray) -> np.ndarray:
    """Value of ``sum c_e s^e`` (principal branch) at complex ``s``.

    Parameters
    ----------
    poly : FracPoly
        ``{exponent: coefficient}``.
    s : ndarray, complex
        Points of the s-plane.

    Returns
    -------
    ndarray, complex
    """
    s = np.asarray(s, dtype=complex)
    return sum(c * s ** float(e) for e, c in poly.items())


@dataclass(frozen=True)
class FractionalStability:
    """Verdict of a commensurate-order characteristic function.

    stable: every root of the w-polynomial has ``|arg w| > pi/(2 q)``;
    root_margin_rad: ``min |arg w_i| - pi/(2 q)`` (> 0 stable; in the w plane);
    q: commensurate denominator (``w = s^(1/q)``), degree: degree in w;
    s_roots: the roots on the principal Riemann sheet (``|arg w| < pi/q``) mapped to ``s = w^q``.
    """

    stable: bool
    root_margin_rad: float
    q: int
    degree: int
    w_roots: np.ndarray
    s_roots: np.ndarray
    criterion: str

    def __str__(self) -> str:
        word = "stable" if self.stable else "UNSTABLE"
        return (f"{self.criterion}: {word}, root margin {self.root_margin_rad:+.4g} rad "
                f"(q={self.q}, degree {self.degree})")


def commensurate_stability(poly: FracPoly, q: int | None = None, criterion: str = "",
                           max_degree: int = MAX_DEGREE) -> FractionalStability:
    """Roots of ``sum c_e s^e`` in ``w = s^(1/q)`` and the verdict ``|arg w| > pi/(2q)``.

    q: commensurate denominator (default: least common denominator of the exponents; any
    multiple gives the same verdict). Raises ValueError if the degree exceeds ``max_degree``.

    Parameters
    ----------
    poly : FracPoly
        ``{exponent: coefficient}`` with rational exponents.
    q : int, optional
        Commensurate denominator.
    criterion : str
        Label of the result.
    max_degree : int
        Largest polynomial degree in w.

    Returns
    -------
    FractionalStability
        The roots in w, the sector test and the verdict.
    """
    poly = {e: c for e, c in poly.items() if c != 0.0}
    if not poly:
        raise ValueError("the characteristic function is identically zero")
    lcd = math.lcm(*(e.denominator for e in poly))
    q = lcd if q is None else int(q)
    if q % lcd:
        raise ValueError(f"q={q} is not allowed: it must be a multiple of the exponents' common denominator {lcd}")
    top = max(poly)
    degree = int(top * q)
    if degree > max_degree:
        raise ValueError(
            f"degree {degree} of the polynomial in w = s^(1/{q}) exceeds max_degree={max_degree}: "
            "choose a simpler rational gamma")
    low = min(poly)
    # scale s = sigma s~ to balance the coefficients (arguments of the roots are unchanged)
    c_top, c_low = abs(poly[top]), abs(poly[low])
    sigma = (c_low / c_top) ** (1.0 / float(top - low)) if top > low else 1.0
    coeffs = np.zeros(degree + 1)
    for e, c in poly.items():
        coeffs[degree - int(e * q)] = c * sigma ** float(e)
    coeffs /= np.max(np.abs(coeffs))
    roots = np.roots(coeffs)
    nonzero = roots[np.abs(roots) > 1e-14]
    zero_roots = roots.size - nonzero.size
    args = np.abs(np.angle(nonzero)) if nonzero.size else np.array([np.pi])
    threshold = math.pi / (2 * q)
    margin_rad = (-threshold if zero_roots else float(np.min(args)) - threshold)
    w_roots = roots * sigma ** (1.0 / q)
    principal = w_roots[np.abs(np.angle(w_roots)) <= math.pi / q * (1 + 1e-12)]
    return FractionalStability(bool(margin_rad > 0), float(margin_rad), q, degree, w_roots,
                               principal ** q, criterion)


# ----------------------------------------------------------------------------------------------
# the paper's characteristic functions


def _ifo_parts(loop: ADRCLoop) -> tuple[Fraction, Fraction, int, int]:
    if loop.kind != "ifo":
        raise ValueError(f"kind={loop.kind!r} is not allowed: the theorems are stated for the IFO-ESO")
    g = as_rational(float(loop.gamma))
    return g, loop.m - loop.n * g, loop.m, loop.n


def eso_characteristic(loop: ADRCLoop) -> FracPoly:
    """``lambda(s) = s^{nu+gamma} (s^{n gamma} + sum_{i<n} beta_i s^{(n-i) gamma}) + beta_n s^gamma
    + beta_{n+1}``, ``nu = m - n gamma`` (``eq_32_``, the IFO-ESO error dynamics ``eq_30_``).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.

    Returns
    -------
    FracPoly
        ``{exponent: coefficient}``.
    """
    g, nu, m, n = _ifo_parts(loop)
    beta = loop.gains
    inner: FracPoly = {n * g: 1.0}
    for i in range(1, n):
        _add(inner, (n - i) * g, beta[i - 1])
    lam = _mul({nu + g: 1.0}, inner)
    _add(lam, g, beta[n - 1])
    _add(lam, Fraction(0), beta[n])
    return lam


def closed_loop_characteristic(loop: ADRCLoop) -> FracPoly:
    """``P(s)`` of Theorem ``th_closed-loop`` (``eq-19`` with ``w^{q1 q2} = s``):
    ``s^gamma (sum_{i<m} a_i s^i) (k_p + sum kd_i s^i + s^{n gamma} + sum_{i<=n} beta_i s^{(n-i) gamma})
    + (s^{n gamma} + k_p + sum kd_i s^i) lambda(s)``. Requires ``b = b0`` (the theorem's case).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.

    Returns
    -------
    FracPoly
        ``{exponent: coefficient}``.
    """
    g, nu, m, n = _ifo_parts(loop)
    if loop.plant_b != loop.b0:
        raise ValueError(f"plant_b={loop.plant_b!r} != b0={loop.b0!r}: Theorem th_closed-loop assumes b = b0")
    beta = loop.gains
    aux: FracPoly = {Fraction(0): loop.kp}
    for i, kd in enumerate(loop.kd, start=1):
        _add(aux, Fraction(i), kd)
    _add(aux, n * g, 1.0)
    first = dict(aux)
    for i in range(1, n + 1):
        _add(first, (n - i) * g, beta[i - 1])
    plant: FracPoly = {}
    for i, a in enumerate(loop.plant_a):
        _add(plant, g + i, a)
    return _sum(_mul(plant, first), _mul(aux, eso_characteristic(loop)))


def theorem_eso(loop: ADRCLoop, max_degree: int = MAX_DEGREE) -> FractionalStability:
    """Theorem ``th_IFO-ESO``: the IFO-ESO error dynamics (``eq_30_``) are BIBO stable iff the
    roots of ``eq_32_`` in ``w = s^(1/q)`` lie in ``|arg w| > pi/(2q)`` (checked exactly here;
    the paper argues it holds for every ``w_o > 0`` with bandwidth gains).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    max_degree : int
        Largest polynomial degree in w.

    Returns
    -------
    FractionalStability
        The roots in w, the sector test and the verdict.
    """
    return commensurate_stability(eso_characteristic(loop), criterion="th_IFO-ESO (eq_32_)",
                                  max_degree=max_degree)


def theorem_closed_loop(loop: ADRCLoop, paper_q: bool = False,
                        max_degree: int = MAX_DEGREE) -> FractionalStability:
    """Theorem ``th_closed-loop``: roots of ``eq-19`` in w with ``|arg w| > pi/(2 q)``.

    paper_q: use the paper's ``q = q1 q2`` (``nu = p1/q1``, ``gamma = p2/q2``) instead of the
    least common denominator (same verdict, larger degree).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    paper_q : bool
        Use q = q1 q2 of the paper.
    max_degree : int
        Largest polynomial degree in w.

    Returns
    -------
    FractionalStability
        The roots in w, the sector test and the verdict.
    """
    poly = closed_loop_characteristic(loop)
    q = None
    if paper_q:
        g, nu, _, _ = _ifo_parts(loop)
        q = nu.denominator * g.denominator
    return commensurate_stability(poly, q=q, criterion="th_closed-loop (eq-19)", max_degree=max_degree)


# ----------------------------------------------------------------------------------------------
# Proposition prop:stable (m = n = 2): the Routh conditions as printed and recomputed


def routh_first_column(coeffs: list[float] | np.ndarray) -> np.ndarray:
    """First column of the Routh array of ``c_0 s^N + c_1 s^{N-1} + ... + c_N`` (no special
    cases: a zero pivot gives inf/nan, which counts as not stable).

    Parameters
    ----------
    coeffs : sequence of float
        ``c_0 .. c_N``, highest power first.

    Returns
    -------
    ndarray
        The first column (all > 0: stable).
    """
    c = np.asarray(coeffs, dtype=float)
    N = c.size - 1
    width = N // 2 + 1
    rows = [np.zeros(width), np.zeros(width)]
    rows[0][: c[0::2].size] = c[0::2]
    rows[1][: c[1::2].size] = c[1::2]
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(N - 1):
            a, b = rows[-2], rows[-1]
            new = np.zeros(width)
            new[:-1] = (b[0] * a[1:] - a[0] * b[1:]) / b[0]
            rows.append(new)
    return np.array([r[0] for r in rows])


@dataclass(frozen=True)
class PropositionCheck:
    """Proposition ``prop:stable``: boundary polynomials ``1P = A0 s^2 + A1 s + A2`` and
    ``2P = B0 s^5 + ... + B5`` (``eq-69``) and the Routh column ``B0, B1, C1..C4`` (``eq-73``).

    printed: the C's from the printed N5..N7/D5..D7; routh: the C's recomputed from the B's;
    stable_printed / stable_routh: the proposition's conditions with either set of C's.
    """

    A: tuple[float, float, float]
    B: tuple[float, ...]
    printed: tuple[float, float, float, float]
    routh: tuple[float, float, float, float]
    stable_printed: bool
    stable_routh: bool


def proposition_stable(a0: float, a1: float, kp: float, omega_o: float) -> PropositionCheck:
    """The conditions of Proposition ``prop:stable`` (m = n = 2, ``beta = (3w, 3w^2, w^3)``).

    Printed ``N6`` has ``- 3 a1 a0 kp - 9 a0 kp`` where the Routh array gives
    ``- 3 a1 a0 kp w_o - 9 a0 kp w_o^2`` (``D7``, which is ``N6/w_o``, is printed right); the two
    agree when ``a0 = 0`` (Section V).

    Parameters
    ----------
    a0 : float
        Plant coefficient a_0.
    a1 : float
        Plant coefficient a_1.
    kp : float
        Proportional gain K_fp.
    omega_o : float
        Observer bandwidth (rad/s).

    Returns
    -------
    PropositionCheck
        Each printed condition, its value and the verdict.
    """
    w = omega_o
    A = (1 + kp + 3 * (1 + kp) * w,
         a1 * (1 + kp + 3 * w + 3 * w ** 2),
         a0 * (1 + kp + 3 * w + 3 * w ** 2) + 3 * (1 + kp) * w ** 2 + (1 + kp) * w ** 3)
    B = (1.0, a1 + 3 * w, a0 + kp + 3 * a1 * w + 3 * w ** 2,
         a1 * kp + 3 * a0 * w + 3 * kp * w + 3 * a1 * w ** 2 + w ** 3,
         a0 * kp + 3 * a0 * w ** 2 + 3 * kp * w ** 2, kp * w ** 3)
    N5 = a0 * a1 + 3 * a1 ** 2 * w + 9 * a1 * w ** 2 + 8 * w ** 3
    D5 = a1 + 3 * w
    N6 = (3 * a1 * (a0 ** 2 + a1 ** 2 * kp) * w + (9 * a0 * a1 ** 2 + 15 * a1 ** 2 * kp) * w ** 2
          + a1 * (10 * a0 + 9 * a1 ** 2 + 18 * kp) * w ** 3 + 30 * a1 ** 2 * w ** 4 + 33 * a1 * w ** 5
          + 8 * w ** 6 - 3 * a1 * a0 * kp - 9 * a0 * kp - 3 * a0 * w ** 4)
    D6 = N5
    N7 = (3 * (a0 ** 3 * a1 * kp + a0 * a1 ** 3 * kp ** 2)
          + (9 * a0 ** 2 * a1 ** 2 * kp + 15 * a0 * a1 ** 2 * kp ** 2) * w
          + (9 * a0 ** 3 * a1 + 9 * a0 ** 2 * a1 * kp + 18 * a0 * a1 ** 3 * kp + 9 * a0 * a1 * kp ** 2
             + 9 * a1 ** 3 * kp ** 2) * w ** 2
          + (27 * a0 ** 2 * a1 ** 2 + 96 * a0 * a1 ** 2 * kp - 24 * a0 * kp ** 2 + 42 * a1 ** 2 * kp ** 2) * w ** 3
          + (30 * a0 ** 2 * a1 + 27 * a0 * a1 ** 3 + 108 * a0 * a1 * kp + 18 * a1 ** 3 * kp
             + 48 * a1 * kp ** 2) * w ** 4
          + (90 * a0 * a1 ** 2 + 54 * a1 ** 2 * kp) * w ** 5 + (99 * a0 * a1 + 48 * a1 * kp) * w ** 6
          + 24 * a0 * w ** 7 - 3 * a0 ** 2 * a1 * kp ** 2 - 9 * a0 ** 2 * kp ** 2 * w
          - 30 * a0 ** 2 * kp * w ** 3 - 9 * a0 ** 2 * w ** 5)
    D7 = (3 * a1 * (a0 ** 2 + a1 ** 2 * kp) + (9 * a0 * a1 ** 2 + 15 * a1 ** 2 * kp) * w
          + a1 * (10 * a0 + 9 * a1 ** 2 + 18 * kp) * w ** 2 + 30 * a1 ** 2 * w ** 3 + 33 * a1 * w ** 4
          + 8 * w ** 5 - 3 * a1 * a0 * kp - 9 * a0 * kp * w - 3 * a0 * w ** 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        printed = (N5 / D5, N6 / D6, N7 / D7, kp * w ** 3)
    col = routh_first_column(B)
    routh = tuple(float(x) for x in col[2:6])

    def ok(C) -> bool:
        return bool(A[0] > 0 and A[1] >= 0 and A[2] > 0 and B[0] > 0 and B[1] > 0
                    and C[0] > 0 and C[1] > 0 and C[2] >= 0 and C[3] > 0)

    return PropositionCheck(A, B, tuple(float(x) for x in printed), routh, ok(printed), ok(routh))


# ----------------------------------------------------------------------------------------------
# exact discrete-time check of an implemented controller


def discrete_loop_stability(controller: SS, plant: SS) -> DiscreteStability:
    """Eigenvalues of the composed discrete closed loop of ``controller`` (``[r, y] -> u``, e.g.
    ``ADRCController.linear_realization()``) and a discrete ``plant`` (e.g. ZOH).

    Parameters
    ----------
    controller : SS
        Discrete controller with inputs ``[r, y]`` and output u (``ADRCController.linear_realization``).
    plant : SS
        Discrete plant with inputs ``[u]`` or ``[u, d]`` and output y.

    Returns
    -------
    DiscreteStability
    """
    A, _, _, _ = feedback_compose(controller, plant)
    return discrete_stability(A)
