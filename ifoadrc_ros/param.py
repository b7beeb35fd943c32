"""``ifoadrc param list|get|set|describe NODE [NAME [VALUE]]``: the standard parameter services.

The stand-in for ``ros2 param`` where ros2cli is not installed, built on the same
rcl_interfaces services (``rclpy.parameter_client.AsyncParameterClient``), so a set has
exactly the effect of ``ros2 param set``: the node's set-parameters callback accepts or rejects
it, /parameter_events reports an accepted change. VALUE is parsed like ros2cli does (YAML,
``rclpy.parameter.get_parameter_value``); an integer given for a double parameter is sent as a
double (``io.kp 2000`` means 2000.0; ros2cli would be refused with a type error).

Exit codes: 0 success; 1 rejected set (the node's reason on stderr), unknown parameter or node
not reachable within ``--timeout`` (one line on stderr); 2 usage: a bad option (``--timeout`` not a
finite number > 0, a node name that breaks the ROS name rules) is refused before rclpy starts.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Iterable

import yaml

from ifoadrc_core.validation import OptionParser, number_option, usage_error

from .cli_checks import check_node_name

__all__ = ["main", "ParamClient", "ParamError"]


class ParamError(Exception):
    """One-line error for the command line."""


_TYPE_NAMES = {1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte array", 6: "bool array",
               7: "integer array", 8: "double array", 9: "string array"}


class ParamClient:
    """Parameter services of remote nodes through one short-lived client node.

    ``with ParamClient() as pc: pc.set("/controller", {"algorithm": "io"})`` -> ``(ok, reason)``.
    """

    def __init__(self, timeout_s: float = 5.0, name: str = "ifoadrc_param") -> None:
        import rclpy  # rclpy on use only: `ifoadrc param --help` runs without ROS
        from rclpy.executors import SingleThreadedExecutor

        self._own = not rclpy.ok()
        if self._own:
            rclpy.init(args=[])
        self.node = rclpy.create_node(f"{name}_{os.getpid()}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.timeout_s = timeout_s
        self._clients: dict[str, Any] = {}

    def __enter__(self) -> "ParamClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Destroy the client node (and shut rclpy down if this client started it)."""
        import rclpy  # rclpy on use only

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._own:
            rclpy.try_shutdown()

    def _client(self, node_name: str):
        from rclpy.parameter_client import AsyncParameterClient  # rclpy on use only

        c = self._clients.get(node_name)
        if c is None:
            c = AsyncParameterClient(self.node, node_name)
            if not c.wait_for_services(timeout_sec=self.timeout_s):
                raise ParamError(f"node {node_name} is not available: no parameter services within {self.timeout_s:g} s")
            self._clients[node_name] = c
        return c

    def _call(self, future, what: str):
        self.executor.spin_until_future_complete(future, timeout_sec=self.timeout_s)
        if not future.done():
            raise ParamError(f"{what}: no answer within {self.timeout_s:g} s")
        if future.exception() is not None:
            raise ParamError(f"{what}: {future.exception()}")
        return future.result()

    def list(self, node_name: str, prefixes: Iterable[str] = ()) -> list[str]:
        res = self._call(self._client(node_name).list_parameters(list(prefixes), 0), "list")
        return sorted(res.result.names)

    def describe(self, node_name: str, names: list[str]):
        res = self._call(self._client(node_name).describe_parameters(names), "describe")
        return list(res.descriptors)

    def get(self, node_name: str, names: list[str]) -> dict[str, Any]:
        from rclpy.parameter import parameter_value_to_python  # rclpy on use only

        known = set(self.list(node_name))
        missing = [n for n in names if n not in known]
        if missing:
            raise ParamError(f"node {node_name} has no parameter {missing[0]!r}")
        res = self._call(self._client(node_name).get_parameters(names), "get")
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def set(self, node_name: str, values: dict[str, Any]) -> tuple[bool, str]:
        """Set all ``values`` in one request (atomically); -> (accepted, reason)."""
        from rcl_interfaces.msg import Parameter as ParameterMsg  # ROS on use only
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import get_parameter_value

        names = list(values)
        known = set(self.list(node_name))
        missing = [n for n in names if n not in known]
        if missing:
            return False, f"node {node_name} has no parameter {missing[0]!r}"
        descs = {d.name: d for d in self.describe(node_name, names)}
        msgs = []
        for name, value in values.items():
            pv = get_parameter_value(value if isinstance(value, str) else _yaml(value))
            want = descs[name].type if name in descs else 0
            if want == ParameterType.PARAMETER_DOUBLE and pv.type == ParameterType.PARAMETER_INTEGER:
                pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, float(pv.integer_value)
            elif want == ParameterType.PARAMETER_DOUBLE_ARRAY and pv.type == ParameterType.PARAMETER_INTEGER_ARRAY:
                pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in
                                                                                         pv.integer_array_value]
            msgs.append(ParameterMsg(name=name, value=pv))
        res = self._call(self._client(node_name).set_parameters_atomically(msgs), "set")
        return bool(res.result.successful), res.result.reason


