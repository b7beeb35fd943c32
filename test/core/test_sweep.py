"""``ifoadrc sweep``: the sweep file's validation, the scenarios, the eigenvalue boundary against
the simulated map, the per-scenario rows against independent runs, and the command's outputs.

The resume-after-SIGKILL and the Dask LocalCluster tests are in ``test_sweep_execution.py``.
"""
from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from cli_helpers import run_cli
from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.presets import PAPER_SECTION6_OBSERVER, section6_scenario
from ifoadrc_core.simulation import run_scenario, simulate
from ifoadrc_core.studies.sweep import map_cells, summarize
from ifoadrc_core.sweeps import MAX_SCENARIOS, SweepSpecError, evaluate_chunk, parse_sweep, point, points

BASE = {"preset": "section5", "algorithms": ["io", "fo", "ifo"], "run": {"duration_s": 0.5, "step": 1.0},
        "axes": {"gain_scale": {"values": [0.5, 1.0, 2.0, 4.0]},
                 "b_ratio": {"values": [0.6, 1.0, 1.05, 1.1, 1.3, 2.0, 3.0]}}}


def _with(path: str, value, base=BASE) -> dict:
    """BASE with ``a.b.c`` set to value (``value is DELETE``: removed)."""
    doc = copy.deepcopy(base)
    keys = path.split(".")
    d = doc
    for k in keys[:-1]:
        d = d.setdefault(k, {})
    if value is DELETE:
        d.pop(keys[-1])
    else:
        d[keys[-1]] = value
    return doc


DELETE = object()

# (change, the key named in the message, words of the rule)
BAD = [
    ("preset", "section7", "preset='section7' is not allowed", "choose one of section6, section5"),
    ("algorithms", ["io", "pid"], "algorithms[1]='pid' is not allowed", "choose from io, fo, ifo"),
    ("algorithms", ["io", "io"], "algorithms=['io', 'io'] is not allowed", "each algorithm at most once"),
    ("algorithms", [], "algorithms=[] is not allowed", "non-empty list"),
    ("run", DELETE, "run is missing", "preset, algorithms, run and axes"),
    ("run.duration_s", -1.0, "run.duration_s=-1.0 is out of range", "allowed (0, 10]"),
    ("run.duration_s", 1e-4, "run.duration_s=0.0001 is out of range", ">= 20 ticks"),
    ("run.step", 0.0, "run.step=0.0 is out of range", "nonzero"),
    ("run.step", "big", "run.step='big' is not allowed", "finite number"),
    ("run.tail_fraction", 0.9, "run.tail_fraction=0.9 is out of range", "(0, 0.5]"),
    ("run.speed", 1.0, "run.speed is not a sweep field", "allowed: duration_s"),
    ("colour", "red", "colour is not a sweep field", "allowed: name"),
    ("axes.kp", {"values": [1.0]}, "axes.kp is not a sweep axis", "gain_scale"),
    ("axes.inertia_scale", {"values": [1.0]}, "axes.inertia_scale={'values': [1.0]} is not allowed",
     "the section5 preset has no inertia_scale"),
    ("axes.gain_scale", {"values": [0.0, 1.0]}, "axes.gain_scale.values[0]=0.0 is out of range", "[0.01, 100]"),
    ("axes.gain_scale", {"values": [1.0, 1.0]}, "axes.gain_scale.values=[1.0, 1.0] is not allowed",
     "each value at most once"),
    ("axes.gamma", {"values": [0.5]}, "axes.gamma.values[0]=0.5 is out of range", "(0.666667, 1)"),
    ("axes.gain_scale", {"range": [0.5, 2.0]}, "axes.gain_scale.range=[0.5, 2.0] is not allowed",
     "a range needs samples"),
    ("axes.gain_scale", {"values": [1.0], "range": [0.5, 2.0]}, "is not allowed", "exactly one of values"),
    ("axes.gain_scale", {"values": [0.5, 1.0], "nominal": 2.0}, "axes.gain_scale.nominal=2.0 is not allowed",
     "one of its values"),
    ("axes.discretization", {"values": ["exact"]}, "axes.discretization.values[0]='exact' is not allowed",
     "accurate, paper"),
    ("discretization", "irid", "discretization='irid' is not allowed", "accurate, paper"),
    ("maps", [["gain_scale", "gamma"]], "maps[0]=['gain_scale', 'gamma'] is not allowed", "two different axes"),
    ("samples", 0, "samples=0 is out of range", "allowed 1.."),
    ("chunk_size", 1.5, "chunk_size=1.5 is not allowed", "integer"),
    ("run.u_limit", -1.0, "run.u_limit=-1.0 is out of range", "(0, inf]"),
    ("motor_file", "motor.yaml", "motor_file='motor.yaml' is not allowed", "only the section6 preset"),
]


