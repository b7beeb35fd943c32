"""rosbag2 ``metadata.yaml``, version 9 (the version written by rosbag2 in Jazzy and Kilted).

The schema is that of ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``: under the key
``rosbag2_bagfile_information`` the fields ``version``, ``storage_identifier``, ``duration``
(``nanoseconds``), ``starting_time`` (``nanoseconds_since_epoch``), ``message_count``,
``topics_with_message_count`` (``topic_metadata``: ``name``, ``type``, ``serialization_format``,
``offered_qos_profiles``, ``type_description_hash``; ``message_count``), ``compression_format``,
``compression_mode``, ``relative_file_paths``, ``files`` (``path``, ``starting_time``,
``duration``, ``message_count``), ``custom_data`` and ``ros_distro``. Version 9 (rosbag2 PR #1476)
writes ``offered_qos_profiles`` as a YAML sequence whose policies are names (``keep_last``,
``reliable``, ``volatile``, ``automatic``) instead of the integers of version 8. MCAP chunk
compression is a storage-plugin setting, so ``compression_format``/``compression_mode`` stay empty
(rosbag2's own file/message compression is not used).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..validation import safe_yaml
from ._errors import BagError

METADATA_VERSION = 9
METADATA_FILE = "metadata.yaml"
ROOT_KEY = "rosbag2_bagfile_information"
INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE {sec: 9223372036, nsec: 854775807}

_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
               "best_available")


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile of a recorded publisher.

    Parameters
    ----------
    history, reliability, durability, liveliness : str
        rmw policy names (``keep_last``, ``reliable``, ``volatile``, ``automatic``, ...).
    depth : int
        History depth.
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int
        Durations, ns (``INFINITE_NS``: infinite).
    avoid_ros_namespace_conventions : bool
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (("history", _HISTORY), ("reliability", _RELIABILITY),
                              ("durability", _DURABILITY), ("liveliness", _LIVELINESS)):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"{name}={value!r} is not a QoS policy name: choose {allowed}")
        if self.depth < 0:
            raise ValueError(f"depth={self.depth} is out of range: must be >= 0")

    def to_yaml(self) -> dict[str, Any]:
        """The version-9 mapping of rosbag2's ``convert<Rosbag2QoS>::encode``."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _time(self.deadline_ns),
            "lifespan": _time(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _time(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_yaml(cls, item: dict[str, Any]) -> QosProfile:
        """The profile of one metadata.yaml entry (policy names, or the integers of version <= 8)."""
        def ns(value: dict[str, int]) -> int:
            return int(value["sec"]) * 1_000_000_000 + int(value["nsec"])

        def name(value: Any, table: tuple[str, ...]) -> str:  # version <= 8 stored integers
            return table[value] if isinstance(value, int) and 0 <= value < len(table) else str(value)

        return cls(
            history=name(item["history"], _HISTORY),
            depth=int(item["depth"]),
            reliability=name(item["reliability"], _RELIABILITY),
            durability=name(item["durability"], _DURABILITY),
            deadline_ns=ns(item["deadline"]),
            lifespan_ns=ns(item["lifespan"]),
            liveliness=name(item["liveliness"], _LIVELINESS),
            liveliness_lease_duration_ns=ns(item["liveliness_lease_duration"]),
            avoid_ros_namespace_conventions=bool(item["avoid_ros_namespace_conventions"]),
        )


def dump_qos_profiles(profiles: list[QosProfile] | tuple[QosProfile, ...]) -> str:
    """The YAML string rosbag2 stores in the MCAP channel metadata ``offered_qos_profiles``."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_yaml() for p in profiles], sort_keys=False).strip()


def parse_qos_profiles(value: Any, *, tolerant: bool = False) -> tuple[QosProfile, ...]:
    """QoS profiles from a metadata.yaml sequence or a channel-metadata YAML string.

    ``tolerant``: a malformed entry (a damaged bag's channel metadata) gives no profiles instead
    of an error; QoS is informative and must not block reading or repairing the messages.
    """
    if not value:
        return ()
    try:
        items = safe_yaml(value) if isinstance(value, str) else value
        return tuple(QosProfile.from_yaml(item) for item in items or ())
    except Exception:  # noqa: BLE001 - any shape of damage: YAMLError, KeyError, TypeError, ValueError...
        if tolerant:
            return ()
        raise


@dataclass(frozen=True)
class TopicRecord:
    """One ``topics_with_message_count`` entry of ``metadata.yaml``.

    Parameters
    ----------
    name, msgtype : str
        Topic name and type.
    message_count : int
    offered_qos_profiles : tuple of QosProfile
    type_description_hash : str
    serialization_format : str
    """

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = "cdr"


def build_metadata(*, relative_file: str, topics: list[TopicRecord], starting_time_ns: int,
                   duration_ns: int, custom_data: dict[str, str] | None = None,
                   ros_distro: str = "") -> dict[str, Any]:
    """The ``metadata.yaml`` mapping (version 9) of a one-file MCAP bag.

    Parameters
    ----------
    relative_file : str
        Name of the MCAP file in the bag directory.
    topics : list of TopicRecord
    starting_time_ns, duration_ns : int
        First log time and duration, ns.
    custom_data : dict[str, str] or None
    ros_distro : str

    Returns
    -------
    dict[str, Any]
    """
    count = sum(t.message_count for t in topics)
    start = {"nanoseconds_since_epoch": int(starting_time_ns)}
    duration = {"nanoseconds": int(duration_ns)}
    return {ROOT_KEY: {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t.name,
                "type": t.msgtype,
                "serialization_format": t.serialization_format,
                "offered_qos_profiles": [q.to_yaml() for q in t.offered_qos_profiles],
                "type_description_hash": t.type_description_hash,
            }, "message_count": int(t.message_count)}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_file],
        "files": [{"path": relative_file, "starting_time": dict(start),
                   "duration": dict(duration), "message_count": count}],
        "custom_data": {str(k): str(v) for k, v in (custom_data or {}).items()} or None,
        "ros_distro": ros_distro,
    }}


def write_metadata(bag_dir: Path, metadata: dict[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (temporary file, then rename; after a failure such as a
    full disk the temporary file is removed and the old ``metadata.yaml``, if any, is unchanged)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + ".tmp")
    try:
        tmp.write_text(yaml.safe_dump(metadata, sort_keys=False, default_flow_style=False),
                       encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# (field, type) per version-9 level; a test checks every field of a written file against these.
_TOP_FIELDS: tuple[tuple[str, type | tuple[type, ...]], ...] = (
    ("version", int), ("storage_identifier", str), ("duration", dict), ("starting_time", dict),
    ("message_count", int), ("topics_with_message_count", list), ("compression_format", str),
    ("compression_mode", str), ("relative_file_paths", list), ("files", list),
    ("custom_data", (dict, type(None))), ("ros_distro", str))
_TOPIC_FIELDS = (("name", str), ("type", str), ("serialization_format", str),
                 ("offered_qos_profiles", (list, str)), ("type_description_hash", str))
_FILE_FIELDS = (("path", str), ("starting_time", dict), ("duration", dict), ("message_count", int))


def validate_metadata(metadata: Any) -> list[str]:
    """Check a ``metadata.yaml`` mapping against the version-9 schema.

    Parameters
    ----------
    metadata : Any
        The loaded mapping.

    Returns
    -------
    list of str
        The problems, one line each; empty when valid.
    """
    if not isinstance(metadata, dict) or not isinstance(metadata.get(ROOT_KEY), dict):
        return [f"top-level key {ROOT_KEY!r} missing"]
    info = metadata[ROOT_KEY]
    problems: list[str] = []

    def check(where: str, mapping: Any, fields) -> None:
        if not isinstance(mapping, dict):
            problems.append(f"{where} is not a mapping")
            return
        for name, typ in fields:
            if name not in mapping:
                problems.append(f"{where}.{name} missing")
            elif not isinstance(mapping[name], typ) or isinstance(mapping[name], bool):
                problems.append(f"{where}.{name}={mapping[name]!r} has the wrong type")

    check(ROOT_KEY, info, _TOP_FIELDS)
    if problems:
        return problems
    if not 1 <= info["version"] <= METADATA_VERSION:
        problems.append(f"version={info['version']} is not in 1..{METADATA_VERSION}")
    for key, sub in (("duration", "nanoseconds"), ("starting_time", "nanoseconds_since_epoch")):
        if not isinstance(info[key].get(sub), int):
            problems.append(f"{key}.{sub} missing or not an integer")
    for i, entry in enumerate(info["topics_with_message_count"]):
        where = f"topics_with_message_count[{i}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("message_count"), int):
            problems.append(f"{where}.message_count missing or not an integer")
            continue
        check(f"{where}.topic_metadata", entry.get("topic_metadata"), _TOPIC_FIELDS)
    for i, entry in enumerate(info["files"]):
        check(f"files[{i}]", entry, _FILE_FIELDS)
    total = sum(e.get("message_count", 0) for e in info["topics_with_message_count"]
                if isinstance(e, dict) and isinstance(e.get("message_count"), int))
    if not problems and total != info["message_count"]:
        problems.append(f"message_count={info['message_count']} differs from the topic sum {total}")
    return problems


def read_metadata(bag_dir: Path) -> dict[str, Any]:
    """Load and validate ``bag_dir/metadata.yaml``.

    Parameters
    ----------
    bag_dir : Path
        The bag directory.

    Returns
    -------
    dict[str, Any]

    Raises
    ------
    BagError
        Unreadable, empty, invalid YAML or not version-9 metadata: one line naming the file.
    """
    path = Path(bag_dir) / METADATA_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None
    if not text.strip():
        raise BagError(f"{path}: file is empty")
    try:
        metadata = safe_yaml(text)
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())
        raise BagError(f"{path}: invalid YAML: {first}") from None
    problems = validate_metadata(metadata)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise BagError(f"{path}: not a rosbag2 metadata file: {problems[0]}{more}")
    return metadata
