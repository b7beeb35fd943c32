"""``ifoadrc experiment`` on the ROS stack (real rclpy, DDS, separate processes), reduced
protocols so each test stays < 30 s: record -> score equals the in-process metrics of the same
scenario (``ifoadrc_core.simulation``), gains changed live, a load step applied by holding the
plant, the Section V LTI plant on the stack."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")
ROOT = Path(__file__).resolve().parents[2]
TS = 1.0 / 16000.0


def _experiment(ros_env, tmp_path: Path, protocol: dict, *extra: str, timeout: float = 60.0):
    path = tmp_path / "protocol.yaml"
    path.write_text(yaml.safe_dump(protocol))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "experiment", str(path), "--out", str(out),
                        "--no-figures", "--retries", "0", *extra], env=dict(ros_env, MPLBACKEND="Agg"),
                       capture_output=True, text=True, timeout=timeout, cwd=str(ROOT))
    return r, out


def test_record_score_equals_the_in_process_metrics(ros_env, tmp_path):
    """IO-ADRC with K = 1.4 (set live on a controller that starts as IFO-ADRC K = 1), step
    0 -> 1000 r/min at 10 ms, load step 0.2 N m at 80 ms (the plant holds for it): the bag's
    score equals step_metrics of section6_scenario run in-process, to rounding."""
    from ifoadrc_core.metrics import step_metrics
    from ifoadrc_core.presets import section6_scenario
    from ifoadrc_core.simulation import Step, run_scenario

    proto = {"plant": "pmsm", "algorithms": ["io"], "gain_scales": [1.4], "duration_s": 0.1,
             "reference": {"steps": [{"t_s": 0.01, "value": 1000.0}]},
             "load": {"steps": [{"t_s": 0.08, "value": 0.2}]}}
    r, out = _experiment(ros_env, tmp_path, proto)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    res = json.loads((out / "results.json").read_text())
    assert res["mode"] == "ros-lockstep" and res["comparison_with_in_process"]["equal"]
    (row,) = res["table"]
    assert (row["run"], row["algorithm"], row["gain_scale"]) == ("01_io_K1.4", "io", 1.4)
    bag = Path(res["runs"][0]["bag"])
    assert (bag / "metadata.yaml").is_file()
    # the segments of the bag: rest, the step (cut at the load step), the load step
    kinds = [(s["kind"], s["changed"]) for s in res["segments"]]
    assert kinds == [("start", []), ("reference step", []), ("parameter change", ["plant.load_torque_N_m"])]
    k0, k1 = round(0.01 / TS), round(0.08 / TS)
    assert (row["t_start_s"], row["samples"]) == (pytest.approx(0.01), k1 - k0)
    # independent in-process run of the same scenario (fresh IO-ADRC K = 1.4, the study's builder)
    tr = run_scenario(section6_scenario("io", 1.4, t_step_s=0.01, duration_s=0.1,
                                        load_torque_N_m=Step(0.08, 0.0, 0.2)))
    m = step_metrics(tr.t_s[k0:k1], tr.speed_rpm[k0:k1] / 1000.0, 1.0, t_step_s=tr.t_s[k0])
    for key, value in m.as_dict().items():
        if value is None:
            assert row[key] is None, key
        else:
            # stack (bag, scored offline) vs in-process: the same engine objects and metrics code; a
            # same-path check (the tolerance is no rounding argument), a wrong tick is >= 1e-4
            assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    cost = res["runs"][0]
    assert cost["exit_code"] == 0 and cost["startup_s"] > 0 and cost["steps_per_s"] > 0
    assert "Stack vs in-process" in r.stdout and "| IO-ADRC | 1.40 |" in r.stdout


def test_section5_lti_plant_on_the_stack(ros_env, tmp_path):
    """The Section V protocol (reduced: IFO-ADRC, K = 1.2, 0.15 s) on the stack with plant:=lti
    equals its in-process twin."""
    proto = yaml.safe_load((ROOT / "config/experiment_section5.yaml").read_text())
    proto.update(algorithms=["ifo"], gain_scales=[1.2], duration_s=0.15)
    proto.pop("compare")  # the comparison columns are in-process (test_experiment_protocol.py)
    r, out = _experiment(ros_env, tmp_path, proto)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    res = json.loads((out / "results.json").read_text())
    (row,) = res["table"]
    assert (row["algorithm"], row["gain_scale"], row["unit"]) == ("ifo", 1.2, "")
    assert res["comparison_with_in_process"]["equal"], res["comparison_with_in_process"]
    twin = json.loads((out / "in_process_results.json").read_text())["table"][0]
    assert row["overshoot_pct"] == twin["overshoot_pct"] and np.isfinite(row["overshoot_pct"])
