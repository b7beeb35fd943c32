"""Argument validation of the whole core, with one error format.

Every check returns the validated value (converted) or raises a one-line ``ValueError``::

    name=value is out of range: rule

(or ``name=value is not allowed: rule`` for a value outside a set of choices or a combination
that is not allowed). The bottom layer: it imports nothing of the project.

The command-line options of every ``ifoadrc`` verb use the same format (``--duration=-1.0 is out
of range: ...``) through :class:`OptionParser` (argparse errors as one capped line, exit code 2),
the argparse ``type=`` factories :func:`number_option` and :func:`path_option`, and
:func:`usage_error` for checks after parsing.
"""
from __future__ import annotations

import argparse
import math
import numbers
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["ALGORITHMS", "out_of_range", "check_real", "check_finite", "check_positive", "check_nonneg",
           "check_int", "check_choice", "check_rated_speed", "MESSAGE_LIMIT", "cap_message", "not_allowed",
           "check_writable_dir", "check_writable_file", "number_option", "path_option", "OptionParser",
           "usage_error", "MAX_YAML_VALUES", "safe_yaml", "read_yaml_file"]

#: The three ADRC algorithms (observer kinds): IO-ADRC (linear ESO), FO-ADRC (FO-ESO), IFO-ADRC (IFO-ESO).
ALGORITHMS = ("io", "fo", "ifo")


def out_of_range(name: str, value: Any, rule: str) -> ValueError:
    """The error ``"name=value is out of range: rule"`` (returned, to be raised by the caller).

    Parameters
    ----------
    name : str
        Parameter name as the user wrote it.
    value : object
        The rejected value (shown with ``repr``).
    rule : str
        What an accepted value satisfies.

    Returns
    -------
    ValueError
    """
    return ValueError(f"{name}={value!r} is out of range: {rule}")