def _yaml(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def _format_value(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_format_value(x) for x in v) + "]"
    return repr(v) if isinstance(v, str) else str(v)


def _describe_text(d) -> str:
    lines = [f"Parameter name: {d.name}", f"  Type: {_TYPE_NAMES.get(d.type, d.type)}",
             f"  Description: {d.description}"]
    cons = []
    if d.read_only:
        cons.append("Read only: true")
    for r in d.floating_point_range:
        cons.append(f"Min value: {r.from_value:g}, Max value: {r.to_value:g}")
    for r in d.integer_range:
        cons.append(f"Min value: {r.from_value}, Max value: {r.to_value}, Step: {r.step}")
    if d.additional_constraints:
        cons.append(d.additional_constraints)
    if cons:
        lines.append("  Constraints:")
        lines += [f"    {c}" for c in cons]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The ``ifoadrc param`` argument parser."""
    p = OptionParser(prog="ifoadrc param", description="ROS parameters of a running node "
                                "(rcl_interfaces services; same effect as ros2 param)")
    p.add_argument("--timeout", default=5.0,
                   type=number_option("--timeout", "a finite number > 0 s", lambda v: v > 0),
                   help="seconds to wait for the node's services (default 5)")
    sub = p.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("list", help="parameter names (optionally with their values)")
    s.add_argument("node")
    s.add_argument("prefix", nargs="?", default=None)
    s.add_argument("--values", action="store_true", help="print NAME: VALUE")
    s = sub.add_parser("get", help="value of a parameter")
    s.add_argument("node")
    s.add_argument("name")
    s = sub.add_parser("set", help="set a parameter (the node may reject it: exit 1 with its reason)")
    s.add_argument("node")
    s.add_argument("name")
    s.add_argument("value")
    s = sub.add_parser("describe", help="descriptor of a parameter")
    s.add_argument("node")
    s.add_argument("name")
    return p


def main(argv: list[str]) -> int:
    """Run ``ifoadrc param list|get|set|describe``.

    Parameters
    ----------
    argv : list of str
        Arguments after ``param``.

    Returns
    -------
    int
        0 success; 1 rejected set, unknown parameter or node not reachable.
    """
    args = build_parser().parse_args(argv)
    try:
        check_node_name("NODE", args.node)
    except ValueError as exc:
        return usage_error("ifoadrc param", exc)
    try:
        with ParamClient(timeout_s=args.timeout) as pc:
            if args.verb == "list":
                names = pc.list(args.node, [args.prefix] if args.prefix else [])
                if args.values and names:
                    for n, v in pc.get(args.node, names).items():
                        print(f"{n}: {_format_value(v)}")
                else:
                    print("\n".join(names))
            elif args.verb == "get":
                print(_format_value(pc.get(args.node, [args.name])[args.name]))
            elif args.verb == "describe":
                if args.name not in pc.list(args.node):
                    raise ParamError(f"node {args.node} has no parameter {args.name!r}")
                print(_describe_text(pc.describe(args.node, [args.name])[0]))
            else:
                ok, reason = pc.set(args.node, {args.name: args.value})
                if not ok:
                    print(f"Setting parameter failed: {reason}", file=sys.stderr)
                    return 1
                print("Set parameter successful")
    except ParamError as exc:
        print(f"ifoadrc param: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into head & co.: no traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
