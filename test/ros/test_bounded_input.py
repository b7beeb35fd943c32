"""Unbounded work refused up front (issue 14): a protocol with more than ``MAX_RUNS`` runs is refused
unless ``ifoadrc experiment --max-runs N`` allows it, before its gain scales are checked one by one;
a protocol file larger than ``MAX_PROTOCOL_BYTES`` is not parsed; every refusal is one capped line."""
from __future__ import annotations


import pytest
import yaml

from cli_helpers import run_cli
from ifoadrc_core.validation import MESSAGE_LIMIT
from ifoadrc_ros.protocol import MAX_PROTOCOL_BYTES, MAX_RUNS, ProtocolError, parse_protocol

GOOD = {"algorithms": ["io", "fo", "ifo"], "duration_s": 0.2,
        "reference": {"initial": 0.0, "steps": [{"t_s": 0.01, "value": 1000.0}]}}


def _scales(n: int) -> list[float]:
    return [round(0.01 + 0.01 * i, 2) for i in range(n)]


def test_too_many_runs_are_refused_unless_allowed():
    n = MAX_RUNS // 3 + 1  # 3 x n > MAX_RUNS
    with pytest.raises(ProtocolError, match=rf"^x.yaml: 3 algorithms x {n} gain_scales = {3 * n} runs is more than "
                                            rf"max_runs={MAX_RUNS}: split the protocol, or allow it explicitly"):
        parse_protocol(dict(GOOD, gain_scales=_scales(n)), "x.yaml")
    assert len(parse_protocol(dict(GOOD, gain_scales=_scales(n)), "x.yaml", max_runs=3 * n).runs()) == 3 * n
    assert len(parse_protocol(dict(GOOD, gain_scales=_scales(MAX_RUNS // 3)), "x.yaml").runs()) <= MAX_RUNS


def test_a_million_runs_are_refused_at_once():
    """The run count is refused before any scale is checked or a run built (before: every scale
    was checked, then the runs built): a million scales, each out of range, give the count's line."""
    with pytest.raises(ProtocolError, match="3000000 runs is more than"):
        parse_protocol(dict(GOOD, gain_scales=[-1.0] * 1_000_000), "x.yaml")


def test_cli_max_runs_option_and_capped_lines(tmp_path):
    n = MAX_RUNS // 3 + 1
    proto = tmp_path / "many.yaml"
    proto.write_text(yaml.safe_dump(dict(GOOD, gain_scales=_scales(n))))
    r = run_cli(["experiment", str(proto), "--out", str(tmp_path / "out"), "--in-process"], tmp_path)
    assert r.returncode == 2 and "--max-runs N" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    r = run_cli(["experiment", str(proto), "--out", str(tmp_path / "out"), "--in-process", "--max-runs", "0"],
                tmp_path)
    assert r.returncode == 2 and "--max-runs" in r.stderr, r.stderr
    r = run_cli(["experiment", str(proto), "--out", str(tmp_path / "out"), "--in-process", "--max-runs",
                 str(3 * n), "--only", "no_such_run"], tmp_path)  # accepted; --only then matches nothing
    assert r.returncode == 2 and "matches no run" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert len(r.stderr.strip()) <= MESSAGE_LIMIT  # the list of run names is capped
    huge = tmp_path / "huge_value.yaml"
    huge.write_text(yaml.safe_dump(dict(GOOD, gain_scales=[1.0], name=list(range(50_000)))))
    r = run_cli(["experiment", str(huge), "--out", str(tmp_path / "out"), "--in-process"], tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and len(r.stderr.strip()) <= MESSAGE_LIMIT, r.stderr[:500]
    big = tmp_path / "big.yaml"
    big.write_text("# padding\n" * (MAX_PROTOCOL_BYTES // 10 + 1))
    r = run_cli(["experiment", str(big), "--out", str(tmp_path / "out"), "--in-process"], tmp_path)
    assert r.returncode == 2 and "more than a protocol file may have" in r.stderr, r.stderr
