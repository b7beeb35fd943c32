"""Checks of the ROS-specific command-line options, free of rclpy (``ifoadrc stack``, ``ifoadrc param``).

Every check returns the validated value or raises a one-line ``ValueError`` in the format of
:mod:`ifoadrc_core.validation` (``--namespace='a b' is not allowed: ...``), so a verb refuses a
bad option before it starts any process or node. Names follow the ROS 2 rules (rmw's
namespace / node-name validation); parameter names and values are checked against the nodes'
tables :data:`ifoadrc_ros.tables.NODE_SPECS` with :func:`ifoadrc_ros.parameters.check_value`.
"""
from __future__ import annotations

import fnmatch
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

from ifoadrc_core.validation import cap_message, not_allowed, safe_yaml

from .parameters import Spec, by_name, check_value
from .tables import NODE_SPECS

__all__ = ["ROS_BUILTIN_PARAMETERS", "NAMESPACE_MAX_LENGTH", "check_namespace", "check_node_name",
           "parameter_value", "check_param_pairs", "check_params_file", "check_ros_args", "params_file_values"]

#: parameters every rclpy node may receive besides its table (``qos_overrides.*`` too)
ROS_BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
#: longest namespace accepted: the stack's topic names under it stay within rmw's 255 characters
NAMESPACE_MAX_LENGTH = 200

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_NAME_RULE = ("ROS names are tokens of letters, digits and '_' separated by single '/', and no token starts "
              "with a digit")


def _bad_token(tokens: Iterable[str]) -> str | None:
    return next((t for t in tokens if not _TOKEN.match(t)), None)


def check_namespace(option: str, text: str) -> str:
    """A ROS namespace (leading and trailing ``/`` optional; ``""`` is the root).

    Parameters
    ----------
    option : str
        The option as the user wrote it (``"--namespace"``).
    text : str
        The namespace.

    Returns
    -------
    str
        ``text`` without its leading and trailing ``/`` (``"a/b"``).

    Raises
    ------
    ValueError
        ``"--namespace='a b' is not allowed: ..."`` naming the offending token.
    """
    inner = text.strip("/")
    if not inner:
        return ""
    if len(inner) > NAMESPACE_MAX_LENGTH:
        raise not_allowed(option, text, f"a namespace has at most {NAMESPACE_MAX_LENGTH} characters")
    if "//" in text:
        raise not_allowed(option, text, f"repeated '/' ({_NAME_RULE})")
    bad = _bad_token(inner.split("/"))
    if bad is not None:
        raise not_allowed(option, text, f"token {bad!r} is not a ROS name ({_NAME_RULE})")
    return inner


def check_node_name(option: str, text: str) -> str:
    """A ROS node name, relative (``controller``) or with its namespace (``/ns/controller``).

    Parameters
    ----------
    option : str
        The option or argument as the user wrote it (``"NODE"``).
    text : str
        The node name.

    Returns
    -------
    str
        ``text`` unchanged.

    Raises
    ------
    ValueError
        ``"NODE='a b' is not allowed: ..."``.
    """
    inner = text[1:] if text.startswith("/") else text
    if not inner or inner.endswith("/"):
        raise not_allowed(option, text, f"a node name ends with its base name ({_NAME_RULE})")
    if "//" in inner:
        raise not_allowed(option, text, f"repeated '/' ({_NAME_RULE})")
    bad = _bad_token(inner.split("/"))
    if bad is not None:
        raise not_allowed(option, text, f"token {bad!r} is not a ROS name ({_NAME_RULE})")
    return text


def parameter_value(spec: Spec | None, value: Any, strict: bool = False) -> Any:
    """``value`` as the parameter takes it: a number written as text (``1e3``) for a number.

    YAML 1.1 reads ``1e3`` as a string, rcl's parameter-file parser as a double: for a ``float``
    parameter it is that number. Unless ``strict``, an ``int`` for a ``float`` parameter becomes
    a ``float`` (for values the stack writes itself: rclpy refuses an integer override of a
    double parameter, so in a user's file it stays an ``int`` and is refused).

    Parameters
    ----------
    spec : Spec or None
        The parameter (None: unknown, ``value`` is returned unchanged).
    value : object
        The value as YAML read it.
    strict : bool, optional
        Keep integers as integers (the value comes from a parameter file rclpy reads).

    Returns
    -------
    object
    """
    if spec is None:
        return value
    if spec.kind in ("int", "float") and isinstance(value, str) and (spec.kind == "float" or not strict):
        try:
            number = float(value)
        except ValueError:
            return value
        value = int(number) if spec.kind == "int" and number.is_integer() else number
    if strict:
        return value
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind == "float[]" and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def _builtin(name: str) -> bool:
    return name in ROS_BUILTIN_PARAMETERS or name.startswith("qos_overrides.")


