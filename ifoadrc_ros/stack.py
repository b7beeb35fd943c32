"""``ifoadrc stack``: start plant and controller (and the recorder) as separate processes.

The stand-in for ``ros2 launch ifoadrc_ros servo.launch.py`` where ros2launch is not
installable: each node is its own process (its own process group), started with the prefix's
Python as ``python -m ifoadrc_ros.<node> --ros-args ...``; SIGINT/SIGTERM are forwarded to all;
when one node ends (the plant after ``--duration``, or a failure) the others are stopped; no
process is left behind on any path. With ``--namespace NS`` every node runs under ``/NS`` and
``/clock`` is remapped to ``/NS/clock`` (the plant publishes the stack's simulation time there, the
controller and recorder read it), so stacks in two namespaces of one domain keep their own clocks;
``/diagnostics`` stays global, each status named by the node's fully qualified name
(``/NS/plant: plant``). Per-node settings go into a generated parameter file that is passed after
the user's ``--params-file`` files, so it wins.

Options are checked before any process starts (:func:`validate`): a bad value, an unknown
parameter name (``--plant-param``, ``--controller-param``, a node's section of a
``--params-file``), an illegal ``--namespace``, an unwritable ``--log-dir`` / ``--record``, or a start
set a node would refuse as a whole (the controller's configuration and stability check, the plant's
motor) is one line on stderr and exit code 2; an unknown name in a wildcard (``/**``) section is a
warning.

Exit code: 0 when every node ended cleanly (after the plant finished or a forwarded signal),
otherwise the first non-zero exit code of a node (2: a node refused at start because another
plant or controller publishes its topics, ``_collision``; 3: a lockstep timeout, with
on_timeout=stop at once, with continue at the end of the run; 4: a controller watchdog fault or a
name collision during the run, ``_watchdog``).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from ifoadrc_core.plants import load_motor_yaml
from ifoadrc_core.validation import OptionParser, cap_message, check_writable_dir, number_option, usage_error

from ._signals import StopFlag
from .cli_checks import check_namespace, check_param_pairs, check_params_file, params_file_values
from .controller_params import controller_config, stability_reason
from .parameters import by_name, find_motor_file, with_motor_defaults
from .plant_params import PLANT_SPECS, plant_models
from .processes import ProcessGroup
from .tables import NODE_SPECS
from .topics import CLOCK, recorder_topics, stack_clock

__all__ = ["main", "build_parser", "node_commands", "validate"]

_RATE = next(s for s in PLANT_SPECS if s.name == "rate_hz")

NODE_MODULES = {"plant": "ifoadrc_ros.plant", "controller": "ifoadrc_ros.controller",
                "recorder": "ifoadrc_ros.recorder", "composed": "ifoadrc_ros.composed"}


def build_parser() -> argparse.ArgumentParser:
    """The ``ifoadrc stack`` argument parser."""
    p = OptionParser(prog="ifoadrc stack", description=(
        "Start the plant and controller nodes (separate processes) and run until --duration of "
        "simulated time has passed or SIGINT/SIGTERM."))
    p.add_argument("--timing", choices=("lockstep", "realtime"), default=None,
                   help="lockstep: deterministic, as fast as the round trips allow (the nodes' default); realtime: "
                        "wall clock (default: the plant's 'timing' parameter, e.g. from --params-file)")
    p.add_argument("--params-file", action="append", default=[], metavar="F",
                   help="ROS parameter file for the nodes (repeatable; e.g. config/servo_section6.yaml)")
    p.add_argument("--namespace", default="", metavar="NS", help="namespace of the nodes and topics")
    p.add_argument("--duration", default=0.0, metavar="S",
                   type=number_option("--duration", "a finite number >= 0 s (0: until interrupted)", lambda v: v >= 0),
                   help="simulated seconds to run (0: until interrupted); in realtime also wall seconds")
    p.add_argument("--rate-hz", default=None, type=number_option(
                       "--rate-hz", f"a finite number in {_RATE.lo:g}..{_RATE.hi:g} Hz",
                       lambda v: _RATE.lo <= v <= _RATE.hi),
                   help="plant/current-loop rate (default: the nodes' 16000)")
    p.add_argument("--plant-param", action="append", default=[], metavar="NAME:=VALUE",
                   help="plant parameter (repeatable), e.g. load_torque_N_m:=0.1")
    p.add_argument("--controller-param", action="append", default=[], metavar="NAME:=VALUE",
                   help="controller parameter (repeatable), e.g. algorithm:=io")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--record", metavar="DIR", default=None, help="record the stack's topics into bag DIR")
    rec.add_argument("--no-record", action="store_true", help="do not start the recorder (the default)")
    p.add_argument("--composed", action="store_true",
                   help="plant and controller as two nodes in ONE process (faster lockstep; still over DDS)")
    p.add_argument("--log-dir", default=None, help="write each node's output to DIR/<node>.log")
    p.add_argument("--grace", default=10.0, type=number_option("--grace", "a finite number >= 0 s", lambda v: v >= 0),
                   help="seconds a node gets to exit after SIGINT")
    return p


def _nodes(args: argparse.Namespace) -> tuple[str, ...]:
    """The parameter tables the stack's nodes use (the composed process runs plant and controller)."""
    return ("plant", "controller", "recorder") if args.record else ("plant", "controller")


