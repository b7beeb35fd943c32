"""Extended state observers: IO-ESO (``eq:IO-ESO2``), FO-ESO (``eq_56``), IFO-ESO (``eq_10``).

Continuous laws (``e = y - z_1``; rho = gamma for FO/IFO, 1 for IO; gains ``beta_i``):

    z_i^(rho)     = z_{i+1} + beta_i e                        i = 1 .. n-1
    z_n^(rho)     = z_{n+1} + b0 u + [IFO] q_hat + beta_n e
    z_{n+1}^(rho) = beta_{n+1} e
    q_hat = z_n^(gamma) - z_n^(chi),   chi = m - (n - 1) gamma      (``eq:ABC``, ``eq_31_``)

    from ifoadrc_core.observers import ESOConfig, make_observer
    obs = make_observer(ESOConfig(kind="ifo", b0=383.635, ts_s=1/8000, omega_o_rad_s=700, gamma=0.75))
    z = obs.step(u, y)          # [z_1, ..., z_{n+1}, q_hat]; obs.ss is the whole observer (A, B, C, D)

Realization (how the laws become one discrete state space)
-----------------------------------------------------------
* IO-ESO: the exact ZOH discretization of the linear ESO (u and the sampled y held), no feedthrough.
* FO/IFO-ESO, ``eq_10`` as written (every row of order gamma): row i is the filter
  ``I_gamma ~ s^-gamma`` applied to its input; ``q_hat = D_gamma z_n - D_chi z_n``. With
  ``realization="faithful"`` (default) ``I_gamma = discretize(-gamma)`` of the fractional module
  (IRID order 7: DC gain 0.278 instead of infinity; Oustaloup: 31.6); ``realization="integral"``
  uses ``I_gamma = (1/s) s^(1-gamma)`` with the exact BDF2 integrator (pole at z = 1), which keeps
  integral action. ``D_gamma`` is the exact inverse of ``I_gamma``; ``D_chi = discretize(chi)`` (its
  integer part a separate block). Every filter keeps its feedthrough (IRID's h[0]).
* The instantaneous equations of one sample are solved once, exactly, when the blocks are composed
  (``LinearNetwork``): a sample is one update ``x <- A x + B [u; y]``. In the closed loop eq_8_
  substituted into row n gives ``b0 u + q_hat = u0 - z_{n+1}`` *in the same sample*, so row n is
  driven by ``u0 + beta_n e`` and ``u[k] = (u0 - q_hat - z_{n+1})/b0`` is an explicit function of the
  state and (r[k], y[k]): there is no algebraic loop through u (the degenerate one). The couplings
  left are well posed: ``e = y - z_1`` through row 1 (return difference 1 + D_I beta_1 = 3.25) and,
  when a limited u (not the command) drives the observer, row n through q_hat
  (1 - D_I (D_gamma - D_chi) = 125.5), Section V with IRID.

Measurements of this realization and the alternatives that were rejected: ``docs/design.md``.
"""
from ._config import ESO_OUSTALOUP_BAND_RAD_S, KINDS, REALIZATIONS, ESOConfig, binomial_gains
from ._eso import DiscreteESO, ESOOperator, add_eso, continuous_freqresp, eso_operators, fractional_ss, integer_ss, make_observer
from ._network import LinearNetwork, Structured

__all__ = ["ESOConfig", "make_observer", "DiscreteESO", "binomial_gains", "continuous_freqresp", "KINDS",
           "REALIZATIONS", "LinearNetwork", "Structured", "add_eso", "fractional_ss", "integer_ss", "eso_operators",
           "ESOOperator", "ESO_OUSTALOUP_BAND_RAD_S"]
