"""The item-6 accuracy table: targets asserted on the numbers the report prints."""
from __future__ import annotations

import numpy as np
import pytest

from ifoadrc_core.fractional import discretize
from ifoadrc_core.studies import accuracy


def test_targets_met_on_the_reported_numbers():
    results = accuracy.target_results()
    assert [r["target"].label for r in results] == ["irid N=7", "oustaloup N=7"]
    for res in results:
        t = res["target"]
        assert res["mag_db"] <= t.mag_db and res["phase_deg"] <= t.phase_deg, res
        assert res["met"]


def test_targets_hold_on_a_denser_grid():
    # The reported maxima must not depend on the grid: 2000 points/decade changes them < 1 %.
    coarse = accuracy.target_results(points_per_decade=200)
    dense = accuracy.target_results(points_per_decade=2000)
    for c, d in zip(coarse, dense):
        assert d["met"]
        assert d["mag_db"] == pytest.approx(c["mag_db"], rel=0.01)
        assert d["phase_deg"] == pytest.approx(c["phase_deg"], rel=0.01)


def test_band_errors_match_a_direct_evaluation():
    f = discretize(0.75, 1 / 8000, "irid", 7)
    mag, ph = accuracy.band_errors(f, 30.0, 1000.0, points_per_decade=200)
    w = np.logspace(np.log10(30.0), 3.0, 306)  # same grid: ceil(200 * log10(1000/30)) + 1 points
    e = f.freqresp(w) / (1j * w) ** 0.75
    assert mag == pytest.approx(np.max(np.abs(20 * np.log10(np.abs(e)))))
    assert ph == pytest.approx(np.max(np.abs(np.degrees(np.angle(e)))))


def test_main_prints_full_table_and_writes_out(tmp_path, capsys):
    out = tmp_path / "acc.md"
    assert accuracy.main(["--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert out.read_text() == printed
    rows = [ln for ln in printed.splitlines() if ln.startswith("| ") and "rad/s" not in ln]
    assert len(rows) == len(accuracy.VARIANTS) * len(accuracy.R_VALUES) == 24
    assert printed.count("-> MET") == 2
    assert "200 points per decade" in printed


def test_cli_dispatches_accuracy(capsys):
    from ifoadrc_ros import cli
    assert cli.main(["accuracy", "--points-per-decade", "50"]) == 0
    assert "Target oustaloup N=7" in capsys.readouterr().out


def test_main_rejects_bad_grid():
    with pytest.raises(SystemExit):
        accuracy.main(["--points-per-decade", "1"])
