"""Bad options of ``ifoadrc stack`` and ``ifoadrc param`` are refused before anything starts.

Each case runs the command as a subprocess (``python -m ifoadrc_ros.cli``, cwd a temporary
directory holding the parameter files below) and expects exit code 2 and one stderr line naming
the option and the value, without a traceback; the stack starts no node (no ``[stack] started``
line) and rclpy is never initialised, so every case takes the start-up time of Python only. The
parameter-file rules (a node's own section is strict, a wildcard ``/**`` section only warns) are
also tested in-process with :func:`ifoadrc_ros.cli_checks.check_params_file`.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from cli_helpers import assert_refused, run_cli, unwritable
from ifoadrc_ros.cli_checks import check_namespace, check_node_name, check_param_pairs, check_params_file

ROOT = Path(__file__).resolve().parents[2]

#: name -> content of the parameter files written into the working directory of each case
FILES = {
    "list.yaml": "- plant\n- controller\n",
    "empty.yaml": "",
    "scalar_node.yaml": "plant: 3\n",
    "no_ros_parameters.yaml": "/plant:\n  rate_hz: 1000.0\n",
    "ros_parameters_scalar.yaml": "/plant:\n  ros__parameters: 3\n",
    "wrong_type.yaml": "/plant:\n  ros__parameters:\n    rate_hz: fast\n",
    "integer_for_double.yaml": "/**/controller:\n  ros__parameters:\n    omega_o: 700\n",
    "out_of_range.yaml": "/**/controller:\n  ros__parameters:\n    gamma: 1.5\n",
    "unknown_named.yaml": "/**/controller:\n  ros__parameters:\n    no_such: 1.0\n",
    "unknown_nested.yaml": "/plant:\n  ros__parameters:\n    motor:\n      no_such: 1.0\n",
    "bad_yaml.yaml": "/plant: [\n",
}

LONG_NS = "a b" * 2000

#: (arguments, option named in the error, value named in the error)
CASES = [
    (["stack", "--duration", "-1"], "--duration", "-1.0"),
    (["stack", "--duration=-1"], "--duration", "-1.0"),
    (["stack", "--duration", "nan"], "--duration", "nan"),
    (["stack", "--duration", "inf"], "--duration", "inf"),
    (["stack", "--duration", "soon"], "--duration", "soon"),
    (["stack", "--rate-hz", "nan"], "--rate-hz", "nan"),
    (["stack", "--rate-hz", "0"], "--rate-hz", "0.0"),
    (["stack", "--rate-hz", "1e9"], "--rate-hz", "1000000000.0"),
    (["stack", "--grace", "-1"], "--grace", "-1.0"),
    (["stack", "--controller-param", "omega_o:=abc"], "--controller-param", "omega_o:=abc"),
    (["stack", "--controller-param", "gamma:=2.0"], "--controller-param", "gamma:=2.0"),
    (["stack", "--controller-param", "omega_o"], "--controller-param", "omega_o"),
    (["stack", "--controller-param", "no_such:=1"], "--controller-param", "no_such"),
    (["stack", "--plant-param", "no_such:=1"], "--plant-param", "no_such"),
    (["stack", "--plant-param", "load_torque_N_m:=[1"], "--plant-param", "load_torque_N_m:=[1"),
    (["stack", "--namespace", "a b"], "--namespace", "a b"),
    (["stack", "--namespace", "1abc"], "--namespace", "1abc"),
    (["stack", "--namespace", "/x//y"], "--namespace", "/x//y"),
    (["stack", "--namespace", "x/~y"], "--namespace", "x/~y"),
    (["stack", "--namespace", LONG_NS], "--namespace", "a b"),
    (["stack", "--log-dir", "file.txt/out"], "--log-dir", "file.txt/out"),
    (["stack", "--log-dir", "/proc/ifoadrc_logs"], "--log-dir", "/proc/ifoadrc_logs"),
    (["stack", "--record", "file.txt/bag"], "--record", "file.txt/bag"),
    (["stack", "--params-file", "no_such.yaml"], "--params-file", "no_such.yaml"),
    *((["stack", "--params-file", name], "--params-file", name) for name in FILES),
    (["param", "--timeout", "nan", "list", "/controller"], "--timeout", "nan"),
    (["param", "--timeout", "0", "get", "/controller", "algorithm"], "--timeout", "0"),
    (["param", "list", "con troller"], "NODE", "con troller"),
    (["param", "get", "/a//b", "x"], "NODE", "/a//b"),
    (["param", "set", "/1node", "x", "1"], "NODE", "/1node"),
]


@pytest.fixture()
def cwd(tmp_path):
    unwritable(tmp_path)
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    return tmp_path


@pytest.mark.parametrize("args, option, value", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_option_is_one_line_exit_2(args, option, value, cwd):
    r = run_cli(args, cwd)
    line = assert_refused(r, option, value)
    assert line.startswith(f"ifoadrc {args[0]}: "), line
    assert "[stack] started" not in r.stderr
    if args[0] == "stack":
        assert not (cwd / "file.txt").is_dir()


def test_long_value_is_capped(cwd):
    line = assert_refused(run_cli(["stack", "--namespace", LONG_NS], cwd), "--namespace", "a b")
    assert line.endswith("…")


def test_params_file_rules(tmp_path):
    nodes = ("plant", "controller")
    wild = tmp_path / "wild.yaml"
    wild.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n    other_pkg_gain: 2.0\n"
                    "/**/controller:\n  ros__parameters:\n    omega_o: 700.0\n    gamma: 1e-1\n"
                    "/other_node:\n  ros__parameters:\n    x: 1\n")
    warnings = check_params_file("--params-file", str(wild), nodes)
    assert len(warnings) == 2 and "'other_pkg_gain'" in warnings[0] and "/other_node" in warnings[1]
    bad_wild = tmp_path / "bad_wild.yaml"
    bad_wild.write_text("/**:\n  ros__parameters:\n    rate_hz: fast\n")  # a known name: its type is checked
    with pytest.raises(ValueError, match=r"rate_hz='fast' is not allowed"):
        check_params_file("--params-file", str(bad_wild), nodes)
    for name in FILES:
        f = tmp_path / name
        f.write_text(FILES[name])
        with pytest.raises(ValueError, match=rf"^--params-file='.*{name}' is not allowed: "):
            check_params_file("--params-file", str(f), nodes)


@pytest.mark.parametrize("path", sorted((ROOT / "config").glob("servo_*.yaml")), ids=lambda p: p.name)
def test_shipped_params_files_pass(path):
    from ifoadrc_ros.stack import build_parser, validate

    assert check_params_file("--params-file", str(path), ("plant", "controller", "recorder")) == []
    assert validate(build_parser().parse_args(["--params-file", str(path)])) == []  # the start set too


def test_valid_names_and_pairs():
    assert check_namespace("--namespace", "/a/b_2/") == "a/b_2"
    assert check_namespace("--namespace", "") == ""
    assert check_node_name("NODE", "/ns/controller") == "/ns/controller"
    assert check_node_name("NODE", "controller") == "controller"
    values = check_param_pairs("--controller-param", ["omega_o:=700", "gamma:=1e-1", "algorithm:=io",
                                                      "use_sim_time:=true"], "controller")
    assert values == {"omega_o": 700.0, "gamma": 0.1, "algorithm": "io", "use_sim_time": True}
    assert isinstance(values["omega_o"], float)


def test_stack_entry_point_refuses_before_any_process(cwd):
    """``python -m ifoadrc_ros.cli stack --duration -1`` as a real process: one line, exit 2, no node."""
    r = run_cli(["stack", "--duration", "-1"], cwd, in_process=False)
    assert_refused(r, "--duration", "-1")
    assert "[stack] started" not in r.stderr


#: (executable, ROS arguments after --ros-args, text of the one refused line) for a node process
NODE_CASES = [
    ("plant", ["--params-file", "unknown_named.yaml"], "has no parameter 'no_such'"),
    ("plant", ["--params-file", "unknown_nested.yaml"], "plant has no parameter 'motor.no_such'"),
    ("plant", ["--params-file", "list.yaml"], "must be a mapping of node names to ros__parameters, not a list"),
    ("plant", ["--params-file", "wrong_type.yaml"], "rate_hz='fast' is not allowed: expected a float"),
    ("controller", ["--params-file", "integer_for_double.yaml"], "rclpy refuses an integer for a double"),
    ("plant", ["-p", "no_such:=1"], "-p='no_such:=1' is not allowed: plant has no parameter 'no_such'"),
    ("controller", ["-p", "omega_o:=700"], "omega_o=700 is not allowed: expected a float (write 700.0"),
    ("recorder", ["-r", "__node:=rec", "--params-file", "rec_section.yaml"], "/rec: recorder has no parameter 'bogus'"),
    ("replay", ["-p", "no_such:=1"], "replay has no parameter 'no_such'"),
    ("composed", ["-p", "no_such:=1"], "controller+plant: -p='no_such:=1' is not allowed"),
]


@pytest.mark.parametrize("node, ros_args, text", NODE_CASES, ids=[f"{c[0]} {' '.join(c[1])}" for c in NODE_CASES])
def test_node_refuses_bad_ros_arguments_in_one_line(node, ros_args, text, cwd, capsys, monkeypatch):
    """A node executable checks its ``--ros-args`` before rclpy starts: exit 2, one stderr line
    naming the argument (before, rclpy printed a traceback or ignored an unknown name)."""
    import importlib

    (cwd / "rec_section.yaml").write_text("/rec:\n  ros__parameters:\n    bogus: 1\n")
    monkeypatch.chdir(cwd)
    main = importlib.import_module(f"ifoadrc_ros.{node}").main
    assert main([node, "--ros-args", *ros_args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and text in err and "Traceback" not in err, err


def test_node_warns_about_wildcard_names_and_reports_rclpy_refusals_in_one_line(cwd, capsys, monkeypatch):
    """A name no node has in a ``/**`` section is a warning; what only rcl can refuse (a node name
    with a space) is still one line, exit 2."""
    from ifoadrc_ros import plant
    from ifoadrc_ros._runtime import check_arguments

    wild = cwd / "wild.yaml"
    wild.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    other_pkg_gain: 2.0\n")
    assert check_arguments(("plant",), ["plant", "--ros-args", "--params-file", str(wild), "--", "x"])
    err = capsys.readouterr().err
    assert err == f"plant: warning: --params-file={str(wild)!r}: /**: no node of plant has parameter 'other_pkg_gain'\n"
    monkeypatch.chdir(cwd)
    assert plant.main(["plant", "--ros-args", "-r", "__node:=a b"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("plant: ") and "__node:=a b" in err and "Traceback" not in err, err


@pytest.mark.parametrize("args, text", [
    (["--params-file", "gamma_rule.yaml"], "controller start parameters (--params-file gamma_rule.yaml) refused: "
                                           "gamma=0.55 is out of range"),
    (["--params-file", "unstable_loop.yaml"], "rule 'discrete-time closed-loop stability'"),
    (["--controller-param", "gamma:=0.6"], "(--controller-param gamma:=0.6) refused: gamma=0.6 is out of range"),
    (["--controller-param", "motor_file:=/nonexistent/motor.yaml"],
     "motor_file='/nonexistent/motor.yaml' is not allowed: no such file"),
], ids=["gamma rule", "unstable loop", "gamma pair", "motor file"])
def test_stack_refuses_a_start_set_the_nodes_would_refuse(args, text, cwd):
    """Every value in range, the set as a whole not (the FO-ESO's gamma rule, an unstable loop):
    refused before any process starts (before, the controller started and exited, the stack with it)."""
    (cwd / "gamma_rule.yaml").write_text("/controller:\n  ros__parameters:\n    gamma: 0.55\n")
    (cwd / "unstable_loop.yaml").write_text("/**:\n  ros__parameters:\n    omega_o: 20000.0\n    gain_scale: 30.0\n")
    r = run_cli(["stack", *args, "--duration", "0.01"], cwd)
    line = assert_refused(r, args[0], args[1].split(":=")[0])
    assert text in line and "[stack] started" not in r.stderr, line
