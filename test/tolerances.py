"""Tolerances for comparing two *different* floating-point computations of one quantity.

Nothing here imports rclpy. The tests call these helpers so that the justification of a tolerance
lives in one place. Each bound is the first-order rounding-error bound of the computation (Higham,
*Accuracy and Stability of Numerical Algorithms*; Golub & Van Loan, *Matrix Computations*) times
a stated safety factor ``C``: large enough that two correct implementations (another BLAS kernel,
thread count, summation order, LAPACK path) always agree, many orders of magnitude below the
error of any real bug the tests look for (a wrong sign, term, gain or composition changes the
compared value by >= 1e-6 relative in every test that uses these).

Where the same operations run in the same order (one code path against itself: ROS stack vs the
in-process engine running the same Python objects, chunked vs unchunked packing, a reset
replaying the same arithmetic) the tests compare bit for bit and need none of this.

Kernels: numpy and scipy here each load a scipy-openblas build with runtime kernel selection
(``OPENBLAS_CORETYPE``; ``tools/blas_matrix.sh`` runs the suite under several). Different kernels
use different FMA/SIMD blockings, so BLAS-3/LAPACK results differ in the last bits, and the
eigenvalues of a non-normal matrix differ by about kappa * eps * ||A|| (measured 1.5e-12 on a
spectral radius of 0.998 whose bound below is 1.2e-10).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg

EPS = float(np.finfo(float).eps)  # 2.22e-16: unit roundoff u = EPS / 2

#: Safety factor over the first-order bounds below (which already carry the dimension factor
#: of the algorithm): covers the two independent computations being compared (x2) and the
#: modest polynomial p(n) in the backward-error bounds of Hessenberg-QR / LU (x5).
C_DEFAULT = 10.0


def eig_condition(A) -> tuple[np.ndarray, np.ndarray, float]:
    """Eigenvalues, their condition numbers kappa_i = ||y_i|| ||x_i|| / |y_i^H x_i| and ||A||_2,
    all of the *balanced* matrix.

    LAPACK's dgeev (numpy.linalg.eig/eigvals, scipy.linalg.eig) balances first (dgebal: a
    permutation and a diagonal similarity D^-1 A D), so its backward error is p(n) eps ||A_bal||
    and the eigenvalue error kappa_bal * p(n) eps ||A_bal||. The closed loops of the tests mix
    states of very different units (||A||_2 up to 1e9, ~5 balanced): the unbalanced product
    kappa * eps * ||A|| would exceed 1 and mean nothing. Elementwise relative rounding of the
    entries of A (composing the same loop in another order) is invariant under the diagonal
    scaling, so it is covered by the same bound.
    """
    A = np.asarray(A, dtype=float)
    Ab, _ = scipy.linalg.matrix_balance(A, permute=True, separate=False)
    w, vl, vr = scipy.linalg.eig(Ab, left=True, right=True)
    kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.abs(np.sum(vl.conj() * vr, axis=0))
    return w, kappa, float(np.linalg.norm(Ab, 2))


def eig_tol(A, C: float = C_DEFAULT) -> np.ndarray:
    """Absolute tolerance for each eigenvalue of A (in the order scipy.linalg.eig returns them):
    C * kappa_i * eps * ||A_bal||_2 (first-order perturbation bound, see eig_condition)."""
    _, kappa, norm = eig_condition(A)
    return C * kappa * EPS * norm


def spectral_radius_tol(A, C: float = C_DEFAULT) -> float:
    """Absolute tolerance for max |lambda_i|: | |l + dl| - |l| | <= |dl|, so the tolerance of the
    dominant eigenvalue, maximized over every eigenvalue whose modulus is within its own
    tolerance of the spectral radius (a near tie may swap which one is dominant)."""
    w, kappa, norm = eig_condition(A)
    tol = C * kappa * EPS * norm
    rho = np.max(np.abs(w))
    return float(np.max(tol[np.abs(w) >= rho - tol]))


def solve_tol(A, C: float = C_DEFAULT) -> float:
    """Relative (normwise) tolerance for x = A^-1 b computed two ways: LU with partial pivoting is
    backward stable with ||dA|| <= p(n) eps ||A||, so ||dx||/||x|| <= cond(A) n eps (x C)."""
    A = np.atleast_2d(np.asarray(A))
    return float(C * np.linalg.cond(A) * A.shape[0] * EPS)


def functional_solve_tol(M, b, c, C: float = C_DEFAULT) -> float:
    """Absolute tolerance for the scalar c^T M^-1 b (a DC gain C (I - A)^-1 B) computed two ways.

    Normwise cond(M) is useless for the badly scaled loops of the tests (1e18 for I - A with an
    integrator, 5e8 balanced); GEPP is componentwise backward stable in practice, |dM| <~ n eps |M|,
    |db| <~ eps |b|, so to first order |d(c^T x)| <= n eps |c^T M^-1| (|M| |x| + |b|) (Skeel's
    componentwise condition, invariant under row and column scaling), times C."""
    M, b, c = (np.atleast_2d(np.asarray(v)) for v in (M, b, c))
    x = np.linalg.solve(M, b)
    y = np.abs(np.linalg.solve(M.T, c.T)).T  # |c^T M^-1|
    return float(C * M.shape[0] * EPS * np.max(y @ (np.abs(M) @ np.abs(x) + np.abs(b))))


def solve_entry_rtol(M, B, C: float = C_DEFAULT) -> np.ndarray:
    """Relative tolerance for each entry of X = M^-1 B (M may be a stack (..., n, n)) computed two
    ways (a closed form, another LAPACK kernel): with GEPP's componentwise backward error
    |dM| <~ n eps |M|, |dB| <~ eps |B|, to first order |dX| <= n eps |M^-1| (|M| |X| + |B|), so
    C n eps (|M^-1| (|M| |X| + |B|)) / |X| entrywise. Unlike n eps cond(M) this is invariant under
    row and column scaling, and it is large exactly where an entry cancels (small |X_ij|)."""
    M, B = np.asarray(M), np.asarray(B)
    X = np.linalg.solve(M, B)
    bound = np.abs(np.linalg.inv(M)) @ (np.abs(M) @ np.abs(X) + np.abs(B))
    with np.errstate(divide="ignore", invalid="ignore"):  # an exact-zero entry has no relative tolerance
        return C * M.shape[-1] * EPS * bound / np.abs(X)


def reduction_tol(n: int, scale: float, C: float = 2.0) -> float:
    """Absolute tolerance for a sum (dot product, matrix-vector row, recursive filter step) of n
    terms evaluated in another order or blocking: each order errs by <= gamma_(n-1) sum |x_i|
    ~ (n - 1) u sum |x_i|, so two orders differ by <= n eps sum |x_i| / 2; C = 2 makes it n eps
    sum |x_i| (FMA or pairwise orders only do better). ``scale`` is sum |x_i| (or a bound of it)."""
    return float(C * max(n, 1) * EPS * scale)


def fft_tol(n: int, norm: float, C: float = C_DEFAULT) -> float:
    """Absolute tolerance for an FFT-based result against a direct evaluation: the radix-2 FFT has
    normwise error <= log2(n) eta ||x|| with eta ~ a few eps (Higham Thm 24.2), so C log2(n) eps
    ||x|| with ``norm`` the 2-norm of the data (times the 2-norm of the kernel for a convolution)."""
    return float(C * max(math.log2(max(n, 2)), 1.0) * EPS * norm)
