"""Parameter snapshots and changes in a bag (``rcl_interfaces/msg/ParameterEvent``).

``/parameter_events`` carries only changes, so the recorder also writes, once per recorded node
and when recording starts, a ParameterEvent with ``node`` set and ``new_parameters`` holding EVERY
parameter of that node, on the topic ``/ifoadrc/parameter_snapshot``. The same message type as
``/parameter_events`` means one decoder gives the full parameter state at any time: snapshot,
then the events in order. It is a topic rather than an MCAP metadata record because rosbags'
AnyReader, mcap-ros2 and ``ros2 bag play`` all see topics, and a topic keeps its log time.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._msgdefs import message_definition, typestore_for

SNAPSHOT_TOPIC = "/ifoadrc/parameter_snapshot"
EVENTS_TOPIC = "/parameter_events"
PARAMETER_EVENT = "rcl_interfaces/msg/ParameterEvent"

# rcl_interfaces/msg/ParameterType
_NOT_SET, _BOOL, _INT, _DOUBLE, _STRING = 0, 1, 2, 3, 4
_BYTES, _BOOLS, _INTS, _DOUBLES, _STRINGS = 5, 6, 7, 8, 9


@functools.lru_cache(maxsize=1)
def _store():
    return typestore_for({PARAMETER_EVENT: message_definition(PARAMETER_EVENT).text})


def _value_msg(store, value: Any):
    t = store.types["rcl_interfaces/msg/ParameterValue"]
    empty = dict(bool_value=False, integer_value=0, double_value=0.0, string_value="",
                 byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, bool),
                 integer_array_value=np.zeros(0, np.int64),
                 double_array_value=np.zeros(0, np.float64), string_array_value=[])
    if value is None:
        return t(type=_NOT_SET, **empty)
    if isinstance(value, (bool, np.bool_)):
        return t(**{**empty, "type": _BOOL, "bool_value": bool(value)})
    if isinstance(value, (int, np.integer)):
        return t(**{**empty, "type": _INT, "integer_value": int(value)})
    if isinstance(value, (float, np.floating)):
        return t(**{**empty, "type": _DOUBLE, "double_value": float(value)})
    if isinstance(value, str):
        return t(**{**empty, "type": _STRING, "string_value": value})
    if isinstance(value, (bytes, bytearray)):
        return t(**{**empty, "type": _BYTES,
                    "byte_array_value": np.frombuffer(bytes(value), np.uint8).copy()})
    items = list(value)
    if all(isinstance(v, (bool, np.bool_)) for v in items) and items:
        return t(**{**empty, "type": _BOOLS, "bool_array_value": np.array(items, bool)})
    if all(isinstance(v, str) for v in items) and items:
        return t(**{**empty, "type": _STRINGS, "string_array_value": items})
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in items):
        return t(**{**empty, "type": _INTS, "integer_array_value": np.array(items, np.int64)})
    if all(isinstance(v, (int, float, np.integer, np.floating)) for v in items):
        return t(**{**empty, "type": _DOUBLES, "double_array_value": np.array(items, np.float64)})
    raise ValueError(f"parameter value {value!r} has no ParameterValue type")


def encode_parameter_event(node: str, new: dict[str, Any], stamp_ns: int, *,
                           changed: dict[str, Any] | None = None,
                           deleted: tuple[str, ...] = ()) -> bytes:
    """CDR bytes of an ``rcl_interfaces/msg/ParameterEvent``, serialized with rosbags.

    Parameters
    ----------
    node : str
        Fully qualified node name.
    new : dict[str, Any]
        ``new_parameters``: name -> Python value (bool, int, float, str, bytes or a list).
    stamp_ns : int
        Event stamp, ns since the epoch.
    changed : dict[str, Any] or None
        ``changed_parameters``.
    deleted : tuple of str
        ``deleted_parameters`` (names).

    Returns
    -------
    bytes
    """
    store = _store()
    types = store.types
    param = types["rcl_interfaces/msg/Parameter"]
    params = lambda d: [param(name=k, value=_value_msg(store, v)) for k, v in d.items()]
    msg = types[PARAMETER_EVENT](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                   nanosec=stamp_ns % 1_000_000_000),
        node=node, new_parameters=params(new), changed_parameters=params(changed or {}),
        deleted_parameters=params(dict.fromkeys(deleted)))
    return bytes(store.serialize_cdr(msg, PARAMETER_EVENT))


def parameter_value(value_msg) -> Any:
    """The Python value of a decoded ``rcl_interfaces/msg/ParameterValue`` (None if not set)."""
    kind = int(value_msg.type)
    return {
        _NOT_SET: lambda v: None, _BOOL: lambda v: bool(v.bool_value),
        _INT: lambda v: int(v.integer_value), _DOUBLE: lambda v: float(v.double_value),
        _STRING: lambda v: str(v.string_value), _BYTES: lambda v: bytes(v.byte_array_value),
        _BOOLS: lambda v: [bool(x) for x in v.bool_array_value],
        _INTS: lambda v: [int(x) for x in v.integer_array_value],
        _DOUBLES: lambda v: [float(x) for x in v.double_array_value],
        _STRINGS: lambda v: [str(x) for x in v.string_array_value],
    }.get(kind, lambda v: None)(value_msg)


@dataclass(frozen=True)
class ParameterChange:
    """One parameter set, declared or deleted during the recording.

    Parameters
    ----------
    log_time_ns, stamp_ns : int
        Receive (log) time and event stamp, ns.
    node : str
        Node the parameter belongs to.
    name : str
        Parameter name.
    value : Any
        New value; None when deleted.
    kind : str
        ``"new"``, ``"changed"`` or ``"deleted"``.
    """

    log_time_ns: int
    stamp_ns: int
    node: str
    name: str
    value: Any
    kind: str


@dataclass
class ParameterLog:
    """Parameter state of the recorded nodes: start snapshot and every later change.

    Parameters
    ----------
    snapshot : dict[str, dict[str, Any]]
        Node -> its parameters when recording started.
    snapshot_time_ns : dict[str, int]
        Node -> log time of its snapshot, ns.
    changes : list of ParameterChange
        The later changes in log-time order.
    """

    snapshot: dict[str, dict[str, Any]] = field(default_factory=dict)
    snapshot_time_ns: dict[str, int] = field(default_factory=dict)
    changes: list[ParameterChange] = field(default_factory=list)

    def at(self, node: str, time_ns: int) -> dict[str, Any]:
        """Parameters of ``node`` in force at log time ``time_ns`` (ns).

        Returns
        -------
        dict[str, Any]
            The snapshot with every change logged at or before ``time_ns`` applied.
        """
        state = dict(self.snapshot.get(node, {}))
        for change in self.changes:
            if change.node == node and change.log_time_ns <= time_ns:
                if change.kind == "deleted":
                    state.pop(change.name, None)
                else:
                    state[change.name] = change.value
        return state


def read_parameter_log(bag) -> ParameterLog:
    """The :class:`ParameterLog` of an open :class:`~ifoadrc_core.bags.Bag`.

    The recorder logs a node's snapshot at the time it requested the parameters. Events logged
    before that are not applied on top of it (the snapshot already holds their effect); events
    logged at or after it are, so a set racing with the request is never lost (re-applying a
    value the snapshot already holds changes nothing).

    Parameters
    ----------
    bag : Bag
        An open bag (topics ``/ifoadrc/parameter_snapshot`` and ``/parameter_events``, when
        recorded).

    Returns
    -------
    ParameterLog
    """
    log = ParameterLog()
    topics = [t for t in (SNAPSHOT_TOPIC, EVENTS_TOPIC) if t in bag.topics]
    events = []
    for raw, msg in bag.decoded(topics):
        stamp = int(msg.stamp.sec) * 1_000_000_000 + int(msg.stamp.nanosec)
        if raw.topic == SNAPSHOT_TOPIC:
            log.snapshot[msg.node] = {p.name: parameter_value(p.value) for p in msg.new_parameters}
            log.snapshot_time_ns[msg.node] = raw.log_time_ns
            continue
        for kind, plist in (("new", msg.new_parameters), ("changed", msg.changed_parameters),
                            ("deleted", msg.deleted_parameters)):
            for p in plist:
                value = None if kind == "deleted" else parameter_value(p.value)
                events.append(ParameterChange(raw.log_time_ns, stamp, msg.node, p.name, value, kind))
    log.changes = [e for e in events
                   if e.log_time_ns >= log.snapshot_time_ns.get(e.node, -1)]
    return log
