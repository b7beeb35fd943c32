"""Fuzzing protocol and sweep files (hypothesis; settings in fuzz_helpers).

A shipped file is damaged (fields replaced by values of any YAML type, removed or added; text
edited; hostile YAML inserted: cyclic aliases, deep nesting, alias bombs, huge integers) and read
as ``ifoadrc experiment`` (``experiment.checked_protocol``) or ``ifoadrc sweep``
(``sweeps.load_sweep``) read it: the result is a valid file or one ``ProtocolError`` /
``SweepSpecError`` line naming the file, never another exception; through the command line, exit
code 2 and one line on stderr, no traceback.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given, strategies as st

from cli_helpers import run_cli
from fuzz_helpers import fuzz
from ifoadrc_core.sweeps import SweepSpecError, load_sweep
from ifoadrc_core.validation import MESSAGE_LIMIT
from ifoadrc_ros.experiment import checked_protocol
from ifoadrc_ros.protocol import ProtocolError

ROOT = Path(__file__).resolve().parents[2]
PROTOCOL = yaml.safe_load((ROOT / "config/experiment_section6.yaml").read_text())
SWEEP = yaml.safe_load((ROOT / "config/sweep_section6_paper.yaml").read_text())

SCALARS = (st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.integers()
           | st.floats(allow_nan=True, allow_infinity=True) | st.floats(-1e4, 1e4)
           | st.text(max_size=10) | st.sampled_from(["io", "fo", "ifo", "pmsm", "lti", "gl", "preset", "paper"]))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8) | st.sampled_from(["t_s", "value", "kp", "steps"]),
                                        inner, max_size=4), max_leaves=10)
#: YAML no generator writes by accident, which broke the readers (RecursionError, an uncaught
#: ValueError) before ``validation.safe_yaml``: tested through the command below
HOSTILE = ("&a {x: *a}", "&b [*b]", "[" * 1000 + "]" * 1000, "9" * 5000, "{a: " * 1000 + "1" + "}" * 1000)
#: inserted by the fuzzing at a random line (the deep ones are left to the test below: ~2 s each)
INSERTED = HOSTILE[:2] + (HOSTILE[3], "!!python/object:os.system ls", "!!binary 'AAAA'", "*undefined", "'\\x00'",
                          '"a\\nb"', "[" + ", ".join(["x" * 200] * 200) + "]", "&c [&d {y: *c}]")


def _paths(doc, prefix=()):
    """Every path (tuple of keys / indices) of a nested document."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


@st.composite
def damaged(draw, base):
    """``base`` with 1..3 fields replaced, removed or added (as YAML text)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if not isinstance(parent, (dict, list)):
            continue
        action = draw(st.sampled_from(["replace", "replace", "remove", "add"]))
        if action == "remove":
            del parent[path[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(VALUES)
        elif action == "add":
            parent.append(draw(VALUES))
        else:
            parent[path[-1]] = draw(VALUES)
    return yaml.safe_dump(doc, sort_keys=False)


@st.composite
def edited_text(draw, text):
    """``text`` with hostile YAML at a random line, or a few characters changed."""
    lines = text.splitlines()
    if draw(st.booleans()):
        i = draw(st.integers(0, len(lines) - 1))
        key = lines[i].split(":", 1)[0] if ":" in lines[i] else "x"
        lines[i] = f"{key}: {draw(st.sampled_from(INSERTED))}"
        return "\n".join(lines) + "\n"
    chars = list(text)
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(chars) - 1))
        chars[at:at + draw(st.integers(0, 3))] = draw(st.text(st.sampled_from(":-[]{}&*!|>'\"#\n 0.e,"), max_size=3))
    return "".join(chars)


def _check_one_line(exc: Exception, path: Path) -> None:
    msg = str(exc)
    assert str(path) in msg, msg  # names the file
    assert "Traceback" not in msg


def _protocol(tmp_path: Path, text: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    try:
        checked_protocol(path)
    except (ProtocolError, ValueError) as exc:  # the node checks' ValueError names the file too
        _check_one_line(exc, path)


def _sweep(tmp_path: Path, text: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    try:
        load_sweep(path)
    except SweepSpecError as exc:
        _check_one_line(exc, path)
        assert "\n" not in str(exc) and len(str(exc)) <= MESSAGE_LIMIT


@fuzz(150)
@given(damaged(PROTOCOL))
def test_damaged_protocol_fields_are_valid_or_one_protocol_error(tmp_path, text):
    _protocol(tmp_path, text)


@fuzz(150)
@given(edited_text((ROOT / "config/experiment_section6.yaml").read_text()))
def test_edited_protocol_text_is_valid_or_one_protocol_error(tmp_path, text):
    _protocol(tmp_path, text)


@fuzz(150)
@given(damaged(SWEEP))
def test_damaged_sweep_fields_are_valid_or_one_sweep_error(tmp_path, text):
    _sweep(tmp_path, text)


@fuzz(100)
@given(edited_text((ROOT / "config/sweep_section6_paper.yaml").read_text()))
def test_edited_sweep_text_is_valid_or_one_sweep_error(tmp_path, text):
    _sweep(tmp_path, text)


@pytest.mark.parametrize("snippet", HOSTILE, ids=["cyclic-map", "cyclic-list", "deep-list", "huge-int",
                                                       "deep-map"])
def test_hostile_yaml_is_one_line_exit_2_through_the_command(tmp_path, snippet):
    """The YAML the fuzzing found breaking the readers (RecursionError, an uncaught ValueError):
    refused by ``ifoadrc experiment`` with exit 2 and one line naming the file."""
    text = (ROOT / "config/experiment_section6.yaml").read_text().replace("omega_o: 700.0", f"omega_o: {snippet}")
    (tmp_path / "p.yaml").write_text(text)
    r = run_cli(["experiment", "p.yaml", "--out", "out"], tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("ifoadrc experiment: p.yaml: ") and not (tmp_path / "out").exists(), lines[0]


def test_alias_bomb_is_refused_quickly():
    from ifoadrc_core.validation import MAX_YAML_VALUES, safe_yaml

    levels = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"] + [
        f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    with pytest.raises(yaml.YAMLError, match=f"more than {MAX_YAML_VALUES} values"):
        safe_yaml("\n".join(levels))
    assert math.isfinite(safe_yaml("x: 1.5")["x"])