@pytest.mark.parametrize("path,value,head,rule", BAD, ids=[b[0] + ":" + repr(b[1])[:20] for b in BAD])
def test_bad_sweep_file_gives_one_line_naming_key_value_and_rule(path, value, head, rule):
    with pytest.raises(SweepSpecError) as ei:
        parse_sweep(_with(path, value), "bad.yaml")
    msg = str(ei.value)
    assert msg.startswith("bad.yaml: ") and "\n" not in msg
    assert head in msg and rule in msg, msg


def test_section6_only_rules_and_the_run_cap():
    six = _with("preset", "section6")
    with pytest.raises(SweepSpecError, match=r"run.step=5000.0 is out of range: allowed \[-3000, 3000\]"):
        parse_sweep(_with("run.step", 5000.0, six), "s.yaml")
    with pytest.raises(SweepSpecError, match=r"run.u_limit=1.0 is not allowed: section6 limits"):
        parse_sweep(_with("run.u_limit", 1.0, six), "s.yaml")
    big = _with("samples", 40_000, _with("axes", {"gain_scale": {"range": [0.5, 2.0]}}))
    with pytest.raises(SweepSpecError, match=rf"120000 scenarios' is out of range: a sweep runs at most "
                                             rf"{MAX_SCENARIOS} scenarios unless allowed \(--max-scenarios N\)"):
        parse_sweep(big, "s.yaml")
    assert parse_sweep(big, "s.yaml", max_scenarios=200_000).scenarios == 120_000


def test_scenarios_depend_only_on_their_index_and_seed():
    doc = _with("samples", 20, _with("axes", {"gain_scale": {"range": [0.5, 2.0], "log": True},
                                              "discretization": {"values": ["paper", "accurate"]}}))
    spec = parse_sweep(doc)
    a = points(spec)
    assert [point(spec, i) for i in reversed(range(spec.scenarios))] == a[::-1]
    assert spec.scenarios == 60 and len({p.seed for p in a}) == 20  # one seed per point, shared by algorithms
    ks = np.array([dict(p.values)["gain_scale"] for p in a])
    assert np.all((ks >= 0.5) & (ks <= 2.0)) and len(set(ks)) == 20
    assert {dict(p.values)["discretization"] for p in a} == {"paper", "accurate"}
    other = parse_sweep(_with("seed", 7, doc))
    assert [dict(p.values) for p in points(other)] != [dict(p.values) for p in a]
    # grid: the last axis varies fastest, every combination once
    g = parse_sweep(BASE)
    assert g.maps == (("gain_scale", "b_ratio"),)  # every pair of axes by default
    combos = [(dict(p.values)["gain_scale"], dict(p.values)["b_ratio"]) for p in points(g)[::3]]
    assert len(set(combos)) == 28 and combos[1] == (0.5, 1.0)


def test_eigenvalue_boundary_agrees_with_the_simulated_map_on_a_linear_sweep():
    """Section V (b/(s(s+a_o)), no limits, so the loop stays linear): the scenarios whose
    linearized discrete loop has spectral radius >= 1 are exactly those whose simulated step
    diverges, over K and b/b0 across the boundary of all three algorithms."""
    spec = parse_sweep(BASE)
    rows = evaluate_chunk(spec, points(spec))
    eig = np.array([r["eig_stable"] for r in rows])
    div = np.array([r["diverged"] for r in rows])
    rho = np.array([r["spectral_radius"] for r in rows])
    assert 10 <= np.sum(~eig) <= 74  # the boundary lies inside the swept box
    assert np.array_equal(eig, ~div), [(r["algorithm"], r["gain_scale"], r["b_ratio"], r["spectral_radius"])
                                       for r in rows if r["eig_stable"] == r["diverged"]]
    # the unstable side includes loops barely past the boundary (rho - 1 < 1e-3: growth ~ rho^4000)
    assert np.min(rho[~eig]) < 1.001
    # IFO-ADRC with the paper's IRID loses stability between b/b0 = 1.05 and 1.1 at every K
    ifo = {(r["gain_scale"], r["b_ratio"]): r["eig_stable"] for r in rows if r["algorithm"] == "ifo"}
    assert all(ifo[(k, 1.05)] and not ifo[(k, 1.1)] for k in (0.5, 1.0, 2.0, 4.0))
    # the map cells carry the same verdicts and radii
    cells = map_cells(spec, rows, "gain_scale", "b_ratio")
    assert cells["ifo"]["spectral_radius"][3, 1] == next(
        r["spectral_radius"] for r in rows if r["algorithm"] == "ifo" and r["gain_scale"] == 1.0
        and r["b_ratio"] == 1.1)
    s = summarize(spec, rows)
    assert all(v["agreement"] == 1.0 for v in s.values())


