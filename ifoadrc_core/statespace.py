"""State-space realizations ``(A, B, C, D)``: frequency response, composition, DC gain, stability.

The bottom layer shared by ``fractional``, ``observers``, ``controllers`` and ``analysis``. A
realization is an :class:`SS` (a named tuple, so ``A, B, C, D = sys`` works) of 2-D float arrays
in the scipy/python-control layout::

    x' = A x + B u      (continuous)   or   x[k+1] = A x[k] + B u[k]   (discrete)
    y  = C x + D u

with A (k, k), B (k, p), C (q, k), D (q, p). Any 4-tuple of array-likes is accepted where an
``SS`` is expected.

Frequency responses follow python-control: an array of shape ``(q, p, N)`` (outputs, inputs,
frequency), frequency axis last.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["SS", "as_ss", "ss_freqresp", "series", "delay_feedthrough", "feedback_compose", "dc_gain",
           "DiscreteStability", "discrete_stability", "solve_equilibrated"]


class SS(NamedTuple):
    """A state-space realization ``(A, B, C, D)``.

    Parameters
    ----------
    A : ndarray, shape (k, k)
        State matrix.
    B : ndarray, shape (k, p)
        Input matrix.
    C : ndarray, shape (q, k)
        Output matrix.
    D : ndarray, shape (q, p)
        Feedthrough matrix.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def as_ss(sys: SS | tuple) -> SS:
    """Validate a realization and return it as float 2-D arrays.

    Parameters
    ----------
    sys : SS or tuple of 4 array-likes
        ``(A, B, C, D)``.

    Returns
    -------
    SS
        The same realization with float arrays of at least two dimensions.

    Raises
    ------
    ValueError
        If the shapes are not A (k,k), B (k,p), C (q,k), D (q,p).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in sys)
    k = A.shape[0]
    if A.shape != (k, k) or B.shape[0] != k or C.shape[1] != k or D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(
            f"(A, B, C, D) shapes {A.shape}, {B.shape}, {C.shape}, {D.shape} are inconsistent: need "
            "A (k,k), B (k,p), C (q,k), D (q,p)")
    return SS(A, B, C, D)


def ss_freqresp(sys: SS | tuple, w_rad_s: np.ndarray, ts_s: float | None = None) -> np.ndarray:
    """Frequency response ``H = C (xI - A)^-1 B + D``.

    Parameters
    ----------
    sys : SS
        Realization with p inputs and q outputs.
    w_rad_s : array_like, shape (N,)
        Angular frequencies (rad/s).
    ts_s : float, optional
        Sample period (s): ``x = exp(j w ts_s)`` (discrete system). ``None``: ``x = j w``
        (continuous system).

    Returns
    -------
    ndarray, complex, shape (q, p, N)
        ``H[i, j, n]`` is the response of output i to input j at ``w_rad_s[n]``.
    """
    A, B, C, D = as_ss(sys)
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    x = 1j * w if ts_s is None else np.exp(1j * w * ts_s)
    k = A.shape[0]
    if k == 0:
        return np.moveaxis(np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy(), 0, -1)
    lhs = x[:, None, None] * np.eye(k)[None] - A[None]
    sol = np.linalg.solve(lhs, np.broadcast_to(B.astype(complex), (w.size,) + B.shape))
    return np.moveaxis(C[None] @ sol + D[None], 0, -1)


def series(first: SS | tuple, second: SS | tuple) -> SS:
    """Series connection: ``second`` driven by the output of ``first``.

    Parameters
    ----------
    first, second : SS
        Realizations with matching sizes (outputs of ``first`` = inputs of ``second``).

    Returns
    -------
    SS
        ``H = H_second H_first``, state ``[x_first; x_second]``.
    """
    A1, B1, C1, D1 = as_ss(first)
    A2, B2, C2, D2 = as_ss(second)
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    return SS(A, np.vstack([B1, B2 @ D1]), np.hstack([D2 @ C1, C2]), D2 @ D1)


def delay_feedthrough(sys: SS | tuple) -> SS:
    """Strictly proper version ``C (zI - A)^-1 B + D z^-1`` of a discrete SISO block.

    The impulse response keeps h[k] for k >= 2, h[1] becomes h[1] + h[0] and h[0] becomes 0; one
    extra state holds the previous input.

    Parameters
    ----------
    sys : SS
        Discrete SISO realization.

    Returns
    -------
    SS
        Realization with ``D = 0`` and one state more.
    """
    A, B, C, D = as_ss(sys)
    k = A.shape[0]
    A2 = np.zeros((k + 1, k + 1))
    A2[:k, :k] = A
    B2 = np.vstack([B, np.ones((1, 1))])
    C2 = np.hstack([C, D])
    return SS(A2, B2, C2, np.zeros((1, 1)))


def feedback_compose(controller: SS | tuple, plant: SS | tuple) -> SS:
    """Close the loop of a controller ``[r, y] -> u`` around a plant ``[u, w...] -> y``.

    The same algebra holds for continuous (``x'``) and discrete (``x[k+1]``) systems::

        controller:  x_c+ = A_c x_c + B_c [r; y],   u = C_c x_c + D_c [r; y]
        plant:       x_p+ = A_p x_p + B_p [u; w],   y = C_p x_p + D_p [u; w]

    Parameters
    ----------
    controller : SS
        Two inputs (reference r, measurement y), one output u.
    plant : SS
        Inputs ``[u, w_1, ...]`` (first column u, further columns exogenous inputs w), one
        output y.

    Returns
    -------
    SS
        Closed loop with state ``[x_c; x_p]``, inputs ``[r, w...]``, outputs ``[y, u]``.

    Raises
    ------
    ValueError
        If the sizes do not fit or the loop is algebraically singular (``1 - D_pu D_cy = 0``).
    """
    Ac, Bc, Cc, Dc = as_ss(controller)
    Ap, Bp, Cp, Dp = as_ss(plant)
    if Bc.shape[1] != 2 or Cc.shape[0] != 1:
        raise ValueError(f"controller has {Bc.shape[1]} inputs and {Cc.shape[0]} outputs: need inputs [r, y], output u")
    if Cp.shape[0] != 1:
        raise ValueError(f"plant has {Cp.shape[0]} outputs: need one output y")
    kc, kp, nw = Ac.shape[0], Ap.shape[0], Bp.shape[1] - 1
    dcr, dcy = Dc[0, 0], Dc[0, 1]
    dpu, dpw = Dp[0, 0], Dp[0, 1:]
    den = 1.0 - dpu * dcy
    if abs(den) < 1e-12:
        raise ValueError(f"the loop is algebraically singular: 1 - D_pu D_cy = {den:g}")
    # y = Cy x + Dy [r; w],  x = [xc; xp]
    Cy = np.hstack([dpu * Cc, Cp]) / den
    Dy = np.concatenate([[dpu * dcr], dpw]) / den
    # u = Cc xc + dcr r + dcy y
    Cu = np.hstack([Cc, np.zeros((1, kp))]) + dcy * Cy
    Du = np.concatenate([[dcr], np.zeros(nw)]) + dcy * Dy
    A = np.zeros((kc + kp, kc + kp))
    A[:kc, :kc] = Ac
    A[kc:, kc:] = Ap
    A[:kc] += np.outer(Bc[:, 1], Cy)
    A[kc:] += np.outer(Bp[:, 0], Cu)
    B = np.zeros((kc + kp, 1 + nw))
    B[:kc, 0] = Bc[:, 0]
    B[:kc] += np.outer(Bc[:, 1], Dy)
    B[kc:] += np.outer(Bp[:, 0], Du)
    B[kc:, 1:] += Bp[:, 1:]
    C = np.vstack([Cy, Cu])
    D = np.vstack([Dy, Du])
    return SS(A, B, C, D)


@dataclass(frozen=True)
class DiscreteStability:
    """Eigenvalue check of a discrete system ``x[k+1] = A x[k]``: stable iff the spectral radius < 1.

    Parameters
    ----------
    stable : bool
        ``spectral_radius < 1 - tol``.
    spectral_radius : float
        Largest eigenvalue modulus.
    margin : float
        ``1 - spectral_radius`` (> 0: stable).
    dominant : complex
        The eigenvalue of largest modulus.
    eigenvalues : ndarray
        All eigenvalues of A.
    """

    stable: bool
    spectral_radius: float
    margin: float
    dominant: complex
    eigenvalues: np.ndarray

    def __str__(self) -> str:
        word = "stable" if self.stable else "UNSTABLE"
        return f"{word}: spectral radius {self.spectral_radius:.9f} (margin {self.margin:.3e})"


def discrete_stability(A: np.ndarray, tol: float = 1e-12) -> DiscreteStability:
    """Stability of ``x[k+1] = A x[k]`` from the eigenvalues of A.

    Parameters
    ----------
    A : ndarray, shape (k, k)
        State matrix.
    tol : float
        Stable iff the spectral radius is below ``1 - tol``.

    Returns
    -------
    DiscreteStability
    """
    eig = np.linalg.eigvals(np.asarray(A, dtype=float))
    if eig.size == 0:
        return DiscreteStability(True, 0.0, 1.0, 0j, eig)
    i = int(np.argmax(np.abs(eig)))
    rho = float(np.abs(eig[i]))
    return DiscreteStability(rho < 1.0 - tol, rho, 1.0 - rho, complex(eig[i]), eig)


def solve_equilibrated(M: np.ndarray, B: np.ndarray, sweeps: int = 6, refine: int = 3) -> np.ndarray:
    """``solve(M, B)`` per frequency after Ruiz row/column equilibration and iterative refinement.

    The residuals of the refinement are formed in extended precision (``clongdouble``): the loop
    equations cancel large terms at low frequency and their entries span ``1 .. w_o^3``.

    Parameters
    ----------
    M : ndarray, complex, shape (N, k, k)
        One matrix per frequency.
    B : ndarray, complex, shape (N, k, p)
        Right-hand sides.
    sweeps : int
        Equilibration sweeps.
    refine : int
        Refinement steps.

    Returns
    -------
    ndarray, complex, shape (N, k, p)
    """
    N, k, _ = M.shape
    r = np.ones((N, k))
    c = np.ones((N, k))
    A = M.copy()
    for _ in range(sweeps):
        ri = 1.0 / np.sqrt(np.max(np.abs(A), axis=2))
        A *= ri[:, :, None]
        ci = 1.0 / np.sqrt(np.max(np.abs(A), axis=1))
        A *= ci[:, None, :]
        r *= ri
        c *= ci
    rb = B * r[:, :, None]
    y = np.linalg.solve(A, rb)
    A_ext, rb_ext = A.astype(np.clongdouble), rb.astype(np.clongdouble)
    y_ext = y.astype(np.clongdouble)
    for _ in range(refine):
        res = rb_ext - A_ext @ y_ext
        y_ext = y_ext + np.linalg.solve(A, res.astype(complex))
    return (y_ext * c[:, :, None]).astype(complex)


def dc_gain(sys: SS | tuple, ts_s: float | None = None, tol: float = 1e-10) -> np.ndarray:
    """Steady-state gain of a realization.

    Parameters
    ----------
    sys : SS
        Realization with p inputs and q outputs.
    ts_s : float, optional
        Sample period (s) of a discrete system: gain ``C (I - A)^-1 B + D``. ``None``: continuous
        system, gain ``-C A^-1 B + D``.
    tol : float
        An eigenvalue of A within ``tol`` of 1 (discrete) or 0 (continuous) is an integrator.

    Returns
    -------
    ndarray, shape (q, p)
        The gain; ``inf`` everywhere when A has an integrator (whether or not it is visible from
        the input and output).
    """
    A, B, C, D = as_ss(sys)
    k = A.shape[0]
    if k == 0:
        return D.copy()
    eig = np.linalg.eigvals(A)
    if np.min(np.abs(eig - (1.0 if ts_s is not None else 0.0))) < tol:
        return np.full(D.shape, np.inf)
    lhs = (np.eye(k) - A) if ts_s is not None else -A
    x = solve_equilibrated(lhs[None].astype(complex), B[None].astype(complex))[0].real
    return C @ x + D
