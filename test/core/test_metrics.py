"""Step metrics against analytic first- and second-order responses; tables.

Tolerances: the metrics interpolate and integrate sampled responses (elementwise numpy and
scalar root solving, no BLAS), so the bounds are the grids' sampling/interpolation errors
(h = 1e-5 s: abs 1e-8..2e-5 on times, rel 1e-6..1e-7 on integrals and overshoot), and rel
1e-9..1e-12 where two metrics are the same numbers through one or two scalar operations.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ifoadrc_core.metrics import (FLUCTUATION_COLUMNS, STEP_COLUMNS, overshoot_fluctuation, render_csv,
                                  render_markdown, step_metrics, step_row)


def second_order(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))


@pytest.mark.parametrize("zeta", [0.2, 0.45, 0.7])
def test_second_order_overshoot_peak_and_settling(zeta):
    wn = 30.0
    t = np.linspace(0, 3.0, 300_001)
    y = second_order(t, zeta, wn)
    m = step_metrics(t, y)
    wd = wn * math.sqrt(1 - zeta ** 2)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-7)
    assert m.peak_time_s == pytest.approx(math.pi / wd, abs=2e-5)
    assert m.peak == pytest.approx(1 + m.overshoot_pct / 100, rel=1e-12)
    # settling: the last time |e| = band, found by root solving the analytic error
    for band, got in ((0.02, m.settling_time_s), (0.05, m.settling_time_5pct_s)):
        f = lambda x: abs(1 - second_order(np.array([x]), zeta, wn)[0]) - band  # noqa: E731
        tt = t[np.abs(1 - y) > band][-1]
        exact = brentq(f, tt, tt + 1e-5)
        assert got == pytest.approx(exact, abs=1e-8)
    # rise 10-90 by root solving
    r10 = brentq(lambda x: second_order(np.array([x]), zeta, wn)[0] - 0.1, 0, math.pi / wd)
    r90 = brentq(lambda x: second_order(np.array([x]), zeta, wn)[0] - 0.9, 0, math.pi / wd)
    assert m.rise_time_s == pytest.approx(r90 - r10, abs=1e-7)
    assert abs(m.steady_state_error) < 1e-7  # envelope exp(-zeta wn 3 s)


def test_first_order_closed_forms():
    tau = 0.05
    t = np.linspace(0, 40 * tau, 400_001)
    y = 1 - np.exp(-t / tau)
    m = step_metrics(t, y)
    assert m.overshoot_pct == 0.0
    assert m.rise_time_s == pytest.approx(tau * math.log(9), rel=1e-8)
    assert m.settling_time_s == pytest.approx(tau * math.log(50), rel=1e-8)
    assert m.settling_time_5pct_s == pytest.approx(tau * math.log(20), rel=1e-8)
    assert m.iae == pytest.approx(tau, rel=1e-6)
    assert m.itae == pytest.approx(tau ** 2, rel=1e-6)


def test_scaled_negative_and_delayed_step():
    zeta, wn = 0.3, 20.0
    t = np.linspace(0, 4.0, 200_001)
    base = step_metrics(t, second_order(t, zeta, wn))
    # step from 3 down to -1 (amplitude -4), starting at t = 0.5
    t0 = 0.5
    y = np.where(t < t0, 3.0, 3.0 - 4.0 * second_order(np.clip(t - t0, 0, None), zeta, wn))
    m = step_metrics(t, y, reference=-1.0, y0=3.0, t_step_s=t0)
    assert m.overshoot_pct == pytest.approx(base.overshoot_pct, rel=1e-9)
    assert m.peak == pytest.approx(-1.0 - 4.0 * base.overshoot_pct / 100, rel=1e-9)
    assert m.settling_time_s == pytest.approx(base.settling_time_s, abs=1e-6)
    assert m.rise_time_s == pytest.approx(base.rise_time_s, abs=1e-6)


def test_never_settles_and_never_rises():
    t = np.linspace(0, 1, 1001)
    y = 0.85 * (1 - np.exp(-t / 0.05))
    m = step_metrics(t, y)
    assert m.settling_time_s is None and m.settling_time_5pct_s is None
    assert m.rise_time_s is None
    assert m.steady_state_error == pytest.approx(0.15, abs=1e-6)
    # inside the 5 % band but not the 2 % band
    m2 = step_metrics(t, 0.97 * (1 - np.exp(-t / 0.05)))
    assert m2.settling_time_s is None and m2.settling_time_5pct_s is not None


def test_bad_input():
    t = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="amplitude"):
        step_metrics(t, t, reference=0.0)
    with pytest.raises(ValueError, match="increasing"):
        step_metrics(t[::-1], t)
    with pytest.raises(ValueError, match="peaks"):
        overshoot_fluctuation([], 1.0)


def test_fluctuation_and_tables():
    assert overshoot_fluctuation([1.21, 1.18, 1.30], 1.0) == pytest.approx(0.12)
    assert overshoot_fluctuation([1210.0, 1180.0], 1000.0) == pytest.approx(0.03)
    t = np.linspace(0, 1, 2001)
    rows = [step_row("IFO", k, step_metrics(t, 1 - np.exp(-t * 20 * k))) for k in (0.8, 1.0)]
    rows.append(step_row("FO", 1.2, step_metrics(t, 0.9 * (1 - np.exp(-t * 20)))))
    md = render_markdown(rows)
    lines = md.strip().splitlines()
    assert lines[0].startswith("| Algorithm | K | Overshoot (%)")
    assert len(lines) == 2 + len(rows)
    assert "never" in lines[-1]
    csv_text = render_csv(rows)
    head, *body = csv_text.strip().splitlines()
    assert head.split(",") == [c.key for c in STEP_COLUMNS]
    assert body[-1].split(",")[3] == ""  # settling None -> empty
    assert float(body[0].split(",")[6]) == rows[0]["peak"]  # full precision
    fl = render_markdown([{"algorithm": "IFO", "overshoot_fluctuation": 0.0123}], FLUCTUATION_COLUMNS)
    assert "0.0123" in fl
