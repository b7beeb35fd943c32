"""Declaring a :class:`~ifoadrc_ros.parameters.Spec` table on an rclpy node.

Each spec becomes ``declare_parameter`` with a ``ParameterDescriptor`` (type, description,
range, choices and constraints, read-only); values from ``-p`` / ``--params-file`` override the defaults and are
checked against the table before the node starts.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

try:  # optional: the ament index of a ROS install or of the pip prefix
    from ament_index_python.packages import get_package_share_directory
except ImportError:
    get_package_share_directory = None

from ifoadrc_core.plants import load_motor_yaml

from .parameters import MOTOR_FILE, Spec, by_name, check_value, find_motor_file, with_motor_defaults

__all__ = ["descriptor", "declare_all", "current_values", "motor_defaults", "declare_checked"]

_TYPES = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "float": ParameterType.PARAMETER_DOUBLE, "str": ParameterType.PARAMETER_STRING,
          "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY, "str[]": ParameterType.PARAMETER_STRING_ARRAY}


def descriptor(s: Spec) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one spec.

    Parameters
    ----------
    s : Spec

    Returns
    -------
    ParameterDescriptor
        Type, description (:meth:`Spec.text`), read-only flag, the range of a number and
        ``additional_constraints``: ``one of: ...`` for choices, then the spec's ``constraints``
        (joined by ``"; "``).
    """
    d = ParameterDescriptor(name=s.name, type=_TYPES[s.kind], description=s.text(), read_only=s.read_only)
    extra = (["one of: " + ", ".join(s.choices)] if s.choices else []) + ([s.constraints] if s.constraints else [])
    d.additional_constraints = "; ".join(extra)
    if s.kind == "float" and (s.lo is not None or s.hi is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if s.lo is None else float(s.lo),
            to_value=math.inf if s.hi is None else float(s.hi), step=0.0)]
    if s.kind == "int" and (s.lo is not None or s.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(s.lo if s.lo is not None else -2**63),
                                        to_value=int(s.hi if s.hi is not None else 2**63 - 1), step=1)]
    return d


def declare_all(node, specs: Iterable[Spec]) -> None:
    """Declare every parameter of ``specs`` on ``node`` with its descriptor."""
    for s in specs:
        default = list(s.default) if s.kind in ("float[]", "str[]") else s.default
        node.declare_parameter(s.name, default, descriptor(s))


def current_values(node, specs: Iterable[Spec]) -> dict[str, Any]:
    """``{name: value}`` of the declared parameters (arrays as lists of float / str)."""
    out = {}
    for s in specs:
        v = node.get_parameter(s.name).value
        out[s.name] = [float(x) for x in v] if s.kind == "float[]" else list(v) if s.kind == "str[]" else v
    return out


def _config_dirs() -> list[Path]:
    """The installed package's ``config/`` (none without an ament index: the working directory only)."""
    if get_package_share_directory is None:
        return []
    try:
        return [Path(get_package_share_directory("ifoadrc_ros")) / "config"]
    except Exception:  # package not in the ament index
        return []


def motor_defaults(node, specs: Sequence[Spec]) -> tuple[Spec, ...]:
    """Declare ``motor_file``; when set, ``specs`` with the ``motor.*`` defaults of that file.

    Explicit ``motor.*`` values from ``-p`` / ``--params-file`` still win over the file.
    """
    declare_all(node, [MOTOR_FILE])
    path = node.get_parameter(MOTOR_FILE.name).value
    if not path:
        return tuple(specs)
    return with_motor_defaults(specs, load_motor_yaml(find_motor_file(path, _config_dirs())))


def declare_checked(node, specs: Sequence[Spec], motor_file: bool = True
                    ) -> tuple[Mapping[str, Spec], dict[str, Any]]:
    """Declare a node's table and check its start values.

    Parameters
    ----------
    node : rclpy.node.Node
    specs : sequence of Spec
        The node's table.
    motor_file : bool, optional
        Also declare ``motor_file`` and take the ``motor.*`` defaults from it (plant, controller).

    Returns
    -------
    specs : mapping of str to Spec
        The table by name (with the motor file's defaults).
    values : dict
        The start values. A value the table refuses raises ``ValueError`` with the reason, so a
        node with a bad ``-p`` / ``--params-file`` value does not start.
    """
    specs = motor_defaults(node, specs) if motor_file else tuple(specs)
    declare_all(node, specs)
    values = current_values(node, specs)
    for s in specs:
        reason = check_value(s, values[s.name])
        if reason:
            raise ValueError(reason)
    return by_name(specs), values
