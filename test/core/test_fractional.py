"""Discrete s^r approximations against analytic truth (issue 2, items 3 and 5).

Truth used: (j w)^r for the frequency response; t^(a-1)/Gamma(a) (sampled, Chen's h[0]) for the
impulse response of s^-a; t^a/Gamma(a+1) for its step response (t^-a/Gamma(1-a) for s^a); the
Grünwald–Letnikov sum with binomial coefficients from scipy.special.binom.
"""
from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from scipy import signal, special

from ifoadrc_core.fractional import (FractionalFilter, discretize, gl_weights, prony,
                                     sampled_impulse_response)

from tolerances import EPS, fft_tol, reduction_tol

TS = 1.0 / 8000.0
RNG = np.random.default_rng(20261213)


def _errors(f: FractionalFilter, lo: float, hi: float, n: int = 400) -> tuple[float, float]:
    """Largest |magnitude error| (dB) and |phase error| (deg) of f vs (jw)^r on a log grid lo..hi."""
    w = np.logspace(math.log10(lo), math.log10(hi), n)
    e = f.freqresp(w) / (1j * w) ** f.r
    return float(np.max(np.abs(20 * np.log10(np.abs(e))))), float(np.max(np.abs(np.degrees(np.angle(e)))))


# ----------------------------------------------------------------------------- frequency response
@pytest.mark.parametrize("r", [-0.75, -0.25, 0.25, 0.5, 0.75, 1.25, -1.25, 1.75, -1.5, 2.25])
def test_irid_order7_frequency_response_within_1dB_5deg_50_to_2000(r):
    mag, ph = _errors(discretize(r, TS, "irid", 7), 50, 2000)
    assert mag <= 1.0 and ph <= 5.0, (mag, ph)


@pytest.mark.parametrize("r", [-0.75, -0.25, 0.25, 0.5, 0.75, 1.25, -1.25, 1.75, -1.5])
def test_oustaloup_order7_frequency_response_within_half_dB_3deg_1_to_1000(r):
    mag, ph = _errors(discretize(r, TS, "oustaloup", 7), 1, 1000)
    assert mag <= 0.5 and ph <= 3.0, (mag, ph)


@pytest.mark.parametrize("r", [0.25, 0.75, 1.25])
def test_gl_differentiator_frequency_response_30_to_1000(r):
    mag, ph = _errors(discretize(r, TS, "gl", memory=1000), 30, 1000)
    assert mag <= 0.5 and ph <= 3.0, (mag, ph)


def test_gl_short_memory_integrator_is_poor_at_low_frequency():
    # Documented limitation: the weights of s^-0.75 decay like j^-0.25, so 1000 taps lose
    # several dB below ~300 rad/s while a long memory recovers them.
    short, _ = _errors(discretize(-0.75, TS, "gl", memory=1000), 30, 300)
    long_, _ = _errors(discretize(-0.75, TS, "gl", memory=100_000), 30, 300)
    assert short > 3.0 and long_ < 0.5 * short


def test_first_order_backward_difference_misses_target_at_r_1_25_bdf2_meets_it():
    bdf2 = _errors(discretize(1.25, TS, "oustaloup", 7), 1, 1000)
    backward = _errors(discretize(1.25, TS, "oustaloup", 7, integer_rule="backward"), 1, 1000)
    assert bdf2[0] <= 0.5 and bdf2[1] <= 3.0
    assert backward[1] > 3.0  # phase error ~ w ts/2 = 3.6 deg at 1000 rad/s


def test_tustin_integer_rule_for_integrators_meets_target():
    mag, ph = _errors(discretize(-1.25, TS, "oustaloup", 7, integer_rule="tustin"), 1, 1000)
    assert mag <= 0.5 and ph <= 3.0


def test_methods_agree_where_both_valid():
    w = np.logspace(math.log10(50), 3, 200)
    for r in (-0.75, 0.75, 1.25):
        hi = discretize(r, TS, "irid", 7).freqresp(w)
        ho = discretize(r, TS, "oustaloup", 7).freqresp(w)
        ratio = hi / ho
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) <= 1.5
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) <= 6.0
    w = np.logspace(math.log10(50), 3, 200)
    for r in (0.25, 0.75):
        ratio = discretize(r, TS, "gl", memory=1000).freqresp(w) / discretize(r, TS, "oustaloup", 7).freqresp(w)
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) <= 1.0
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) <= 4.0


