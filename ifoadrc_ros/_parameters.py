"""Declarative ROS parameters: one table per node gives the declaration (descriptor with
description, range, choices, read-only), the ``--help`` text, the README table and the range
check of the node's single validating set-parameters callback.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["Spec", "declare_all", "current_values", "check_value", "help_text", "markdown_table",
           "motor_defaults", "MOTOR_FILE", "declare_checked", "candidate"]


@dataclass(frozen=True)
class Spec:
    """One parameter. ``default`` fixes the type (bool, int, float, str or list of float).

    ``lo``/``hi``: inclusive range (numbers); ``choices``: allowed strings; ``read_only``: needs a
    restart (set it with ``-p`` or ``--params-file``); ``unit`` is shown with the description.
    """

    name: str
    default: Any
    description: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "float"
        if isinstance(d, str):
            return "str"
        return "float[]"

    def text(self) -> str:
        parts = [self.description]
        if self.unit:
            parts.append(f"[{self.unit}]")
        if self.choices:
            parts.append("one of: " + ", ".join(self.choices))
        if self.lo is not None or self.hi is not None:
            parts.append(f"range {_num(self.lo)}..{_num(self.hi)}")
        if self.read_only:
            parts.append("(read-only: restart to change)")
        return " ".join(parts)


def _num(v: float | None) -> str:
    return "-inf" if v is None else f"{v:g}"


def check_value(spec: Spec, value: Any) -> str | None:
    """Reason why ``value`` is not allowed for ``spec`` (None when it is)."""
    kind = spec.kind
    if kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    ok_type = {
        "bool": isinstance(value, bool),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, float),
        "str": isinstance(value, str),
        "float[]": isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                           for v in value),
    }[kind]
    if not ok_type:
        return f"{spec.name}={value!r} is not allowed: expected a {kind}"
    if kind in ("int", "float"):
        if not math.isfinite(value):
            return f"{spec.name}={value!r} is out of range: it must be finite"
        if (spec.lo is not None and value < spec.lo) or (spec.hi is not None and value > spec.hi):
            return f"{spec.name}={value!r} is out of range: allowed {_num(spec.lo)}..{_num(spec.hi)}" + (
                f" {spec.unit}" if spec.unit else "")
    if kind == "float[]" and not all(math.isfinite(v) for v in value):
        return f"{spec.name}={list(value)!r} is out of range: every entry must be finite"
    if spec.choices and value not in spec.choices:
        return f"{spec.name}={value!r} is not allowed: choose one of {', '.join(spec.choices)}"
    return None


def declare_all(node, specs: Iterable[Spec]) -> None:
    """Declare every parameter with its descriptor (values from -p / --params-file override)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    types = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
             "float": ParameterType.PARAMETER_DOUBLE, "str": ParameterType.PARAMETER_STRING,
             "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY}
    for s in specs:
        d = ParameterDescriptor(name=s.name, type=types[s.kind], description=s.text(), read_only=s.read_only)
        if s.choices:
            d.additional_constraints = "one of: " + ", ".join(s.choices)
        if s.kind == "float" and (s.lo is not None or s.hi is not None):
            d.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if s.lo is None else float(s.lo),
                to_value=math.inf if s.hi is None else float(s.hi), step=0.0)]
        if s.kind == "int" and (s.lo is not None or s.hi is not None):
            d.integer_range = [IntegerRange(from_value=int(s.lo if s.lo is not None else -2**63),
                                            to_value=int(s.hi if s.hi is not None else 2**63 - 1), step=1)]
        default = list(s.default) if s.kind == "float[]" else s.default
        node.declare_parameter(s.name, default, d)


def current_values(node, specs: Iterable[Spec]) -> dict[str, Any]:
    out = {}
    for s in specs:
        v = node.get_parameter(s.name).value
        out[s.name] = [float(x) for x in v] if s.kind == "float[]" else v
    return out


