"""The defaults realize the design (issue 12 item 4): Section VI servo against its continuous truth.

With the defaults of ``presets.section6_scenario`` (= ``ESOConfig`` defaults = ``ACCURATE_OBSERVER``:
Oustaloup 7 on [1e-2, 1e4] rad/s, integral realization), PI current loop at 16 kHz and the speed
loop at 8 kHz, step 0 -> 1000 r/min, 0.6 s record:

* K = 1, FO and IFO: overshoot within 1.5 pp of the exactly fractional loop's (research
  measured +0.23 / +0.80 pp; the floor of the current loop alone is +0.36 pp for IO), and
  ``steady_state_error`` (mean of the last 2 % of the record) within 0.003 of the truth's over
  the same record (the design creeps: 0.0079 at 0.6 s; research measured |d| <= 4e-4);
* every K in {0.6, 1, 1.4}: integral action by ``analysis.discrete_steady_state`` on the
  controller's linear realization with the ZOH of `eq_45`: |y/d| < 1e-12 and |1 - y/r| <= 1e-5
  (measured <= 3e-17 and <= 1.5e-6; the tolerance is the DC solve's rounding with poles within
  ~1e-6 of z = 1, see its docstring).
"""
import numpy as np
import pytest

from ifoadrc_core import analysis as A
from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.observers import ESOConfig
from ifoadrc_core.presets import ACCURATE_OBSERVER, section6_adrc_config, section6_scenario
from ifoadrc_core.simulation import run_scenario
from ifoadrc_core.studies._continuous import continuous_rows, section6_loop

RECORD_S = 0.6
STEP_RPM = 1000.0


def _eso_fields(eso: ESOConfig) -> dict:
    return {"method": eso.method, "order": eso.order, "fractional_options": eso.fractional_options,
            "realization": eso.realization}


def test_esoconfig_defaults_are_the_accurate_observer():
    eso = ESOConfig("ifo", 2380.9, 1 / 8000, omega_o_rad_s=700.0, gamma=0.75)
    assert _eso_fields(eso) == ACCURATE_OBSERVER
    assert _eso_fields(section6_adrc_config("fo").eso) == ACCURATE_OBSERVER
    # another method without options gets its own defaults (no Oustaloup band is passed to IRID)
    assert ESOConfig("ifo", 1.0, 1e-4, omega_o_rad_s=700.0, gamma=0.75, method="irid").fractional_options == ()


@pytest.mark.parametrize("alg", ["fo", "ifo"])
def test_default_servo_is_within_tolerance_of_the_continuous_truth(alg):
    tr = run_scenario(section6_scenario(alg, 1.0, step_rpm=STEP_RPM, duration_s=RECORD_S))
    m = step_metrics(tr.t_s, tr.speed_rpm / STEP_RPM, 1.0)
    (truth,), _ = continuous_rows({(alg, 1.0): section6_loop(alg, 1.0)}, RECORD_S)
    assert abs(m.overshoot_pct - truth["overshoot_pct"]) <= 1.5
    assert abs(m.steady_state_error - truth["steady_state_error"]) <= 0.003
    assert m.settling_time_s is not None  # it settles (the paper's IRID-5 never does in 2 %)


@pytest.mark.parametrize("alg", ["fo", "ifo"])
@pytest.mark.parametrize("k", [0.6, 1.0, 1.4])
def test_default_observer_keeps_integral_action(alg, k):
    cfg = section6_adrc_config(alg, k)
    ss = A.discrete_steady_state(ADRCController(cfg).linear_realization(), section6_loop(alg, k), cfg.ts_s)
    assert abs(ss.disturbance_gain) < 1e-12
    assert abs(1.0 - ss.reference_gain) <= 1e-5
    assert ss.integral_action and ss.zero_steady_state_error


def test_the_paper_observer_misses_the_tolerances():
    """The check can fail: IRID-5 faithful (the paper's Section VI) has no integral action."""
    from ifoadrc_core.presets import PAPER_SECTION6_OBSERVER

    cfg = section6_adrc_config("ifo", 1.0, **PAPER_SECTION6_OBSERVER)
    ss = A.discrete_steady_state(ADRCController(cfg).linear_realization(), section6_loop("ifo", 1.0), cfg.ts_s)
    assert not ss.integral_action and abs(1.0 - ss.reference_gain) > 0.05
    assert np.isfinite(ss.reference_gain)


def test_switching_the_method_takes_the_new_methods_default_options():
    from ifoadrc_core.controllers import ADRCConfig

    cfg = section6_adrc_config("ifo")
    irid = cfg.replace(method="irid", order=5)
    assert (irid.eso.method, irid.eso.fractional_options) == ("irid", ())
    back = irid.replace(method="oustaloup", order=7)
    assert back == cfg
    kept = cfg.replace(method="oustaloup", fractional_options=(("band", (0.1, 1e3)),))  # same method: as given
    assert kept.eso.options["band"] == (0.1, 1e3) and isinstance(kept, ADRCConfig)
