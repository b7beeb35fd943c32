"""The Section V study: simulation consistency, the results.json schema (reduced run), the CLI."""
import json
import math

import numpy as np
import pytest
from scipy import signal

from ifoadrc_core import analysis as A
from ifoadrc_core.statespace import feedback_compose
from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.studies import section5 as S5

ROW_KEYS = {"algorithm", "gain_scale", "overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s",
            "peak", "steady_state_error"}


@pytest.mark.parametrize("alg", ["io", "ifo"])
def test_simulation_equals_composed_linear_loop(alg):
    """ctrl.step + LTIPlant.step in the engine's order == the composed discrete closed loop."""
    cfg = S5.Section5Config(t_end_s=0.2)
    t, y, u = S5.simulate_step(cfg, alg, 1.0, "irid", "faithful")
    from ifoadrc_core.controllers import ADRCController

    lin = ADRCController(S5.controller_config(cfg, alg, 1.0, "irid", "faithful")).linear_realization()
    Acl, Bcl, Ccl, Dcl = feedback_compose(lin, A.plant_ss_zoh(cfg.b, (0.0, cfg.a_o), cfg.ts_s))
    _, out, _ = signal.dlsim((Acl, Bcl, Ccl, Dcl, cfg.ts_s), np.ones(t.size))
    # dlsim's matrix recursion vs the per-sample objects: other order, n eps sum|terms| per step; the
    # loop is stable, so rounding does not grow past its slow modes; u = sum c_i x_i cancels gains up
    # to w_o^3, hence relative to max|u|. Both bounds are > 1e4x the rounding, < the 1e-3 of a wrong law
    assert np.max(np.abs(out[:, 0] - y)) < 1e-9
    assert np.max(np.abs(out[:, 1] - u)) < 1e-7 * max(1.0, np.max(np.abs(u)))


def test_continuous_ifo_step_close_to_oustaloup_simulation():
    """Exact fractional loop (Laplace inversion) vs the loop with Oustaloup N=7 (1-1000 rad/s)."""
    cfg = S5.Section5Config(t_end_s=0.5)
    tc, yc = A.step_response(cfg.loop("ifo"), cfg.t_end_s)
    t, y, _ = S5.simulate_step(cfg, "ifo", 1.0, "oustaloup", "faithful")
    mc, md = step_metrics(tc, yc), step_metrics(t, y)
    assert abs(mc.overshoot_pct - md.overshoot_pct) < 1.0
    assert abs(mc.rise_time_s - md.rise_time_s) < 1e-3
    assert np.max(np.abs(np.interp(t, tc, yc) - y)) < 0.03


def test_reduced_study_schema(tmp_path):
    out = tmp_path / "s5"
    rc = S5.main(["--out", str(out), "--t-end", "0.4", "--no-figures", "--no-integral", "--no-continuous"])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    for key in ("margins", "fair_pd", "table", "tables_by_discretization", "overshoot_fluctuation", "steady_state"):
        assert key in res
    for alg in ("io", "fo", "ifo"):
        assert set(res["margins"][alg]) >= {"omega_c_rad_s", "phase_margin_deg"}
        assert all(math.isfinite(res["margins"][alg][k]) for k in ("omega_c_rad_s", "phase_margin_deg"))
    assert res["margins"]["ifo"]["omega_c_rad_s"] == pytest.approx(42.8312444, rel=1e-7)
    assert set(res["fair_pd"]) == {"kip", "kid"}
    assert res["fair_pd"]["kip"] == pytest.approx(1562.689351, rel=1e-8)
    assert len(res["table"]) == 9
    for row in res["table"]:
        assert set(row) == ROW_KEYS
        assert row["algorithm"] in ("io", "fo", "ifo") and row["gain_scale"] in (0.8, 1.0, 1.2)
        assert row["settling_time_s"] is None or row["settling_time_s"] > 0
    assert set(res["tables_by_discretization"]) == {"irid", "oustaloup"}
    assert res["tables_by_discretization"]["irid"] == res["table"]
    for rows in res["tables_by_discretization"].values():
        assert all(set(r) == ROW_KEYS for r in rows) and len(rows) == 9
    # fluctuation = (max - min) of the table's peaks
    for alg in ("io", "fo", "ifo"):
        peaks = [r["peak"] for r in res["table"] if r["algorithm"] == alg]
        # the same floats and one subtraction, whatever the order: exact to the rounding of |peak| ~ 1
        assert res["overshoot_fluctuation"][alg] == pytest.approx(max(peaks) - min(peaks), abs=1e-12)
    # steady state of every loop, with the integral-action verdict
    for key in ("continuous", "irid", "oustaloup"):
        for alg in ("io", "fo", "ifo"):
            st = res["steady_state"][key][alg]
            assert isinstance(st["integral_action"], bool) and math.isfinite(st["reference_gain"])
    assert res["steady_state"]["irid"]["io"]["integral_action"]
    assert not res["steady_state"]["irid"]["ifo"]["integral_action"]
    for name in ("table_1.md", "table_1.csv", "table_1_oustaloup.md", "overshoot_fluctuation.md", "summary.md"):
        assert (out / name).stat().st_size > 0
    assert (out / "table_1.md").read_text().startswith("| Algorithm | K |")


def test_study_cli_registry(capsys):
    from ifoadrc_core.studies import study
    from ifoadrc_ros import cli

    assert cli.COMMANDS["study"][0] == "ifoadrc_core.studies.study"
    assert study.main([]) == 2
    assert "section5" in capsys.readouterr().out
    assert study.main(["nope"]) == 2
    study.register("dummy", "ifoadrc_core.studies.section5", "test entry")
    try:
        assert "dummy" in study.STUDIES
    finally:
        del study.STUDIES["dummy"]
