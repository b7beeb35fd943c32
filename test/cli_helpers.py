"""Running ``ifoadrc`` as a user does, and the assertion of the bad-option guarantee.

A bad option is refused before anything starts: exit code 2, stderr exactly one line that names
the option and the value, no traceback (``ifoadrc_core.validation.OptionParser`` and the checks
of ``ifoadrc_ros.cli_checks``).
"""
from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import traceback
from pathlib import Path

from ifoadrc_core.validation import MESSAGE_LIMIT

TIMEOUT_S = 25.0


def unwritable(tmp: Path) -> tuple[Path, Path]:
    """(a regular file, a path under it): never writable, root included."""
    f = tmp / "file.txt"
    f.write_text("x\n")
    return f, f / "out"


def run_cli(args: list[str], cwd: Path, *, in_process: bool = True) -> subprocess.CompletedProcess:
    """``ifoadrc ARGS`` in ``cwd``, stdout and stderr captured as text.

    In process (default): ``ifoadrc_ros.cli.main(ARGS)`` with redirected streams, the exit code
    from its return value or ``SystemExit``; an exception escaping ``main`` is what a user would
    see as a traceback, so its formatted traceback is appended to stderr. ``in_process=False``
    runs ``python -m ifoadrc_ros.cli ARGS`` as a user does (the entry point end to end).
    """
    if not in_process:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        return subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", *args], cwd=cwd, capture_output=True,
                              text=True, timeout=TIMEOUT_S, env=env)
    from ifoadrc_ros import cli

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(list(args))
            except SystemExit as exc:
                if isinstance(exc.code, str):
                    print(exc.code, file=sys.stderr)
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except Exception:  # noqa: BLE001 - reported as the traceback a user would see
                traceback.print_exc(file=sys.stderr)
                code = 1
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["ifoadrc", *args], int(code or 0), out.getvalue(), err.getvalue())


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