def help_text(executable: str, summary: str, specs: Sequence[Spec]) -> str:
    lines = [f"usage: ros2 run ifoadrc_ros {executable} [--ros-args -p NAME:=VALUE ... --params-file FILE]",
             "", summary, "", "parameters:"]
    for s in specs:
        default = s.default if s.kind != "str" else repr(s.default)
        lines.append(f"  {s.name} ({s.kind}, default {default}): {s.text()}")
    return "\n".join(lines)


def markdown_table(specs: Sequence[Spec]) -> str:
    rows = ["| parameter | type | default | unit | range / choices | live | meaning |",
            "|---|---|---|---|---|---|---|"]
    for s in specs:
        rng = ", ".join(s.choices) if s.choices else (
            f"{_num(s.lo)} .. {_num(s.hi)}" if (s.lo is not None or s.hi is not None) else "")
        default = f"{s.default:g}" if s.kind == "float" else repr(s.default)
        rows.append(f"| `{s.name}` | {s.kind} | {default} | {s.unit} | {rng} | "
                    f"{'no (restart)' if s.read_only else 'yes'} | {s.description} |")
    return "\n".join(rows)


def by_name(specs: Iterable[Spec]) -> Mapping[str, Spec]:
    return {s.name: s for s in specs}


#: read-only string parameter of both nodes: a motor YAML (``ifoadrc_core.plants.load_motor_yaml``
#: format, e.g. config/motor_60st_m00630c.yaml) that gives the defaults of the ``motor.*`` parameters
MOTOR_FILE = Spec("motor_file", "", "motor YAML giving the defaults of motor.* (load_motor_yaml format; "
                  "relative paths: working directory, then the package's config/)", read_only=True)


def motor_defaults(node, specs: Sequence[Spec]) -> tuple[Spec, ...]:
    """Declare ``motor_file``; when set, return ``specs`` with the ``motor.*`` defaults taken from
    that file (explicit ``motor.*`` values from -p / --params-file still win)."""
    from dataclasses import replace
    from pathlib import Path

    declare_all(node, [MOTOR_FILE])
    path = node.get_parameter("motor_file").value
    if not path:
        return tuple(specs)
    from ifoadrc_core.plants import load_motor_yaml

    candidates = [Path(path)]
    if not Path(path).is_absolute():
        try:
            from ament_index_python.packages import get_package_share_directory

            candidates.append(Path(get_package_share_directory("ifoadrc_ros")) / "config" / path)
        except Exception:  # not installed with an ament index: the working directory only
            pass
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        raise ValueError(f"motor_file={path!r} is not allowed: no such file")
    motor = load_motor_yaml(found)
    out = []
    for s in specs:
        if s.name.startswith("motor.") and hasattr(motor, s.name[6:]):
            value = getattr(motor, s.name[6:])
            s = replace(s, default=int(value) if s.kind == "int" else float(value))
        out.append(s)
    return tuple(out)


def declare_checked(node, specs: Sequence[Spec]) -> tuple[Mapping[str, Spec], dict[str, Any]]:
    """``motor_file`` defaults, declaration, then the start values checked (``ValueError`` with the
    reason, so a node with a bad -p/--params-file value does not start) -> (specs by name, values)."""
    specs = motor_defaults(node, specs)
    declare_all(node, specs)
    values = current_values(node, specs)
    for s in specs:
        reason = check_value(s, values[s.name])
        if reason:
            raise ValueError(reason)
    return by_name(specs), values


def _python(spec: Spec, value: Any) -> Any:
    if spec.kind == "float[]":
        return [float(x) for x in value]
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def candidate(specs: Mapping[str, Spec], values: Mapping[str, Any], params) -> tuple[dict[str, Any], str | None]:
    """``values`` with a parameter set applied, or the reason the first bad entry is refused."""
    cand = dict(values)
    for p in params:
        spec = specs.get(p.name)
        if spec is None:
            return cand, f"unknown parameter {p.name!r}"
        value = _python(spec, p.value)
        reason = check_value(spec, value)
        if reason:
            return cand, reason
        cand[p.name] = value
    return cand, None