def test_methods_agree_in_time_on_a_sine_in_the_valid_band():
    w0 = 300.0  # rad/s
    n = np.arange(4000)
    x = np.sin(w0 * n * TS)
    ys = [discretize(0.75, TS, m, **kw).filter(x) for m, kw in
          (("irid", {"order": 7}), ("oustaloup", {"order": 7}), ("gl", {"memory": 1000}))]
    exact = w0 ** 0.75 * np.sin(w0 * n * TS + 0.75 * math.pi / 2)  # steady state of s^0.75 sin
    tail = slice(2000, None)
    for y in ys:
        assert np.max(np.abs(y[tail] - exact[tail])) <= 0.08 * w0 ** 0.75


# ----------------------------------------------------------------------------- time domain
@pytest.mark.parametrize("a", [0.25, 0.5, 0.75])
@pytest.mark.parametrize("order", [5, 7])
def test_irid_first_samples_equal_sampled_impulse_response(a, order):
    f = discretize(-a, TS, "irid", order)
    h = sampled_impulse_response(a, TS, 200, (7 * TS / 8) ** a)
    # scalar libm expressions (pow, gamma: <= 1 ulp each, no BLAS): 1e-15 is the same expression, 1e-12 ~ 4500 eps
    assert h[0] == pytest.approx((7 * TS / 8) ** a, rel=1e-15)
    assert h[5] == pytest.approx(TS * (5 * TS) ** (a - 1) / math.gamma(a), rel=1e-12)
    imp = f.impulse(200)
    # Prony matches the first order + 1 samples exactly in exact arithmetic; the fit solves a small
    # Toeplitz system and the filter recursion replays it: rounding ~ cond * eps, 1e-9 relative
    np.testing.assert_allclose(imp[: order + 1], h[: order + 1], rtol=1e-9)
    # least-squares tail over the 200-sample window (measured: l2 0.2-1.9 %, N = 7 pointwise <= 3.2 %)
    assert np.linalg.norm(imp - h) / np.linalg.norm(h) < (0.005 if order == 7 else 0.025)
    if order == 7:
        assert np.max(np.abs(imp[1:] / h[1:] - 1)) < 0.05


def test_irid_window_and_h0_options_are_used():
    h0 = 0.8 * (7 * TS / 8) ** 0.5
    f = discretize(-0.5, TS, "irid", 7, window=400, h0=h0)
    assert f.options["window"] == 400 and f.options["h0"] == h0
    assert f.impulse(1)[0] == pytest.approx(h0, rel=1e-9)
    b, a = prony(sampled_impulse_response(0.5, TS, 400, h0), 7, 7)
    _, h_fit = signal.freqz(b, a, [0.01, 0.1])
    # the filter's sections vs freqz of the (b, a) polynomials near z = 1: polynomial evaluation
    # with condition sum|a_i| / |a(z)| (large near the poles), so a generous 1e-7 relative
    np.testing.assert_allclose(f.freqresp(np.array([0.01, 0.1]) / TS), h_fit, rtol=1e-7)


def test_irid_differentiator_is_inverse_of_the_fit():
    fi = discretize(-0.75, TS, "irid", 7)
    fd = discretize(0.75, TS, "irid", 7)
    x = RNG.standard_normal(3000)
    # the two fits are inverse polynomials: rounding through both recursions (noise gain ~ 2e2), 1e-9 ~ 4e6 eps
    np.testing.assert_allclose(fd.filter(fi.filter(x)), x, atol=1e-9)


def _step_truth(r: float, n: np.ndarray) -> np.ndarray:
    t = (n + 0.5) * TS  # midpoint convention of a sampled response
    return t ** (-r) / math.gamma(1 - r)  # step response of s^r (r < 1): t^-r / Gamma(1 - r)