def check_real(name: str, value: Any, rule: str, ok: Callable[[float], bool] | None = None) -> float:
    """A finite real number (``bool`` excluded) that satisfies ``ok``.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    rule : str
        The rule stated in the error.
    ok : callable, optional
        Extra condition on ``float(value)``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or (ok is not None and not ok(float(value))):
        raise out_of_range(name, value, rule)
    return float(value)


def check_finite(name: str, value: Any, rule: str = "it must be a finite number") -> float:
    """``float(value)`` if it is finite (any value ``float()`` accepts, e.g. numpy scalars).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        Converted with ``float``.
    rule : str
        The rule stated in the error.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"`` (value after conversion).
    """
    value = float(value)
    if not math.isfinite(value):
        raise out_of_range(name, value, rule)
    return value


def check_positive(name: str, value: Any, what: str, upper: float | None = None, unit: str = "") -> float:
    """A finite number > 0 (and < ``upper`` if given).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check (an ``int`` or ``float``).
    what : str
        What the parameter is, e.g. ``"the sampling period"``.
    upper : float, optional
        Exclusive upper bound.
    unit : str
        Unit appended to the rule, with its leading space (``" s"``, ``" rad/s"``).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: <what> must be a finite number > 0<unit>"`` or
        ``"... must be 0 < name < upper<unit>"``.
    """
    bound = f"0 < {name} < {upper:.6g}{unit}" if upper is not None else f"a finite number > 0{unit}"
    return check_real(name, value, f"{what} must be {bound}", lambda v: v > 0 and (upper is None or v < upper))


def check_nonneg(name: str, value: Any, what: str, unit: str = "") -> float:
    """A finite number >= 0.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    what : str
        What the parameter is.
    unit : str
        Unit appended to the rule, with its leading space.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        ``"name=value is out of range: <what> must be a finite number >= 0<unit>"``.
    """
    return check_real(name, value, f"{what} must be a finite number >= 0{unit}", lambda v: v >= 0)


def check_int(name: str, value: Any, lo: int, hi: int | None = None, rule: str | None = None, *,
              integral_float: bool = False) -> int:
    """An integer in ``lo..hi`` (``bool`` excluded).

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check (Python or numpy integer).
    lo : int
        Smallest accepted value.
    hi : int, optional
        Largest accepted value (no upper bound if None).
    rule : str, optional
        The rule stated in the error; default ``"it must be an integer in lo..hi"`` (or
        ``">= lo"``).
    integral_float : bool
        Also accept a float with an integer value (``7.0``).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``"name=value is out of range: rule"``.
    """
    ok = isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, bool)
    if not ok and integral_float and isinstance(value, float) and value.is_integer():
        ok = True
    if not ok or int(value) < lo or (hi is not None and int(value) > hi):
        if rule is None:
            rule = f"it must be an integer in {lo}..{hi}" if hi is not None else f"it must be an integer >= {lo}"
        raise out_of_range(name, value, rule)
    return int(value)


def check_choice(name: str, value: Any, choices: tuple[str, ...], rule: str | None = None) -> str:
    """One of ``choices``.

    Parameters
    ----------
    name : str
        Parameter name.
    value : object
        The value to check.
    choices : tuple of str
        The accepted values.
    rule : str, optional
        The rule stated in the error; default ``"choose one of 'a', 'b'"``.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        ``"name=value is out of range: choose one of ..."``.
    """
    if not isinstance(value, str) or value not in choices:
        raise out_of_range(name, value, rule or f"choose one of {', '.join(repr(c) for c in choices)}")
    return value


def check_rated_speed(name: str, speed_rpm: float, rated_speed_rpm: float, allow_over_rated_speed: bool) -> float:
    """A speed reference within the motor's rated speed (or any speed when allowed).

    Parameters
    ----------
    name : str
        Parameter name (``"speed_ref_rpm"``).
    speed_rpm : float
        Speed reference (r/min); for a profile its largest magnitude.
    rated_speed_rpm : float
        Rated speed of the motor (r/min).
    allow_over_rated_speed : bool
        Accept any speed.

    Returns
    -------
    float
        ``speed_rpm``.

    Raises
    ------
    ValueError
        ``"name=value is out of range: |name| must be <= the rated speed R r/min unless
        allow_over_rated_speed=True"``.
    """
    if not allow_over_rated_speed and abs(speed_rpm) > rated_speed_rpm:
        raise out_of_range(name, speed_rpm, f"|{name}| must be <= the rated speed {rated_speed_rpm:g} r/min unless "
                                            f"allow_over_rated_speed=True")
    return speed_rpm


#: Longest error message a command prints (characters, "…" included).
MESSAGE_LIMIT = 300


def cap_message(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` on one line (every line boundary ``str.splitlines`` knows becomes a space, other
    non-printable characters are escaped, e.g. ``\\x00``), at most ``limit`` characters.

    Parameters
    ----------
    text : str
        The message.
    limit : int, optional
        Largest length; a longer message is cut and ends with "…".

    Returns
    -------
    str
    """
    line = " ".join(str(text).splitlines())
    if not line.isprintable():  # damaged bytes quoted in a message: NUL, escapes, ...
        line = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in line)
    return line if len(line) <= limit else line[:limit - 1] + "…"


def not_allowed(name: str, value: Any, rule: str) -> ValueError:
    """The error ``"name=value is not allowed: rule"`` (returned, to be raised by the caller).

    Parameters
    ----------
    name : str
        Parameter or option name as the user wrote it.
    value : object
        The rejected value (shown with ``repr``).
    rule : str
        What an accepted value satisfies.

    Returns
    -------
    ValueError
    """
    return ValueError(f"{name}={value!r} is not allowed: {rule}")