def validate(args: argparse.Namespace) -> list[str]:
    """Check the options argparse cannot: namespace, parameters, parameter files, log directory, and
    the start set of the nodes as a whole (:func:`_check_start_values`).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``ifoadrc stack`` arguments.

    Returns
    -------
    list of str
        Warnings (unknown names in wildcard sections of parameter files), one line each.

    Raises
    ------
    ValueError
        One line naming the option, the value and the rule.
    """
    check_namespace("--namespace", args.namespace)
    check_param_pairs("--plant-param", args.plant_param, "plant")
    check_param_pairs("--controller-param", args.controller_param, "controller")
    warnings = []
    for f in args.params_file:
        warnings += check_params_file("--params-file", f, _nodes(args))
    for option, path in (("--log-dir", args.log_dir), ("--record", args.record)):
        if path:
            check_writable_dir(option, path)
    _check_start_values(args)
    return warnings


def _check_start_values(args: argparse.Namespace) -> None:
    """The nodes' start configuration as a whole (each value was checked alone): the controller's
    configuration and discrete-time stability check, the plant's motor; ``ValueError`` naming the
    options it comes from (a set each node would refuse at start, after the processes started)."""
    plant, ctrl = _stack_values(args)
    sources = " ".join([f"--params-file {f}" for f in args.params_file]
                       + [f"--{n}-param {p}" for n in ("plant", "controller") for p in getattr(args, f"{n}_param")])
    for node, own, build in (("controller", ctrl, _controller_start), ("plant", plant, _plant_start)):
        values = {s.name: s.default for s in NODE_SPECS[node]}
        for f in args.params_file:
            values.update(params_file_values(f, node))
        values.update(own)
        try:
            build(values)
        except ValueError as exc:
            raise ValueError(f"{node} start parameters ({sources or 'defaults'}) refused: "
                             f"{exc}") from None


def _motor(values: dict[str, Any], node: str) -> dict[str, Any]:
    """``values`` with the ``motor.*`` defaults of ``motor_file`` (explicit values still win)."""
    if not values.get("motor_file"):
        return values
    from ._node_parameters import _config_dirs  # the package's config/ (ROS message imports: on use only)

    motor = load_motor_yaml(find_motor_file(values["motor_file"], _config_dirs()))
    defaults = {s.name: s.default for s in with_motor_defaults(NODE_SPECS[node], motor)}
    explicit = {k: v for k, v in values.items() if v != by_name(NODE_SPECS[node])[k].default}
    return {**defaults, **explicit}


def _controller_start(values: dict[str, Any]) -> None:
    v = _motor(values, "controller")
    cfg = controller_config(v)
    if v["stability_check"]:
        reason = stability_reason(v, cfg)
        if reason:
            raise ValueError(reason)


def _plant_start(values: dict[str, Any]) -> None:
    plant_models(_motor(values, "plant"))


def node_commands(args: argparse.Namespace, params_path: str) -> dict[str, list[str]]:
    """The command line of every process the stack starts.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``ifoadrc stack`` arguments.
    params_path : str
        The generated parameter file (passed after the user's ``--params-file`` files, so it wins).

    Returns
    -------
    dict of str to list of str
        Node name -> argv (the recorder first when recording).
    """
    ros = ["--ros-args"]
    ns = args.namespace.strip("/")
    if ns:  # the stack's own clock: two stacks on one domain never share /clock
        ros += ["-r", f"__ns:=/{ns}", "-r", f"{CLOCK}:={stack_clock(ns)}"]
    for f in args.params_file:
        ros += ["--params-file", str(Path(f).resolve())]
    ros += ["--params-file", params_path]
    py = [sys.executable, "-m"]
    names = ["composed"] if args.composed else ["plant", "controller"]
    cmds = {n: py + [NODE_MODULES[n]] + ros for n in names}
    if args.record:
        cmds = {"recorder": py + [NODE_MODULES["recorder"]] + ros, **cmds}
    return cmds