def test_section6_rows_equal_the_per_tick_servo_and_the_eq45_check():
    """The PMSM rows of a sweep chunk against the per-tick objects (run_scenario, the Python loop)."""
    doc = {"preset": "section6", "algorithms": ["io", "ifo"], "run": {"duration_s": 0.12, "step": 300.0},
           "axes": {"gain_scale": {"values": [1.0, 3.0]}, "inertia_scale": {"values": [1.0, 2.0]}}}
    spec = parse_sweep(doc)
    pts = points(spec)
    rows = evaluate_chunk(spec, pts)
    for p, r in zip(pts[::3], rows[::3]):
        v = dict(p.values)
        sc = section6_scenario(p.algorithm, v["gain_scale"], step_rpm=300.0, duration_s=0.12,
                               plant_motor=replace(spec.motor, j_kg_m2=spec.motor.j_kg_m2 * v["inertia_scale"]),
                               **PAPER_SECTION6_OBSERVER)
        plant, ctrl = sc.build()
        tr = simulate(plant, ctrl, sc.speed_ref_rpm, sc.duration_s, engine="python")
        m = step_metrics(tr.t_s, tr.speed_rpm / 300.0, 1.0)
        # the sweep's compiled loop computes what the Python loop does, in the same order: equal
        assert r["iae"] == m.iae
        assert r["overshoot_pct"] == m.overshoot_pct
        assert r["peak_abs_actuator"] == float(np.max(np.abs(tr.i_q_A)))
    assert all(r["eig_stable"] and 0.9 < r["spectral_radius"] < 1.0 for r in rows)


GRID_YAML = """\
name: tiny
preset: section5
algorithms: [io, ifo]
chunk_size: 4
run: {duration_s: 0.3, step: 1.0}
requirement: {overshoot_pct_max: 40.0, settling_time_5pct_s_max: 0.25}
axes:
  gain_scale: {values: [1.0, 2.0]}
  b_ratio: {values: [1.0, 1.1]}
  omega_o_rad_s: {values: [500.0, 700.0]}
maps: [[gain_scale, b_ratio]]
"""


def test_command_writes_parquet_json_summary_and_maps(tmp_path):
    import pyarrow.parquet as pq

    (tmp_path / "tiny.yaml").write_text(GRID_YAML)
    res = run_cli(["sweep", "tiny.yaml", "--out", "out", "--processes", "1", "--quiet"], tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "out"
    t = pq.read_table(out / "results.parquet")
    assert t.num_rows == 16 and t.column("index").to_pylist() == list(range(16))
    assert {"eig_stable", "well_behaved", "overshoot_pct", "limit_fraction", "omega_o_rad_s"} <= set(t.column_names)
    assert sorted(p.name for p in out.glob("map_*.png")) == ["map_gain_scale__b_ratio.png"]
    assert "| IFO-ADRC | 8 |" in (out / "summary.md").read_text()
    assert "IO-ADRC: meets the requirement in" in res.stdout
    # the same command again: every chunk is kept, nothing runs
    again = run_cli(["sweep", "tiny.yaml", "--out", "out", "--quiet", "--no-maps"], tmp_path)
    assert again.returncode == 0 and "4 kept from before" in (out / "summary.md").read_text()
    # another sweep into the same directory is refused
    (tmp_path / "other.yaml").write_text(GRID_YAML.replace("step: 1.0", "step: 2.0"))
    bad = run_cli(["sweep", "other.yaml", "--out", "out"], tmp_path)
    assert bad.returncode == 2 and "holds chunks of another sweep" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args,words", [
    (["missing.yaml", "--out", "o"], "missing.yaml: no such file"),
    (["tiny.yaml"], "the following arguments are required: --out"),
    (["tiny.yaml", "--out", "o", "--processes", "0"], "--processes=0 is out of range"),
    (["tiny.yaml", "--out", "o", "--max-scenarios", "10"], "at most 10 scenarios"),
])
def test_command_bad_input_is_one_line_exit_2(tmp_path, args, words):
    (tmp_path / "tiny.yaml").write_text(GRID_YAML)
    res = run_cli(["sweep", *args], tmp_path)
    assert res.returncode == 2 and words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("name", ["sweep_section6_paper.yaml", "sweep_section6_accurate.yaml"])
def test_shipped_sweeps_are_valid_and_cover_both_discretizations(name):
    from pathlib import Path

    from ifoadrc_core.sweeps import load_sweep

    spec = load_sweep(Path(__file__).resolve().parents[2] / "config" / name)
    assert spec.preset == "section6" and spec.algorithms == ("io", "fo", "ifo")
    assert spec.discretization == ("paper" if "paper" in name else "accurate")
    assert 100 <= spec.scenarios <= 1000 < MAX_SCENARIOS