def _probe(directory: Path) -> None:
    """Create and remove a file in ``directory`` (``OSError`` when that is not possible)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".ifoadrc_probe_", dir=directory)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot create a file in {str(directory)!r}: {_reason(exc)}") from None
    os.close(fd)
    os.unlink(probe)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def check_writable_dir(option: str, path: str | os.PathLike) -> Path:
    """An output directory that exists and accepts a new file, or that can be created.

    Nothing is created: a probe file is written and removed in the directory, or (when it does
    not exist yet) in its nearest existing ancestor, which must be a directory. Works where
    permission bits do not block (root).

    Parameters
    ----------
    option : str
        The option as the user wrote it (``"--out"``).
    path : str or path-like
        The directory.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        ``"option='path' is not allowed: it must be a writable directory (reason)"``.
    """
    p = Path(path)
    try:
        base = p.absolute()
        while not base.exists() and base != base.parent:
            base = base.parent
        if not base.is_dir():
            raise NotADirectoryError(20, f"{str(base)!r} is not a directory")
        _probe(base)
    except OSError as exc:
        raise not_allowed(option, str(path), f"it must be a writable directory ({_reason(exc)})") from None
    return p


def check_writable_file(option: str, path: str | os.PathLike) -> Path:
    """An output file that can be written: its directory exists and accepts it; it is no directory.

    Nothing is left behind: an existing file is opened for appending and closed unchanged, a new
    one is probed with a removed temporary file beside it.

    Parameters
    ----------
    option : str
        The option as the user wrote it (``"--out"``).
    path : str or path-like
        The file.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        ``"option='path' is not allowed: it must be a writable file (reason)"``.
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise IsADirectoryError(21, "it is a directory")
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise FileNotFoundError(2, f"{str(parent)!r} is not an existing directory")
        if p.exists():
            with open(p, "a", encoding="utf-8"):
                pass
        else:
            _probe(parent)
    except OSError as exc:
        raise not_allowed(option, str(path), f"it must be a writable file ({_reason(exc)})") from None
    return p


def number_option(option: str, rule: str, ok: Callable[[float], bool] = math.isfinite,
                  integer: bool = False) -> Callable[[str], float | int]:
    """An argparse ``type=`` that parses a number and checks it.

    Parameters
    ----------
    option : str
        The option as the user writes it (``"--duration"``), named in the error.
    rule : str
        What an accepted value satisfies, e.g. ``"a finite number >= 0 s"``.
    ok : callable, optional
        Condition on the parsed value (only finite values reach it; default: finite).
    integer : bool, optional
        Parse an integer instead of a float.

    Returns
    -------
    callable
        ``str -> float`` (or ``int``) raising ``argparse.ArgumentTypeError`` with
        ``"option=value is out of range: rule"`` (``"... is not allowed: rule"`` when the text is
        no number).
    """
    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(str(not_allowed(option, text, rule))) from None
        if not math.isfinite(value) or not ok(value):
            raise argparse.ArgumentTypeError(str(out_of_range(option, value, rule)))
        return value

    parse.__name__ = "number"
    return parse


