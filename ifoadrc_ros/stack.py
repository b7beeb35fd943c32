"""``ifoadrc stack``: start plant and controller (and the recorder) as separate processes.

The stand-in for ``ros2 launch ifoadrc_ros servo.launch.py`` where ros2launch is not
installable: each node is its own process (its own process group), started with the prefix's
Python as ``python -m ifoadrc_ros.<node> --ros-args ...``; SIGINT/SIGTERM are forwarded to all;
when one node ends (the plant after ``--duration``, or a failure) the others are stopped; no
process is left behind on any path. Per-node settings go into a generated parameter file that
is passed after the user's ``--params-file`` files, so it wins.

Exit code: 0 when every node ended cleanly (after the plant finished or a forwarded signal),
otherwise the first non-zero exit code of a node (3: lockstep timeout with on_timeout=stop).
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

from .processes import ProcessGroup
from .topics import recorder_topics

__all__ = ["main", "build_parser", "node_commands"]

NODE_MODULES = {"plant": "ifoadrc_ros.plant", "controller": "ifoadrc_ros.controller",
                "recorder": "ifoadrc_ros.recorder", "composed": "ifoadrc_ros.composed"}


def build_parser() -> argparse.ArgumentParser:
    """The ``ifoadrc stack`` argument parser."""
    p = argparse.ArgumentParser(prog="ifoadrc stack", description=(
        "Start the plant and controller nodes (separate processes) and run until --duration of "
        "simulated time has passed or SIGINT/SIGTERM."))
    p.add_argument("--timing", choices=("lockstep", "realtime"), default=None,
                   help="lockstep: deterministic, as fast as the round trips allow (the nodes' default); realtime: "
                        "wall clock (default: the plant's 'timing' parameter, e.g. from --params-file)")
    p.add_argument("--params-file", action="append", default=[], metavar="F",
                   help="ROS parameter file for the nodes (repeatable; e.g. config/servo_section6.yaml)")
    p.add_argument("--namespace", default="", metavar="NS", help="namespace of the nodes and topics")
    p.add_argument("--duration", type=float, default=0.0, metavar="S",
                   help="simulated seconds to run (0: until interrupted); in realtime also wall seconds")
    p.add_argument("--rate-hz", type=float, default=None, help="plant/current-loop rate (default: the nodes' 16000)")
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
    p.add_argument("--grace", type=float, default=10.0, help="seconds a node gets to exit after SIGINT")
    return p


def _value(text: str) -> Any:
    return yaml.safe_load(text)


def _pairs(items: list[str], flag: str) -> dict[str, Any]:
    out = {}
    for item in items:
        if ":=" not in item:
            raise SystemExit(f"ifoadrc stack: {flag} {item!r} is not NAME:=VALUE")
        name, text = item.split(":=", 1)
        out[name.strip()] = _value(text)
    return out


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
    if ns:
        ros += ["-r", f"__ns:=/{ns}"]
    for f in args.params_file:
        ros += ["--params-file", str(Path(f).resolve())]
    ros += ["--params-file", params_path]
    py = [sys.executable, "-m"]
    names = ["composed"] if args.composed else ["plant", "controller"]
    cmds = {n: py + [NODE_MODULES[n]] + ros for n in names}
    if args.record:
        cmds = {"recorder": py + [NODE_MODULES["recorder"]] + ros, **cmds}
    return cmds


def _write_params(args: argparse.Namespace, path: str) -> None:
    ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    plant: dict[str, Any] = {"timing": args.timing} if args.timing else {}
    ctrl: dict[str, Any] = {"timing": args.timing} if args.timing else {}
    if args.duration:
        plant["duration_s"] = float(args.duration)
    if args.rate_hz:
        plant["rate_hz"] = ctrl["rate_hz"] = float(args.rate_hz)
    if args.record:  # the recorder latches recorder/ready once it matched every loop publisher
        plant["min_subscribers"] = 2
        plant["start_on"] = "recorder/ready"
    plant.update(_pairs(args.plant_param, "--plant-param"))
    ctrl.update(_pairs(args.controller_param, "--controller-param"))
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
    for f in args.params_file:
        if not Path(f).is_file():
            print(f"ifoadrc stack: parameter file {f} does not exist", file=sys.stderr)
            return 2
    tmp = tempfile.TemporaryDirectory(prefix="ifoadrc_stack_")
    params_path = os.path.join(tmp.name, "stack_params.yaml")
    _write_params(args, params_path)
    group = ProcessGroup(new_session=False)  # the nodes share the launcher's group and die with it
    received: list[int] = []

    def on_signal(signum, _frame):
        received.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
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
        while not received:
            done = group.poll()
            if done:
                first = done[0]
                rc = first.popen.returncode
                print(f"[stack] {first.name} exited with code {rc}", file=sys.stderr, flush=True)
                code = rc if rc else 0
                break
            time.sleep(0.05)
        if received:
            print(f"[stack] {signal.Signals(received[0]).name}: stopping the nodes", file=sys.stderr, flush=True)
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
        for s, h in old.items():
            signal.signal(s, h)
        for f in logs:
            f.close()
        tmp.cleanup()
