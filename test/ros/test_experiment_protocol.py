"""Experiment protocols (ifoadrc_ros.protocol) and ``ifoadrc experiment`` without ROS: the
shipped configs, every invalid-protocol case (one line: file, field, value, allowed range), and
the in-process mode on the Section V plant."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ifoadrc_ros.protocol import ProtocolError, load_protocol, parse_protocol

ROOT = Path(__file__).resolve().parents[2]
GOOD = {"algorithms": ["io", "ifo"], "gain_scales": [0.6, 1.4], "duration_s": 0.2,
        "reference": {"initial": 0.0, "steps": [{"t_s": 0.01, "value": 1000.0}]}}


def test_shipped_protocols_load():
    p6 = load_protocol(ROOT / "config/experiment_section6.yaml")
    assert (p6.plant, p6.rate_hz, p6.algorithms, p6.gain_scales) == ("pmsm", 16000.0, ("io", "fo", "ifo"),
                                                                     (0.6, 1.0, 1.4))
    assert p6.gains["io"] == {"kp": 2314.69, "kd_s": 0.0185} and p6.gains["ifo"] == {"kp": 750.0}
    assert [r.name for r in p6.runs()][:2] == ["01_io_K0.6", "02_io_K1"] and len(p6.runs()) == 9
    assert p6.runs()[2].live_parameters() == {"algorithm": "io", "gain_scale": 1.4, "io.kp": 2314.69,
                                              "io.kd": 0.0185}
    assert p6.ticks == 9760 and p6.controller["preset"] == "accurate"
    assert p6.compare.continuous and [(v.label, dict(v.controller)) for v in p6.compare.in_process] == [
        ("paper", {"preset": "paper"})]
    p5 = load_protocol(ROOT / "config/experiment_section5.yaml")
    assert (p5.plant, p5.rate_hz, p5.gain_scales, p5.gains["fo"]["kp"]) == ("lti", 8000.0, (0.8, 1.0, 1.2), 356.0)


def test_defaults_nested_names_and_profiles():
    p = parse_protocol(dict(GOOD, controller={"current_loop": {"bandwidth_rad_s": 4000.0}}), "x.yaml")
    assert p.controller == {"current_loop.bandwidth_rad_s": 4000.0}
    assert p.gains["fo"] == {"kp": 750.0} and p.load.steps == ()
    assert p.reference(0.0) == 0.0 and p.reference(0.01) == 1000.0
    assert p.name == "x"


BAD = [
    ({"algorithms": ["io", "pid"]}, "x.yaml: algorithms[1]='pid' is not allowed: choose from io, fo, ifo"),
    ({"algorithms": []}, "x.yaml: algorithms=[] is not allowed: expected a non-empty list"),
    ({"algorithms": ["io", "io"]}, "x.yaml: algorithms=['io', 'io'] is not allowed: each algorithm at most once"),
    ({"gain_scales": [0.6, 0.0]}, "x.yaml: gain_scales[1]=0.0 is out of range: allowed [0.01, 100]"),
    ({"gain_scales": [1, "big"]}, "x.yaml: gain_scales[1]='big' is not allowed: expected a finite number in [0.01, 100]"),
    ({"duration_s": -1}, "x.yaml: duration_s=-1 is out of range: allowed (0, 60]"),
    ({"duration_s": 5e-05}, "x.yaml: duration_s=5e-05 is out of range: a run needs at least 2 plant steps"),
    ({"rate_hz": 10.0}, "x.yaml: rate_hz=10.0 is out of range: allowed [100, 100000]"),
    ({"plant": "dc_motor"}, "x.yaml: plant='dc_motor' is not allowed: choose one of pmsm, lti"),
    ({"gains": {"io": {"kp": -3.0}}}, "x.yaml: gains.io.kp=-3.0 is out of range: allowed [0, 1e+09]"),
    ({"gains": {"fo": {"kd_s": 0.1}}}, "x.yaml: gains.fo.kd_s is not a protocol field (allowed: kp)"),
    ({"gains": {"pid": {}}}, "x.yaml: gains.pid is not a protocol field (allowed: io, fo, ifo)"),
    ({"reference": {"steps": [{"t_s": 0.3, "value": 1.0}]}},
     "x.yaml: reference.steps[0].t_s=0.3 is out of range: allowed [0, 0.2)"),
    ({"reference": {"steps": [{"t_s": 0.1, "value": 5000.0}]}},
     "x.yaml: reference.steps[0].value=5000.0 is out of range: allowed [-3000, 3000]"),
    ({"reference": {"steps": [{"t_s": 0.1, "value": 1.0}, {"t_s": 0.05, "value": 2.0}]}},
     "x.yaml: reference.steps[1].t_s=0.05 is out of range: allowed (0.1, 0.2)"),
    ({"reference": {"steps": []}}, "x.yaml: reference.steps=[] is not allowed: at least one step is needed"),
    ({"reference": {"steps": [{"t_s": 0.1}]}}, "x.yaml: reference.steps[0]={'t_s': 0.1} is not allowed: each step "
                                               "needs t_s and value"),
    ({"load": {"steps": [{"t_s": 0.0, "value": 0.1}]}}, "x.yaml: load.steps[0].t_s=0.0 is out of range: allowed (0, 0.2)"),
    ({"load": {"initial": "heavy"}}, "x.yaml: load.initial='heavy' is not allowed: expected a finite number"),
    ({"controller": {"gain_scale": 2.0}}, "x.yaml: controller.gain_scale is not allowed here"),
    ({"controller": {"reference": {"times_s": [0.0]}}}, "x.yaml: controller.reference.times_s is not allowed here"),
    ({"plant_params": {"load_torque_N_m": 0.2}}, "x.yaml: plant_params.load_torque_N_m is not allowed here"),
    ({"speed": 3}, "x.yaml: speed is not a protocol field (allowed: name, description, plant"),
    ({"compare": {"continuous": "yes"}}, "x.yaml: compare.continuous='yes' is not allowed: expected true or false"),
    ({"compare": {"continuous": True}, "load": {"steps": [{"t_s": 0.1, "value": 0.1}]}},
     "x.yaml: compare.continuous=true is not allowed with this reference/load"),
    ({"compare": {"in_process": [{"label": "stack"}]}},
     "x.yaml: compare.in_process[0].label='stack' is not allowed: expected a name of letters"),
    ({"compare": {"in_process": [{"label": "a"}, {"label": "a"}]}},
     "x.yaml: compare.in_process[1].label='a' is not allowed: each label at most once"),
    ({"compare": {"in_process": [{"label": "a", "controller": {"gain_scale": 2.0}}]}},
     "x.yaml: compare.in_process[0].controller.gain_scale is not allowed here"),
    ({"compare": {"in_process": [{"label": "a", "preset": "paper"}]}},
     "x.yaml: compare.in_process[0].preset is not a protocol field (allowed: label, controller)"),
    ({"compare": {"paper": True}}, "x.yaml: compare.paper is not a protocol field (allowed: continuous, in_process)"),
]


@pytest.mark.parametrize("change,message", BAD, ids=[m.split(": ", 1)[1][:40] for _, m in BAD])
def test_invalid_protocols_name_file_field_value_and_range(change, message):
    with pytest.raises(ProtocolError) as exc:
        parse_protocol(dict(GOOD, **change), "x.yaml")
    text = str(exc.value)
    assert text.startswith(message), text
    assert "\n" not in text


def test_missing_required_field_and_empty_document():
    doc = dict(GOOD)
    del doc["gain_scales"]
    with pytest.raises(ProtocolError, match=r"^x.yaml: gain_scales is missing"):
        parse_protocol(doc, "x.yaml")
    with pytest.raises(ProtocolError, match=r"^x.yaml: the document=\[1, 2\] is not allowed: expected a mapping"):
        parse_protocol([1, 2], "x.yaml")


def _cli(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "experiment", *args], capture_output=True,
                          text=True, timeout=120, cwd=str(ROOT), env=env)


def test_cli_bad_protocol_files_are_one_line_exit_2(tmp_path, capsys):
    cases = {}
    cases["missing"] = (tmp_path / "nope.yaml", "no such file")
    (tmp_path / "empty.yaml").write_text("")
    cases["empty"] = (tmp_path / "empty.yaml", "the file is empty")
    (tmp_path / "broken.yaml").write_text("algorithms: [io\nduration_s: 1\n")
    cases["yaml"] = (tmp_path / "broken.yaml", "not valid YAML at line")
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00\x81garbage")
    cases["binary"] = (tmp_path / "binary.yaml", "cannot read")
    cases["directory"] = (tmp_path, "is a directory")
    (tmp_path / "unknown_param.yaml").write_text(yaml.safe_dump(dict(GOOD, controller={"omega_oo": 1.0})))
    cases["unknown controller parameter"] = (tmp_path / "unknown_param.yaml",
                                             "controller.omega_oo is not a parameter of the controller node")
    (tmp_path / "range.yaml").write_text(yaml.safe_dump(dict(GOOD, controller={"gamma": 1.5})))
    cases["node range"] = (tmp_path / "range.yaml", "controller.gamma=1.5 is out of range: allowed 0.01..0.99")
    (tmp_path / "plant_param.yaml").write_text(yaml.safe_dump(dict(GOOD, plant_params={"motor": {"j_kg_m2": -1.0}})))
    cases["plant range"] = (tmp_path / "plant_param.yaml", "plant_params.motor.j_kg_m2=-1.0 is out of range")
    (tmp_path / "motor_file.yaml").write_text(yaml.safe_dump(dict(GOOD, plant_params={"motor_file": "m.yaml"})))
    cases["motor file"] = (tmp_path / "motor_file.yaml", "plant_params.motor_file is not supported")
    from ifoadrc_ros.experiment import main

    for name, (path, must) in cases.items():
        if name in ("missing", "yaml"):  # as a process: exit code and stderr as a user sees them
            r = _cli(str(path), "--out", str(tmp_path / "out"))
            code, err = r.returncode, r.stderr
        else:
            code = main([str(path), "--out", str(tmp_path / "out")])
            err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2, (name, err)
        assert len(lines) == 1 and lines[0].startswith(f"ifoadrc experiment: {path}") and must in lines[0], \
            (name, lines)
    assert main([str(ROOT / "config/experiment_section6.yaml"), "--out", str(tmp_path / "o"), "--only", "pid"]) == 2
    assert "matches no run" in capsys.readouterr().err


def test_in_process_lti_protocol_matches_the_engine(tmp_path):
    """``--in-process`` on a small Section V protocol: the table equals step_metrics of the
    same LTI loop run directly with the engine (Section V builders)."""
    from ifoadrc_core.metrics import step_metrics
    from ifoadrc_core.plants import LTIPlant
    from ifoadrc_core.studies.section5 import Section5Config, controller_config, plant_params
    from ifoadrc_core.controllers import ADRCServo
    from ifoadrc_core.plants import LTIPlantTick
    from ifoadrc_core.simulation import Step, simulate

    proto = {"plant": "lti", "algorithms": ["ifo"], "gain_scales": [0.8, 1.2], "duration_s": 0.3,
             "reference": {"steps": [{"t_s": 0.01, "value": 1.0}]}, "controller": {"preset": "paper"}}
    path = tmp_path / "s5.yaml"
    path.write_text(yaml.safe_dump(proto))
    out = tmp_path / "out"
    r = _cli(str(path), "--out", str(out), "--in-process", "--no-figures")
    assert r.returncode == 0, r.stderr
    assert "| IFO-ADRC | 0.80 |" in r.stdout
    res = json.loads((out / "results.json").read_text())
    assert res["mode"] == "in-process" and [row["run"] for row in res["table"]] == ["01_ifo_K0.8", "02_ifo_K1.2"]
    cfg = Section5Config()
    peaks = []
    for row, k in zip(res["table"], (0.8, 1.2)):
        tr = simulate(LTIPlantTick(LTIPlant(plant_params(cfg))),
                      ADRCServo(controller_config(cfg, "ifo", k, "irid", "faithful")), Step(0.01, 0.0, 1.0), 0.3)
        n0 = round(0.01 * 8000)
        m = step_metrics(tr.t_s[n0:], tr.y[n0:], 1.0, t_step_s=tr.t_s[n0])
        for key in ("overshoot_pct", "peak", "rise_time_s", "steady_state_error", "iae", "itae"):
            # the CLI runs this same engine and metrics code in a subprocess (one code path: identical
            # on one machine); rel 1e-12 is not a rounding argument, a wrong run differs by >= 1e-3
            assert row[key] == pytest.approx(getattr(m, key), rel=1e-12, abs=1e-15), key
        peaks.append(m.peak)
    assert res["overshoot_fluctuation"]["ifo"] == pytest.approx(max(peaks) - min(peaks), rel=1e-12)
    assert np.isfinite(res["wall_time_s"])


def test_compare_rows_tolerance_and_mismatches():
    from ifoadrc_ros.experiment import compare_rows

    base = {"run": "01_io_K1", "algorithm": "io", "gain_scale": 1.0, "overshoot_pct": 16.27, "settling_time_s": 0.21,
            "settling_time_5pct_s": 0.14, "rise_time_s": 0.043, "peak": 1.1627, "steady_state_error": 1.4e-05,
            "iae": 0.044, "itae": 0.002}
    same = compare_rows([dict(base)], [dict(base)])
    assert same["equal"] and same["pairs"] == 1 and max(same["max_relative_difference"].values()) == 0.0
    # a 1e-9 change of a near-zero steady-state error is judged against the step (floor 1), not itself
    assert compare_rows([dict(base, steady_state_error=1.4e-05 + 1e-9)], [base])["equal"]
    off = compare_rows([dict(base, peak=1.1637)], [base])
    assert not off["equal"] and off["max_relative_difference"]["peak"] == pytest.approx(0.001 / 1.1627)
    never = compare_rows([dict(base, settling_time_s=None)], [base])
    assert not never["equal"] and "settling_time_s is None on the stack" in never["mismatches"][0]
    missing = compare_rows([dict(base, run="02_io_K1.4")], [base])
    assert not missing["equal"] and missing["mismatches"] == ["02_io_K1.4: no in-process row"]


def test_existing_bags_are_refused_without_force(tmp_path, capsys):
    from ifoadrc_ros.experiment import main

    (tmp_path / "out" / "bags" / "01_io_K0.6").mkdir(parents=True)
    assert main([str(ROOT / "config/experiment_section6.yaml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"ifoadrc experiment: {tmp_path / 'out' / 'bags' / '01_io_K0.6'} exists already: choose a new "
                   "--out directory or add --force to replace it")


def test_compare_columns_in_process_on_one_algorithm(tmp_path):
    """``compare``: the continuous design, the protocol's controller and a variant side by side; the
    columns are the core's own computations (continuous_rows of the Section VI truth, the twin with
    preset paper = section6_scenario with PAPER_SECTION6_OBSERVER)."""
    from ifoadrc_core.presets import PAPER_SECTION6_OBSERVER, section6_scenario
    from ifoadrc_core.simulation import Step, run_scenario
    from ifoadrc_core.metrics import step_metrics
    from ifoadrc_core.studies._continuous import continuous_rows, section6_loop

    proto = {"algorithms": ["ifo"], "gain_scales": [1.0], "duration_s": 0.21,
             "reference": {"steps": [{"t_s": 0.01, "value": 1000.0}]},
             "compare": {"continuous": True, "in_process": [{"label": "paper", "controller": {"preset": "paper"}}]}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(proto))
    out = tmp_path / "out"
    r = _cli(str(path), "--out", str(out), "--in-process")
    assert r.returncode == 0, r.stderr
    assert "## Design vs realization" in r.stdout and "'continuous' = the continuous-time design" in r.stdout
    res = json.loads((out / "results.json").read_text())["comparison_columns"]
    assert res["columns"] == ["continuous", "in_process", "paper"]
    row = res["rows"][0]
    (truth,), _ = continuous_rows({("ifo", 1.0): section6_loop("ifo", 1.0)}, 0.2)
    assert row["overshoot_pct:continuous"] == pytest.approx(truth["overshoot_pct"], rel=1e-9)
    sc = section6_scenario("ifo", 1.0, duration_s=0.21, **PAPER_SECTION6_OBSERVER).with_(
        speed_ref_rpm=Step(0.01, 0.0, 1000.0))
    tr = run_scenario(sc)
    m = step_metrics(tr.t_s, tr.speed_rpm / 1000.0, 1.0, t_step_s=0.01)
    assert row["overshoot_pct:paper"] == pytest.approx(m.overshoot_pct, rel=1e-6, abs=1e-9)
    assert abs(row["overshoot_pct:in_process"] - truth["overshoot_pct"]) < 1.5  # the accurate default
    assert set(res["overshoot_fluctuation"]) == {"continuous", "in_process", "paper"}
    assert (out / "compare_ifo.png").stat().st_size > 1000 and (out / "design_vs_realization.md").exists()