def path_option(option: str, kind: str) -> Callable[[str], Path | str]:
    """An argparse ``type=`` for an output path, checked for writability when parsed.

    Parameters
    ----------
    option : str
        The option as the user writes it (``"--out"``).
    kind : {"dir", "file"}
        :func:`check_writable_dir` or :func:`check_writable_file` (nothing is created).

    Returns
    -------
    callable
        ``str -> Path`` (``""`` stays ``""``: no output) raising ``argparse.ArgumentTypeError``.
    """
    check = {"dir": check_writable_dir, "file": check_writable_file}[kind]

    def parse(text: str) -> Path | str:
        if text == "":
            return text
        try:
            return check(option, text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = "path"
    return parse


def usage_error(prog: str, message: Any) -> int:
    """Print ``"prog: message"`` as one capped line on stderr; returns the usage exit code 2.

    Parameters
    ----------
    prog : str
        The command, e.g. ``"ifoadrc stack"``.
    message : object
        The error (a ``ValueError`` from a check, or text).

    Returns
    -------
    int
        2.
    """
    print(cap_message(f"{prog}: {message}"), file=sys.stderr)
    return 2


class OptionParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one capped line ``"prog: message"`` (exit 2).

    A message of a ``type=`` check that already names its option (``--duration=-1.0 is out of
    range: ...``) is printed without argparse's ``argument --duration:`` prefix; sub-parsers are
    of the same class.
    """

    def error(self, message: str):  # noqa: D102 - argparse API
        m = re.match(r"argument ([^:]+): (.*)", message, re.S)
        if m and m.group(2).startswith(tuple(f"{o}=" for o in m.group(1).split("/"))):
            message = m.group(2)
        self.exit(usage_error(self.prog, message))


#: Most values (scalars and containers, an alias counted each time it is used) a YAML document of
#: the project may hold: every configuration file, protocol, sweep and bag metadata is far smaller.
MAX_YAML_VALUES = 100_000


def safe_yaml(text: str) -> Any:
    """``yaml.safe_load(text)`` that only ever fails with a one-line ``yaml.YAMLError``.

    Beyond PyYAML's own errors it refuses what would break (or hang) the code reading the
    document: nesting deeper than the interpreter's recursion limit, an integer of more digits
    than Python converts, an alias inside the value it names (a cyclic document, on which any
    recursive walk never ends) and aliases that expand to more than :data:`MAX_YAML_VALUES`
    values (exponential "billion laughs" documents).

    Parameters
    ----------
    text : str
        The document.

    Returns
    -------
    Any
        The loaded document.
    """
    import yaml  # PyYAML is needed only to read files: the numeric core imports without it

    try:
        doc = yaml.safe_load(text)
    except RecursionError:
        raise yaml.YAMLError("the document is nested too deeply") from None
    except ValueError as exc:  # e.g. an integer longer than sys.get_int_max_str_digits()
        raise yaml.YAMLError(f"a value cannot be converted: {cap_message(exc, 120)}") from None
    count, path, stack = 0, set(), [(None, iter((doc,)))]
    while stack:  # iterative depth-first walk: no recursion, the current path for cycles
        owner, items = stack[-1]
        item = next(items, stack)
        if item is stack:
            stack.pop()
            path.discard(id(owner))
            continue
        count += 1
        if count > MAX_YAML_VALUES:
            raise yaml.YAMLError(f"the document holds more than {MAX_YAML_VALUES} values (aliases expanded)")
        if isinstance(item, (dict, list)):
            if id(item) in path:
                raise yaml.YAMLError("an alias refers to a value that contains it (a cyclic document)")
            path.add(id(item))
            stack.append((item, iter(item.items() if isinstance(item, dict) else item)))
        elif isinstance(item, tuple):  # a (key, value) pair of a mapping
            stack.append((item, iter(item)))
    return doc


def read_yaml_file(path, kind: str, error: type[Exception], needs: str, max_bytes: int | None = None) -> Any:
    """The document of a YAML file of the user's (a protocol, a sweep), every failure one line.

    Parameters
    ----------
    path : Path or str
        The file.
    kind : str
        What the file is, for the messages (``"protocol"``).
    error : type
        The exception raised (``ProtocolError``); its message names the file.
    needs : str
        What a file of this kind needs, for the message about an empty file.
    max_bytes : int, optional
        Larger files are refused before they are parsed.

    Returns
    -------
    Any
        The loaded document (never None).
    """
    import yaml  # as in safe_yaml

    p = Path(path)
    try:
        if max_bytes is not None and p.is_file() and p.stat().st_size > max_bytes:
            raise error(f"{p}: {p.stat().st_size} bytes is more than a {kind} file may have ({max_bytes} bytes)")
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{p}: no such file") from None
    except IsADirectoryError:
        raise error(f"{p}: is a directory, not a {kind} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{p}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        doc = safe_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise error(f"{p}: not valid YAML{where}: {problem}") from None
    if doc is None:
        raise error(f"{p}: the file is empty: a {kind} needs {needs}")
    return doc
