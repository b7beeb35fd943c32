"""Scoring (ifoadrc_core.scoring): analytic step responses, segmentation at reference steps,
parameter changes and gaps, labels, gain groups, the bag glue, and the in-process engine.

Tolerances: sampling bounds derived in place (peak: |y''| h^2 / 2; times: one sample h), and
rel 1e-12 where a value is the same floats through one scalar operation (max - min, a scaling);
bag vs trace scoring reads the same float64 values back bit for bit (==)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.scoring import Epoch, Run, label_of, run_from_bag, run_from_trace, score_run, split_segments
from scoring_helpers import CONTROLLER, second_order_step, write_stack_bag

TS = 1.0 / 16000.0


def _run(t, y, ref, epochs=None, before=None, gaps=()):
    epochs = epochs or (Epoch(0, float(t[0]), dict(CONTROLLER), {}),)
    return Run("synthetic", t, y, ref, tuple(epochs), reference_before=before, gaps=gaps)


# -------------------------------------------------------------------------------------------------
# analytic step responses


def test_first_order_step_metrics_are_the_closed_forms():
    """y = r0 + A (1 - exp(-(t - t0)/tau)) after a step r0 -> r0 + A at t0: overshoot 0,
    settling 2 % = tau ln 50, 5 % = tau ln 20, rise = tau ln 9, IAE = tau (1 - e^{-T/tau}),
    ITAE = tau^2 (1 - e^{-T/tau} (1 + T/tau)) (per unit of the step)."""
    tau, t0, r0, r1, T = 0.02, 0.05, 200.0, 1000.0, 0.4
    t = np.arange(0, round((t0 + T) / TS) + 1) * TS
    x = np.where(t >= t0, 1.0 - np.exp(-(t - t0) / tau), 0.0)
    y = r0 + (r1 - r0) * x
    ref = np.where(t >= t0 - 1e-12, r1, r0)
    scores = score_run(_run(t, y, ref, before=r0))
    (row,) = scores.rows()
    h = TS  # trapezoid / interpolation errors are O(h^2 / tau) and O(h)
    assert row["kind"] == "reference step" and row["t_start_s"] == pytest.approx(t0)
    assert row["overshoot_pct"] == 0.0
    assert row["settling_time_s"] == pytest.approx(tau * math.log(50.0), abs=h)
    assert row["settling_time_5pct_s"] == pytest.approx(tau * math.log(20.0), abs=h)
    assert row["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=h)
    Tn = t[-1] - row["t_start_s"]
    assert row["iae"] == pytest.approx(tau * (1 - math.exp(-Tn / tau)), rel=1e-5)
    assert row["itae"] == pytest.approx(tau ** 2 * (1 - math.exp(-Tn / tau) * (1 + Tn / tau)), rel=1e-5)
    assert row["steady_state_error"] == pytest.approx(0.0, abs=1e-7)
    assert row["peak_rpm"] == pytest.approx(r0 + (r1 - r0) * x[-1])
    assert row["step_from_rpm"] == r0 and row["step_to_rpm"] == r1
    assert row["iae_rpm_s"] == pytest.approx(row["iae"] * 800.0)


@pytest.mark.parametrize("zeta", [0.3, 0.6])
def test_second_order_overshoot_and_peak_time_are_the_closed_forms(zeta):
    """Underdamped second order: M_p = exp(-pi zeta / sqrt(1 - zeta^2)), t_p = pi / omega_d;
    a downward step (1000 -> 400 r/min) scores the same per unit."""
    wn = 60.0
    t0 = 0.02
    t = np.arange(0, round(0.8 / TS)) * TS
    x = np.where(t >= t0, second_order_step(t - t0, zeta, wn), 0.0)
    mp = math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))
    tp = math.pi / (wn * math.sqrt(1 - zeta ** 2))
    for r0, r1 in ((0.0, 1000.0), (1000.0, 400.0)):
        y = r0 + (r1 - r0) * x
        ref = np.where(t >= t0 - 1e-12, r1, r0)
        (row,) = score_run(_run(t, y, ref, before=r0)).rows()
        # sampling the peak costs at most |y''(t_p)| h^2 / 2 <= omega_n^2 h^2 / 2
        sample_err = 0.5 * wn ** 2 * TS ** 2
        assert 1 + mp - sample_err <= row["peak"] <= 1 + mp
        assert row["overshoot_pct"] == pytest.approx(100 * mp, abs=100 * sample_err)
        assert row["peak_time_s"] == pytest.approx(tp, abs=TS)
        assert row["peak_rpm"] == pytest.approx(r0 + (r1 - r0) * row["peak"], rel=1e-12)


# -------------------------------------------------------------------------------------------------
# segmentation and labels


def test_segments_at_steps_parameter_changes_ramps_and_gaps():
    n = 1000
    t = np.arange(n) * TS
    ref = np.zeros(n)
    ref[100:] = 1000.0
    ref[400:405] = np.linspace(900, 500, 5)  # a ramp over 5 samples
    ref[405:] = 500.0
    y = ref.copy()
    c1 = dict(CONTROLLER, gain_scale=1.4)
    epochs = (Epoch(0, 0.0, dict(CONTROLLER), {}),
              Epoch(250, t[250], c1, {}, ("gain_scale",)),
              Epoch(300, t[300], dict(c1, paused=True), {}, ()))  # passive: no boundary
    segs = split_segments(_run(t, y, ref, epochs, before=0.0, gaps=(700,)))
    got = [(s.start, s.stop, s.kind, s.step_from, s.step_to, s.label.gain_scale) for s in segs]
    assert got == [(0, 100, "start", 0.0, 0.0, 1.0), (100, 250, "reference step", 0.0, 1000.0, 1.0),
                   (250, 400, "parameter change", 1000.0, 1000.0, 1.4),
                   (400, 700, "reference ramp", 1000.0, 500.0, 1.4), (700, n, "gap", 500.0, 500.0, 1.4)]
    assert segs[2].changed == ("gain_scale",)
    assert [s.is_step for s in segs] == [False, True, False, True, False]


def test_step_at_the_first_sample_uses_the_reference_before_the_record():
    t = np.arange(200) * TS
    ref = np.full(200, 1000.0)
    segs = split_segments(_run(t, ref * 0.5, ref, before=0.0))
    assert [(s.kind, s.step_from, s.step_to) for s in segs] == [("reference step", 0.0, 1000.0)]
    segs = split_segments(_run(t, ref * 0.5, ref))  # unknown before: no step
    assert [s.kind for s in segs] == ["start"]


def test_labels_carry_algorithm_effective_gains_and_the_settings():
    io = label_of(dict(CONTROLLER, algorithm="io", gain_scale=0.6), {"load_torque_N_m": 0.1, "paused": True})
    assert (io.algorithm, io.gain_scale, io.kp, io.kd_s) == ("io", 0.6, pytest.approx(0.6 * 2314.69), 0.0185)
    ifo = label_of(dict(CONTROLLER, gain_scale=1.4))
    assert (ifo.kp, ifo.kd_s) == (pytest.approx(1050.0), None)
    s = dict(io.settings)
    assert s["omega_o"] == 700.0 and s["plant.load_torque_N_m"] == 0.1
    assert "gain_scale" not in s and "plant.paused" not in s and "reference.times_s" not in s
    # runs differing only in K share their settings (one gain group)
    assert label_of(dict(CONTROLLER, gain_scale=0.6)).settings == ifo.settings


def test_gain_groups_and_overshoot_fluctuation():
    t = np.arange(0, round(0.5 / TS)) * TS
    ref = np.where(t >= 0.01, 1.0, 0.0)
    runs, peaks = [], []
    for k, zeta in ((0.6, 0.7), (1.0, 0.5), (1.4, 0.35)):
        x = np.where(t >= 0.01, second_order_step(t - 0.01, zeta, 80.0), 0.0)
        ep = (Epoch(0, 0.0, dict(CONTROLLER, gain_scale=k), {}),)
        runs.append(Run(f"K{k}", t, 1000 * x, 1000 * ref, ep, reference_before=0.0))
        peaks.append(float(np.max(x)))
    other = Run("omega_o", t, 1000 * x, 1000 * ref, (Epoch(0, 0.0, dict(CONTROLLER, omega_o=900.0), {}),),
                reference_before=0.0)
    from ifoadrc_core.scoring import score_runs

    sc = score_runs(runs + [other])
    groups = sc.groups()
    assert [len(g.members) for g in groups] == [3, 1]
    assert groups[0].gain_scales == [0.6, 1.0, 1.4]
    assert groups[0].overshoot_fluctuation == pytest.approx(max(peaks) - min(peaks), rel=1e-12)
    assert sc.fluctuation() == {"ifo#1": groups[0].overshoot_fluctuation, "ifo#2": 0.0}
    assert [r["gain_scale"] for r in sc.rows()] == [0.6, 1.0, 1.0, 1.4]


# -------------------------------------------------------------------------------------------------
# the in-process engine and the bag glue


@pytest.fixture(scope="module")
def engine_trace():
    """IFO-ADRC K = 1 from rest, step 0 -> 1000 r/min at 10 ms, gain_scale -> 1.4 at 60 ms."""
    from ifoadrc_core.presets import section6_scenario
    from ifoadrc_core.simulation import ScheduledChange, run_scenario

    sc = section6_scenario("ifo", 1.0, duration_s=0.1, t_step_s=0.01)
    sc = sc.with_(changes=(ScheduledChange(0.06, "controller", {"kp": 1.4 * 750.0}),))
    return run_scenario(sc)


def test_engine_trace_scores_equal_the_direct_metrics(engine_trace):
    tr = engine_trace
    run = run_from_trace(tr, CONTROLLER, changes=[(0.06, {"gain_scale": 1.4})], reference_before=0.0)
    sc = score_run(run)
    kinds = [(s.segment.kind, s.segment.start) for s in sc.segments]
    k_step, k_change = round(0.01 / TS), round(0.06 / TS)
    assert kinds == [("start", 0), ("reference step", k_step), ("parameter change", k_change)]
    (row,) = sc.rows()
    direct = step_metrics(tr.t_s[k_step:k_change], tr.speed_rpm[k_step:k_change] / 1000.0, 1.0,
                          t_step_s=tr.t_s[k_step])
    for key, value in direct.as_dict().items():
        assert row[key] == value, key
    assert sc.segments[2].segment.label.gain_scale == 1.4


def test_bag_of_the_engine_trace_scores_like_the_trace(engine_trace, tmp_path):
    """The trace written in the stack's wire format (measurements, estimates with param_seq,
    snapshot, the gain change as a parameter event) scores exactly like the trace; a repeated
    (retransmitted) measurement counts once."""
    tr = engine_trace
    k_change = round(0.06 / TS)
    ctrl = dict(CONTROLLER, **{"reference.times_s": [0.01], "reference.values_rpm": [1000.0]})
    bag = write_stack_bag(tmp_path / "bag", tr.speed_rpm, controller=ctrl,
                          changes=[(k_change, "controller", {"gain_scale": 1.4}), (5, "plant", {"paused": False})],
                          repeat_ticks=(17, 999), chunk_size_bytes=20000)
    from_bag = score_run(run_from_bag(bag))
    from_trace = score_run(run_from_trace(tr, ctrl, changes=[(0.06, {"gain_scale": 1.4})], reference_before=0.0))
    strip = lambda rows: [{k: v for k, v in r.items() if k != "source"} for r in rows]
    assert strip(from_bag.rows()) == strip(from_trace.rows())
    assert [(s.segment.kind, s.segment.start, s.segment.label.gain_scale) for s in from_bag.segments] == \
        [(s.segment.kind, s.segment.start, s.segment.label.gain_scale) for s in from_trace.segments]
    assert from_bag.runs[0].problems == ()


def test_bag_change_received_late_moves_back_to_the_applied_tick(tmp_path):
    """A live change received while the loop runs is logged a few ticks after the controller
    applied it; param_seq of the estimates puts the boundary on the applied tick."""
    n = 2000
    speed = np.full(n, 1000.0)
    ctrl = dict(CONTROLLER, **{"reference.times_s": [0.0], "reference.values_rpm": [1000.0]})
    for delay, estimates, expected in ((7, True, 1000), (7, False, 1007), (0, False, 1000)):
        path = write_stack_bag(tmp_path / f"late{delay}{estimates}", speed, controller=ctrl, estimates=estimates,
                               changes=[(1000, "controller", {"gain_scale": 0.6})], event_delay_ticks=delay)
        run = run_from_bag(path)
        assert [(e.index, e.controller["gain_scale"], e.changed) for e in run.epochs] == \
            [(0, 1.0, ()), (expected, 0.6, ("gain_scale",))], (delay, estimates)


def test_bag_with_gaps_and_namespace(tmp_path):
    n = 800
    t = np.arange(n) * TS
    speed = np.where(t >= 0.01, 1000 * (1 - np.exp(-(t - 0.01) / 0.005)), 0.0)
    ctrl = dict(CONTROLLER, **{"reference.times_s": [0.01], "reference.values_rpm": [1000.0]})
    bag = write_stack_bag(tmp_path / "ns", speed, controller=ctrl, drop_ticks=range(500, 510), namespace="servo1")
    run = run_from_bag(bag)
    assert len(run) == n - 10 and run.gaps == (500,)
    assert any("10 samples missing" in p for p in run.problems)
    sc = score_run(run)
    assert [s.segment.kind for s in sc.segments] == ["start", "reference step", "gap"]
    assert sc.segments[1].segment.stop == 500


def test_a_segment_without_plant_parameters_joins_its_unique_group():
    """A bag without the plant's snapshot (recorder timed out) still joins the gain group that
    matches it in algorithm, step and controller settings."""
    from ifoadrc_core.scoring import score_runs

    t = np.arange(0, round(0.2 / TS)) * TS
    ref = np.where(t >= 0.01, 1000.0, 0.0)
    runs = []
    for k, zeta, plant in ((0.6, 0.7, {"rate_hz": 16000.0}), (1.0, 0.5, {}), (1.4, 0.35, {"rate_hz": 16000.0})):
        y = 1000.0 * np.where(t >= 0.01, second_order_step(t - 0.01, zeta, 80.0), 0.0)
        runs.append(Run(f"K{k}", t, y, ref, (Epoch(0, 0.0, dict(CONTROLLER, gain_scale=k), plant),),
                        reference_before=0.0))
    (group,) = score_runs(runs).groups()
    assert group.gain_scales == [0.6, 1.0, 1.4]
    other = Run("other plant", t, runs[0].output, ref, (Epoch(0, 0.0, dict(CONTROLLER), {"rate_hz": 8000.0}),),
                reference_before=0.0)
    groups = score_runs([other] + runs).groups()  # two candidate groups: the unknown one stays alone
    assert sorted(len(g.members) for g in groups) == [1, 1, 2]
