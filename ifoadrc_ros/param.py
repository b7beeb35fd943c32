"""``ifoadrc param list|get|set|describe NODE [NAME [VALUE]]``: the standard parameter services.

The stand-in for ``ros2 param`` where ros2cli is not installed, built on the same
rcl_interfaces services (``rclpy.parameter_client.AsyncParameterClient``), so a set has
exactly the effect of ``ros2 param set``: the node's set-parameters callback accepts or rejects
it, /parameter_events reports an accepted change. Output as ros2cli's: ``get`` prints
``Double value is: 700.0`` / ``String value is: ifo`` (``--hide-type``: the value alone), ``set``
prints ``Set parameter successful`` or ``Setting parameter failed: REASON``.

VALUE is parsed like ros2cli does (YAML, ``rclpy.parameter.get_parameter_value``), then matched to
the parameter's declared type where ros2cli differs only by spelling (ros2cli sends YAML's guess
and rclpy refuses it with "Wrong parameter type, expected '3' got '2'"): an integer for a double
parameter is sent as a double (``io.kp 2000`` means 2000.0), and so is a number YAML 1.1 reads as
text (``1e308``, ``1e3``: no dot); any other mismatch is refused before sending, naming both types
(``omega_o is a double parameter; 'abc' is a string``). Reasons are capped to one line.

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

from ifoadrc_core.validation import OptionParser, cap_message, number_option, usage_error

from .cli_checks import check_node_name

__all__ = ["main", "ParamClient", "ParamError", "get_text"]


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

    def get_values(self, node_name: str, names: list[str]) -> list:
        """The ``rcl_interfaces/ParameterValue`` of each name (``ParamError`` for an unknown one)."""
        known = set(self.list(node_name))
        missing = [n for n in names if n not in known]
        if missing:
            raise ParamError(f"node {node_name} has no parameter {missing[0]!r}")
        return list(self._call(self._client(node_name).get_parameters(names), "get").values)

    def get(self, node_name: str, names: list[str]) -> dict[str, Any]:
        from rclpy.parameter import parameter_value_to_python  # rclpy on use only

        return {n: parameter_value_to_python(v) for n, v in zip(names, self.get_values(node_name, names))}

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
            text = value if isinstance(value, str) else _yaml(value)
            pv = get_parameter_value(text)
            d = descs.get(name)
            if d is not None and not d.dynamic_typing and d.type != ParameterType.PARAMETER_NOT_SET:
                pv = _as_declared(pv, d.type)
                if pv.type != d.type:
                    hint = _WRITE.get(d.type, "write a value of its type")
                    return False, cap_message(
                        f"{name} is {_a(_TYPE_NAMES.get(d.type, 'unknown'))} parameter; {text!r} is "
                        f"{_a(_TYPE_NAMES.get(pv.type, 'unknown'))} ({hint})")
            msgs.append(ParameterMsg(name=name, value=pv))
        res = self._call(self._client(node_name).set_parameters_atomically(msgs), "set")
        return bool(res.result.successful), cap_message(res.result.reason)


#: how to write a value of each declared type (the hint of a type mismatch)
_WRITE = {1: "write true or false", 2: "write a whole number, e.g. 7", 3: "write a number, e.g. 700 or 1.5e3",
          4: "quote a value YAML would read otherwise, e.g. \"'1'\"", 6: "write [true, false]",
          7: "write [1, 2]", 8: "write [1.0, 2.5]", 9: "write [a, b]"}


def _a(word: str) -> str:
    return f"{'an' if word[0] in 'aeiou' else 'a'} {word}"


def _as_declared(pv, declared: int):
    """``pv`` converted to the declared type where ros2cli's YAML guess is only a spelling away:
    an integer (array) for a double (array) parameter, and a number YAML 1.1 reads as text
    (``1e308``, ``1e3``: no dot) for a double parameter. Other mismatches are returned unchanged."""
    from rcl_interfaces.msg import ParameterType  # ROS on use only

    if declared == ParameterType.PARAMETER_DOUBLE and pv.type == ParameterType.PARAMETER_INTEGER:
        pv.type, pv.double_value = declared, float(pv.integer_value)
    elif declared == ParameterType.PARAMETER_DOUBLE and pv.type == ParameterType.PARAMETER_STRING:
        try:
            number = float(pv.string_value)
        except ValueError:
            return pv
        pv.type, pv.double_value = declared, number
    elif declared == ParameterType.PARAMETER_DOUBLE_ARRAY and pv.type == ParameterType.PARAMETER_INTEGER_ARRAY:
        pv.type, pv.double_array_value = declared, [float(x) for x in pv.integer_array_value]
    return pv


#: ``ros2 param get``'s label of each type
_GET_LABELS = {1: "Boolean value is:", 2: "Integer value is:", 3: "Double value is:", 4: "String value is:",
               5: "Byte values are:", 6: "Boolean values are:", 7: "Integer values are:", 8: "Double values are:",
               9: "String values are:"}


def get_text(pv, hide_type: bool = False) -> str:
    """What ``ros2 param get`` prints for a ``ParameterValue``: ``"Double value is: 700.0"``
    (``hide_type``: the value alone); ``"Parameter not set."`` for an unset one.

    Parameters
    ----------
    pv : rcl_interfaces.msg.ParameterValue
    hide_type : bool, optional
        As ros2cli's ``--hide-type``.

    Returns
    -------
    str
    """
    from rclpy.parameter import parameter_value_to_python  # rclpy on use only

    label = _GET_LABELS.get(pv.type)
    if label is None:
        return "Parameter not set."
    value = parameter_value_to_python(pv)
    if pv.type in (7, 8):  # ros2cli: array('d', ...).tolist()
        value = [int(x) if pv.type == 7 else float(x) for x in value]
    elif pv.type in (5, 6, 9):
        value = list(value)
    return str(value) if hide_type else f"{label} {value}"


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
    s = sub.add_parser("get", help="value of a parameter, printed as ros2 param get does ('Double value is: 700.0')")
    s.add_argument("node")
    s.add_argument("name")
    s.add_argument("--hide-type", action="store_true", help="print the value alone")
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
                print(get_text(pc.get_values(args.node, [args.name])[0], args.hide_type))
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
