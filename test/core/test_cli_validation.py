"""Bad options of the ROS-free ``ifoadrc`` verbs are refused before any computation.

Each case runs the command as a subprocess (``python -m ifoadrc_ros.cli``, cwd a temporary
directory) and expects exit code 2 and one stderr line naming the option and the value, without
a traceback. Unwritable outputs are paths under a regular file (or in ``/proc``), which no user,
root included, can create. The shared checks themselves are tested in-process.
"""
from __future__ import annotations

import argparse

import pytest

from cli_helpers import assert_refused, run_cli, unwritable
from ifoadrc_core.validation import (MESSAGE_LIMIT, OptionParser, cap_message, check_writable_dir,
                                     check_writable_file, number_option, path_option)

UNDER_FILE = "file.txt/out"  # relative to the test's working directory, see unwritable()

#: (arguments, option named in the error, value named in the error)
CASES = [
    (["accuracy", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["accuracy", "--out", "/proc/ifoadrc/out.md"], "--out", "/proc/ifoadrc/out.md"),
    (["accuracy", "--out", "."], "--out", "."),  # a directory, not a file
    (["study", "section5", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["study", "section6", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["study", "section6", "--out", "/proc/ifoadrc"], "--out", "/proc/ifoadrc"),
    (["study", "observers", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["score", "no_such_bag", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["observe", "no_such_bag", "--out", UNDER_FILE + ".csv"], "--out", UNDER_FILE + ".csv"),
    (["experiment", "no_such.yaml", "--out", UNDER_FILE], "--out", UNDER_FILE),
    (["experiment", "no_such.yaml", "--out", "o", "--timeout", "nan"], "--timeout", "nan"),
    (["experiment", "no_such.yaml", "--out", "o", "--timeout", "0"], "--timeout", "0"),
    (["experiment", "no_such.yaml", "--out", "o", "--retries", "-1"], "--retries", "-1"),
    (["experiment", "no_such.yaml", "--out", "o", "--retries", "two"], "--retries", "two"),
]


@pytest.mark.parametrize("args, option, value", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_bad_option_is_one_line_exit_2(args, option, value, tmp_path):
    unwritable(tmp_path)
    r = run_cli(args, tmp_path)
    line = assert_refused(r, option, value)
    assert line.startswith("ifoadrc "), line


def test_writable_out_still_written(tmp_path):
    out = tmp_path / "sub" / "table.md"
    (tmp_path / "sub").mkdir()
    r = run_cli(["accuracy", "--out", str(out), "--points-per-decade", "2"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == r.stdout


def test_writable_checks(tmp_path):
    f, under = unwritable(tmp_path)
    assert check_writable_dir("--out", tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()  # nothing created
    assert check_writable_dir("--out", tmp_path) == tmp_path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]  # probe removed
    assert check_writable_file("--out", f) == f and f.read_text() == "x\n"  # existing file untouched
    assert check_writable_file("--out", tmp_path / "new.csv") == tmp_path / "new.csv"
    assert not (tmp_path / "new.csv").exists()
    for check in (check_writable_dir, check_writable_file):
        with pytest.raises(ValueError, match=r"^--out='.*file.txt/out' is not allowed: it must be a writable"):
            check("--out", under)
    with pytest.raises(ValueError, match="it must be a writable directory"):
        check_writable_dir("--log-dir", f)
    with pytest.raises(ValueError, match="it must be a writable file"):
        check_writable_file("--out", tmp_path)
    assert path_option("--out", "file")("") == ""


def test_number_option_messages():
    duration = number_option("--duration", "a finite number >= 0 s", lambda v: v >= 0)
    assert duration("0.5") == 0.5
    for text, shown in (("-1", "--duration=-1.0 is out of range"), ("nan", "--duration=nan is out of range"),
                        ("inf", "--duration=inf is out of range"), ("x", "--duration='x' is not allowed")):
        with pytest.raises(argparse.ArgumentTypeError, match=f"^{shown}: a finite number >= 0 s$"):
            duration(text)
    assert number_option("--n", "an integer", integer=True)("3") == 3


def test_option_parser_one_line_without_prefix(capsys):
    p = OptionParser(prog="ifoadrc x")
    p.add_argument("--duration", type=number_option("--duration", "a finite number > 0 s", lambda v: v > 0))
    p.add_argument("--mode", choices=("a", "b"))
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--duration", "-1"])
    assert exc.value.code == 2
    assert capsys.readouterr().err == "ifoadrc x: --duration=-1.0 is out of range: a finite number > 0 s\n"
    with pytest.raises(SystemExit):
        p.parse_args(["--mode", "c" * 5000])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "argument --mode" in err and len(err.rstrip("\n")) == MESSAGE_LIMIT


def test_cap_message():
    assert cap_message("short") == "short"
    assert cap_message("a\nb") == "a b"
    long = cap_message("x" * 1000)
    assert len(long) == MESSAGE_LIMIT and long.endswith("…")


def test_the_installed_entry_point_refuses_the_same_way(tmp_path):
    """The same guarantee through ``python -m ifoadrc_ros.cli`` (a real process, as a user runs it)."""
    _, under = unwritable(tmp_path)
    line = assert_refused(run_cli(["accuracy", "--out", str(under)], tmp_path, in_process=False), "--out", str(under))
    assert line.startswith("ifoadrc "), line
