"""Argument validation and refusals of ``discretize`` (issue 2, item 4)."""
from __future__ import annotations

import numpy as np
import pytest

from ifoadrc_core.fractional import _irid, discretize

TS = 1.0 / 8000.0


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(r=0.0), r"^r=0\.0 is out of range: .*finite real number other than 0"),
    (dict(r=float("nan")), r"^r=nan is out of range"),
    (dict(r=float("inf")), r"^r=inf is out of range"),
    (dict(r="0.5"), r"^r='0\.5' is out of range"),
    (dict(ts_s=0.0), r"^ts_s=0\.0 is out of range: .*> 0 s"),
    (dict(ts_s=-1e-4), r"^ts_s=-0\.0001 is out of range"),
    (dict(ts_s=float("nan")), r"^ts_s=nan is out of range"),
    (dict(method="tustin"), r"^method='tustin' is out of range: choose one of 'irid', 'oustaloup', 'gl'"),
    (dict(order=1), r"^order=1 is out of range: the IIR order must be an integer in 2\.\.12"),
    (dict(order=13), r"^order=13 is out of range: .*2\.\.12"),
    (dict(order=7.5), r"^order=7\.5 is out of range"),
    (dict(order=True), r"^order=True is out of range"),
    (dict(method="oustaloup", order=15), r"^order=15 is out of range: .*2\.\.12"),
    (dict(method="gl", memory=9), r"^memory=9 is out of range: .*integer in 10\.\.100000"),
    (dict(method="gl", memory=100_001), r"^memory=100001 is out of range"),
    (dict(method="gl", order=7), r"^order=7 is out of range: method 'gl' has no IIR order; give memory"),
    (dict(method="oustaloup", band=(1000.0, 1.0)), r"^band=\(1000\.0, 1\.0\) is out of range: .*0 < w_b < w_h"),
    (dict(method="oustaloup", band=(-1.0, 10.0)), r"^band=\(-1\.0, 10\.0\) is out of range"),
    (dict(method="oustaloup", band=(0.0, 10.0)), r"^band=\(0\.0, 10\.0\) is out of range"),
    (dict(method="oustaloup", band=(1.0,)), r"^band=\(1\.0,\) is out of range"),
    (dict(method="oustaloup", band=(1.0, float("inf"))), r"^band=\(1\.0, inf\) is out of range"),
    (dict(method="oustaloup", prewarp_rad_s=30000.0), r"^prewarp_rad_s=30000\.0 is out of range: .*< 25132\.7"),
    (dict(window=15), r"^window=15 is out of range: .*integer in 16\.\.100000"),
    (dict(h0=-1.0), r"^h0=-1\.0 is out of range"),
    (dict(memory=100), r"^memory=100 is out of range: method 'irid' takes the options window, h0, integer_rule"),
    (dict(integer_rule="simpson"), r"^integer_rule='simpson' is out of range: choose one of 'bdf2', 'tustin', 'backward'"),
    (dict(r=1.25, integer_rule="tustin"), r"^integer_rule='tustin' is out of range for r=1\.25: .*pole at z = -1"),
])
def test_bad_arguments_raise_one_line_value_error(kwargs, pattern):
    args = dict(r=0.75, ts_s=TS, method="irid")
    args.update(kwargs)
    with pytest.raises(ValueError, match=pattern) as info:
        discretize(args.pop("r"), args.pop("ts_s"), **args)
    assert "\n" not in str(info.value)


def test_non_minimum_phase_fit_is_not_inverted():
    # A small h[0] makes the Prony fit of s^-0.75 non-minimum phase (zero at |z| = 8.8); the
    # integrator is still fine (its zeros are unconstrained) but the differentiator is refused.
    h0 = 1e-4
    f = discretize(-0.75, TS, "irid", 7, h0=h0)
    assert np.max(np.abs(f.zeros)) > 1.0 and np.all(np.abs(f.poles) < 1.0)
    with pytest.raises(ValueError, match=r"^r=0\.75 is out of range for method 'irid' .*not minimum phase "
                                         r"\(zero \|z\| = 8\.8.*inversion needs all zeros \|z\| < 1"):
        discretize(0.75, TS, "irid", 7, h0=h0)


def test_unstable_irid_fit_is_refused(monkeypatch):
    # Prony fits of t^(a-1) sequences came out stable in every case searched; force an
    # unstable fit to exercise the refusal (pole at z = 1.2).
    monkeypatch.setattr(_irid, "prony", lambda h, nb, na: (np.array([1.0, 0.5, 0.0]), np.array([1.0, -1.2, 0.0])))
    with pytest.raises(ValueError, match=r"^r=-0\.5 is out of range .*pole with \|z\| = 1\.2 >= 1"):
        discretize(-0.5, TS, "irid", 2)


def test_pole_rounded_onto_unit_circle_is_refused():
    # band edge 1e-16 rad/s: the lowest Oustaloup pole (c - w)/(c + w) rounds to z = 1.
    with pytest.raises(ValueError, match=r"^r=0\.75 is out of range for method 'oustaloup' .*pole with \|z\| = "
                                         r"1\.0.* >= 1 \(rounding\); all poles must be \|z\| < 1"):
        discretize(0.75, TS, "oustaloup", 7, band=(1e-16, 1000.0))


def test_integer_r_uses_integer_rule_only():
    f = discretize(2.0, TS, "irid")
    assert f.integer_order == 2 and f.fractional_order == 0.0 and f.state_dim == 4
    w = np.array([100.0])
    z = np.exp(1j * w * TS)
    np.testing.assert_allclose(f.freqresp(w), ((3 - 4 / z + 1 / z ** 2) / (2 * TS)) ** 2)


def test_dense_views_refused_for_huge_memory():
    f = discretize(0.5, TS, "gl", memory=50_000)
    with pytest.raises(ValueError, match=r"^memory=50000 is out of range: a dense state space .*<= 4097"):
        f.ss
    assert f.filter(np.ones(10)).shape == (10,)
