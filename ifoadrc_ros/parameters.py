"""Declarative ROS parameters, free of rclpy.

One table of :class:`Spec` per node gives the declaration (descriptor with description, range,
choices, read-only), the ``--help`` text, the Markdown table of the documentation and the range
check of the node's single validating set-parameters callback. The tables themselves live in
``controller_params``, ``plant_params`` and ``bag_params``; ``_node_parameters`` declares them
on an rclpy node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["Spec", "check_value", "help_text", "markdown_table", "by_name", "candidate", "MOTOR_FILE",
           "with_motor_defaults", "find_motor_file"]


@dataclass(frozen=True)
class Spec:
    """One ROS parameter of a node.

    Parameters
    ----------
    name : str
        Parameter name (dots group, e.g. ``motor.rs_ohm``).
    default : bool, int, float, str, list of float or list of str
        Default value; its Python type fixes the parameter type (:attr:`kind`).
    description : str
        What the parameter sets (the descriptor's description starts with it).
    unit : str, optional
        Unit shown with the description (``"s"``, ``"rad/s"``, ...).
    lo, hi : float, optional
        Inclusive range of a number (None: unbounded on that side).
    choices : tuple of str, optional
        Allowed values of a string.
    read_only : bool, optional
        True when a change needs a restart (set it with ``-p`` or ``--params-file``).
    constraints : str, optional
        The admitted set in words where ``lo``/``hi``/``choices`` cannot say it (e.g. a rule that
        couples the value to another parameter); it becomes the descriptor's
        ``additional_constraints`` and is shown in ``--help`` and the Markdown tables. Text only:
        the check is the node's (or the core configuration's) own.
    """

    name: str
    default: Any
    description: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    constraints: str = ""

    @property
    def kind(self) -> str:
        """Parameter type: ``bool``, ``int``, ``float``, ``str``, ``float[]`` or ``str[]``."""
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "float"
        if isinstance(d, str):
            return "str"
        if d and all(isinstance(x, str) for x in d):
            return "str[]"
        return "float[]"

    def text(self) -> str:
        """The descriptor's description: meaning, unit, choices, range, read-only note."""
        parts = [self.description]
        if self.unit:
            parts.append(f"[{self.unit}]")
        if self.choices:
            parts.append("one of: " + ", ".join(self.choices))
        if self.lo is not None or self.hi is not None:
            parts.append(f"range {_num(self.lo)}..{_num(self.hi)}")
        if self.constraints:
            parts.append(f"({self.constraints})")
        if self.read_only:
            parts.append("(read-only: restart to change)")
        return " ".join(parts)

    def extremes(self) -> tuple[Any, ...]:
        """The admissible values at the edges of the parameter's set: both ends of a numeric range
        (an unbounded side: the default), every choice, both booleans; the default for a list.

        Returns
        -------
        tuple
            Candidate values of :attr:`kind`'s type (the costliest value of a parameter is one of them).
        """
        kind = self.kind
        if kind == "bool":
            return (False, True)
        if self.choices:
            return tuple(self.choices)
        if kind in ("int", "float"):
            cast = int if kind == "int" else float
            return tuple(dict.fromkeys(cast(self.default if b is None else b) for b in (self.lo, self.hi)))
        return (self.default,)


def _num(v: float | None) -> str:
    return "-inf" if v is None else f"{v:g}"


def _cell(v: float | None) -> str:
    return str(v) if isinstance(v, int) and not isinstance(v, bool) else _num(v)


def check_value(spec: Spec, value: Any) -> str | None:
    """Why ``value`` is not allowed for ``spec``.

    Parameters
    ----------
    spec : Spec
        The parameter.
    value : Any
        Candidate value (an int is accepted for a float parameter).

    Returns
    -------
    str or None
        One line ``name=value is out of range: ...`` / ``... is not allowed: ...``; None when the
        value is allowed.
    """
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
        "str[]": isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value),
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


def help_text(executable: str, summary: str, specs: Sequence[Spec]) -> str:
    """The ``--help`` text of a node executable.

    Parameters
    ----------
    executable : str
        Name after ``ros2 run ifoadrc_ros``.
    summary : str
        One paragraph on what the node does.
    specs : sequence of Spec
        Every parameter the node declares, in declaration order.

    Returns
    -------
    str
        Usage line, summary and one line per parameter.
    """
    lines = [f"usage: ros2 run ifoadrc_ros {executable} [--ros-args -p NAME:=VALUE ... --params-file FILE]",
             "", summary, "", "parameters:"]
    for s in specs:
        default = s.default if s.kind != "str" else repr(s.default)
        lines.append(f"  {s.name} ({s.kind}, default {default}): {s.text()}")
    return "\n".join(lines)