def _integer_for_double(spec: Spec, value: Any) -> bool:
    ints = [value] if spec.kind == "float" else value if spec.kind == "float[]" and isinstance(value, list) else []
    return any(isinstance(v, int) and not isinstance(v, bool) for v in ints)


def _reason(node: str, specs: Mapping[str, Spec], name: str, value: Any,
            strict: bool = False) -> tuple[Any, str | None]:
    """(converted value, why it is refused or None) of one parameter of ``node``."""
    spec = specs.get(name)
    if spec is None:
        if _builtin(name):
            return value, None
        return value, (f"{node} has no parameter {name!r} "
                       f"('ros2 run ifoadrc_ros {node} --help' lists them)")
    value = parameter_value(spec, value, strict)
    if strict and _integer_for_double(spec, value):
        written = [float(v) for v in value] if isinstance(value, list) else float(value)
        return value, (f"{name}={value!r} is not allowed: expected a {spec.kind} (write {written!r}: rclpy "
                       f"refuses an integer for a double parameter)")
    return value, check_value(spec, value)


def check_param_pairs(option: str, items: Iterable[str], node: str, strict: bool = False) -> dict[str, Any]:
    """``NAME:=VALUE`` options of one node, every name and value checked against its table.

    Parameters
    ----------
    option : str
        The option as the user wrote it (``"--controller-param"``).
    items : iterable of str
        The ``NAME:=VALUE`` texts (VALUE in YAML).
    node : str
        The node (a key of :data:`~ifoadrc_ros.tables.NODE_SPECS`).
    strict : bool, optional
        rclpy reads the values itself (``--ros-args -p``): an integer for a double is refused.

    Returns
    -------
    dict
        ``{name: value}`` with the values converted as :func:`parameter_value` does.

    Raises
    ------
    ValueError
        ``"--controller-param='omega_o:=abc' is not allowed: omega_o='abc' is not allowed: expected
        a float"``, or naming the unknown parameter.
    """
    specs = by_name(NODE_SPECS[node])
    out: dict[str, Any] = {}
    for item in items:
        if ":=" not in item:
            raise not_allowed(option, item, "write NAME:=VALUE")
        name, text = (part.strip() for part in item.split(":=", 1))
        try:
            value = safe_yaml(text)
        except yaml.YAMLError as exc:
            raise not_allowed(option, item, f"VALUE is not YAML ({cap_message(exc, 80)})") from None
        value, reason = _reason(node, specs, name, value, strict)
        if reason:
            raise not_allowed(option, item, reason)
        out[name] = value
    return out