def test_random_maps_show_the_worst_case_per_bin():
    spec = parse_sweep(_with("bins", 2, _with("samples", 4, _with("axes", {
        "gain_scale": {"range": [1.0, 4.0], "log": True}, "b_ratio": {"range": [0.5, 1.5]}}))))
    base = {"algorithm": "io", "diverged": False, "well_behaved": True, "spectral_radius": 0.9,
            "settling_time_5pct_s": 0.1}
    rows = [dict(base, gain_scale=1.5, b_ratio=0.6, overshoot_pct=5.0),     # bin (0, 0)
            dict(base, gain_scale=1.9, b_ratio=0.9, overshoot_pct=12.0, settling_time_5pct_s=None,
                 spectral_radius=0.95),                                     # bin (0, 0): worse
            dict(base, gain_scale=3.0, b_ratio=1.4, overshoot_pct=1.0, diverged=True, well_behaved=False,
                 spectral_radius=1.2)]                                       # bin (1, 1) (x: log edge at 2)
    rows += [dict(r, algorithm=a) for a in ("fo", "ifo") for r in rows]
    c = map_cells(spec, rows, "gain_scale", "b_ratio")
    io = c["io"]
    assert c["xlabels"] == ["1.41", "2.83"]  # geometric bin centres of the log axis
    assert io["overshoot_pct"][0, 0] == 12.0 and io["settling_time_5pct_s"][0, 0] == math.inf
    assert io["spectral_radius"][0, 0] == 0.95 and io["stability"][0, 0] == 0
    assert io["stability"][1, 1] == 2 and io["diverged"][1, 1] == 1.0
    assert np.isnan(io["overshoot_pct"][0, 1]) and np.isnan(io["overshoot_pct"][1, 0])  # empty bins


def test_noisy_section6_scenarios_are_seeded_per_point_and_repeatable():
    """Current noise leaves the vectorized engine (per-scenario loop); the noise seed is the
    point's, so a run repeats exactly and two points differ."""
    doc = {"preset": "section6", "algorithms": ["fo"], "discretization": "accurate", "samples": 2,
           "run": {"duration_s": 0.02, "step": 200.0},
           "axes": {"current_noise_std_A": {"values": [0.2]}, "gamma": {"values": [0.8]}}}
    spec = parse_sweep(doc)
    pts = points(spec)
    assert pts[0].values == pts[1].values and pts[0].seed != pts[1].seed  # the same point but its seed
    a = evaluate_chunk(spec, pts)
    b = evaluate_chunk(spec, pts[::-1])[::-1]
    assert a == b and a[0]["iae"] != a[1]["iae"]  # repeatable; the noise differs with the seed
    qspec = parse_sweep(_with("axes.current_noise_std_A", {"values": [0.0]}, doc))
    quiet = evaluate_chunk(qspec, points(qspec)[:1])
    assert quiet[0]["iae"] != a[0]["iae"] and all(r["finite"] for r in a)


def test_progress_line_counts_runs_rate_and_eta():
    import io

    from ifoadrc_core.sweeps import Progress

    buf = io.StringIO()
    p = Progress(100, done=20, stream=buf, every_s=0.0)
    p.update(30)
    line = buf.getvalue().strip()
    assert line.startswith("sweep: 50/100 runs (50 %), ") and "runs/s, ETA " in line
    p.update(50)
    assert buf.getvalue().strip().splitlines()[-1].startswith("sweep: 100/100 runs (100 %)")


def test_motor_file_is_the_nominal_motor_relative_to_the_sweep_file(tmp_path):
    from ifoadrc_core.sweeps import load_sweep

    (tmp_path / "m.yaml").write_text("motor: {j_kg_m2: 2.0e-4}\n")
    (tmp_path / "s.yaml").write_text("preset: section6\nalgorithms: [io]\nmotor_file: m.yaml\n"
                                     "run: {duration_s: 0.01, step: 100.0}\naxes: {gain_scale: {values: [1.0]}}\n")
    spec = load_sweep(tmp_path / "s.yaml")
    assert spec.motor.j_kg_m2 == 2.0e-4 and spec.motor.rs_ohm == 11.6
    (tmp_path / "m.yaml").write_text("motor: {jj: 1}\n")
    with pytest.raises(SweepSpecError, match=r"s.yaml: motor_file='m.yaml' is not allowed: cannot load the motor: "
                                             r"motor file .*unknown field"):
        load_sweep(tmp_path / "s.yaml")