def markdown_table(specs: Sequence[Spec]) -> str:
    """A Markdown table of parameters (name, type, default, unit, range or choices, live, meaning).

    ``|`` inside a cell is escaped; "live" is "yes" for parameters a running node accepts; a
    spec's ``constraints`` follow its range in the "range / choices" cell.

    Parameters
    ----------
    specs : sequence of Spec
        The parameters, one row each, in this order.

    Returns
    -------
    str
        The table, without a trailing newline.
    """
    rows = ["| parameter | type | default | unit | range / choices | live | meaning |",
            "|---|---|---|---|---|---|---|"]
    for s in specs:
        rng = ", ".join(s.choices) if s.choices else (
            f"{_cell(s.lo)} .. {_cell(s.hi)}" if (s.lo is not None or s.hi is not None) else "")
        if s.constraints:
            rng = f"{rng}; {s.constraints}" if rng else s.constraints
        default = f"{s.default:g}" if s.kind == "float" else repr(s.default)
        cells = (f"`{s.name}`", s.kind, f"`{default}`", s.unit, rng, "no (restart)" if s.read_only else "yes",
                 s.description)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows)


def by_name(specs: Iterable[Spec]) -> Mapping[str, Spec]:
    """``{spec.name: spec}`` of a table."""
    return {s.name: s for s in specs}


#: read-only string parameter of the plant and controller nodes: a motor YAML
#: (``load_motor_yaml`` format, e.g. config/motor_60st_m00630c.yaml) giving the ``motor.*`` defaults
MOTOR_FILE = Spec("motor_file", "", "motor YAML giving the defaults of motor.* (load_motor_yaml format; "
                  "relative paths: working directory, then the package's config/)", read_only=True)


def find_motor_file(path: str, config_dirs: Sequence[Path] = ()) -> Path:
    """The file ``motor_file=path`` names.

    Parameters
    ----------
    path : str
        Absolute path, or relative to the working directory, then to each of ``config_dirs``.
    config_dirs : sequence of Path, optional
        Directories searched for a relative ``path`` after the working directory (the nodes pass
        the installed package's ``config/``).

    Returns
    -------
    Path
        The first existing file (``ValueError`` when there is none).
    """
    candidates = [Path(path)]
    if not Path(path).is_absolute():
        candidates += [Path(d) / path for d in config_dirs]
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        raise ValueError(f"motor_file={path!r} is not allowed: no such file")
    return found


def with_motor_defaults(specs: Sequence[Spec], motor) -> tuple[Spec, ...]:
    """``specs`` with the default of every ``motor.<field>`` taken from ``motor``.

    Parameters
    ----------
    specs : sequence of Spec
        A node's table.
    motor : PMSMParams
        The motor whose fields give the new defaults (explicit ``-p`` values still win).

    Returns
    -------
    tuple of Spec
    """
    out = []
    for s in specs:
        if s.name.startswith("motor.") and hasattr(motor, s.name[6:]):
            value = getattr(motor, s.name[6:])
            s = replace(s, default=int(value) if s.kind == "int" else float(value))
        out.append(s)
    return tuple(out)


def _python(spec: Spec, value: Any) -> Any:
    if spec.kind == "float[]":
        return [float(x) for x in value]
    if spec.kind == "str[]":
        return [str(x) for x in value]
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def candidate(specs: Mapping[str, Spec], values: Mapping[str, Any], params) -> tuple[dict[str, Any], str | None]:
    """The values a parameter set would give, or the reason it is refused.

    Parameters
    ----------
    specs : mapping of str to Spec
        The node's table by name.
    values : mapping of str to Any
        Current values.
    params : iterable
        The requested changes: objects with ``name`` and ``value`` (``rclpy.parameter.Parameter``).
        Names outside ``specs`` are parameters rclpy declares itself (``use_sim_time``,
        ``start_type_description_service``, ...; rclpy refuses undeclared names before any
        callback runs): they are accepted and left to rclpy, neither checked nor put in ``values``.

    Returns
    -------
    values : dict
        ``values`` with the set's entries of ``specs`` applied (up to the first refused entry).
    reason : str or None
        Why the first refused entry is refused; None when the whole set is allowed.
    """
    cand = dict(values)
    for p in params:
        spec = specs.get(p.name)
        if spec is None:  # declared by rclpy itself: its business
            continue
        value = _python(spec, p.value)
        reason = check_value(spec, value)
        if reason:
            return cand, reason
        cand[p.name] = value
    return cand, None