@pytest.mark.parametrize("method, kw, window, tol", [
    ("irid", {"order": 7}, (40, 160), 0.025),
    ("oustaloup", {"order": 7}, (40, 8000), 0.01),
    ("gl", {"memory": 1000}, (40, 1000), 0.01),
    ("gl", {"memory": 200}, (40, 200), 0.01),
])
@pytest.mark.parametrize("a", [0.25, 0.5, 0.75, 1.25])
def test_step_response_of_integrator_is_t_to_the_a_over_gamma(method, kw, window, tol, a):
    # Windows: 5 ms .. 20 ms (IRID, 50-2000 rad/s), 5 ms .. 1 s (Oustaloup, 1-1000 rad/s),
    # 5 ms .. M ts (GL: exact sum inside its memory).
    n = np.arange(window[1])
    y = discretize(-a, TS, method, **kw).filter(np.ones(n.size))
    s = slice(*window)
    rel = np.abs(y[s] / _step_truth(-a, n)[s] - 1)
    assert np.max(rel) <= tol, np.max(rel)


@pytest.mark.parametrize("method, kw, tol", [("irid", {"order": 7}, 0.03), ("oustaloup", {"order": 7}, 0.06),
                                             ("gl", {"memory": 1000}, 0.01)])
@pytest.mark.parametrize("a", [0.25, 0.75])
def test_step_response_of_differentiator_is_t_to_the_minus_a_over_gamma(method, kw, tol, a):
    # 5-20 ms; measured max errors: irid 1.1/2.1 %, oustaloup 0.9/5.1 % (its finite DC gain
    # w_b^a and the ripple matter as t^-a decays), gl 0.1/0.7 % for a = 0.25/0.75.
    n = np.arange(160)
    y = discretize(a, TS, method, **kw).filter(np.ones(n.size))
    rel = np.abs(y[40:] / _step_truth(a, n)[40:] - 1)
    assert np.max(rel) <= tol, np.max(rel)


def test_gl_equals_exact_grunwald_letnikov_sum():
    r, m = 0.6, 300
    x = RNG.standard_normal(700)
    f = discretize(r, TS, "gl", memory=m)
    j = np.arange(m)
    w = (-1.0) ** j * special.binom(r, j)
    # recursion w_j = w_(j-1) (1 - (r + 1)/j) accumulates ~ j eps (<= 300 eps = 7e-14) vs scipy's binom
    np.testing.assert_allclose(gl_weights(r, m), w, rtol=1e-12, atol=1e-15)
    exact = np.array([TS ** -r * sum(w[i] * x[n - i] for i in range(min(n + 1, m))) for n in range(x.size)])
    y = np.array([f.step(v) for v in x])
    # a 300-term sum in another order: reduction_tol(300, sum|w x|) ~ 1e-13 |y|; 1e-10 is generous
    np.testing.assert_allclose(y, exact, rtol=1e-10, atol=1e-10 * np.max(np.abs(exact)))


# ----------------------------------------------------------------------------- step / filter / ss
CASES = [(-0.75, "irid", {"order": 7}), (0.75, "irid", {"order": 5}), (1.25, "irid", {"order": 7}),
         (-1.25, "irid", {"order": 7}), (-2.5, "oustaloup", {"order": 7}), (0.25, "oustaloup", {"order": 6}),
         (1.75, "gl", {"memory": 50}), (-0.5, "gl", {"memory": 60}), (-1.0, "irid", {}), (2.0, "gl", {}),
         (-1.5, "oustaloup", {"order": 7, "integer_rule": "tustin"}), (1.5, "irid", {"integer_rule": "backward"})]


