"""Frequency- and time-domain analysis of IO-, FO- and IFO-ADRC loops (paper Sections III-V).

* :class:`ADRCLoop` describes a loop (plant ``b/(s^m + ... + a_0)``, ESO kind/order/gains, the
  auxiliary law); :func:`loop_response` solves the loop equations at ``s = jw`` for any m, n,
  gamma and returns ``P = Y/U0``, ``Z_1/Y``, the open loop at u0 (the paper's ``G_ifo``), the
  loop gain at the plant input, ``Y/R``, ``Y/D``, the controller's ``U/R``, ``U/Y``, and the model
  error ``Delta_o``/MSE ``e_o`` (``eq_43``). Pass a :class:`DiscreteOperator` (and a ZOH plant
  response) to evaluate the same loop with discretized ``s^r``.
* closed forms of the paper: :func:`p_ifo` (``eq_57_``), :func:`p_fo` (``eq_60``), :func:`p_io`,
  :func:`delta_ifo` (``eq_44``), :func:`delta_fo` (``eq_66``), ``Z_1/Y``; misprints documented
  in :mod:`._closed_forms`.
* :func:`margin` (words as python-control) and :func:`fair_pd` / :func:`fair_pd_for` (the IO PD
  matching a crossover and phase margin, Section V).
* stability: :func:`theorem_eso` (``th_IFO-ESO``), :func:`theorem_closed_loop`
  (``th_closed-loop``), :func:`proposition_stable` (``prop:stable``); the exact discrete check
  :func:`discrete_loop_stability` of an implemented controller with a ZOH plant, via
  :func:`ifoadrc_core.statespace.feedback_compose`.
* discrete loop: :func:`discrete_loop_response`, :func:`discrete_margins`,
  :func:`discrete_steady_state`.
* operator accuracy at the loop: :func:`loop_operator_accuracy` (each ``s^r`` of the ESO against
  ``(j w)^r`` at the nominal loop's crossover, over ``[omega_c/10, pi/(2 ts)]``, and its DC gain).
"""
from ._closed_forms import (delta_fo, delta_ifo, delta_o, eso_den_ifo, mse, p_fo, p_ifo, p_io, z1_over_y_fo,
                            z1_over_y_ifo, z1_over_y_io)
from ._design import fair_pd_for, loop_margins
from ._discrete import (DiscreteLoopResponse, SteadyState, continuous_steady_state, discrete_loop_response,
                        discrete_margins, discrete_steady_state, plant_with_disturbance_zoh)
from ._loop import (ADRCLoop, LoopResponse, LoopSolution, loop_response, model_error, open_loop, plant_freqresp,
                    solve_loop, solve_loop_at)
from ._operators import ContinuousOperator, DiscreteOperator, LaplaceOperator
from ._operator_accuracy import (CROSSOVER_TOLERANCE_DB, CROSSOVER_TOLERANCE_DEG, POINTS_PER_DECADE,
                                 LoopOperatorAccuracy, OperatorAccuracy, crossover_rad_s, log_grid, loop_operator_accuracy, nominal_loop,
                                 operator_accuracy, operator_error)
from ._lti import plant_ss_continuous, plant_ss_zoh
from ._margins import FairPD, Margins, fair_pd, margin
from ._timeresp import invert_laplace, step_response
from ._stability import (MAX_DEGREE, FractionalStability, PropositionCheck, closed_loop_characteristic,
                         commensurate_stability, discrete_loop_stability, eso_characteristic, evaluate,
                         proposition_stable, routh_first_column, theorem_closed_loop, theorem_eso)

__all__ = [
    "ADRCLoop", "ContinuousOperator", "DiscreteOperator", "LoopResponse", "LoopSolution", "loop_response", "open_loop",
    "solve_loop", "plant_freqresp", "LaplaceOperator", "model_error", "solve_loop_at",
    "p_ifo", "p_fo", "p_io", "delta_ifo", "delta_fo", "delta_o", "mse", "eso_den_ifo", "z1_over_y_ifo",
    "z1_over_y_fo", "z1_over_y_io",
    "Margins", "margin", "FairPD", "fair_pd", "fair_pd_for", "loop_margins",
    "FractionalStability", "PropositionCheck", "MAX_DEGREE", "commensurate_stability", "eso_characteristic",
    "closed_loop_characteristic", "evaluate", "theorem_eso", "theorem_closed_loop", "proposition_stable",
    "routh_first_column", "discrete_loop_stability",
    "plant_ss_continuous", "plant_ss_zoh",
    "DiscreteLoopResponse", "SteadyState", "discrete_loop_response", "discrete_margins", "discrete_steady_state",
    "continuous_steady_state", "plant_with_disturbance_zoh", "invert_laplace", "step_response",
    "CROSSOVER_TOLERANCE_DB", "CROSSOVER_TOLERANCE_DEG", "POINTS_PER_DECADE", "OperatorAccuracy",
    "LoopOperatorAccuracy", "log_grid", "operator_error", "nominal_loop", "crossover_rad_s", "operator_accuracy", "loop_operator_accuracy",
]
