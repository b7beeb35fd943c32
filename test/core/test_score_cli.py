"""``ifoadrc score BAG... [--out DIR]``: outputs, the studies' results.json entries, and every
bad-input case (one line naming the file, non-zero exit, no traceback, the rest still written)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ifoadrc_core.studies.score import main
from scoring_helpers import CONTROLLER, second_order_step, write_stack_bag

TS = 1.0 / 16000.0
STUDY_KEYS = {"algorithm", "gain_scale", "overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s",
              "peak", "steady_state_error"}


def _bag(path: Path, k: float, zeta: float, alg: str = "ifo", n: int = 4000, **kw) -> Path:
    t = np.arange(n) * TS
    speed = 1000.0 * np.where(t >= 0.01, second_order_step(t - 0.01, zeta, 90.0), 0.0)
    ctrl = dict(CONTROLLER, algorithm=alg, gain_scale=k,
                **{"reference.times_s": [0.01], "reference.values_rpm": [1000.0]})
    return write_stack_bag(path, speed, controller=ctrl, **kw)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    return [_bag(root / f"k{k}", k, z, chunk_size_bytes=16384) for k, z in ((0.6, 0.7), (1.0, 0.5), (1.4, 0.35))]


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def test_score_writes_tables_results_and_figures(bags, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([str(b) for b in bags] + ["--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "| Algorithm | K | Overshoot (%) | Settling 2% (s) |" in printed.out
    assert "| IFO-ADRC | 1.40 |" in printed.out
    res = json.loads((out / "results.json").read_text())
    assert [r["gain_scale"] for r in res["table"]] == [0.6, 1.0, 1.4]
    assert all(STUDY_KEYS <= set(r) for r in res["table"])
    peaks = [r["peak"] for r in res["table"]]
    assert res["overshoot_fluctuation"] == {"ifo": pytest.approx(max(peaks) - min(peaks))}
    assert res["overshoot_fluctuation_groups"][0]["gain_scales"] == [0.6, 1.0, 1.4]
    for name in ("table.md", "table.csv", "segments.csv", "overshoot_fluctuation.md", "overshoot_fluctuation.csv",
                 "step_1_ifo.png"):
        assert (out / name).stat().st_size > 0, name
    header = (out / "table.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["algorithm", "gain_scale", "overshoot_pct", "settling_time_s", "settling_time_5pct_s",
                          "rise_time_s", "peak", "steady_state_error"]


def test_score_command_needs_no_rclpy(bags):
    code = ("import sys; from ifoadrc_ros.cli import main; rc = main(['score', %r]); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'; sys.exit(rc)" % str(bags[0]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "| IFO-ADRC | 0.60 |" in r.stdout


def _truncated(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    mcap = next(dst.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return dst


def _corrupt(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    mcap = next(dst.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    mid = len(data) // 3
    data[mid:mid + 64] = b"\xa5" * 64
    mcap.write_bytes(bytes(data))
    return dst


def _no_topics(dst: Path) -> Path:
    from ifoadrc_core.bags import BagWriter, encode_parameter_event

    with BagWriter(dst) as w:
        cid = w.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
        w.write(cid, 1, encode_parameter_event("/plant", {"x": 1.0}, 1))
    return dst


def _bad_cases(root: Path, good: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path, text the one-line message must contain)."""
    empty_dir = root / "empty_dir"
    empty_dir.mkdir()
    empty_file = root / "empty_file"
    empty_file.mkdir()
    (empty_file / "empty_file_0.mcap").write_bytes(b"")
    text = root / "notes.txt"
    text.write_text("not a bag\n")
    bad_meta = root / "bad_meta"
    import shutil

    shutil.copytree(good, bad_meta)
    (bad_meta / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    return {
        "missing": (root / "does_not_exist", "no such file"),
        "empty dir": (empty_dir, "not a bag"),
        "empty file": (empty_file, "empty_file_0.mcap"),
        "text file": (text, "notes.txt"),
        "invalid metadata": (bad_meta, "metadata.yaml"),
        "no measurement topic": (_no_topics(root / "no_topics"), "no messages on /measurement"),
    }


def test_every_unreadable_bag_is_one_line_and_the_good_one_is_still_written(bags, tmp_path, capsys):
    cases = _bad_cases(tmp_path, bags[0])
    out = tmp_path / "out"
    args = [str(p) for p, _ in cases.values()] + [str(bags[1]), "--out", str(out)]
    assert main(args) == 1
    err = _lines(capsys.readouterr().err)
    messages = [ln for ln in err if not ln.startswith("ifoadrc score: wrote")]
    assert len(messages) == len(cases), err
    for (name, (path, must)), line in zip(cases.items(), messages):
        assert line.startswith("ifoadrc score: ") and path.name in line and must in line, (name, line)
    assert not any("Traceback" in ln for ln in err)
    res = json.loads((out / "results.json").read_text())
    assert [r["gain_scale"] for r in res["table"]] == [1.0]
    assert len(res["problems"]) == len(cases)


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_damaged_bag_scores_what_is_readable(bags, tmp_path, capsys, damage):
    src = _bag(tmp_path / "long", 1.0, 0.5, n=16000, chunk_size_bytes=16384)
    bag = (_truncated if damage == "truncated" else _corrupt)(src, tmp_path / damage)
    out = tmp_path / "out"
    code = main([str(bag), "--out", str(out)])
    err = _lines(capsys.readouterr().err)
    assert code == 1
    assert all(ln.startswith("ifoadrc score: ") for ln in err) and not any("Traceback" in ln for ln in err)
    assert any(damage in "truncated" and ("truncated" in ln or "footer" in ln or "summary" in ln)
               or damage == "corrupt" and ("missing" in ln or "CRC" in ln or "chunk" in ln) for ln in err), err
    res = json.loads((out / "results.json").read_text())
    segs = res["segments"]
    assert segs and segs[0]["source"] == str(bag)
    # the step response up to the damage is still scored
    assert [r["kind"] for r in res["table"]] == ["reference step"]
    assert res["table"][0]["samples"] < 16000 - 160


def test_subprocess_exit_codes_and_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "score", str(tmp_path / "nope")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert _lines(r.stderr) == [f"ifoadrc score: {tmp_path / 'nope'}: no such file or directory"]
    r = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "score"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
