"""LTI plant (``eq_6``/``eq_7``): exact ZOH against analytic responses, disturbances, batch form."""
import math

import numpy as np
import pytest
from scipy.signal import cont2discrete

from ifoadrc_core.plants import BatchLTIPlant, LTIPlant, LTIPlantParams, zoh_matrices
from ifoadrc_core.presets import section5_plant
from tolerances import EPS, reduction_tol

TS = 1.0 / 8000.0
A_O, B = 26.08, 383.635


def test_section5_step_response_equals_the_analytic_one():
    # b/(s(s+a)) driven by a unit step: y(t) = b/a (t - (1 - exp(-a t))/a); ZOH is exact for a step
    plant = section5_plant(TS)
    n = 4000
    y = np.array([plant.output] + [plant.step(1.0) for _ in range(n)])
    t = np.arange(n + 1) * TS
    exact = B / A_O * (t - (1.0 - np.exp(-A_O * t)) / A_O)
    # the plant integrator accumulates each step's rounding: <= n eps max|y| (reduction_tol) = 9e-13
    # relative for n = 4000; 1e-11 leaves 10x
    assert np.max(np.abs(y - exact)) <= max(1e-11, reduction_tol(n, 1.0, C=10.0)) * np.max(np.abs(exact))


def test_third_order_plant_matches_partial_fractions_and_scipy_zoh():
    # b/((s+1)(s+2)(s+3)) = b/(s^3 + 6 s^2 + 11 s + 6); unit-step response by partial fractions
    p = LTIPlantParams(a=(6.0, 11.0, 6.0), b=2.0, ts_s=0.01)
    plant = LTIPlant(p)
    n = 600
    y = np.array([plant.output] + [plant.step(1.0) for _ in range(n)])
    t = np.arange(n + 1) * 0.01
    exact = 1 / 3 - np.exp(-t) + np.exp(-2 * t) - np.exp(-3 * t) / 3
    # stable plant (slowest mode 100 steps): rounding accumulates over ~100 steps, ~100 eps |y| = 7e-15
    assert np.max(np.abs(y - exact)) <= 1e-12
    phi, gam = zoh_matrices(p)
    A, Bc, C, D = p.continuous_ss()
    Ad, Bd, *_ = cont2discrete((A, Bc, C, D), 0.01, method="zoh")
    # zoh_matrices vs scipy's expm: both accurate to a few eps ||Ad|| normwise, so the small entries
    # (~1e-6) need an absolute bound of C eps ||Ad||_1 (2.2e-15; the old 1e-15 was ~4 eps)
    atol = 10 * EPS * np.linalg.norm(Ad, 1)
    np.testing.assert_allclose(phi, Ad, rtol=1e-12, atol=atol)
    np.testing.assert_allclose(gam * p.b, Bd[:, 0], rtol=1e-12, atol=10 * EPS * np.linalg.norm(Bd, 1))


def test_sample_convention_output_then_step():
    plant = section5_plant(TS)
    assert plant.output == 0.0 and plant.t_s == 0.0
    y1 = plant.step(1.0)
    assert y1 == plant.output and plant.t_s == TS
    # one sample of ZOH u = 1 from rest
    exact = B / A_O * (TS - (1.0 - math.exp(-A_O * TS)) / A_O)
    # y1 = 3.0e-6; the formula cancels TS against (1 - exp(-a TS))/a: exp's last bit costs B/a^2 eps
    # = 1.3e-16 absolute, the plant's ZOH gain as much; 1e-15 is ~8x that
    assert abs(y1 - exact) <= 1e-15
    plant.reset()
    assert plant.output == 0.0 and plant.t_s == 0.0


def test_input_disturbance_enters_at_the_mth_derivative():
    # eq_7: y^(m) = ... + b u + d, so d = b c acts like u = c
    a = section5_plant(TS)
    b = section5_plant(TS)
    c = section5_plant(TS, disturbance=lambda t: B * 0.3 if t >= 0.01 else 0.0)
    for k in range(400):
        ya = a.step(0.3 if k * TS >= 0.01 else 0.0)
        yb = b.step(0.0, d=B * 0.3 if k * TS >= 0.01 else 0.0)
        yc = c.step(0.0)
        # u = 0.3 vs d = b 0.3: the inputs differ by one rounding (a constant relative error <= eps); the
        # state updates are the same operations on states that differ in the last bits, accumulated by
        # the integrator over k steps (<= k eps relative): reduction_tol(k, 1) relative, >= 1e-14
        rel = max(1e-14, reduction_tol(k + 1, 1.0))
        assert ya == pytest.approx(yb, rel=rel, abs=1e-16)
        assert ya == pytest.approx(yc, rel=rel, abs=1e-16)


def test_output_disturbance_adds_to_the_measurement_only():
    clean = section5_plant(TS)
    dist = section5_plant(TS, disturbance=lambda t: 0.25, disturbance_side="output")
    assert dist.output == 0.25
    for _ in range(100):
        yc, yd = clean.step(1.0), dist.step(1.0)
        # identical states (asserted below); yd = y + 0.25 rounds once at |y| <= 0.1: <= eps |yd|
        assert yd - yc == pytest.approx(0.25, abs=1e-14)
    np.testing.assert_array_equal(clean.state, dist.state)
    step_d = section5_plant(TS, disturbance_side="output")
    assert step_d.step(0.0, d=0.5) == 0.5 and step_d.state[0] == 0.0


def test_batch_plant_equals_per_plant_loop():
    rng = np.random.default_rng(1)
    params = [LTIPlantParams(a=(rng.uniform(0, 5), rng.uniform(10, 40)), b=rng.uniform(100, 500), ts_s=TS)
              for _ in range(7)]
    batch = BatchLTIPlant(params)
    singles = [LTIPlant(p) for p in params]
    for k in range(300):
        u = rng.standard_normal(7)
        d = rng.standard_normal(7)
        yb = batch.step(u, d)
        ys = [pl.step(ui, di) for pl, ui, di in zip(singles, u, d)]
        # vectorized vs per-plant arithmetic (same formulas, numpy vs scalar order): a few eps per step,
        # integrator accumulation over 300 steps <= 300 eps = 7e-14 relative; rtol 1e-12
        np.testing.assert_allclose(yb, ys, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kwargs, match", [
    (dict(a=(), b=1.0, ts_s=TS), "m >= 1"),
    (dict(a=(0.0, 1.0), b=0.0, ts_s=TS), "b=0.0 is out of range"),
    (dict(a=(0.0, 1.0), b=1.0, ts_s=0.0), "ts_s=0.0 is out of range"),
    (dict(a=(0.0, math.nan), b=1.0, ts_s=TS), r"a\[1\]=nan is out of range"),
    (dict(a=(0.0, 1.0), b=1.0, ts_s=TS, disturbance_side="left"), "disturbance_side='left'"),
])
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LTIPlantParams(**kwargs)
