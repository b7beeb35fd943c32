"""State-space realizations of the LTI plant ``b / (s^m + a_{m-1} s^{m-1} + ... + a_0)``."""
from __future__ import annotations

import numpy as np

from ..plants import LTIPlantParams, zoh_matrices
from ..statespace import SS


def plant_ss_continuous(b: float, a: tuple[float, ...]) -> SS:
    """Continuous realization of the plant ``b / (s^m + a_{m-1} s^{m-1} + ... + a_0)``.

    Parameters
    ----------
    b : float
        High-frequency gain.
    a : tuple of float
        ``(a_0, ..., a_{m-1})``.

    Returns
    -------
    SS
        States ``(y, y', ..., y^(m-1))``, input u, output y (``LTIPlantParams.continuous_ss``).
    """
    return SS(*LTIPlantParams(a=tuple(a), b=b, ts_s=1.0).continuous_ss())


def plant_ss_zoh(b: float, a: tuple[float, ...], ts_s: float) -> SS:
    """The plant discretized exactly with a zero-order hold (the realization ``LTIPlant`` steps).

    Parameters
    ----------
    b : float
        High-frequency gain.
    a : tuple of float
        ``(a_0, ..., a_{m-1})``.
    ts_s : float
        Sample period (s).

    Returns
    -------
    SS
        ``x[k+1] = Phi x + Gamma b u``, ``y = x_0`` (``zoh_matrices``).
    """
    phi, gam = zoh_matrices(LTIPlantParams(a=tuple(a), b=b, ts_s=ts_s))
    m = phi.shape[0]
    C = np.zeros((1, m))
    C[0, 0] = 1.0
    return SS(phi, (gam * b).reshape(m, 1), C, np.zeros((1, 1)))