@pytest.mark.parametrize("r, method, kw", CASES)
def test_filter_equals_repeated_step_and_continues_state(r, method, kw):
    f = discretize(r, TS, method, **kw)
    x = RNG.standard_normal(1500)
    y_step = np.array([f.step(v) for v in x])
    state_after_step = f.state
    f.reset()
    assert np.all(f.state == 0)
    y_blocks = np.concatenate([f.filter(x[:1]), f.filter(x[1:777]), f.filter(x[777:])])
    scale = np.max(np.abs(y_step))
    # filter() (scipy lfilter/sosfilt, or FFT) vs step() (Python): the same recursion in another
    # order. Each sample rounds ~ (k + 1) eps |terms|, propagated by the filter's impulse response:
    # poles at z = 1 (integer part) make it grow with n, so the bound is C (k + 1) eps sum|h| max|x|
    # (reduction_tol), or 1e-12 of the output scale where that is larger
    noise = float(np.sum(np.abs(f.impulse(x.size))) * np.max(np.abs(x)))
    atol = max(1e-12 * scale, reduction_tol(f.state_dim + 1, noise, C=10.0))
    np.testing.assert_allclose(y_blocks, y_step, rtol=0, atol=atol)
    np.testing.assert_allclose(f.state, state_after_step, rtol=1e-12, atol=max(
        1e-12 * np.max(np.abs(state_after_step)), atol))
    # step continues after filter
    f2 = discretize(r, TS, method, **kw)
    f2.filter(x[:1000])
    y_mixed = np.array([f2.step(v) for v in x[1000:]])
    np.testing.assert_allclose(y_mixed, y_step[1000:], rtol=0, atol=atol)


@pytest.mark.parametrize("r, method, kw", CASES)
def test_state_space_has_same_time_and_frequency_response(r, method, kw):
    f = discretize(r, TS, method, **kw)
    A, B, C, D = f.ss
    k = f.state_dim
    assert A.shape == (k, k) and B.shape == (k, 1) and C.shape == (1, k) and D.shape == (1, 1)
    # time: same output and the same state vector at every sample
    x = RNG.standard_normal(400)
    xs = np.zeros((k, 1))
    for v in x:
        y_ss = (C @ xs + D * v)[0, 0]
        y = f.step(v)
        xs = A @ xs + B * v
        # Python step vs (A, B, C, D) by numpy: other order, poles near/at 1 accumulate ~ n eps; 1e-9 is generous
        assert y == pytest.approx(y_ss, rel=1e-9, abs=1e-9 * (1 + abs(y)))
    np.testing.assert_allclose(f.state, xs.ravel(), rtol=1e-9, atol=1e-9 * (1 + np.max(np.abs(xs))))
    # frequency
    w = np.logspace(1, 4, 25)
    h_ss = np.array([(C @ np.linalg.solve(np.exp(1j * wi * TS) * np.eye(k) - A, B) + D)[0, 0] for wi in w])
    # resolvent solve vs the sections' rational evaluation: relative error ~ n eps cond(zI - A), with
    # cond ~ 1/|z - p| for poles near z = 1 and w ts >= 1.25e-3: a generous rtol 1e-7
    np.testing.assert_allclose(h_ss, f.freqresp(w), rtol=1e-7)
    # poles of the realization are the filter's poles
    if k:
        # a k-fold pole at z = 1 (integer part, k <= 2 here) is a Jordan block: eig perturbs it by
        # ~ (eps ||A||)^(1/k) ~ 1e-8 (simple poles: eig_tol ~ 1e-12); roots of the sections likewise
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(f.poles), atol=1e-6)


def test_state_setter_round_trip_and_copies():
    f = discretize(-1.25, TS, "oustaloup", 7)
    x = RNG.standard_normal(100)
    f.filter(x)
    s = f.state
    y_next = [f.step(v) for v in x[:10]]
    g = discretize(-1.25, TS, "oustaloup", 7)
    g.state = s
    assert [g.step(v) for v in x[:10]] == y_next
    f.state = s
    for h in (copy.deepcopy(f), pickle.loads(pickle.dumps(f))):
        assert [h.step(v) for v in x[:10]] == y_next
    with pytest.raises(ValueError, match="state of size 3"):
        f.state = np.zeros(3)


def test_gl_state_round_trip():
    f = discretize(0.5, TS, "gl", memory=64)
    x = RNG.standard_normal(200)
    f.filter(x)
    s = f.state
    np.testing.assert_array_equal(s, x[::-1][:63])  # past inputs, newest first
    y = [f.step(v) for v in x[:5]]
    f.state = s
    assert [f.step(v) for v in x[:5]] == y


