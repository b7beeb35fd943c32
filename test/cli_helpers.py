"""Running ``ifoadrc`` as a user does, and the assertion of the bad-option guarantee.

A bad option is refused before anything starts: exit code 2, stderr exactly one line that names
the option and the value, no traceback (``ifoadrc_core.validation.OptionParser`` and the checks
of ``ifoadrc_ros.cli_checks``).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from ifoadrc_core.validation import MESSAGE_LIMIT

TIMEOUT_S = 25.0


def unwritable(tmp: Path) -> tuple[Path, Path]:
    """(a regular file, a path under it): never writable, root included."""
    f = tmp / "file.txt"
    f.write_text("x\n")
    return f, f / "out"


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """``python -m ifoadrc_ros.cli ARGS`` in ``cwd`` (stdout and stderr captured as text)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=TIMEOUT_S, env=env)


def assert_refused(r: subprocess.CompletedProcess, option: str, value: str) -> str:
    """Exit code 2, one stderr line naming ``option`` and ``value``, capped, no traceback; -> the line."""
    lines = r.stderr.splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr[-2000:]
    assert len(lines) == 1, r.stderr[-2000:]
    line = lines[0]
    assert option in line and value in line, line
    assert len(line) <= MESSAGE_LIMIT, len(line)
    return line
