"""The compiled closed loop of the engine (``simulation/_compiled_engine``) against the Python loop.

The compiled loop runs the same functions as the Python objects (``limit_voltage``, ``etd2_advance``,
``sense``, ``dq_pi``, ``adrc_sample``, ``observer_outputs``), compiled from the same sources, in the
same order: every column is equal bit for bit (no reordered sum; numba emits no fused multiply-add
without fastmath), and the objects are left in the same state. The logged observer signals are
compiled sums in both paths; checked against numpy's product (another summation order) within the
rounding of one n-term sum in two orders, ``n eps sum_j |est_ij rec_j|`` (``tolerances.reduction_tol``),
per sample.
"""
import numpy as np
import pytest

from ifoadrc_core.plants import SensorParams
from ifoadrc_core.presets import section6_scenario
from ifoadrc_core.simulation import Piecewise, Ramp, ScheduledChange, Step, Sum, simulate
from ifoadrc_core.simulation._compiled_engine import covers
from tolerances import reduction_tol

EST = ("z1", "f_hat", "q_hat", "u0")


def _runs(sc, **kw):
    p, c = sc.build()
    assert covers(p, c)
    a = simulate(p, c, sc.speed_ref_rpm, sc.duration_s, changes=sc.changes, log_every=sc.log_every, **kw)
    state_a = (p._id, p._iq, p._w, p._th, p._k, c._k, c.current_controller._xd, c.speed_controller.state.tolist())
    p, c = sc.build()
    b = simulate(p, c, sc.speed_ref_rpm, sc.duration_s, changes=sc.changes, log_every=sc.log_every,
                 engine="python", **kw)
    state_b = (p._id, p._iq, p._w, p._th, p._k, c._k, c.current_controller._xd, c.speed_controller.state.tolist())
    return a, b, state_a, state_b


CASES = {
    "ifo step, estimates": section6_scenario("ifo", duration_s=0.05),
    "io ramp+load, delay, encoder, log_every 3": section6_scenario(
        "io", duration_s=0.04, load_torque_N_m=Sum((Step(0.01, 0.0, 0.2), Ramp(0.02, 0.03, 0.0, -0.1)))
    ).with_(log_every=3, speed_ref_rpm=Piecewise((0.0, 0.02), (800.0, -300.0)), computation_delay=True,
            sensors=SensorParams(encoder_counts_per_rev=4096, speed_filter_tc_s=0.002)),
    "fo changes (gain, plant, observer switch), estimates off": section6_scenario("fo", duration_s=0.05).with_(
        log_estimates=False,
        changes=(ScheduledChange(0.01, "controller", {"kp": 600.0}),
                 ScheduledChange(0.02, "plant", {"load_torque": 0.1}),
                 ScheduledChange(0.030031, "controller", {"omega_o_rad_s": 900.0}),
                 ScheduledChange(0.04, "controller", {"bandwidth_rad_s": 3000.0}))),
}


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_loop_equals_python_loop(name):
    a, b, sa, sb = _runs(CASES[name])
    assert a.columns == b.columns
    np.testing.assert_array_equal(a.t_s, b.t_s)
    for col in a.columns:
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)
    assert sa == sb  # the objects are left in the same state
    assert np.nanmax(np.abs(a.speed_rpm)) > 100.0


def test_logged_estimates_are_the_product_within_the_rounding_of_one_sum():
    sc = section6_scenario("ifo", duration_s=0.03)
    a, _, _, _ = _runs(sc)
    p, c = sc.build()
    adrc = c.speed_controller
    est = adrc._real.est
    rows = [0, est.shape[0] - 3, est.shape[0] - 2, est.shape[0] - 1]
    worst = 0.0
    for k in range(len(a)):
        m = p.measure()
        cmd = c.step(m, float(a.reference[k]))
        rec = np.array(adrc._kernel.record())
        bound = np.array([reduction_tol(est.shape[1], v) for v in (np.abs(est) @ np.abs(rec))[rows]])
        logged = np.array([a[col][k] for col in EST])
        assert np.all(np.abs(logged - (est @ rec)[rows]) <= bound), k
        worst = max(worst, float(np.max(np.abs(logged - (est @ rec)[rows]) / bound)))
        p.step(cmd)
    assert np.isfinite(worst)


def test_over_rated_reference_raises_at_its_tick():
    p, c = section6_scenario("io", duration_s=0.01).build()
    with pytest.raises(ValueError, match="speed_ref_rpm"):
        simulate(p, c, Step(0.005, 0.0, 3500.0), 0.01)
    assert p.tick == 80  # the ticks before the over-rated one ran, as in the Python loop


def test_noisy_plant_is_not_covered_and_engine_is_checked():
    sc = section6_scenario("io", duration_s=0.01).with_(sensors=SensorParams(current_noise_std_A=0.01, seed=3))
    p, c = sc.build()
    assert not covers(p, c)
    with pytest.raises(ValueError, match="engine="):
        simulate(p, c, 0.0, 0.01, engine="numba")
