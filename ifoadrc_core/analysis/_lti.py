"""State-space helpers: ZOH plant, frequency response, feedback composition, discrete stability.

A realization is a tuple ``(A, B, C, D)`` of 2-D numpy arrays (scipy/python-control layout).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SS = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def as_ss(sys: SS) -> SS:
    """Validate ``(A, B, C, D)`` and return float 2-D arrays."""
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in sys)
    k = A.shape[0]
    if A.shape != (k, k) or B.shape[0] != k or C.shape[1] != k or D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(
            f"(A, B, C, D) shapes {A.shape}, {B.shape}, {C.shape}, {D.shape} are inconsistent: need "
            "A (k,k), B (k,p), C (q,k), D (q,p)")
    return A, B, C, D


def plant_ss_continuous(b: float, a: tuple[float, ...]) -> SS:
    """``b / (s^m + a_{m-1} s^{m-1} + ... + a_0)`` in the states ``(y, y', ..., y^(m-1))``
    (``ifoadrc_core.plants.LTIPlantParams.continuous_ss``)."""
    from ifoadrc_core.plants import LTIPlantParams

    return LTIPlantParams(a=tuple(a), b=b, ts_s=1.0).continuous_ss()


def plant_ss_zoh(b: float, a: tuple[float, ...], ts_s: float) -> SS:
    """The plant discretized exactly with a zero-order hold, the realization ``LTIPlant`` steps
    (``ifoadrc_core.plants.zoh_matrices``): ``x[k+1] = Phi x + Gamma b u``, ``y = x_0``."""
    from ifoadrc_core.plants import LTIPlantParams, zoh_matrices

    phi, gam = zoh_matrices(LTIPlantParams(a=tuple(a), b=b, ts_s=ts_s))
    m = phi.shape[0]
    C = np.zeros((1, m))
    C[0, 0] = 1.0
    return phi, (gam * b).reshape(m, 1), C, np.zeros((1, 1))


def ss_freqresp(sys: SS, w_rad_s: np.ndarray, ts_s: float | None = None) -> np.ndarray:
    """``H = C (xI - A)^-1 B + D`` with ``x = jw`` (continuous) or ``exp(j w ts)`` (discrete).

    Returns an array of shape ``(N, q, p)``.
    """
    A, B, C, D = as_ss(sys)
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    x = 1j * w if ts_s is None else np.exp(1j * w * ts_s)
    k = A.shape[0]
    if k == 0:
        return np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy()
    lhs = x[:, None, None] * np.eye(k)[None] - A[None]
    sol = np.linalg.solve(lhs, np.broadcast_to(B.astype(complex), (w.size,) + B.shape))
    return C[None] @ sol + D[None]


def feedback_compose(controller: SS, plant: SS) -> SS:
    """Close the loop of a controller ``[r, y] -> u`` around a plant ``[u, w...] -> y``.

    controller: ``x_c+ = A_c x_c + B_c [r; y]``, ``u = C_c x_c + D_c [r; y]`` (B_c, D_c have two
    columns: reference, measurement). plant: ``x_p+ = A_p x_p + B_p [u; w]``,
    ``y = C_p x_p + D_p [u; w]`` (first input column u, further columns exogenous w).
    The same algebra holds for continuous (``x'``) and discrete (``x[k+1]``) systems.
    Returns ``(A, B, C, D)`` with state ``[x_c; x_p]``, inputs ``[r, w...]``, outputs ``[y, u]``.
    Raises ValueError if the loop is algebraically singular (``1 - D_pu D_cy = 0``).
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
    return A, B, C, D


@dataclass(frozen=True)
class DiscreteStability:
    """Eigenvalue check of a discrete closed loop: stable iff the spectral radius is < 1.

    margin = ``1 - spectral_radius`` (> 0 stable); dominant = the eigenvalue of largest modulus.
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
    """Stability of ``x[k+1] = A x[k]`` from its eigenvalues."""
    eig = np.linalg.eigvals(np.asarray(A, dtype=float))
    if eig.size == 0:
        return DiscreteStability(True, 0.0, 1.0, 0j, eig)
    i = int(np.argmax(np.abs(eig)))
    rho = float(np.abs(eig[i]))
    return DiscreteStability(rho < 1.0 - tol, rho, 1.0 - rho, complex(eig[i]), eig)


def dc_gain(sys: SS, ts_s: float | None = None, tol: float = 1e-10) -> np.ndarray:
    """Steady-state gain ``C (I - A)^-1 B + D`` (discrete) or ``-C A^-1 B + D`` (continuous);
    ``inf`` when A has an eigenvalue within ``tol`` of 1 (discrete) or 0 (continuous), i.e. an
    integrator (whether or not it is visible from the input and output)."""
    A, B, C, D = as_ss(sys)
    k = A.shape[0]
    if k == 0:
        return D.copy()
    eig = np.linalg.eigvals(A)
    if np.min(np.abs(eig - (1.0 if ts_s is not None else 0.0))) < tol:
        return np.full(D.shape, np.inf)
    lhs = (np.eye(k) - A) if ts_s is not None else -A
    from ._loop import _solve_equilibrated

    x = _solve_equilibrated(lhs[None].astype(complex), B[None].astype(complex))[0].real
    return C @ x + D
