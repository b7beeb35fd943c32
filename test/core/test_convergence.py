"""Convergence of the fractional discretizations to the continuous design (issue 12 item 2).

Every test runs the shipped study's own functions (``ifoadrc_core.studies.convergence``) on a
few cases. Numbers of the full grid (``ifoadrc study convergence``): docs/convergence.md.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from cli_helpers import assert_refused, run_cli
from ifoadrc_core.studies import convergence as C

OUST = C.oustaloup(1e-2, 1e4)      # the family that converges
ACCURATE = C.oustaloup(1e-3, 2e4)  # the widest band of the grid (the most accurate operator at N = 12)


def _run(sections, algorithms, discretization, orders, realization="integral", extra=()):
    """Distance rows ``(section, family, algorithm, N) -> row`` and IO floors ``section -> row``
    of the truths (IO + ``algorithms``), IO-ADRC and the FO/IFO runs at K = 1 in ``sections``."""
    cfg = C.ConvergenceConfig()
    truths = dict.fromkeys(C.truth_section(s) for s in sections)
    cases = [C.Case(t, a, 1.0, truth=True) for t in truths for a in ("io",) + tuple(algorithms)]
    cases += [C.Case(s, "io", 1.0) for s in sections]
    cases += [C.Case(s, a, 1.0, discretization, n, realization) for s in sections for a in algorithms for n in orders]
    cases += list(extra)
    rows = C.run_cases(cases, cfg, processes=2)
    dist = {(r["section"], r["family"], r["algorithm"], r["order"]): r for r in C.distance_rows(rows)}
    return dist, {r["section"]: r for r in C.floor_rows(rows)}


def test_section5_oustaloup_integral_distance_shrinks_with_order():
    """Section V LTI loop (8 kHz, linear discrete loop), K = 1: |overshoot distance| of
    Oustaloup [1e-2, 1e4] integral falls with N = 3, 5, 7 (FO 17.5 -> 1.97 -> 0.06 pp, IFO 7.8 ->
    2.8 -> 0.00 pp) and from N = 7 on stays below the IO floor (+0.71 pp: sampling; measured
    <= 0.49 pp). Beyond N = 7 it no longer shrinks: it sits at the sampling level."""
    dist, floors = _run(("V",), ("fo", "ifo"), OUST, (3, 5, 7, 9, 12))
    floor = floors["V"]
    assert floor["status"] == "ok" and 0.3 < floor["d_overshoot_pp"] < 1.2  # measured +0.71
    for alg in ("fo", "ifo"):
        d = {n: abs(dist[("V", OUST.label, alg, n)]["d_overshoot_pp"]) for n in (3, 5, 7, 9, 12)}
        assert all(dist[("V", OUST.label, alg, n)]["status"] == "ok" for n in d)
        assert d[3] > d[5] > d[7], (alg, d)
        assert max(d[n] for n in (7, 9, 12)) <= floor["d_overshoot_pp"], (alg, d)
        # the design's (tiny) creep is reproduced: steady-state error within 1e-3 of the truth's
        assert all(abs(dist[("V", OUST.label, alg, n)]["d_sse"]) < 1e-3 for n in (7, 9, 12))


def test_servo_fo_within_the_io_floor_plus_half_a_point_from_order_6():
    """Section VI servo (PI current loop, 8 kHz), K = 1, Oustaloup [1e-2, 1e4] integral:
    FO-ADRC within the IO floor (+0.36 pp) + 0.5 pp for every N >= 6 (measured N = 6..12:
    +0.59, +0.23, +0.62, +0.49, +0.49, +0.51, +0.51)."""
    dist, floors = _run(("VI",), ("fo",), OUST, (6, 8, 10, 12))
    floor = floors["VI"]
    assert 0.1 < floor["d_overshoot_pp"] < 0.6  # measured +0.36
    for n in (6, 8, 10, 12):
        r = dist[("VI", OUST.label, "fo", n)]
        assert r["status"] == "ok" and r["integral_action"], r
        assert abs(r["d_overshoot_pp"]) <= floor["d_overshoot_pp"] + C.FLOOR_MARGIN_PP, (n, r["d_overshoot_pp"])
        assert abs(r["d_sse"]) <= C.SSE_TOLERANCE


def test_servo_ifo_converges_to_its_own_floor_which_is_the_current_loop():
    """IFO-ADRC on the servo does NOT stay within the IO floor + 0.5 pp (0.86): it levels off at
    +0.8...+0.99 pp (N = 8: +0.99). Its own floor, the distance with the most accurate operator of
    the grid (Oustaloup [1e-3, 2e4], N = 12: +0.84 pp), is reached within 0.5 pp from N = 6; with
    imposed currents (VI-ideal) IFO is within the IO floor (+0.30) + 0.5 pp (measured <= 0.31):
    the PI current loop, not the operator, costs IFO ~0.75 pp."""
    acc = C.Case("VI", "ifo", 1.0, ACCURATE, 12, "integral")
    dist, floors = _run(("VI", "VI-ideal"), ("ifo",), OUST, (6, 8, 12), extra=(acc,))
    floor, ideal_floor = floors["VI"], floors["VI-ideal"]
    own = dist[("VI", ACCURATE.label, "ifo", 12)]["d_overshoot_pp"]
    assert 0.5 < own < 1.2  # measured +0.84: above the IO floor + 0.5 = 0.86 only by a hair, but well above IO's 0.36
    d = {n: dist[("VI", OUST.label, "ifo", n)]["d_overshoot_pp"] for n in (6, 8, 12)}
    assert all(abs(v - own) <= C.FLOOR_MARGIN_PP for v in d.values()), (own, d)
    assert d[8] > floor["d_overshoot_pp"] + C.FLOOR_MARGIN_PP  # the assertion fails for IFO (0.99 > 0.86)
    assert 0.1 < ideal_floor["d_overshoot_pp"] < 0.5  # measured +0.30
    for n in (6, 8, 12):
        assert abs(dist[("VI-ideal", OUST.label, "ifo", n)]["d_overshoot_pp"]) <= ideal_floor["d_overshoot_pp"] + C.FLOOR_MARGIN_PP


def test_status_unstable_and_invalid_are_not_simulated():
    cfg = C.ConvergenceConfig()
    # Oustaloup faithful N = 3 makes the Section VI IFO loop unstable (spectral radius 1.00016)
    r = C.run_case(C.Case("VI", "ifo", 1.0, OUST, 3, "faithful"), cfg)
    assert r["status"] == "unstable" and r["spectral_radius"] >= 1.0 and "overshoot_pct" not in r
    bad = C.Discretization("irid", (("integer_rule", "bdf2"), ("window", 5)), "irid w5")  # window < 2N + 2
    r = C.run_case(C.Case("V", "fo", 1.0, bad, 3, "integral"), cfg)
    assert r["status"] == "invalid" and "window" in r["error"]


def test_converged_from_and_never_count():
    rows = [{"order": n, "status": s, "max_abs_d_overshoot_pp": d}
            for n, s, d in ((3, "unstable", None), (4, "ok", 3.0), (5, "ok", 0.4), (6, "ok", 0.9), (7, "ok", 0.2),
                            (8, "ok", 0.3))]
    assert C.converged_from(rows, 1.0) == 5
    assert C.converged_from(rows, 0.5) == 7
    assert C.converged_from(rows, 0.1) is None
    rows[-1]["status"] = "unstable"
    assert C.converged_from(rows, 1.0) is None
    # "never" settles is counted per gain scale, the settling distance left out
    truth = {("VI", "fo", k): {"overshoot_pct": 10.0, "steady_state_error": 0.0, "settling_time_s": 0.2, "peak": 1.1}
             for k in (0.6, 1.0)}
    runs = [{"section": "VI", "family": "f", "method": "m", "realization": "integral", "order": 5, "algorithm": "fo",
             "gain_scale": k, "status": "ok", "overshoot_pct": 11.0, "steady_state_error": 0.01, "peak": 1.11,
             "settling_time_s": ts, "integral_action": True} for k, ts in ((0.6, 0.3), (1.0, None))]
    (d,) = C.distance_rows([dict(v, section="VI", algorithm="fo", gain_scale=k[2], family="truth", status="ok")
                            for k, v in truth.items()] + runs)
    assert d["never"] == 1 and d["d_settling_s"] is None and d["d_overshoot_pp"] == pytest.approx(1.0)


def test_cli_quick_writes_every_output(tmp_path):
    r = run_cli(["study", "convergence", "--out", str(tmp_path / "c"), "--quick", "--sections", "VI",
                 "--processes", "2"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    out = tmp_path / "c"
    for name in ("results.json", "summary.md", "distances.md", "distances.csv", "overshoot_by_order.md",
                 "sse_by_order.csv", "floor.md", "truth.md", "convergence.png"):
        assert (out / name).is_file(), name
    res = json.loads((out / "results.json").read_text())
    assert {d["section"] for d in res["distances"]} == {"VI"}
    assert res["runs"] == len(res["runs_table"]) == 3 + 1 + 2 * 2 * 2  # truths, IO, {irid, oust} x N x alg
    assert "runs/s" in r.stderr and "ETA" in r.stderr


@pytest.mark.parametrize("args, option, value", [
    (["--processes", "0"], "--processes", "0"),
    (["--processes", "two"], "--processes", "two"),
    (["--sections", "VII"], "--sections", "VII"),
    (["--sections", ","], "--sections", ","),
])
def test_cli_bad_options_one_line(args, option, value, tmp_path):
    r = run_cli(["study", "convergence", "--out", str(tmp_path / "c"), *args], tmp_path)
    assert_refused(r, option, value)


@pytest.mark.parametrize("kw, name", [({"gain_scales_vi": (0.0,)}, "gain_scales_vi"), ({"orders": (0,)}, "orders"),
                                      ({"duration_vi_s": -1.0}, "duration_vi_s"), ({"sections": ("X",)}, "sections"),
                                      ({"realizations": ("exact",)}, "realizations")])
def test_config_refuses_bad_values_naming_them(kw, name):
    with pytest.raises(ValueError, match=f"^{name}="):
        C.ConvergenceConfig(**kw)


def test_section5_linear_loop_equals_the_engine():
    """The study's Section V runs (linear discrete loop) are the Section V study's engine
    recursion (``simulate_step``: controller object + ZOH plant), here for the paper's IRID-7."""
    from ifoadrc_core.controllers import ADRCController
    from ifoadrc_core.studies._section5_config import Section5Config
    from ifoadrc_core.studies._section5_parts import simulate_step

    cfg5 = Section5Config()
    case = C.Case("V", "ifo", 1.0, C.irid(200), 7, "faithful")
    lin = ADRCController(C._section5_controller(case)).linear_realization()
    t, y = C._linear_step(lin, cfg5.loop("ifo", 1.0), cfg5.ts_s, cfg5.t_end_s)
    t_e, y_e, _ = simulate_step(cfg5, "ifo", 1.0, "irid", "faithful")
    assert t.shape == t_e.shape
    # two recursions of one linear system (composed matrices vs blockwise steps), 8001 steps of a
    # stable loop: rounding ~1e-12 of the unit step; an indexing or feedthrough error is O(1e-2)
    assert np.max(np.abs(y - y_e)) < 1e-9
    r = C.run_case(case, C.ConvergenceConfig())
    assert r["overshoot_pct"] == pytest.approx(32.67, abs=0.01)  # table_1, IRID 7 faithful, K = 1