# ----------------------------------------------------------------------------- poles and zeros
@pytest.mark.parametrize("r, k", [(-1.25, 1), (-2.5, 2), (-1.0, 1), (-3.75, 3)])
@pytest.mark.parametrize("method", ["irid", "oustaloup", "gl"])
def test_integrators_keep_exact_poles_at_one(r, k, method):
    f = discretize(r, TS, method, **({"memory": 200} if method == "gl" else {}))
    p = f.poles
    assert np.sum(p == 1.0) == k  # exactly 1.0 in floating point
    assert np.all(np.abs(p[p != 1.0]) < 1.0)
    assert np.isinf(f.freqresp(0.0)) and f.integer_order == -k
    y = f.filter(np.ones(20000))  # integral action: the step response keeps growing
    assert y[-1] > 1.9 * y[10000]


@pytest.mark.parametrize("method", ["irid", "oustaloup", "gl"])
def test_fractional_integrator_has_finite_dc_gain_and_stable_poles(method):
    f = discretize(-0.75, TS, method, **({"memory": 200} if method == "gl" else {}))
    assert np.isfinite(abs(f.freqresp(0.0)))
    assert np.all(np.abs(f.poles) < 1.0)


def test_differentiator_zeros_at_one_are_exact_and_dc_gain_zero():
    f = discretize(1.25, TS, "irid", 7)
    assert np.sum(f.zeros == 1.0) == 1
    assert f.freqresp(0.0) == 0.0


def test_oustaloup_sos_keeps_poles_inside_where_plain_tf_does_not():
    # DESIGN.md: the (b, a) polynomial form of the order-7 filter at 8 kHz has roots outside
    # the unit circle after rounding; the sections do not.
    f = discretize(-0.75, TS, "oustaloup", 7)
    assert np.all(np.abs(f.poles) < 1.0)
    _, a = signal.sos2tf(np.array(f.sos))
    assert np.max(np.abs(np.roots(a))) > 1.0


def test_oustaloup_corner_frequencies_follow_the_recursion():
    from ifoadrc_core.fractional import oustaloup_analog
    wz, wp, k = oustaloup_analog(0.5, 7, (0.01, 1e4))
    ratio = (1e4 / 0.01) ** (1 / 7)
    np.testing.assert_allclose(wz[1:] / wz[:-1], ratio)
    np.testing.assert_allclose(wp / wz, ratio ** 0.5)
    # the continuous filter is exact at the geometric centre of the band
    wc = math.sqrt(0.01 * 1e4)
    h = k * np.prod((1j * wc + wz) / (1j * wc + wp))
    assert abs(h) == pytest.approx(wc ** 0.5, rel=1e-9)


def test_repr_and_metadata():
    f = discretize(1.25, TS, "irid", 7)
    assert (f.r, f.ts_s, f.method, f.order, f.integer_order) == (1.25, TS, "irid", 7, 1)
    assert f.fractional_order == pytest.approx(0.25)
    assert "irid" in repr(f)
    assert discretize(0.5, TS, "gl", memory=300).order == 300


def test_gl_fft_block_path_equals_direct_blocks():
    # M * len(x) > 5e7 switches filter() to FFT convolution; it must agree with the direct path.
    x = RNG.standard_normal(60_000)
    f = discretize(-0.75, TS, "gl", memory=1000)
    y_fft = f.filter(x)
    s_fft = f.state
    f.reset()
    y_direct = np.concatenate([f.filter(x[i:i + 1000]) for i in range(0, x.size, 1000)])
    # FFT convolution: normwise error ~ C log2(n) eps ||x|| ||w|| (fft_tol, bounds every sample) vs
    # the direct 1000-term sums: n eps sum|w x| (reduction_tol); together 1.5e-13 here, 5x the old
    # 1e-12 of the output scale (27); a block mis-alignment errs by O(scale)
    w = gl_weights(-0.75, 1000) * TS ** 0.75
    atol = fft_tol(x.size + w.size, float(np.linalg.norm(x) * np.linalg.norm(w))) + reduction_tol(
        w.size, float(np.max(np.convolve(np.abs(x), np.abs(w))[: x.size])))
    np.testing.assert_allclose(y_fft, y_direct, rtol=0, atol=atol)
    np.testing.assert_array_equal(s_fft, f.state)