def _stack_values(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    """(plant, controller) parameters the stack sets itself (its generated parameter file)."""
    plant: dict[str, Any] = {"timing": args.timing} if args.timing else {}
    ctrl: dict[str, Any] = {"timing": args.timing} if args.timing else {}
    if args.duration:
        plant["duration_s"] = float(args.duration)
    if args.rate_hz:
        plant["rate_hz"] = ctrl["rate_hz"] = float(args.rate_hz)
    if args.record:  # nothing is sent before every writer and every reader of the recorded loop matched:
        # the recorder latches recorder/ready once its readers matched every loop publisher; each writer
        # waits for its own subscribers (the plant's for controller and recorder, the controller's, before it
        # subscribes to the measurement, for plant and recorder)
        plant.update(min_subscribers=2, min_clock_subscribers=1, start_on="recorder/ready")
        ctrl.update(min_command_subscribers=2, min_estimates_subscribers=1)
    plant.update(check_param_pairs("--plant-param", args.plant_param, "plant"))
    ctrl.update(check_param_pairs("--controller-param", args.controller_param, "controller"))
    return plant, ctrl


def _write_params(args: argparse.Namespace, path: str) -> None:
    ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    plant, ctrl = _stack_values(args)
    doc = {f"{ns}/plant": {"ros__parameters": plant}, f"{ns}/controller": {"ros__parameters": ctrl}}
    if args.record:
        doc[f"{ns}/recorder"] = {"ros__parameters": {"output": str(Path(args.record).resolve()),
                                                     "topics": recorder_topics(ns)}}
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False))


def main(argv: list[str]) -> int:
    """Run ``ifoadrc stack``.

    Parameters
    ----------
    argv : list of str
        Arguments after ``stack``.

    Returns
    -------
    int
        0 when every node ended cleanly, else the first non-zero exit code of a node.
    """
    args = build_parser().parse_args(argv)
    try:
        warnings = validate(args)
    except ValueError as exc:
        return usage_error("ifoadrc stack", exc)
    for w in warnings:
        print(cap_message(f"ifoadrc stack: warning: {w}"), file=sys.stderr)
    tmp = tempfile.TemporaryDirectory(prefix="ifoadrc_stack_")
    params_path = os.path.join(tmp.name, "stack_params.yaml")
    _write_params(args, params_path)
    group = ProcessGroup(new_session=False)  # the nodes share the launcher's group and die with it
    received = StopFlag().install()  # async-signal-safe: the handler only stores the signal
    logs = []
    code = 0
    try:
        for name, cmd in node_commands(args, params_path).items():
            out = None
            if args.log_dir:
                Path(args.log_dir).mkdir(parents=True, exist_ok=True)
                out = open(Path(args.log_dir) / f"{name}.log", "w")
                logs.append(out)
            child = group.start(name, cmd, stdout=out, stderr=out)
            print(f"[stack] started {name} (pid {child.pid})", file=sys.stderr, flush=True)
        while not received.is_set():
            done = group.poll()
            if done:
                first = done[0]
                rc = first.popen.returncode
                print(f"[stack] {first.name} exited with code {rc}", file=sys.stderr, flush=True)
                code = rc if rc else 0
                break
            time.sleep(0.05)
        if received.is_set():
            print(f"[stack] {signal.Signals(received.signum).name}: stopping the nodes", file=sys.stderr, flush=True)
        # the loop nodes first (they flush their last messages to the recorder), then the recorder
        results = group.stop(grace_s=args.grace, only=[c.name for c in group.children if c.name != "recorder"])
        results.update(group.stop(grace_s=args.grace, only=["recorder"]))
        for name, rc in results.items():
            if rc not in (0, None, -signal.SIGINT) and code == 0:
                code = rc if rc > 0 else 128 - rc
                print(f"[stack] {name} ended with code {rc}", file=sys.stderr, flush=True)
        return code
    finally:
        group.stop(grace_s=1.0, term_s=1.0)
        received.restore()
        for f in logs:
            f.close()
        tmp.cleanup()
