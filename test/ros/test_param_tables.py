"""The parameter tables of the documentation come from the nodes' Spec tables (no rclpy)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ifoadrc_ros.parameters import check_value, markdown_table
from ifoadrc_ros.tables import NODE_SPECS, parameter_table, parameter_tables

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("node", sorted(NODE_SPECS))
def test_every_parameter_has_one_row(node):
    specs = NODE_SPECS[node]
    rows = parameter_table(node).splitlines()
    assert len(rows) == 2 + len(specs) and len({s.name for s in specs}) == len(specs)
    for s, row in zip(specs, rows[2:]):
        assert row.startswith(f"| `{s.name}` | {s.kind} |") and row.count(" | ") == 6, row
        assert s.description and check_value(s, s.default) is None, s.name


def test_pipes_in_a_description_are_escaped():
    from ifoadrc_ros.parameters import Spec

    row = markdown_table([Spec("x", 1.0, "limit of |u_dq|", "V", 0.0, 10)]).splitlines()[2]
    assert row == r"| `x` | float | `1` | V | 0 .. 10 | yes | limit of \|u_dq\| |"


def test_the_tool_prints_every_table():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "param_tables.py")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout == parameter_tables()
    for node in NODE_SPECS:
        assert f"### `{node}`\n\n{parameter_table(node)}\n" in r.stdout
    one = subprocess.run([sys.executable, str(ROOT / "tools" / "param_tables.py"), "replay"], capture_output=True,
                         text=True, timeout=120)
    assert one.stdout == parameter_table("replay") + "\n"