def _flatten(mapping: Mapping[Any, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, name + ".")
        else:
            yield name, value


def _sections(doc: Any, where: str) -> Iterable[tuple[str, Any]]:
    """(node key, ros__parameters value) of every node section; ``ValueError`` for a bad shape."""
    if not isinstance(doc, dict) or not doc:
        what = "empty" if doc is None or doc == {} else f"a {type(doc).__name__}"
        raise ValueError(f"{where or 'the file'} must be a mapping of node names to ros__parameters, not {what}")
    for key, value in doc.items():
        if key == "ros__parameters":
            if not where:
                raise ValueError("ros__parameters must be under a node name (e.g. /**/controller:)")
            yield where, value
            continue
        if not isinstance(key, str):
            raise ValueError(f"{where + '/' if where else ''}{key!r}: a node name must be a string")
        if not isinstance(value, dict):
            if where:
                raise ValueError(f"{where}: a node section holds only ros__parameters: {{NAME: VALUE}} "
                                 f"(found {key!r})")
            raise ValueError(f"{key}: a node name maps to ros__parameters: {{NAME: VALUE}}, "
                             f"not a value of type {type(value).__name__}")
        yield from _sections(value, f"{where}/{key.strip('/')}")


def params_file_values(path: str, node: str) -> dict[str, Any]:
    """The values a (checked) parameter file gives one node: every section matching it (a wildcard
    or its name), in file order, later entries winning.

    Parameters
    ----------
    path : str
        A file :func:`check_params_file` accepted.
    node : str
        The executable (a key of :data:`~ifoadrc_ros.tables.NODE_SPECS`).

    Returns
    -------
    dict
        ``{name: value}`` (values as rclpy will take them).
    """
    doc = safe_yaml(Path(path).read_text(encoding="utf-8"))
    specs = by_name(NODE_SPECS[node])
    out: dict[str, Any] = {}
    for key, params in _sections(doc, ""):
        base = key.rstrip("/").rsplit("/", 1)[-1]
        if base == node or (base not in NODE_SPECS and fnmatch.fnmatchcase(node, base)):
            for name, value in _flatten(params):
                if name in specs:
                    out[name] = parameter_value(specs[name], value, strict=True)
    return out


def check_params_file(option: str, path: str, nodes: Iterable[str],
                      aliases: Mapping[str, str] | None = None) -> list[str]:
    """Check a ROS parameter file against the tables of the nodes it is given to.

    A section for a node by name (``/plant``, ``/**/controller``) must name parameters of that
    node with values of their type and range; a wildcard section (``/**``) may carry parameters
    the nodes do not have (shared files set ``use_sim_time`` and other packages' parameters):
    those are returned as warnings, as are sections that match none of ``nodes``.

    Parameters
    ----------
    option : str
        The option as the user wrote it (``"--params-file"``).
    path : str
        The file.
    nodes : iterable of str
        The executables the file is given to (keys of :data:`~ifoadrc_ros.tables.NODE_SPECS`).
    aliases : mapping of str to str, optional
        Node name -> executable for renamed nodes (``-r __node:=rec``: ``{"rec": "recorder"}``).

    Returns
    -------
    list of str
        Warnings, one line each.

    Raises
    ------
    ValueError
        ``"--params-file='f.yaml' is not allowed: /plant: ..."``: not a file, not YAML, wrong shape,
        unknown parameter of a named node, value of the wrong type or range.
    """
    nodes = tuple(nodes)
    p = Path(path)
    if not p.is_file():
        raise not_allowed(option, path, "no such file")
    try:
        doc = safe_yaml(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise not_allowed(option, path, f"not a readable YAML file ({cap_message(exc, 120)})") from None
    try:
        sections = list(_sections(doc, ""))
    except ValueError as exc:
        raise not_allowed(option, path, str(exc)) from None
    warnings = []
    for key, params in sections:
        if not isinstance(params, dict):
            raise not_allowed(option, path, f"{key}: ros__parameters must be a mapping NAME: VALUE, "
                                            f"not a value of type {type(params).__name__}")
        base = key.rstrip("/").rsplit("/", 1)[-1]
        base = (aliases or {}).get(base, base)
        named = base in NODE_SPECS
        targets = (base,) if named else tuple(n for n in nodes if fnmatch.fnmatchcase(n, base))
        if not targets:
            warnings.append(f"{option}={path!r}: section {key} matches none of the nodes ({', '.join(nodes)})")
            continue
        for name, value in _flatten(params):
            results = [(n, _reason(n, by_name(NODE_SPECS[n]), name, value, strict=True)) for n in targets]
            known = [(n, r) for n, (_, r) in results if name in by_name(NODE_SPECS[n]) or _builtin(name)]
            if not known and not named:
                warnings.append(f"{option}={path!r}: {key}: no node of {', '.join(targets)} has parameter {name!r}")
                continue
            for _, reason in (known if not named else [(n, r) for n, (_, r) in results]):
                if reason:
                    raise not_allowed(option, path, f"{key}: {reason}")
    return warnings


_NODE_REMAP = re.compile(r"(?:([^:=]+):)?__node:=(.+)\Z")


def _ros_tokens(argv: Sequence[str]) -> list[str]:
    """The ROS arguments of a command line: every ``--ros-args ... [--]`` block."""
    out, inside = [], False
    for tok in argv:
        if tok == "--ros-args":
            inside = True
        elif inside and tok == "--":
            inside = False
        elif inside:
            out.append(tok)
    return out


def check_ros_args(executables: Sequence[str], argv: Sequence[str]) -> list[str]:
    """Check a node process's ``--ros-args`` against the tables of its nodes before rclpy reads them.

    ``--params-file F`` as :func:`check_params_file` (a section for one of the nodes, also under a
    name given by ``-r __node:=NAME``, is strict; a wildcard section only warns about names no node
    has), ``-p NAME:=VALUE`` as :func:`check_param_pairs` with rclpy's types (``-p`` reaches every
    node of the process: a name none of them has is refused). Other ROS arguments are rclpy's.

    Parameters
    ----------
    executables : sequence of str
        The process's nodes (keys of :data:`~ifoadrc_ros.tables.NODE_SPECS`).
    argv : sequence of str
        The command line (``sys.argv``).

    Returns
    -------
    list of str
        Warnings, one line each.

    Raises
    ------
    ValueError
        One line naming the argument, the value and the rule.
    """
    tokens = _ros_tokens(argv)
    pairs, files, aliases = [], [], {}
    for flag, value in zip(tokens, tokens[1:] + [""]):
        if flag in ("-p", "--param"):
            pairs.append(value)
        elif flag == "--params-file":
            files.append(value)
        elif flag in ("-r", "--remap"):
            m = _NODE_REMAP.match(value)
            if m and len(executables) == 1:
                aliases[m.group(2)] = executables[0]
    for item in pairs:
        name = item.split(":=", 1)[0].strip()
        owners = [n for n in executables if name in by_name(NODE_SPECS[n]) or _builtin(name)]
        for node in owners or executables[:1]:
            check_param_pairs("-p", [item], node, strict=True)
    warnings: list[str] = []
    for f in files:
        warnings += check_params_file("--params-file", f, executables, aliases)
    return warnings
