"""The loop of an *implemented* (discrete) controller with a ZOH plant: responses, margins,
steady state, eigenvalues, next to the continuous loop it approximates.

The controller is any discrete realization ``[r, y] -> u`` (``ADRCController.linear_realization()``);
the sample sequence is the engine's: ``y[k]`` measured, ``u[k]`` computed from it and held over
``[k ts, (k+1) ts)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._loop import ADRCLoop, loop_response
from ..statespace import SS, as_ss, dc_gain, feedback_compose, ss_freqresp
from ._lti import plant_ss_zoh
from ._margins import Margins, margin


def plant_with_disturbance_zoh(loop: ADRCLoop, ts_s: float) -> SS:
    """ZOH plant of ``loop`` with inputs ``[u, d]`` (``y^(m) = ... + b u + d``, ``eq_7``).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    ts_s : float
        Sample period (s).

    Returns
    -------
    SS
        Inputs ``[u, d]``, output y.
    """
    A, B, C, D = plant_ss_zoh(loop.plant_b, loop.plant_a, ts_s)
    return A, np.hstack([B, B / loop.plant_b]), C, np.hstack([D, D / loop.plant_b])


@dataclass(frozen=True)
class DiscreteLoopResponse:
    """Responses of the discrete loop at ``z = exp(j w ts)``.

    closed_loop: ``Y/R``; disturbance: ``Y/D`` (d enters as in ``eq_7``); open_loop_u: loop gain
    at the plant input ``-C_y G``; controller_r, controller_y: ``U/R``, ``U/Y`` of the controller;
    plant: ``G(z)``.
    """

    w_rad_s: np.ndarray
    ts_s: float
    closed_loop: np.ndarray
    disturbance: np.ndarray
    open_loop_u: np.ndarray
    controller_r: np.ndarray
    controller_y: np.ndarray
    plant: np.ndarray


def discrete_loop_response(controller: SS, plant: SS, ts_s: float, w_rad_s: np.ndarray) -> DiscreteLoopResponse:
    """Frequency responses of the composed discrete loop (``plant`` inputs ``[u]`` or ``[u, d]``).

    Parameters
    ----------
    controller : SS
        Discrete controller with inputs ``[r, y]`` and output u (``ADRCController.linear_realization``).
    plant : SS
        Discrete plant with inputs ``[u]`` or ``[u, d]`` and output y.
    ts_s : float
        Sample period (s).
    w_rad_s : ndarray
        Frequencies (rad/s).

    Returns
    -------
    DiscreteLoopResponse
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    cl = feedback_compose(controller, plant)
    H = ss_freqresp(cl, w, ts_s)
    K = ss_freqresp(controller, w, ts_s)
    Ap, Bp, Cp, Dp = as_ss(plant)
    G = ss_freqresp((Ap, Bp[:, :1], Cp, Dp[:, :1]), w, ts_s)[0, 0]
    dist = H[0, 1] if H.shape[1] > 1 else np.full(w.shape, np.nan + 0j)
    return DiscreteLoopResponse(w, float(ts_s), H[0, 0], dist, -K[0, 1] * G,
                                K[0, 0], K[0, 1], G)


def discrete_margins(controller: SS, plant: SS, ts_s: float, w_min_rad_s: float = 1e-1,
                     w_max_rad_s: float | None = None) -> Margins:
    """Margins of the discrete loop gain at the plant input, ``-C_y(z) G(z)``, searched up to
    ``w_max`` (default 0.999 of Nyquist).

    Parameters
    ----------
    controller : SS
        Discrete controller with inputs ``[r, y]`` and output u (``ADRCController.linear_realization``).
    plant : SS
        Discrete plant with inputs ``[u]`` or ``[u, d]`` and output y.
    ts_s : float
        Sample period (s).
    w_min_rad_s : float
        Lower end of the search (rad/s).
    w_max_rad_s : float, optional
        Upper end of the search (rad/s), at most 0.999 of Nyquist.

    Returns
    -------
    Margins
    """
    nyq = math.pi / ts_s
    w_max = 0.999 * nyq if w_max_rad_s is None else min(w_max_rad_s, 0.999 * nyq)
    Ap, Bp, Cp, Dp = as_ss(plant)
    pu = (Ap, Bp[:, :1], Cp, Dp[:, :1])

    def L(w: np.ndarray) -> np.ndarray:
        K = ss_freqresp(controller, w, ts_s)[0, 1]
        return -K * ss_freqresp(pu, w, ts_s)[0, 0]

    return margin(L, w_min_rad_s, w_max)


@dataclass(frozen=True)
class SteadyState:
    """Steady state of a loop after unit steps.

    reference_gain: ``y/r`` at DC; steady_state_error = ``1 - y/r`` (per unit reference);
    disturbance_gain: ``y/d`` at DC (s^2; 0 = a constant disturbance is rejected);
    integral_action: the loop rejects a constant disturbance (``|y/d| < tol_dist``);
    zero_steady_state_error: ``|1 - y/r| < tol_ref``; controller_dc_y: ``U/Y`` of the controller
    at DC (inf, or a huge number when rounding hides the pole at z = 1, when it integrates).
    """

    reference_gain: float
    steady_state_error: float
    disturbance_gain: float
    integral_action: bool
    zero_steady_state_error: bool
    controller_dc_y: float


def discrete_steady_state(controller: SS, loop: ADRCLoop, ts_s: float, tol_ref: float = 1e-5,
                          tol_dist: float = 1e-12) -> SteadyState:
    """DC behaviour of the composed discrete loop of ``controller`` and the ZOH plant of ``loop``.

    The DC solve is equilibrated and refined; loops with poles within ~1e-6 of z = 1 (Oustaloup
    bands reaching 0.01 rad/s) still carry a relative rounding of a few 1e-6 in y/r, hence the
    default ``tol_ref``; the disturbance gain separates the realizations by > 10 decades.

    Parameters
    ----------
    controller : SS
        Discrete controller with inputs ``[r, y]`` and output u (``ADRCController.linear_realization``).
    loop : ADRCLoop
        The loop.
    ts_s : float
        Sample period (s).
    tol_ref : float
        Tolerance of ``y/r = 1`` at DC.
    tol_dist : float
        Tolerance of ``y/d = 0`` at DC.

    Returns
    -------
    SteadyState
    """
    cl = feedback_compose(controller, plant_with_disturbance_zoh(loop, ts_s))
    g = dc_gain(cl, ts_s)
    kdc = dc_gain(controller, ts_s)
    ref, dist = float(g[0, 0]), float(g[0, 1])
    return SteadyState(ref, 1.0 - ref, dist, bool(abs(dist) < tol_dist), bool(abs(1.0 - ref) < tol_ref),
                       float(kdc[0, 1]))


def continuous_steady_state(loop: ADRCLoop, w_low_rad_s: float = 1e-7) -> SteadyState:
    """The same quantities for the continuous loop, read at a very low frequency.

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_low_rad_s : float
        Frequency standing in for DC (rad/s).

    Returns
    -------
    SteadyState
    """
    r = loop_response(loop, np.array([w_low_rad_s]))
    ref, dist = complex(r.closed_loop[0]), complex(r.disturbance[0])
    return SteadyState(ref.real, 1.0 - ref.real, abs(dist), bool(abs(dist) < 1e-6), bool(abs(1 - ref) < 1e-4),
                       float(abs(r.controller_y[0])))
